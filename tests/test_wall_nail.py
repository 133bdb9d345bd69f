"""The wall nail (hmamp/tasks/wall_nail): a second task from the same arm, blows and reward along
the nail's horizontal axis; its Gymnasium id, DPPCP on it, and training and evaluating it by --task."""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import hmamp  # noqa: F401  (registers hmamp/WallNail-v0)
from hmamp import config as config_io
from hmamp.baselines.dppcp import DPPCPController
from hmamp.cli import main
from hmamp.eval.evaluate import nail_placements, run_trials
from hmamp.learn.config import TrainConfig
from hmamp.motion.clip import reference_clips
from hmamp.motion.features import HEAD
from hmamp.sim.env_config import EnvConfig
from hmamp.tasks import make_env
from hmamp.tasks.hammer.scripted import scripted_strike_actions
from hmamp.tasks.wall_nail.env import HOME_DISTANCE, NAIL_Z, WallNailEnv
from hmamp.tasks.wall_nail.scene import BOARD_X, NAIL_HEAD_X

CLEAN = dict(randomize=False, obs_noise=False)


def test_the_home_pose_holds_the_face_to_the_board_in_front_of_the_nail():
    env = WallNailEnv(EnvConfig(num_envs=1, **CLEAN))
    env.reset(placement=np.array([[0.0, 0.25]]))
    m, d = env.model, mujoco.MjData(env.model)
    d.qpos[:] = env.backend.qpos[0]
    d.mocap_pos[:] = [[BOARD_X, 0.0, 0.25]]
    mujoco.mj_forward(m, d)
    np.testing.assert_allclose(d.site("head").xpos, [NAIL_HEAD_X - HOME_DISTANCE, 0.0, 0.25], atol=2e-3)
    face_normal = -d.site("head").xmat.reshape(3, 3)[:, 2]
    assert face_normal @ [1.0, 0.0, 0.0] > 0.999  # toward the board
    assert d.ncon == 0
    np.testing.assert_allclose(env.targets()[0], [NAIL_HEAD_X, 0.0, 0.25], atol=1e-6)


def test_gymnasium_make_of_its_id_passes_check_env():
    env = gym.make("hmamp/WallNail-v0")
    check_env(env.unwrapped, skip_render_check=True)
    obs, _ = env.reset(seed=1, options={"placement": (0.1, 0.3)})
    np.testing.assert_allclose(env.unwrapped.env.targets()[0, 1:], [0.1, 0.3], atol=1e-6)
    env.close()


def test_a_strike_along_the_axis_drives_the_nail_into_the_board_and_a_miss_hits_the_board():
    env = WallNailEnv(EnvConfig(num_envs=3, **CLEAN), seed=0)
    env.reset(placement=np.array([[0.0, 0.25], [0.12, 0.2], [0.0, 0.25]]))
    miss = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, -0.06]])  # the third aims 6 cm below the nail
    actions = scripted_strike_actions(env, lift=0.2, speed=0.3, aim_offset=miss)
    knocked, failed, board, depth = np.zeros(3, bool), np.zeros(3, bool), np.zeros(3, bool), np.zeros(3)
    impulse = np.zeros((3, 3))
    alive = np.ones(3, bool)
    for a in actions:
        _, _, term, trunc, info = env.step(a)
        knocked |= info["success"] & alive
        failed |= info["failure"] & alive
        board |= info["failure_contacts"]["board"] & alive
        depth = np.where(alive, np.maximum(depth, info["signals"]["nail_depth"]), depth)
        impulse += info["signals"]["blow_impulse"] * alive[:, None]
        alive &= ~(term | trunc)
        if not alive.any():
            break
    assert knocked[:2].all() and not failed[:2].any()
    assert (depth[:2] > 2e-4).all()  # driven in along +x, by the blow alone (the episode ends with it)
    assert np.all(impulse[:2, 0] > 0.8 * np.linalg.norm(impulse[:2], axis=1))  # the blow pushes into the board
    assert failed[2] and board[2] and not knocked[2]


def test_dppcp_knocks_the_wall_nail_face_on_without_a_backswing():
    cfg = EnvConfig(num_envs=10, task="wall-nail")
    placements = nail_placements(cfg, 10, seed=4)
    assert np.all((placements[:, 1] >= NAIL_Z[0]) & (placements[:, 1] <= NAIL_Z[1]))
    trials = run_trials(DPPCPController(), cfg, placements, seed=4, human_paths=[], show_progress=False)
    assert np.mean([t.metrics.success for t in trials]) >= 0.9
    assert np.nanmean([t.metrics.vertical_ratio for t in trials]) > 0.8  # along the nail, not sideways
    assert not any(t.metrics.backswing for t in trials)


@pytest.fixture(scope="module")
def reference_start_env():
    """16 wall-nail envs that start every episode from the built-in clip's reference starts (the
    table is solved once: 30 rows of inverse kinematics)."""
    env = make_env(EnvConfig(task="wall-nail", num_envs=16, start_pose_fraction=1.0, **CLEAN), seed=1)
    env.use_reference_starts(reference_clips([], 0.275), 5.0)
    return env


def test_reference_starts_put_the_head_out_from_the_board_as_the_clips_put_it_above_the_nail(reference_start_env):
    env = reference_start_env
    env.reset(seed=2)
    out = (env.keypoints()[:, HEAD] - env.targets()) @ env.target_axis  # m in front of the board
    assert out.min() > 0.04 and np.median(out) > 0.15  # wound up, away from the board


def test_reference_starts_off_the_centre_line_keep_the_head_in_the_nail_s_strike_plane(reference_start_env):
    # the clips swing in their strike plane; a start for a nail 0.2 m aside must be there too
    # (a turn of joint 1 toward it, as the table's rows take, puts heads 0.1 m aside)
    env = reference_start_env
    for y in (-0.2, 0.2):
        env.reset(seed=2, placement=np.tile([y, 0.25], (16, 1)))
        aside = env.keypoints()[:, HEAD, 1] - env.targets()[:, 1]
        assert np.abs(aside).max() < 0.03


def test_train_and_evaluate_by_task(tmp_path, capsys):
    out = tmp_path / "wall"
    assert main(["train", "--no-progress", "--task", "wall-nail", "--preset", "quick", "--iterations", "2",
                 "--num-envs", "4", "--set", "env.threads=1", "--out", str(out)]) == 0
    assert config_io.load(TrainConfig, out / "config.yaml").env.task == "wall-nail"
    assert main(["evaluate", "--method", "hmamp", "--run", str(out), "--trials", "2", "--envs", "2",
                 "--csv", str(tmp_path / "t.csv")]) == 0
    assert (tmp_path / "t.csv").read_text().startswith("trial,nail_y,nail_z,")
    assert main(["evaluate", "--method", "hmamp", "--run", str(out), "--trials", "2", "--task", "hammer"]) == 2
    assert "trained with task wall-nail, not hammer" in capsys.readouterr().err
    assert main(["export", str(out), "--out", str(tmp_path / "w.onnx")]) == 2
    assert "the deploy loop strikes the table nail" in capsys.readouterr().err
    assert not (tmp_path / "w.onnx").exists()
    assert main(["train", "--task", "shelf"]) == 2
    assert "invalid choice: 'shelf'" in capsys.readouterr().err
