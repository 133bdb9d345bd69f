"""``hmamp sim render`` and ``hmamp bench sim`` end to end (small)."""

import json

import pytest

from hmamp.cli import main
from hmamp.errors import UserError
from hmamp.tasks.hammer.bench import bench_sim


def test_render_writes_mp4(tmp_path):
    from hmamp.sim.render import _renderer
    from hmamp.tasks.hammer.scene import load_model

    try:
        _renderer(load_model()).close()
    except UserError as e:
        pytest.skip(f"no offscreen GL here: {e}")
    out = tmp_path / "clip.mp4"
    assert main(["sim", "render", "--out", str(out), "--steps", "5", "--policy", "random"]) == 0
    assert out.stat().st_size > 1000


def test_render_rejects_non_mp4(tmp_path, capsys):
    assert main(["sim", "render", "--out", str(tmp_path / "x.avi")]) == 2
    assert "hmamp: error:" in capsys.readouterr().err


def test_bench_reports_both_figures(tmp_path):
    res = bench_sim(num_envs=4, seconds=0.6, threads=1, progress=False)
    assert res["rollout_chunked_steps_per_s"] > 0 and res["rounds"] >= 1
    assert res["env_steps_per_s"] > 0 and res["rollout_steps_per_s"] > 0
    assert res["ratio"] == pytest.approx(res["env_steps_per_s"] / res["rollout_steps_per_s"], rel=1e-2)
    out = tmp_path / "b.json"
    assert main(["bench", "sim", "--envs", "2", "--seconds", "0.4", "--threads", "1", "--json", str(out)]) == 0
    assert set(json.loads(out.read_text())) >= {"env_steps_per_s", "rollout_steps_per_s", "ratio"}
