"""Metrics on signals with a known answer; the library Frechet distance against an exact DP."""

from __future__ import annotations

import numpy as np
import pytest

from hmamp.eval import metrics
from hmamp.eval.frechet import frechet_distance


def exact_discrete_frechet(a: np.ndarray, b: np.ndarray) -> float:
    """Eiter & Mannila's recursion, written out independently of the library."""
    n, m = len(a), len(b)
    d = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=-1)
    ca = np.full((n, m), np.inf)
    for i in range(n):
        for j in range(m):
            if i == 0 and j == 0:
                prev = -np.inf
            else:
                prev = min(
                    ca[i - 1, j] if i else np.inf,
                    ca[i, j - 1] if j else np.inf,
                    ca[i - 1, j - 1] if i and j else np.inf,
                )
            ca[i, j] = max(prev, d[i, j])
    return float(ca[-1, -1])


def test_constant_force_for_known_time_gives_f_times_t():
    dt, force = 0.02, np.array([0.0, 0.0, -200.0])  # 200 N straight down for 3 steps = 0.06 s
    impulse = np.zeros((10, 3))
    impulse[4:7] = force * dt
    impulse[8] = [0.0, 0.0, -50.0]  # a second, later contact must not count
    peak = np.linalg.norm(impulse, axis=1) / dt
    span = metrics.contact_span(peak)
    assert span == (4, 7)
    assert metrics.span_impulse(impulse, span) == pytest.approx(200.0 * 0.06)
    assert metrics.vertical_force_ratio(impulse, span) == pytest.approx(1.0)


def test_vertical_ratio_of_tilted_constant_force_is_cosine():
    tilt = np.deg2rad(30.0)
    f = 100.0 * np.array([np.sin(tilt), 0.0, -np.cos(tilt)])
    impulse = np.tile(f * 0.02, (4, 1))
    span = metrics.contact_span(np.full(4, 100.0))
    assert metrics.vertical_force_ratio(impulse, span) == pytest.approx(np.cos(tilt))
    assert metrics.span_impulse(impulse, span) == pytest.approx(100.0 * 0.08)


def test_no_contact_gives_zero_impulse_and_nan_ratio():
    span = metrics.contact_span(np.zeros(5))
    assert span is None
    assert metrics.span_impulse(np.zeros((5, 3)), span) == 0.0
    assert np.isnan(metrics.vertical_force_ratio(np.zeros((5, 3)), span))


def test_known_power_trace_energy():
    # tau = 2 N*m, omega = 3 rad/s on joint 1 and tau = -1, omega = 4 on joint 2 (|P| = 6 + 4 W) for 1 s
    t = 100
    torque = np.zeros((t, 7))
    qvel = np.zeros((t, 7))
    torque[:, 0], qvel[:, 0] = 2.0, 3.0
    torque[:, 1], qvel[:, 1] = -1.0, 4.0
    assert metrics.joint_work(torque, qvel, 0.01) == pytest.approx(10.0)
    # a sinusoid: integral of |sin| over a full period 2*pi is 4
    ts = np.linspace(0, 2 * np.pi, 20001)[:-1]
    torque = np.zeros((ts.size, 7))
    qvel = np.zeros((ts.size, 7))
    torque[:, 3], qvel[:, 3] = np.sin(ts), 1.0
    assert metrics.joint_work(torque, qvel, ts[1] - ts[0]) == pytest.approx(4.0, rel=1e-4)


def test_energy_runs_to_the_knock_step_and_efficiency_is_the_ratio():
    energy = np.ones(10)  # 1 J per step
    assert metrics.arm_energy(energy, (3, 5)) == pytest.approx(4.0)  # steps 0..3
    assert metrics.arm_energy(energy, None) == pytest.approx(10.0)
    assert metrics.efficiency(2.0, 4.0) == pytest.approx(0.5)
    assert metrics.efficiency(2.0, 0.0) == 0.0


def test_frechet_of_parallel_lines_is_their_offset():
    x = np.linspace(0, 1, 11)
    a = np.stack([x, np.zeros_like(x), np.zeros_like(x)], axis=1)
    b = a + [0.0, 0.0, 0.3]
    assert frechet_distance(a, b) == pytest.approx(0.3)
    # a curve that goes back and forth is far from one that does not: the leash must cover the detour
    c = np.array([[0, 0, 0], [1, 0, 0], [0, 0, 0], [1, 0, 0]], float)
    d = np.array([[0, 0, 0], [1, 0, 0]], float)
    assert frechet_distance(c, d) == pytest.approx(1.0)
    assert frechet_distance(d, d) == 0.0


def test_frechet_floor_bounds_the_mean_frechet_from_below():
    rng = np.random.default_rng(0)
    humans = [rng.normal(size=(rng.integers(2, 20), 3)) for _ in range(5)]
    for _ in range(20):
        path = rng.normal(size=(rng.integers(2, 20), 3))
        assert metrics.frechet_floor(path[0], humans) <= metrics.mean_frechet(path, humans) + 1e-12
    # a human path shifted by an offset scores exactly the offset, the floor
    shifted = humans[0] + [0.1, 0.0, 0.0]
    assert metrics.mean_frechet(shifted, humans[:1]) == pytest.approx(metrics.frechet_floor(shifted[0], humans[:1]))
    assert np.isnan(metrics.frechet_floor(np.zeros(3), []))


@pytest.mark.parametrize("seed", range(5))
def test_library_frechet_matches_exact_dp(seed):
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(rng.integers(2, 30), 3))
    b = rng.normal(size=(rng.integers(2, 30), 3))
    assert frechet_distance(a, b) == pytest.approx(exact_discrete_frechet(a, b), abs=1e-12)


def test_trial_metrics_backswing_path_frame_and_time():
    dt = 0.02
    t = 20
    z = np.concatenate([np.linspace(0.3, 0.5, 10), np.linspace(0.5, 0.0, 10)])  # rises 0.2 m, then down
    head = np.stack([np.full(t, 0.6), np.full(t, 0.2), z], axis=1)
    impulse = np.zeros((t, 3))
    impulse[19] = [0, 0, -3.0]
    signals = {
        "impulse": impulse,
        "blow_impulse": impulse,
        "impact_impulse": impulse * 0.4,
        "pressing_impulse": impulse * 0.6,
        "impact_time": np.where(np.arange(t) == 19, 0.004, 0.0),
        "contact_time": np.where(np.arange(t) == 19, 0.02, 0.0),
        "peak_force": np.linalg.norm(impulse, axis=1) / dt,
        "impact_speed": np.where(np.arange(t) == 19, 2.0, 0.0),
        "energy": np.full(t, 0.5),
        "energy_positive": np.full(t, 0.2),
        "energy_signed": np.full(t, -0.1),
        "torque": np.full((t, 7), 2.0) * np.sign(np.arange(7) - 3),
        "head_pos": head,
        "nail_depth": np.concatenate([np.full(19, 0.001), [0.004]]),
    }
    target = np.array([0.6, 0.2, 0.0])
    rot = np.array([[0, 1, 0], [-1, 0, 0], [0, 0, 1]], float)  # target on +y from the pivot -> +x
    m, path, span = metrics.trial_metrics(signals, True, dt, np.array([0.6, 0.2, 0.3]), rot, target, [np.zeros((2, 3))])
    assert span == (19, 20)
    assert m.contact_impulse == pytest.approx(3.0)
    assert m.impact_impulse == pytest.approx(1.2) and m.pressing_impulse == pytest.approx(1.8)
    assert m.peak_force == pytest.approx(150.0)
    assert m.impact_duration == pytest.approx(0.004) and m.contact_duration == pytest.approx(0.02)
    assert m.impact_momentum == pytest.approx(0.45 * 2.0)  # the 0.45 kg head at 2 m/s
    assert m.struck_mass == pytest.approx(1.2 / 2.0)  # kg
    assert m.depth_per_blow == pytest.approx(0.003)  # 1 mm before the blow, 4 mm after
    assert m.arm_energy == pytest.approx(10.0) and m.arm_energy_positive == pytest.approx(4.0)
    assert m.efficiency == pytest.approx(1.2 / 4.0) and m.efficiency_abs == pytest.approx(0.12)
    assert m.arm_energy_signed == pytest.approx(-2.0) and np.isnan(m.efficiency_signed)  # E <= 0: undefined
    assert m.time_to_knock == pytest.approx(0.4)
    assert m.backswing and m.head_rise == pytest.approx(0.2)
    assert m.nail_depth == pytest.approx(0.004)
    assert m.peak_torque == pytest.approx(2.0)
    assert path.shape == (21, 3)
    np.testing.assert_allclose(path[-1], [0, 0, 0], atol=1e-12)
    assert m.frechet == pytest.approx(0.5)  # the highest point of the path, 0.5 m above the nail
    assert m.frechet_floor == pytest.approx(0.3)  # the start, 0.3 m above the human path's first point


def test_arm_mechanics_potential_energy_is_mgh_and_joint_1_turns_level():
    from hmamp.sim import gen3
    from hmamp.tasks.hammer.scene import load_model

    mech = metrics.ArmMechanics(load_model())
    home = gen3.HOME_QPOS.astype(float)
    turned = home + np.eye(7)[0] * 0.8  # joint 1's axis is vertical: no height changes
    p0, k0 = mech(home, np.zeros(7))
    p1, k1 = mech(turned, np.eye(7)[0] * 1.0)
    assert p1 == pytest.approx(p0, abs=1e-3) and k0 == 0.0 and k1 > 0  # J
    bent = home + np.eye(7)[1] * 0.3  # joint 2 tips the arm over: its weight falls
    assert mech(bent, np.zeros(7))[0] < p0 - 1.0  # J
    # kinetic energy is quadratic in speed
    assert mech(turned, np.eye(7)[0] * 2.0)[1] == pytest.approx(4 * k1)
    change = metrics.energy_to_knock(mech, (home, np.zeros(7)), np.stack([bent, home]), np.zeros((2, 7)), (1, 2))
    assert change[0] == pytest.approx(mech(bent, np.zeros(7))[0] - p0) and change[1] == 0.0
    assert np.isnan(metrics.energy_to_knock(mech, (home, np.zeros(7)), home[None], np.zeros((1, 7)), None)[0])
