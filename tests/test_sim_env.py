"""HammerEnv: API, speed limits, reset region, determinism, bad input, divergence."""

import numpy as np
import pytest

from hmamp.errors import UserError
from hmamp.sim.env_config import EnvConfig
from hmamp.sim.observation import OBS_LAYOUT
from hmamp.tasks.hammer.env import HammerEnv


def make(n=4, **kw):
    kw.setdefault("threads", 2)
    seed = kw.pop("seed", 0)
    return HammerEnv(EnvConfig(num_envs=n, **kw), seed=seed)


def test_api_shapes_and_info():
    env = make(3)
    obs = env.reset()
    assert obs.shape == (3, env.obs_dim) and obs.dtype == np.float32
    assert env.obs_dim == sum(s for _, s in OBS_LAYOUT) and env.obs_layout == OBS_LAYOUT
    assert env.default_qpos.shape == (7,)
    obs, rew, term, trunc, info = env.step(np.zeros((3, 7), np.float32))
    assert obs.shape == (3, env.obs_dim) and rew.shape == (3,) and rew.dtype == np.float32
    assert term.dtype == bool and trunc.dtype == bool
    assert set(info["reward_terms"]) >= {"force", "distance"}
    assert info["keypoints"].shape == (3, 7, 3) and info["target"].shape == (3, 3)
    for k, shape in {"impulse": (3, 3), "peak_force": (3,), "energy": (3,), "torque": (3, 7), "qvel": (3, 7),
                     "head_pos": (3, 3), "nail_depth": (3,)}.items():
        assert info["signals"][k].shape == shape, k
    assert env.keypoints().shape == (3, 7, 3) and env.targets().shape == (3, 3)
    # distance term at home: the face is ~0.28 m above the nail
    assert 0.6 < info["reward_terms"]["distance"].min() < 0.85


def test_torch_actions_accepted():
    torch = pytest.importorskip("torch")
    env = make(2)
    obs, *_ = env.step(torch.zeros(2, 7))
    assert isinstance(obs, np.ndarray)


@pytest.mark.parametrize("bad", [np.full((2, 7), np.nan), np.full((2, 7), np.inf), np.zeros((2, 6)), np.zeros((3, 7))])
def test_bad_actions_rejected(bad):
    env = make(2)
    with pytest.raises(ValueError):
        env.step(bad.astype(np.float32))


def test_speed_limits_random_and_bang_bang():
    """Free motion (no failure contact in the step): every joint within 5 % of its limit."""
    n = 16
    env = make(n)
    rng = np.random.default_rng(0)
    worst = np.zeros(7)
    for t in range(120):
        if t < 60:
            a = rng.uniform(-1, 1, (n, 7))
        elif t % 10 == 0:
            a = rng.choice([-1.0, 1.0], (n, 7))
        _, _, _, _, info = env.step(a.astype(np.float32))
        ok = ~info["failure"]
        worst = np.maximum(worst, (info["signals"]["peak_qvel"][ok] / env.velocity_limit).max(axis=0))
    assert worst.max() <= 1.05, worst
    # the same actions without limits go far beyond them: the test can fail
    env = make(n, arm="unlimited")
    fast = 0.0
    for t in range(20):
        _, _, _, _, info = env.step(rng.choice([-1.0, 1.0], (n, 7)).astype(np.float32))
        fast = max(fast, float((info["signals"]["peak_qvel"] / env.velocity_limit).max()))
    assert fast > 2.0


def test_the_unlimited_arm_has_the_authors_torques_and_no_governor():
    from hmamp.sim import gen3

    limited, free = make(1), make(1, arm="unlimited")
    assert np.allclose(limited.model.jnt_actfrcrange[:7, 1], gen3.TORQUE_LIMIT)
    assert np.allclose(free.model.jnt_actfrcrange[:7, 1], gen3.UNLIMITED_TORQUE)
    assert np.allclose(free.model.actuator_forcerange[:7, 1], gen3.UNLIMITED_TORQUE)
    assert (free._ctrl[:, 7:] == 0).all() and (limited._ctrl[:, 7:] == 1).all()
    with pytest.raises(UserError, match="env.arm"):
        make(1, arm="ur5")


def test_reset_places_nail_in_region():
    env = make(32)
    tg = env.targets()
    cfg = env.cfg
    assert (tg[:, 0] >= cfg.nail_x[0]).all() and (tg[:, 0] <= cfg.nail_x[1]).all()
    assert (tg[:, 1] >= cfg.nail_y[0]).all() and (tg[:, 1] <= cfg.nail_y[1]).all()
    assert tg[:, 0].std() > 0.03 and tg[:, 1].std() > 0.05
    env.reset(placement=np.tile([0.6, 0.1], (32, 1)))
    assert np.allclose(env.targets()[:, :2], [0.6, 0.1], atol=1e-6)


def test_determinism_same_seed_same_50_steps():
    def roll(seed):
        env = make(4, seed=0)
        obs0 = env.reset(seed=seed)
        rng = np.random.default_rng(1)
        out = [obs0]
        for _ in range(50):
            obs, rew, *_ = env.step(rng.uniform(-1, 1, (4, 7)).astype(np.float32))
            out += [obs, rew[:, None]]
        return np.concatenate(out, axis=1)

    a, b, c = roll(5), roll(5), roll(6)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_diverging_env_resets_alone():
    env = make(3, obs_noise=False)
    for _ in range(3):
        env.step(np.zeros((3, 7), np.float32))
    env.backend.qvel[1, :] = 1e9  # blow up env 1
    _, rew, term, trunc, info = env.step(np.zeros((3, 7), np.float32))
    assert info["diverged"] == 1 and trunc[1] and not trunc[0] and not trunc[2]
    assert np.isfinite(env.backend.qvel).all() and rew[1] == 0.0
    assert env._step[1] == 0 and env._step[0] == 4


def test_absolute_actions_for_inverts_the_mapping():
    env = make(2)
    q = env.default_qpos + 0.2
    np.testing.assert_allclose(env.actions_for(np.tile(q, (2, 1))), np.full((2, 7), 0.2 / env.cfg.action_scale), atol=1e-5)


def test_unknown_action_mode_is_refused():
    from hmamp.errors import UserError

    with pytest.raises(UserError, match="action_mode"):
        make(1, action_mode="velocity")


def test_cartesian_actions_move_the_head_straight_within_the_speed_limits():
    env = make(3, action_mode="cartesian", randomize=False, obs_noise=False)
    assert env.action_dim == 6 and dict(env.obs_layout)["prev_action"] == 6
    env.reset(seed=0)
    head0 = env.keypoints()[:, 6].copy()
    for _ in range(10):
        env.step(np.zeros((3, 6)))
    np.testing.assert_allclose(env.keypoints()[:, 6], head0, atol=2e-3)  # zero twist: the head stays
    up = np.zeros((3, 6))
    up[:, 2] = 0.5  # 0.5 m/s up
    peak = 0.0
    for _ in range(25):
        *_, info = env.step(up)
        peak = max(peak, float((np.abs(info["signals"]["qvel"]) / env.velocity_limit).max()))
    rise = env.keypoints()[:, 6] - head0
    assert (rise[:, 2] > 0.15).all()  # 0.5 s at up to 0.5 m/s
    assert (np.linalg.norm(rise[:, :2], axis=1) < 0.2 * rise[:, 2]).all()  # and straight up
    assert peak < 1.05
    with pytest.raises(ValueError, match="cartesian"):
        env.actions_for(np.zeros((3, 7)))


def test_head_jacobian_matches_mujoco():
    """The batched forward kinematics gives MuJoCo's own site Jacobian at random arm poses."""
    import mujoco

    from hmamp.tasks.hammer.scene import load_model
    from hmamp.sim.task_space import HeadJacobian

    model = load_model()
    data = mujoco.MjData(model)
    q = np.random.default_rng(3).uniform(-3.0, 3.0, (32, 7))
    jac = HeadJacobian(model)(q)
    jp, jr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    for i in range(len(q)):
        data.qpos[:7] = q[i]
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        mujoco.mj_jacSite(model, data, jp, jr, model.site("head").id)
        np.testing.assert_allclose(jac[i], np.vstack([jp[:, :7], jr[:, :7]]), atol=1e-10)
