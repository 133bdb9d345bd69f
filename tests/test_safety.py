"""The safety layer: property-based (hypothesis) and worked cases.

For any sequence of policy wishes (finite, huge, NaN, inf, jumps) and stop requests, what leaves
the layer stays inside every limit, moves continuously within the acceleration limit, and the
stop engages when it must and ends at rest.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hmamp.deploy.limits import SafetyLimits
from hmamp.deploy.safety import SafetyLayer, brake_step
from hmamp.sim import gen3
from hmamp.tasks.hammer.scene import load_model

DT = 0.02
EPS = 1e-9
META = {  # the figures an exported sidecar carries (Kinova's, via hmamp.sim.gen3)
    "limits": {"position_lower": [j.limit[0] if j.limit else None for j in gen3.JOINTS],
               "position_upper": [j.limit[1] if j.limit else None for j in gen3.JOINTS],
               "velocity": gen3.VELOCITY_LIMIT.tolist(), "acceleration": gen3.ACCELERATION_LIMIT.tolist(),
               "torque": gen3.TORQUE_LIMIT.tolist()},
    "control": {"dt_s": DT},
    "scene": {"table_z_m": -0.2, "nail_head_z_m": -0.13},
}
MODEL = load_model()


def layer(nail=(0.6, 0.0)) -> SafetyLayer:
    s = SafetyLayer(SafetyLimits.from_sidecar(META, nail), MODEL)
    s.enable(gen3.HOME_QPOS)
    return s


def check_output(s: SafetyLayer, q0, v0, cmd) -> None:
    """Every limit on one command ``cmd`` that followed the commanded state ``(q0, v0)``."""
    lim = s.limits
    assert np.isfinite(cmd.q).all() and np.isfinite(cmd.v).all()
    assert np.all(cmd.q >= lim.q_lo - EPS) and np.all(cmd.q <= lim.q_hi + EPS)
    assert np.all(np.abs(cmd.v) <= lim.v_max + EPS)
    assert np.all(np.abs(cmd.v - v0) <= lim.a_max * DT + EPS)  # continuous within the acceleration limit
    np.testing.assert_allclose(cmd.q, q0 + cmd.v * DT, atol=1e-12)  # the position integrates the velocity
    assert s._pose_violation(cmd.q, cmd.v) is None  # workspace box, floors, arm clearance, speed cap
    tau = s.torque(cmd.q, cmd.v, (cmd.v - v0) / DT)
    assert np.all(np.abs(tau) <= lim.tau_max + 1e-6) or cmd.braking


wish = st.one_of(
    st.lists(st.floats(-3, 3), min_size=7, max_size=7).map(lambda x: ("rate", np.array(x))),  # rad/s-ish steps
    st.lists(st.floats(-1e6, 1e6), min_size=7, max_size=7).map(lambda x: ("jump", np.array(x))),  # wild targets
    st.sampled_from([("nan", None), ("inf", None), ("none", None)]),
    st.floats(0.2, 3.0).map(lambda g: ("down", g)),  # fold the arm toward the table, hard
)


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True)
@given(st.lists(st.tuples(wish, st.integers(1, 30)), min_size=1, max_size=6), st.floats(0.45, 0.75),
       st.floats(-0.2, 0.2), st.one_of(st.none(), st.integers(0, 120)))
def test_output_always_within_limits(segments, nx, ny, stop_at):
    wishes = [w for w, reps in segments for _ in range(reps)]  # each wish held for a while, then the next
    s = layer((nx, ny))
    stopped_at = None
    for k, (kind, x) in enumerate(wishes):
        if stop_at is not None and k == stop_at:
            s.stop("operator stop")
        q0, v0 = s.q.copy(), s.v.copy()
        if kind == "rate":
            q_des = q0 + x * DT * 10
        elif kind == "jump":
            q_des = x
        elif kind == "down":
            q_des = q0 + x * np.r_[0, 0.05, 0, 0.05, 0, 0.02, 0]
        elif kind == "nan":
            q_des = np.full(7, np.nan)
        elif kind == "inf":
            q_des = np.array([np.inf, 0, 0, 0, 0, 0, -np.inf])
        else:
            q_des = None
        cmd = s.filter(q_des)
        check_output(s, q0, v0, cmd)
        if kind in ("nan", "inf"):
            assert s.stopping  # a non-finite wish engages the stop at once
        if s.stopping:
            stopped_at = k if stopped_at is None else stopped_at
            assert cmd.braking
            np.testing.assert_allclose(cmd.v, brake_step(v0, s.limits.a_max, DT))
    if stopped_at is not None:  # once stopped: at rest within the braking time, then holding
        for _ in range(int(np.ceil(float(np.max(gen3.VELOCITY_LIMIT / gen3.ACCELERATION_LIMIT)) / DT)) + 1):
            q0, v0 = s.q.copy(), s.v.copy()
            check_output(s, q0, v0, s.filter(q0 + 1.0))
        assert s.at_rest
        q_hold = s.q.copy()
        cmd = s.filter(q_hold + 1.0)
        np.testing.assert_array_equal(cmd.q, q_hold)
        assert not np.any(cmd.v)


def test_nothing_moves_before_enable():
    s = SafetyLayer(SafetyLimits.from_sidecar(META, (0.6, 0.0)), MODEL)
    cmd = s.filter(gen3.HOME_QPOS + 0.5)
    assert cmd.braking and not np.any(cmd.v)


@pytest.mark.parametrize("bad, why", [
    (np.r_[0.0, 2.40, 3.14, -1.74, 0.0, -1.0, 1.57], "joint 2 range"),
    (np.r_[0.0, 1.45, 3.14, -0.60, 0.0, -1.0, 1.57], "outside the safety limits"),
])
def test_enable_refuses_a_pose_outside_the_limits(bad, why):
    s = SafetyLayer(SafetyLimits.from_sidecar(META, (0.6, 0.0)), MODEL)
    with pytest.raises(ValueError, match=why):
        s.enable(bad)
    with pytest.raises(ValueError, match="moving"):
        s.enable(gen3.HOME_QPOS, np.full(7, 0.2))


def test_head_is_kept_off_the_table_away_from_the_nail():
    """Push the head straight down far from the nail: it stops above the floor, then holds."""
    s = layer(nail=(0.45, 0.2))
    lim = s.limits
    for _ in range(200):
        q0, v0 = s.q.copy(), s.v.copy()
        cmd = s.filter(s.q + np.r_[0, 0.05, 0, 0.05, 0, 0, 0])  # joints 2 and 4 fold the arm down
        check_output(s, q0, v0, cmd)
    head, _ = s.points(s.q)
    assert head[2] >= lim.table_z + lim.floor_clearance - 1e-9
    assert head[2] < lim.table_z + lim.floor_clearance + 0.1  # it went down as far as allowed
    assert any(kind == "limit" for kind, _ in s.events)


def test_brake_step_stops_in_proportion():
    v = np.r_[1.3, -0.6, 0, 0, 0.2, 0, 0]
    a = gen3.ACCELERATION_LIMIT
    n = 0
    while np.any(v):
        w = brake_step(v, a, DT)
        assert np.all(np.abs(w - v) <= a * DT + EPS) and np.all(np.abs(w) <= np.abs(v))
        if np.any(w):
            np.testing.assert_allclose(w / np.linalg.norm(w), v / np.linalg.norm(v))  # same direction
        v, n = w, n + 1
    assert n == int(np.ceil(1.3 / 8.6 / DT))
