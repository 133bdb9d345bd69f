"""``hmamp demo``: the shipped policies against DPPCP, then the report."""

from __future__ import annotations

import json


from hmamp.cli import main
from hmamp.eval.evaluate import DATA_DIR

SHIPPED = [DATA_DIR / "runs" / m / f for m in ("hmamp", "clone", "rl-noamp") for f in ("policy.pt", "metrics.csv", "PROVENANCE.md")]


def test_shipped_policies_are_small_and_documented():
    for path in SHIPPED:
        assert path.is_file(), path
        assert path.stat().st_size < 3_000_000, path  # weights only, a few MB at most


def test_demo_writes_the_report(tmp_path, capsys):
    out = tmp_path / "report"
    assert main(["demo", "--trials", "2", "--envs", "2", "--out", str(out)]) == 0
    table = capsys.readouterr().out
    for method in ("hmamp", "clone", "rl-noamp", "dppcp"):
        assert method in table
        doc = json.loads((out / f"eval_{method}.json").read_text())
        assert doc["trials"] == 2
    for name in ("index.md", "index.html", "training_rewards.png", "discriminator.png", "head_paths.png", "nail_force.png", "blow.png"):
        assert (out / name).is_file(), name
    page = (out / "index.md").read_text()
    assert "Table I" in page and "knock impulse: the impact" in page and "peak nail force" in page
    for row in ("impact impulse", "peak nail force"):
        assert row in table


def test_demo_refuses_a_report_folder_that_is_not_one(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("mine")
    assert main(["demo", "--trials", "1", "--envs", "1", "--out", str(tmp_path)]) == 2
    assert capsys.readouterr().err.startswith("hmamp: error:")
    assert (tmp_path / "notes.txt").read_text() == "mine"
