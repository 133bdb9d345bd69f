"""benchmarks/table_one.py: Table I of the shipped policies, on a few nails (the driver, not its figures)."""

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RUNS = ROOT / "hmamp/data/runs"


@pytest.fixture(scope="module")
def table_one():
    spec = importlib.util.spec_from_file_location("table_one", ROOT / "benchmarks/table_one.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["table_one"] = module
    spec.loader.exec_module(module)
    return module


def test_the_table_sets_each_method_beside_dppcp_and_the_paper(table_one, tmp_path, capsys):
    out = tmp_path / "t.json"
    assert table_one.main(["--arm", "gen3", "--hmamp", str(RUNS / "hmamp"), "--rl-noamp", str(RUNS / "rl-noamp"),
                           "--trials", "4", "--envs", "4", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "| impact impulse (the blow) | N*s |" in text and "1.80x" in text and "0.33x" in text
    assert out.is_file()


def test_a_policy_on_the_other_arm_is_refused(table_one, capsys):
    assert table_one.main(["--arm", "unlimited", "--hmamp", str(RUNS / "hmamp"), "--rl-noamp", str(RUNS / "rl-noamp"),
                           "--trials", "2", "--envs", "2"]) == 2
    assert capsys.readouterr().err.startswith("hmamp: error: ")
