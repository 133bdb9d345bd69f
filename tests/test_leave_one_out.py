"""``benchmarks/leave_one_out.py`` end to end on the quick preset: the RL-noAMP baseline, seeds with
clips left out in turn, a style-0 control, the table and its summary."""

import json
import subprocess
import sys
from pathlib import Path

from hmamp.motion.clip import load_clip, save_clip

ROOT = Path(__file__).resolve().parents[1]


def test_seeds_with_clips_left_out_in_turn(tmp_path):
    clips = tmp_path / "clips"
    clips.mkdir()
    builtin = load_clip(ROOT / "hmamp/data/synthetic_hammering.json")
    for k in range(2):
        save_clip(builtin, clips / f"clip{k}.json")
    out = tmp_path / "loo"
    cmd = [sys.executable, str(ROOT / "benchmarks/leave_one_out.py"), "--seeds", "3..4", "--clips", str(clips),
           "--preset", "quick", "--minutes", "0.02", "--eval-minutes", "0.01", "--trials", "2", "--controls", "1",
           "--out", str(out)]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    assert "skill on 0 of 2 seeds" in done.stdout  # a few quick iterations reach nothing
    summary = json.loads((out / "summary.json").read_text())
    assert summary["seeds"] == 2 and summary["reached"] == 0 and 0.0 <= summary["control_max_swing"] <= 1.0
    assert set(json.loads((out / "rl_noamp.json").read_text())) == {"clip0.json", "clip1.json"}
    for name, held_out in (("hmamp_s3", "clip0"), ("hmamp_s4", "clip1"), ("control_s3", "clip0")):
        doc = json.loads((out / f"{name}.json").read_text())
        assert doc["config"]["motion"]["clips"] == [str(clips / f"clip{1 - int(held_out[-1])}.json")]
        assert (doc["config"]["style_weight"] == 0.0) == name.startswith("control")
    # resumed: nothing is rerun
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert again.returncode == 0 and "start " not in again.stdout
