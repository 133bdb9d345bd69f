"""hmamp export: ONNX + sidecar, parity with torch, loading with onnxruntime alone."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from deploy_helpers import RUN, exported
from hmamp.cli import main
from hmamp.errors import UserError

KINOVA = Path(__file__).resolve().parents[2] / "shared/robots/kinova_gen3.json"


@pytest.fixture(scope="module")
def policy(tmp_path_factory):
    return exported(tmp_path_factory)


def test_parity_on_10000_observations(policy):
    _, meta = policy
    par = meta["parity"]
    assert par["observations"] == 10000 and par["random"] > 0 and par["recorded"] > 0
    assert (par["atol"], par["rtol"]) == (1e-5, 1e-5)
    assert par["max_abs_diff"] <= 1e-4  # float32 rounding: the random observations' actions reach |a| of 20-40


def test_a_graph_that_differs_is_refused_and_nothing_written(tmp_path, monkeypatch):
    import copy

    import torch

    from hmamp.deploy import export as ex

    real = ex.onnx_bytes

    def nudged(trained):  # every action 1e-3 off: far above the tolerance for |a| < 10
        off = copy.deepcopy(trained)
        with torch.no_grad():
            [p for p in off.mlp.parameters()][-1].add_(1e-3)
        return real(off)

    monkeypatch.setattr(ex, "onnx_bytes", nudged)
    with pytest.raises(UserError, match="nothing written"):
        ex.export(RUN, tmp_path / "p.onnx", n_random=200, n_recorded=200)
    assert not any(tmp_path.iterdir())


def test_parity_recomputed_here(policy):
    """The sidecar's figure is not trusted: recompute on fresh recorded observations."""
    from hmamp.deploy.export import recorded_observations
    from hmamp.deploy.runtime import OnnxPolicy
    from hmamp.deploy.source import load_trained

    path, _ = policy
    trained = load_trained(RUN)
    obs = recorded_observations(trained, 600, seed=7)
    onnx = OnnxPolicy(path)
    got = np.stack([onnx.act(o) for o in obs[:200]])
    assert np.abs(got - trained.act(obs[:200])).max() <= 1e-5


def test_sidecar_says_what_a_controller_needs(policy):
    path, meta = policy
    assert meta["joint_names"] == [f"joint_{i}" for i in range(1, 8)]
    assert meta["control"]["rate_hz"] == pytest.approx(50.0) and meta["control"]["episode_steps"] == 152
    assert meta["action"]["mode"] == "cartesian" and meta["action"]["dim"] == 6
    assert [e["name"] for e in meta["observation"]["layout"]][:3] == ["head_pos", "nail_pos", "head_to_nail"]
    assert sum(e["size"] for e in meta["observation"]["layout"]) == meta["observation"]["dim"] == 36
    assert all(e["units"] for e in meta["observation"]["layout"])
    assert meta["provenance"]["commit"] == "ea3a9ce8d7bf06ad93c14f036323c42ce8701b96"  # the shipped run's PROVENANCE
    assert len(meta["provenance"]["config_sha256"]) == 64
    assert json.loads(Path(str(path) + ".json").read_text()) == meta


def test_limits_are_kinovas_figures(policy):
    if not KINOVA.is_file():
        pytest.skip(f"{KINOVA} not found")
    _, meta = policy
    k = json.loads(KINOVA.read_text())
    joints = [j for j in k["joints"] if j["type"] != "fixed"]
    lim = meta["limits"]
    assert lim["torque"] == [float(j["effort"]) for j in joints]
    assert lim["position_lower"] == [j.get("lower") for j in joints]
    assert lim["position_upper"] == [j.get("upper") for j in joints]
    assert lim["velocity"] == k["joint_speed_limits"]["max_velocity"]
    assert lim["acceleration"] == k["joint_speed_limits"]["max_acceleration"]


def test_loads_without_torch(policy):
    path, _ = policy
    code = ("import sys; sys.modules['torch'] = None\n"
            "from hmamp.deploy.runtime import OnnxPolicy\n"
            "import numpy as np\n"
            f"p = OnnxPolicy({str(path)!r})\n"
            "a = p.act(np.zeros(p.obs_dim, np.float32))\n"
            "assert 'torch' not in sys.modules or sys.modules['torch'] is None\n"
            "print(a.shape)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "(6,)"


def test_tampered_model_is_refused(policy, tmp_path):
    from hmamp.deploy.runtime import OnnxPolicy

    path, _ = policy
    bad = tmp_path / "bad.onnx"
    data = bytearray(path.read_bytes())
    data[-10] ^= 0xFF
    bad.write_bytes(bytes(data))
    (tmp_path / "bad.onnx.json").write_text(Path(str(path) + ".json").read_text())
    with pytest.raises(UserError, match="sha256"):
        OnnxPolicy(bad)
    with pytest.raises(UserError, match="sidecar not found"):
        (tmp_path / "lone.onnx").write_bytes(path.read_bytes())
        OnnxPolicy(tmp_path / "lone.onnx")


def test_cli_bad_input_is_one_line_and_writes_nothing(tmp_path, capsys):
    assert main(["export", str(RUN), "--out", str(tmp_path / "p.txt")]) == 2
    assert main(["export", str(tmp_path / "nope"), "--out", str(tmp_path / "p.onnx")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(e.startswith("hmamp: error: ") for e in err)
    assert list(tmp_path.iterdir()) == [tmp_path / "nope"] or list(tmp_path.iterdir()) == []


def test_a_policy_of_the_unlimited_arm_is_not_exported_for_the_gen3(tmp_path, capsys):
    import shutil

    import torch

    run = tmp_path / "run"
    shutil.copytree(RUN, run)
    policy = torch.load(run / "policy.pt", weights_only=True)
    policy["config"]["env"]["arm"] = "unlimited"
    torch.save(policy, run / "policy.pt")
    assert main(["export", str(run), "--out", str(tmp_path / "p.onnx")]) == 2
    assert "trained on the unlimited arm" in capsys.readouterr().err
    assert not (tmp_path / "p.onnx").exists()
