"""``hmamp train --look-every``: looks at the policy during training keep its best checkpoint."""

from __future__ import annotations

import json
import math

import torch

from hmamp.cli import main
from hmamp.eval.evaluate import find_policy_file
from hmamp.eval.looks import BEST_POLICY, LOOKS_FILE, score

QUICK = ["train", "--preset", "quick", "--iterations", "4", "--no-progress", "--set", "look.trials=4"]


def weights(path):
    return torch.load(path, weights_only=True)["mlp"]


def test_score_puts_the_weaker_of_knocks_and_backswing_first_then_frechet():
    a = {"success": 1.0, "swing": 0.5, "frechet_m": 0.1}
    b = {"success": 0.6, "swing": 0.6, "frechet_m": 0.3}
    c = {"success": 0.6, "swing": 0.9, "frechet_m": 0.2}
    nothing = {"success": 0.6, "swing": 0.6, "frechet_m": math.nan}
    assert score(b) > score(a) and score(c) > score(b) > score(nothing)
    winds_up = {"success": 0.0, "swing": 0.6, "frechet_m": math.nan}
    still = {"success": 0.0, "swing": 0.0, "frechet_m": math.nan}
    assert score(winds_up) > score(still)


def test_a_run_without_the_style_keeps_its_best_knocks():
    """RL-noAMP and the style-0 control are not paid to wind up: a chance wind-up in an early look
    does not beat the later looks that knock more (the wall nail's RL-noAMP, 2026-12-24)."""
    early = {"success": 0.52, "swing": 0.02, "frechet_m": 0.33}
    late = {"success": 1.0, "swing": 0.0, "frechet_m": 0.33}
    assert score(early) > score(late)  # with the style: the weaker of the two rates first
    assert score(late, style=False) > score(early, style=False)
    nearer = dict(late, frechet_m=0.30)
    assert score(nearer, style=False) > score(late, style=False)


def test_looks_keep_the_best_policy_and_leave_training_as_it_was(tmp_path, capsys):
    assert main(QUICK + ["--look-every", "2", "--out", str(tmp_path / "looked")]) == 0
    assert main(QUICK + ["--out", str(tmp_path / "plain")]) == 0
    looked, plain = tmp_path / "looked", tmp_path / "plain"
    doc = json.loads((looked / LOOKS_FILE).read_text())
    assert [e["iteration"] for e in doc["looks"]] == [2, 4]
    assert doc["best"] == max(doc["looks"], key=score)
    for e in doc["looks"]:
        assert 0.0 <= e["success"] <= 1.0 and 0.0 <= e["swing"] <= 1.0 and e["env_steps"] == e["iteration"] * 16 * 24
        knock_s = e["knock_time_median_s"]  # NaN (None as read back) when no trial knocked
        assert (knock_s is None or math.isnan(knock_s)) if e["success"] == 0 else 0.0 < knock_s <= 152 * 0.02
    assert (looked / BEST_POLICY).is_file() and not list(looked.glob(f".{BEST_POLICY}*"))
    assert find_policy_file(looked) == looked / BEST_POLICY and find_policy_file(plain) == plain / "policy.pt"
    assert not (plain / BEST_POLICY).exists() and not (plain / LOOKS_FILE).exists()
    # the looks neither change the weights nor the random streams of training
    final_looked, final_plain = weights(looked / "policy.pt"), weights(plain / "policy.pt")
    assert all(torch.equal(final_looked[k], final_plain[k]) for k in final_plain)
    if doc["best"]["iteration"] == 4:
        best = weights(looked / BEST_POLICY)
        assert all(torch.equal(best[k], final_plain[k]) for k in final_plain)

    # resumed, the run keeps its looks and adds the new ones
    assert main(["train", "--out", str(looked), "--resume", "--iterations", "6", "--no-progress"]) == 0
    doc = json.loads((looked / LOOKS_FILE).read_text())
    assert [e["iteration"] for e in doc["looks"]] == [2, 4, 6]


def test_a_broken_looks_file_is_refused_in_one_line(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(QUICK[:4] + ["2", "--no-progress", "--set", "look.trials=2", "--look-every", "2", "--out", str(out)]) == 0
    (out / LOOKS_FILE).write_text("{not json")
    capsys.readouterr()
    assert main(["train", "--out", str(out), "--resume", "--iterations", "3", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("hmamp: error:") and LOOKS_FILE in err and len(err.strip().splitlines()) == 1


def test_a_run_without_the_skill_is_warned_once_and_the_progress_line_shows_the_look(tmp_path, capsys):
    out = tmp_path / "warned"
    args = QUICK + ["--look-every", "2", "--set", f"look.warn_after_steps={2 * 16 * 24}", "--out", str(out)]
    assert main(args) == 0
    doc = json.loads((out / LOOKS_FILE).read_text())
    assert not any(e["success"] >= 0.95 and e["swing"] >= 0.95 for e in doc["looks"])  # 4 quick iterations
    err = capsys.readouterr().err
    assert err.count("hmamp: warning: no look has knocked and wound up") == 1
    assert [bool(e.get("warned")) for e in doc["looks"]] == [True, False]
    assert main(["train", "--out", str(out), "--resume", "--iterations", "6", "--no-progress"]) == 0
    assert "hmamp: warning" not in capsys.readouterr().err  # warned once per run, resumes included


def test_the_look_hook_returns_the_last_rates_for_the_progress_line():
    from hmamp.eval.looks import BestCheckpoint

    hook = BestCheckpoint.__new__(BestCheckpoint)
    hook.looks = []
    assert hook.progress() == {}
    hook.looks = [{"success": 0.29, "swing": 0.78}]
    assert hook.progress() == {"look": "knocks 29% wind-up 78%"}
