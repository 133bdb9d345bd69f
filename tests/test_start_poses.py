"""Reference state initialisation: start poses along a swing, turned toward any nail."""

import numpy as np
import pytest

from hmamp.motion.features import amp_features
from hmamp.sim.env_config import EnvConfig
from hmamp.tasks.hammer.env import HammerEnv
from hmamp.tasks.hammer.scene import NAIL_HEAD_Z
from hmamp.tasks.hammer.start_poses import reference_start_poses, tool_pitch

NAILS = np.array([[0.6, 0.0], [0.5, 0.15], [0.7, -0.18], [0.48, -0.05]])


def rows(radii):
    """Start-pose table rows for table nails at these distances (m) from the base on +x."""
    r = np.asarray(radii, np.float64)
    return r, np.column_stack([r, np.zeros_like(r), np.full_like(r, NAIL_HEAD_Z)])


def test_tool_pitch_known_answers():
    np.testing.assert_allclose(tool_pitch(np.array([[1.0, 0, 0], [0, 0, 1.0], [-1.0, 0, 0], [1.0, 0, -1.0]])),
                               [0.0, np.pi / 2, np.pi, -np.pi / 4])


@pytest.fixture(scope="module")
def posed_env():
    env = HammerEnv(EnvConfig(num_envs=4, threads=1, randomize=False, obs_noise=False, start_pose_fraction=1.0))
    offsets = np.array([[0.0, 0.0, 0.15], [0.0, 0.0, 0.3], [-0.1, 0.0, 0.45]])
    pitches = np.radians([10.0, 15.0, 110.0])
    table = reference_start_poses(env.model, offsets, pitches, *rows([0.5, 0.6, 0.7]))
    env.set_start_poses(table)
    return env, offsets, pitches, table


def test_start_poses_put_head_and_hammer_where_the_reference_does(posed_env):
    env, offsets, pitches, table = posed_env
    assert table.poses.shape == (3, 3, 7) and list(table.frames) == [0, 1, 2]
    for seed in range(3):
        env.reset(seed=seed, placement=NAILS)
        f = amp_features(env.keypoints(), env.targets())
        # the sampled frame is the one whose head height matches; x/y within the table's radius step
        m = np.argmin(np.abs(f[:, 16:17] - offsets[None, :, 2]), axis=1)
        np.testing.assert_allclose(f[:, 16], offsets[m, 2], atol=0.03)
        np.testing.assert_allclose(f[:, 15], 0.0, atol=0.03)  # in the strike plane, whatever the nail's yaw
        np.testing.assert_allclose(f[:, 14], offsets[m, 0], atol=0.06)
        np.testing.assert_allclose(tool_pitch(f[:, 6:9]), pitches[m], atol=np.radians(8))


def test_start_pose_fraction_zero_starts_at_home(posed_env):
    env, *_ = posed_env
    home = HammerEnv(EnvConfig(num_envs=4, threads=1, randomize=False, obs_noise=False))
    home.set_start_poses(posed_env[3])  # a table alone changes nothing
    home.reset(placement=NAILS)
    np.testing.assert_allclose(home.backend.qpos[:, :7], np.tile(home.default_qpos, (4, 1)), atol=1e-6)


def test_unreachable_reference_is_refused(posed_env):
    env, *_ = posed_env
    with pytest.raises(ValueError, match="reachable"):
        reference_start_poses(env.model, np.array([[0.0, 0.0, 3.0]]), np.zeros(1), *rows([0.6]))


def test_start_velocities_move_the_head_and_hammer_as_the_reference_does(posed_env):
    env, offsets, pitches, _ = posed_env
    head_v = np.array([[0.0, 0.0, -0.3], [0.2, 0.0, -0.2], [0.1, 0.0, 0.3]])  # m/s
    rates = np.array([-0.5, 0.0, 1.0])  # rad/s
    table = reference_start_poses(env.model, offsets, pitches, *rows([0.6]), head_v, rates)
    h = 1e-3  # s: a finite difference along the table's joint velocities (features are float32)
    for m in range(len(offsets)):
        q, qd = table.poses[0, m], table.velocities[0, m]
        (k0, t0), (k1, t1) = (_head_and_axis(env, q + s * qd) for s in (0.0, h))
        np.testing.assert_allclose((k1 - k0) / h, head_v[m], atol=5e-3)
        np.testing.assert_allclose((tool_pitch(t1) - tool_pitch(t0)) / h, rates[m], atol=5e-3)


def _head_and_axis(env, q):
    env.backend.set_state(np.arange(env.num_envs), np.tile(np.append(q, 0.0), (env.num_envs, 1)),
                          np.zeros((env.num_envs, env.backend.nv)), np.tile(q, (env.num_envs, 1)))
    env.backend.forward(np.arange(env.num_envs))
    f = amp_features(env.keypoints(), np.array([[0.6, 0.0, NAIL_HEAD_Z]] * env.num_envs))
    return f[0, 14:17], f[0, 6:9]


def test_moving_starts_respect_the_speed_limits(posed_env):
    env, offsets, pitches, _ = posed_env
    head_v = np.array([[0.0, 0.0, -5.0], [0.0, 0.0, -0.05], [0.0, 0.0, 5.0]])  # the first and last too fast
    table = reference_start_poses(env.model, offsets, pitches, *rows([0.5, 0.6, 0.7]), head_v)
    moving = HammerEnv(EnvConfig(num_envs=4, threads=1, randomize=False, obs_noise=False, start_pose_fraction=1.0,
                                 start_pose_velocity=True))
    moving.set_start_poses(table)
    limit = moving._vmax
    for seed in range(4):
        moving.reset(seed=seed, placement=NAILS)
        qd = moving.backend.qvel[:, :7]
        assert (np.abs(qd) <= limit + 1e-9).all() and (np.abs(qd).max(axis=1) > 0).all()
        sampled = np.argmin(np.abs(amp_features(moving.keypoints(), moving.targets())[:, 16:17] - offsets[None, :, 2]), axis=1)
        for i, m in enumerate(sampled):  # a direction kept: scaled down as a whole, never clipped per joint
            v = table.velocities[np.argmin(np.abs(table.rows - np.hypot(*NAILS[i]))), m]
            np.testing.assert_allclose(qd[i] / np.abs(qd[i]).max(), v / np.abs(v).max(), atol=1e-6)
    posed_env[0].reset(placement=NAILS)
    np.testing.assert_allclose(posed_env[0].backend.qvel[:, :7], 0.0)  # start_pose_velocity off: at rest
