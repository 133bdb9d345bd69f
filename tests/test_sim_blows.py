"""Blows: the force term pays once per blow, a blow's impulse is integrated over its whole
contact, repeated blows count only after the head lifts clear (``env.max_blows``)."""

import numpy as np
import pytest

from hmamp.sim.env_config import EnvConfig

from hmamp.tasks.hammer.blows import BLOW_WINDOW, CONTACT_FORCE

from hmamp.tasks.hammer.env import HammerEnv
from hmamp.tasks.hammer.scripted import scripted_strike_actions

NAILS = np.array([[0.6, 0.0], [0.52, 0.12]])


def strike(max_blows: int = 1, steps: int | None = None):
    env = HammerEnv(EnvConfig(num_envs=2, threads=1, randomize=False, obs_noise=False, max_blows=max_blows), seed=0)
    env.reset(placement=NAILS)
    actions = scripted_strike_actions(env, speed=0.3)
    log = []
    for t in range(len(actions) + (steps or 0)):
        a = actions[min(t, len(actions) - 1)]
        _, _, term, trunc, info = env.step(a)
        log.append((info, term | trunc, env.backend.timestep))
        if max_blows and (term | trunc).all():
            break
    return env, log


def test_a_blow_pays_once_and_its_impulse_covers_the_whole_contact():
    env, log = strike()
    knocks = np.array([info["knock"] for info, _, _ in log])
    assert (knocks.sum(axis=0) == 1).all()  # one blow per env
    force_paid = np.array([info["reward_terms"]["force"] for info, _, _ in log])
    assert ((force_paid > 0) == knocks).all()  # the force term pays in the knock step only
    blow = np.array([info["signals"]["blow_impulse"] for info, _, _ in log]).sum(axis=0)
    step_impulse = np.array([info["signals"]["impulse"] for info, _, _ in log])
    knock_step = knocks.argmax(axis=0)
    for i in range(2):
        # the blow holds at least the knock step's contact, and at most the window's worth more
        assert np.linalg.norm(blow[i]) >= np.linalg.norm(step_impulse[knock_step[i], i]) * 0.5
        assert blow[i][2] < -0.3  # N*s, down on the nail
    # the blow's contact is its impact (the first force pulse) and the pressing after it
    impact = np.array([info["signals"]["impact_impulse"] for info, _, _ in log]).sum(axis=0)
    pressing = np.array([info["signals"]["pressing_impulse"] for info, _, _ in log]).sum(axis=0)
    np.testing.assert_allclose(impact + pressing, blow, atol=1e-5)
    assert (impact[:, 2] < -0.1).all()  # N*s: the head arrived moving, so there is an impact
    impact_time = np.array([info["signals"]["impact_time"] for info, _, _ in log]).sum(axis=0)
    contact_time = np.array([info["signals"]["contact_time"] for info, _, _ in log]).sum(axis=0)
    assert ((0 < impact_time) & (impact_time <= contact_time) & (contact_time <= BLOW_WINDOW + 1e-9)).all()
    ended = np.array([done for _, done, _ in log])
    last = ended.argmax(axis=0)
    assert ((last - knock_step) <= int(np.ceil(BLOW_WINDOW / env.cfg.control_dt))).all()
    assert all(log[last[i]][0]["success"][i] for i in range(2))


def test_touching_the_nail_without_a_knock_pays_no_force():
    env = HammerEnv(EnvConfig(num_envs=1, threads=1, randomize=False, obs_noise=False, knock_force=1e9), seed=0)
    env.reset(placement=NAILS[:1])
    touched = False
    for a in scripted_strike_actions(env, speed=0.3):
        _, _, term, trunc, info = env.step(a)
        touched |= bool(info["signals"]["peak_force"][0] > CONTACT_FORCE)
        assert info["reward_terms"]["force"][0] == 0.0 and not info["knock"][0]
        if (term | trunc).any():
            break
    assert touched


def test_without_a_blow_limit_the_episode_goes_on_and_a_pressed_hammer_is_no_second_blow():
    env, log = strike(max_blows=0, steps=20)
    knocks = np.array([info["knock"] for info, _, _ in log]).sum(axis=0)
    ended = np.array([done for _, done, _ in log]).any(axis=0)
    assert (knocks == 1).all() and not ended.any()  # the head stays on the nail: not armed again
    assert (log[-1][0]["blows"] == 1).all()


def test_a_blow_whose_contact_ends_with_its_step_is_over_in_the_next():
    """The window stays open past the knock step; the next step has no contact from its first
    substep: the blow is over there (and the episode ends), not left open forever."""
    import numpy as np

    from hmamp.tasks.hammer.blows import Blows

    b = Blows(1, np.ones(7), knock_force=20.0, clear_height=0.05, timestep=0.002)
    force = np.zeros((1, 10, 3))
    force[0, 5:, 2] = -100.0  # contact from substep 5 to the end of the knock step
    head, nail = np.array([[0.6, 0.0, 0.1]]), np.array([[0.6, 0.0, 0.1]])
    first = b.step(force, np.linalg.norm(force, axis=-1), head, nail, np.zeros(1, bool))
    assert first["knock"][0] and not first["over"][0]
    second = b.step(np.zeros((1, 10, 3)), np.zeros((1, 10)), head, nail, np.zeros(1, bool))
    assert second["over"][0] and not second["knock"][0]
    np.testing.assert_allclose(first["impulse"][0], [0.0, 0.0, -100.0 * 5 * 0.002])
    # without the head's path every blow is an impact: a flat 100 N pulse never falls to half
    np.testing.assert_allclose(first["impact_impulse"][0], first["impulse"][0])


def test_the_impact_ends_with_the_substep_its_force_falls_under_half_its_peak():
    from hmamp.tasks.hammer.blows import Blows

    b = Blows(1, np.ones(7), knock_force=20.0, clear_height=0.05, timestep=0.002)
    fz = np.array([0.0, 0.0, 400.0, 800.0, 300.0, 200.0, 150.0, 150.0, 150.0, 150.0])  # N
    force = np.zeros((1, 10, 3))
    force[0, :, 2] = -fz
    head = np.zeros((1, 10, 3))
    head[0, :, 2] = -0.002 * np.arange(1, 11)  # 1 m/s down
    out = b.step(force, fz[None], head[:, -1], head[:, -1], np.zeros(1, bool), head)
    dt = 0.002
    np.testing.assert_allclose(out["impact_impulse"][0, 2], -(400 + 800 + 300) * dt)
    np.testing.assert_allclose(out["pressing_impulse"][0, 2], -(200 + 150 * 4) * dt)
    assert out["impact_time"][0] == pytest.approx(3 * dt) and out["contact_time"][0] == pytest.approx(8 * dt)


def test_an_episode_its_blows_end_is_paid_the_rest_of_its_time_at_its_last_distance_term():
    env, log = strike()
    g, limit = env.cfg.reward_gamma, env.cfg.episode_steps
    ended = np.array([done for _, done, _ in log])
    for i in range(2):
        last = ended[:, i].argmax()
        rests = np.array([info["rest"][i] for info, _, _ in log])
        assert (rests[:last] == 0).all()  # nothing before the end
        left = limit - (last + 1)
        assert np.isclose(rests[last], sum(g**k for k in range(1, left + 1)))
        assert left > 20 and rests[last] > 10  # a knock well inside the time limit forgoes a lot
        info = log[last][0]
        dist = np.linalg.norm(info["keypoints"][i, 6] - info["target"][i])
        expected = env.cfg.w_distance * (1 - np.tanh(dist)) * (1 + rests[last])
        assert np.isclose(info["reward_terms"]["distance"][i], expected, rtol=1e-5)


def test_the_aim_term_pays_the_head_over_the_nail_and_the_rest_at_the_knock():
    env = HammerEnv(EnvConfig(num_envs=2, threads=1, randomize=False, obs_noise=False, w_aim=2.0), seed=0)
    env.reset(placement=np.array([[0.6, 0.0], [0.6, 0.15]]))
    _, _, _, _, info = env.step(np.zeros((2, 7), np.float32))
    off_axis = np.linalg.norm((info["keypoints"][:, 6] - info["target"])[:, :2], axis=1)
    expected = 2.0 * (1 - np.tanh(off_axis / env.cfg.aim_scale))
    np.testing.assert_allclose(info["reward_terms"]["aim"], expected, rtol=1e-5, atol=1e-6)
    assert info["reward_terms"]["aim"][1] < info["reward_terms"]["aim"][0]  # the nail 15 cm aside pays less
    _, log = strike()
    assert all((info["reward_terms"]["aim"] == 0).all() for info, _, _ in log)  # weighted 0 by default


def test_an_episode_that_runs_on_after_its_blows_forgoes_nothing():
    _, log = strike(max_blows=0, steps=30)
    assert all((info["rest"] == 0).all() for info, _, _ in log)


def test_a_knock_before_the_beat_is_a_failure_that_pays_nothing():
    def run(strike_after: int):
        """Per env: the step its episode ended, success, failure, force paid, knocks."""
        cfg = EnvConfig(num_envs=2, threads=1, randomize=False, obs_noise=False, strike_after_steps=strike_after)
        env = HammerEnv(cfg, seed=0)
        env.reset(placement=NAILS)
        end, out = np.full(2, -1), {k: np.zeros(2) for k in ("success", "failure", "force", "knocks")}
        for t, a in enumerate(scripted_strike_actions(env, speed=0.3)):
            _, _, term, trunc, info = env.step(a)
            live = end < 0
            out["force"] += live * info["reward_terms"]["force"]
            out["knocks"] += live * info["knock"]
            for k in ("success", "failure"):
                out[k] = np.where(live, info[k], out[k])
            end = np.where(live & (term | trunc), t, end)
            if (end >= 0).all():
                return end, out
        raise AssertionError("the scripted strike did not end both episodes")

    end, on_time = run(0)
    assert on_time["success"].all() and (on_time["force"] > 0).all() and (on_time["knocks"] == 1).all()
    _, early = run(int(end.max()) + 5)  # the same strike, now before the beat
    assert early["failure"].all() and not early["success"].any()
    assert (early["force"] == 0).all() and (early["knocks"] == 0).all()


def test_the_learner_s_env_without_signals_steps_the_same():
    """``env.signals = False`` (how the learner steps it) skips evaluation's figures only: the same
    observations, rewards, knocks and ends as with them, and no ``info["signals"]``."""
    runs = []
    for signals in (True, False):
        env = HammerEnv(EnvConfig(num_envs=2, threads=1, randomize=False, obs_noise=False, max_blows=3), seed=0)
        env.signals = signals
        env.reset(placement=NAILS)
        actions = scripted_strike_actions(env, speed=0.3)
        steps = [env.step(actions[min(t, len(actions) - 1)]) for t in range(len(actions) + 30)]
        assert ("signals" in steps[-1][4]) == signals
        runs.append([(obs, r, term, trunc, info["knock"], info["rest"]) for obs, r, term, trunc, info in steps])
    assert sum(int(s[4].sum()) for s in runs[0]) >= 2  # blows were dealt
    for with_signals, without in zip(*runs):
        for x, y in zip(with_signals, without):
            np.testing.assert_array_equal(x, y)
