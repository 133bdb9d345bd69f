"""The rate-limited joint reference: one source for the simulator and the robot loop.

Per control period the servo's reference ``q_ref`` (rad) moves with a velocity ``v_ref``
(rad/s) inside the joints' speed limit ``vmax`` and acceleration limit ``amax`` (rad/s^2), either
toward a joint target (:func:`toward_target`) or at commanded joint velocities
(:func:`at_velocity`). Arrays are ``(..., 7)``; :class:`hmamp.tasks.hammer.env.HammerEnv` steps ``(N, 7)``,
``hmamp.deploy`` one arm's ``(7,)``.
"""

from __future__ import annotations

import numpy as np


def scaled_into_limits(qd: np.ndarray, vmax: np.ndarray) -> np.ndarray:
    """Joint velocities ``qd`` rad/s scaled down, each arm's as a whole, into ``|qd| <= vmax``."""
    over = (np.abs(qd) / vmax).max(axis=-1, keepdims=True)
    return qd / np.maximum(over, 1.0)


def toward_target(q_des: np.ndarray, q_ref: np.ndarray, v_ref: np.ndarray, vmax: np.ndarray, amax: np.ndarray,
                  dt: float) -> tuple[np.ndarray, np.ndarray]:
    """``(q_ref', v_ref')``: one period toward ``q_des`` within the limits, each joint slowing
    down in time to stop at its target."""
    err = q_des - q_ref
    cap = np.minimum(vmax, np.sqrt(2.0 * amax * np.abs(err)))  # the fastest speed that still stops there
    v = np.clip(err / dt, -cap, cap)
    v = np.clip(v, v_ref - amax * dt, v_ref + amax * dt)
    v = np.clip(v, -vmax, vmax)
    return q_ref + v * dt, v


def at_velocity(qd: np.ndarray, q_ref: np.ndarray, v_ref: np.ndarray, vmax: np.ndarray, amax: np.ndarray, dt: float,
                q_lo: np.ndarray, q_hi: np.ndarray, limited: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """``(q_ref', v_ref')``: one period at joint velocities ``qd``. With ``limited`` the velocity
    and its change are each scaled down as a whole into the limits, so the reference keeps the
    commanded direction in joint space (and with it the head's direction of motion); the result
    stays inside the joint range ``[q_lo, q_hi]``."""
    if limited:
        qd = scaled_into_limits(qd, vmax)
        dv = qd - v_ref
        over = (np.abs(dv) / (amax * dt)).max(axis=-1, keepdims=True)
        qd = v_ref + dv / np.maximum(over, 1.0)
    q = np.clip(q_ref + qd * dt, q_lo, q_hi)
    return q, (q - q_ref) / dt
