"""``hmamp evaluate`` and ``hmamp report``: tables, files, and one-line errors for bad input."""

from __future__ import annotations

import csv
import json
import os

import numpy as np
import pytest
import torch

from hmamp.cli import main
from hmamp.errors import UserError
from hmamp.eval.evaluate import mean_ci, nail_placements
from hmamp.sim.env_config import EnvConfig

from conftest import PUBLISHED_CLIPS as DATASET  # noqa: E402


def test_mean_ci_is_the_student_t_interval():
    x = [1.0, 2.0, 3.0, 4.0, float("nan")]
    s = mean_ci(x)
    assert s["n"] == 4 and s["mean"] == pytest.approx(2.5)
    assert s["ci95"] == pytest.approx(3.182446 * np.std([1, 2, 3, 4], ddof=1) / 2, rel=1e-5)


def test_placements_depend_on_the_seed_only():
    a = nail_placements(EnvConfig(num_envs=4), 10, seed=7)
    b = nail_placements(EnvConfig(num_envs=32), 10, seed=7)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, nail_placements(EnvConfig(num_envs=4), 10, seed=8))


@pytest.fixture(scope="module")
def dppcp_eval(tmp_path_factory):
    out = tmp_path_factory.mktemp("eval")
    js, cs = out / "dppcp.json", out / "dppcp.csv"
    args = ["evaluate", "--method", "dppcp", "--trials", "6", "--seed", "3", "--envs", "6", "--json", str(js), "--csv", str(cs)]
    if DATASET.is_dir():
        args += ["--motions", str(DATASET)]
    return main(args), js, cs


def test_evaluate_dppcp_prints_the_table_and_writes_json_and_csv(dppcp_eval, capsys):
    rc, js, cs = dppcp_eval
    assert rc == 0
    doc = json.loads(js.read_text())
    assert doc["method"] == "dppcp" and doc["trials"] == 6 and len(doc["per_trial"]) == 6
    assert doc["summary"]["success"]["mean"] >= 5 / 6
    summary = doc["summary"]
    assert summary["impact_impulse"]["mean"] > 0 and summary["peak_force"]["mean"] > 100  # N
    for key in ("impact_impulse", "pressing_impulse"):  # the contact is the two phases
        assert summary[key]["mean"] <= summary["contact_impulse"]["mean"] + 1e-9
    assert summary["arm_energy_positive"]["mean"] <= summary["arm_energy"]["mean"]
    # the signed work is where the energy went: potential + kinetic + what friction took
    for t in doc["per_trial"]:
        assert t["potential_change"] < 0 and t["kinetic_at_contact"] > 0  # the arm falls onto the nail
    assert "NaN" not in js.read_text()  # null, not a bare NaN
    trace = doc["traces"][0]
    assert len(trace["blow_t"]) == len(trace["blow_force"]) > 10 and trace["impact_duration"] > 0
    assert 0 < doc["summary"]["frechet"]["mean"] < 2.0
    assert len(doc["traces"][0]["head_path"]) >= 2
    rows = list(csv.DictReader(cs.open()))
    assert len(rows) == 6 and float(rows[0]["arm_energy"]) > 0


def test_evaluate_prints_every_metric(tmp_path, capsys):
    assert main(["evaluate", "--method", "dppcp", "--trials", "2", "--envs", "2"]) == 0
    out = capsys.readouterr().out
    for label in ("impact impulse", "pressing impulse", "peak nail force", "positive work", "efficiency I_impact/E_positive",
                  "vertical force ratio", "Frechet", "success rate", "backswing"):
        assert label in out


def test_report_writes_index_and_figures(dppcp_eval, tmp_path):
    _, js, _ = dppcp_eval
    run = tmp_path / "run"
    run.mkdir()
    out = tmp_path / "report"
    assert main(["report", str(run), "--out", str(out), "--eval", str(js), "--no-video"]) == 0
    md = (out / "index.md").read_text()
    assert "DPPCP" in md and "4238" in md  # ours beside the authors'
    for png in ("training_rewards.png", "discriminator.png", "head_paths.png", "nail_force.png"):
        assert (out / png).stat().st_size > 1000
    assert "<table>" in (out / "index.html").read_text()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".report")]  # no temp folder left


def _exit_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("hmamp: error: "), err
    return err[0]


def test_trials_zero_is_refused(capsys):
    assert main(["evaluate", "--method", "dppcp", "--trials", "0"]) == 2
    assert "--trials" in _exit_line(capsys)


def test_run_dir_without_checkpoint_is_refused(tmp_path, capsys):
    assert main(["evaluate", "--method", "hmamp", "--run", str(tmp_path), "--trials", "1"]) == 2
    assert "no policy.pt or checkpoint" in _exit_line(capsys)


def test_policy_with_another_obs_layout_is_refused(tmp_path, capsys):
    from hmamp.learn.policy import export_policy
    from rsl_rl.modules import MLP

    layout = [["joint_pos", 7], ["something_else", 3]]
    mlp = MLP(10, 7, [8], "elu")
    path = tmp_path / "policy.pt"
    export_policy(path, mlp, torch.zeros(10), torch.ones(10), 1e-8, layout, [8], "elu", 7)
    assert main(["evaluate", "--method", "hmamp", "--policy", str(path), "--trials", "1"]) == 2
    assert "observation layout" in _exit_line(capsys)


def test_unwritable_output_is_refused_before_any_work(tmp_path, capsys):
    locked = tmp_path / "locked"
    locked.mkdir()
    os.chmod(locked, 0o500)
    try:
        if os.access(locked, os.W_OK):
            pytest.skip("running as a user who can write anywhere")
        assert main(["evaluate", "--method", "dppcp", "--trials", "1", "--json", str(locked / "x.json")]) == 2
        _exit_line(capsys)
        assert list(locked.iterdir()) == []
    finally:
        os.chmod(locked, 0o700)


def test_output_under_a_file_is_refused(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["evaluate", "--method", "dppcp", "--trials", "1", "--json", str(blocker / "out.json")]) == 2
    _exit_line(capsys)
    assert main(["report", "--out", str(blocker / "rep"), "--eval", str(blocker)]) == 2
    _exit_line(capsys)


def test_a_checkpoint_gives_the_same_actor_as_its_policy(tmp_path):
    """A run folder with only checkpoint.pt: the actor is rebuilt from the PPO state."""
    from rsl_rl.modules import MLP

    from hmamp.eval.evaluate import find_policy_file, load_policy_file
    from hmamp.learn.checkpoint import save_checkpoint
    from hmamp.learn.policy import export_policy
    from hmamp.sim.observation import OBS_LAYOUT

    dim = sum(s for _, s in OBS_LAYOUT)
    torch.manual_seed(0)
    mlp = MLP(dim, 7, [16, 8], "elu")
    mean, std = torch.randn(dim), torch.rand(dim) + 0.5
    actor = {f"mlp.{k}": v for k, v in mlp.state_dict().items()}
    actor.update({"obs_normalizer._mean": mean[None], "obs_normalizer._std": std[None]})
    save_checkpoint(tmp_path / "checkpoint.pt", {
        "obs_layout": [list(x) for x in OBS_LAYOUT],
        "config": {"ppo": {"actor_hidden_dims": [16, 8], "activation": "elu", "obs_normalization": True}},
        "ppo": {"actor_state_dict": actor},
    })
    export_policy(tmp_path / "ref.pt", mlp, mean, std, 1e-2, OBS_LAYOUT, [16, 8], "elu", 7)
    found = find_policy_file(tmp_path)
    assert found.name in ("checkpoint.pt", "ref.pt")
    a = load_policy_file(tmp_path / "checkpoint.pt", OBS_LAYOUT)
    b = load_policy_file(tmp_path / "ref.pt", OBS_LAYOUT)
    x = np.random.default_rng(0).normal(size=(4, dim)).astype(np.float32)
    np.testing.assert_allclose(a.act(x), b.act(x), atol=1e-6)


def test_report_video_of_a_strike(dppcp_eval, tmp_path):
    from hmamp.eval.report import write_report

    _, js, _ = dppcp_eval
    out = write_report([], tmp_path / "rep", [js], videos=True)
    md = (out / "index.md").read_text()
    if not (out / "dppcp.mp4").exists():
        assert "No video for DPPCP" in md
        pytest.skip("no offscreen OpenGL here: " + md.split("No video for DPPCP:")[1].splitlines()[0])
    assert (out / "dppcp.mp4").stat().st_size > 10_000 and "dppcp.mp4" in md


def test_human_paths_from_an_upswing_height():
    from hmamp.eval.evaluate import human_reference

    whole, cut = human_reference(None)[0], human_reference(None, 0.2)[0]
    for w, c in zip(whole, cut):
        assert len(c) < len(w) and np.allclose(c, w[len(w) - len(c):])  # the same path, its start dropped
        assert c[0, 2] >= 0.2 > w[0, 2]  # m above the strike point


def test_negative_human_from_is_refused(capsys):
    assert main(["evaluate", "--method", "dppcp", "--trials", "1", "--human-from", "-0.1"]) == 2
    assert "--human-from" in _exit_line(capsys)


def test_a_policy_is_evaluated_with_the_action_mapping_it_was_trained_with(tmp_path):
    from rsl_rl.modules import MLP

    from hmamp.eval.evaluate import PolicyController, load_policy_file, with_policy_actions
    from hmamp.learn.policy import export_policy
    from hmamp.sim.observation import OBS_LAYOUT

    dim = sum(s for _, s in OBS_LAYOUT)
    export_policy(tmp_path / "p.pt", MLP(dim, 7, [8], "elu"), torch.zeros(dim), torch.ones(dim), 1e-2, OBS_LAYOUT,
                  [8], "elu", 7, config={"env": {"action_mode": "cartesian", "head_speed": 0.7}})
    controller = PolicyController(load_policy_file(tmp_path / "p.pt", OBS_LAYOUT))
    cfg = with_policy_actions(EnvConfig(num_envs=3), controller)
    assert (cfg.action_mode, cfg.head_speed, cfg.num_envs, cfg.arm) == ("cartesian", 0.7, 3, "gen3")


def test_a_policy_runs_on_the_arm_it_was_trained_on_and_no_other(tmp_path):
    from rsl_rl.modules import MLP

    from hmamp.eval.evaluate import PolicyController, load_policy_file, with_policy_actions
    from hmamp.learn.policy import export_policy
    from hmamp.sim.observation import OBS_LAYOUT

    dim = sum(s for _, s in OBS_LAYOUT)
    export_policy(tmp_path / "p.pt", MLP(dim, 7, [8], "elu"), torch.zeros(dim), torch.ones(dim), 1e-2, OBS_LAYOUT,
                  [8], "elu", 7, config={"env": {"arm": "unlimited"}})
    controller = PolicyController(load_policy_file(tmp_path / "p.pt", OBS_LAYOUT))
    assert with_policy_actions(EnvConfig(), controller).arm == "unlimited"
    assert with_policy_actions(EnvConfig(), controller, "unlimited").arm == "unlimited"
    with pytest.raises(UserError, match="trained with arm unlimited"):
        with_policy_actions(EnvConfig(), controller, "gen3")
    assert with_policy_actions(EnvConfig(), object(), "unlimited").arm == "unlimited"  # a planner runs on the arm asked for
    assert with_policy_actions(EnvConfig(), object()).arm == "gen3"
    assert with_policy_actions(EnvConfig(), controller).task == "hammer"  # trained before tasks were saved
    with pytest.raises(UserError, match="trained with task hammer, not wall-nail"):
        with_policy_actions(EnvConfig(), controller, task="wall-nail")


def test_the_default_human_from_is_where_the_arm_starts():
    """Fréchet distances compare the robot's path with the human's from the same height."""
    from hmamp.motion.clip import ARM_START_HEIGHT
    from hmamp.sim.env_config import EnvConfig
    from hmamp.tasks.hammer.env import HammerEnv

    env = HammerEnv(EnvConfig(num_envs=1, randomize=False, obs_noise=False, threads=1))
    env.reset()
    height = env.keypoints()[0, 6, 2] - env.targets()[0, 2]
    assert abs(height - ARM_START_HEIGHT) < 1e-3


def test_json_files_hold_null_where_a_number_is_undefined(tmp_path):
    from hmamp.fileio import write_json

    write_json(tmp_path / "x.json", {"a": float("nan"), "b": [1.5, float("inf")], "c": {"d": np.float64("nan")}})
    text = (tmp_path / "x.json").read_text()
    assert "NaN" not in text and "Infinity" not in text
    assert json.loads(text) == {"a": None, "b": [1.5, None], "c": {"d": None}}
