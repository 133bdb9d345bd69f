"""Blows on the nail: counting them, each one's impact and pressing impulse, the impact speeds.

A blow is knocked in the control step whose peak head-nail force first passes ``knock_force``
while the head is *armed*. Its *contact* runs from its first contact substep until the contact
separates, for at most ``BLOW_WINDOW`` s (which may run into the next control step); the head is
armed at an episode's start and again once it has drawn back ``clear_height`` from the nail head
along the nail's outward axis after a blow, so a hammer resting on the nail is no second blow.

The contact is split in two, here and nowhere else:

* the **impact phase**: the first force pulse. It exists only if the head closes on the nail
  faster than ``REST_SPEED`` over the substep before the contact (a head that touches at rest and
  then pushes has no impact), and it ends with the first substep whose force has fallen under
  ``PULSE_END`` of the pulse's peak so far (the half-maximum convention of a pulse's width; that
  substep is the pulse's last), at the first separation, or with the window. For a free head this
  impulse is the momentum the blow took from it, m*dv (``benchmarks/drop_test.py``).
* the **pressing phase**: the rest of the contact (the arm's servo pushing on a stopped head).
"""

from __future__ import annotations

import numpy as np

CONTACT_FORCE = 1.0  # N: a head-nail force above this is contact
BLOW_WINDOW = 0.02  # s: a blow's contact is followed at most this long from its first contact
REST_SPEED = 0.01  # m/s: a head closing on the nail slower than this touches it at rest
PULSE_END = 0.5  # the impact's force pulse ends once the force falls under this share of its peak

NONE, IMPACT, PRESSING = 0, 1, 2  # the phase of a blow's contact


class Blows:
    """The blow state of ``n`` envs.

    Args:
        n: envs.  velocity_limit: (7,) rad/s, the joints' speed limits.  knock_force: N.
        clear_height: m.  timestep: s, the physics substep.  axis: (3,) the nail's outward axis
        (unit; up for a nail in a table): the head closes on the nail against it and clears it along it.
    """

    def __init__(self, n: int, velocity_limit: np.ndarray, knock_force: float, clear_height: float,
                 timestep: float, axis=(0.0, 0.0, 1.0)) -> None:
        self.velocity_limit, self.knock_force, self.clear_height = velocity_limit, knock_force, clear_height
        self.axis = np.asarray(axis, dtype=np.float64)
        self.timestep = timestep
        self.window = int(round(BLOW_WINDOW / timestep))  # substeps
        self.count = np.zeros(n, np.int64)  # blows counted this episode
        self.left = np.zeros(n, np.int64)  # substeps left in the current blow's window
        self.phase = np.zeros(n, np.int64)  # NONE, IMPACT or PRESSING
        self.pulse_peak = np.zeros(n)  # N, the impact pulse's largest force so far
        self.armed = np.ones(n, bool)
        self.head_hist = np.zeros((n, 2, 3))  # the head at the last two substeps, m
        self.qvel_hist = np.zeros((n, 2, 7))  # the joint speeds there, rad/s

    def reset(self, ids: np.ndarray, head: np.ndarray, qvel: np.ndarray) -> None:
        """Episodes ``ids`` start with the head at ``head (k, 3)`` m, joints at ``qvel (k, 7)`` rad/s."""
        self.count[ids] = 0
        self.left[ids] = 0
        self.phase[ids] = NONE
        self.pulse_peak[ids] = 0.0
        self.armed[ids] = True
        self.head_hist[ids] = head[:, None, :]
        self.qvel_hist[ids] = qvel[:, None, :]

    def step(self, force: np.ndarray, fmag: np.ndarray, head: np.ndarray, nail: np.ndarray,
             stopped: np.ndarray, head_sub: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """One control step: ``force (N, nsub, 3)`` and ``fmag (N, nsub)`` N at every substep,
        ``head``, ``nail (N, 3)`` m at its end, ``stopped`` envs (a failure) knock nothing,
        ``head_sub (N, nsub, 3)`` m the head at every substep (without it every blow is an impact).
        Call before :meth:`impact` (it reads the head history that :meth:`impact` moves on).

        Returns ``knock`` (a blow starts), ``over`` (a blow's window closed), and the blows' part
        of this step: ``impulse`` (N, 3) N*s over the whole contact, ``impact_impulse`` and
        ``pressing_impulse`` (N, 3) N*s over its two phases, ``impact_time`` and ``contact_time``
        (N,) s."""
        n, nsub = fmag.shape
        dt = self.timestep
        contact = fmag > CONTACT_FORCE
        knock = (fmag.max(axis=1) >= self.knock_force) & self.armed & ~stopped
        self.count += knock
        self.armed &= ~knock
        start = np.where(knock, np.argmax(contact, axis=1), -1)  # the blow's first contact substep
        open_ = knock | (self.left > 0)  # a blow's window is open in this step
        impulse, impact = np.zeros((n, 3)), np.zeros((n, 3))
        impact_time, contact_time = np.zeros(n), np.zeros(n)
        blow = open_.any()  # (most steps have no blow: skip the closing speed and the loop)
        if blow:
            closing = self._closing_speed(contact, head_sub) > REST_SPEED if head_sub is not None else np.ones(n, bool)
        for j in range(nsub if blow else 0):
            opens = start == j
            self.left = np.where(opens, self.window, self.left)
            self.phase = np.where(opens, np.where(closing, IMPACT, PRESSING), self.phase)
            self.pulse_peak = np.where(opens, 0.0, self.pulse_peak)
            in_window = self.left > 0
            self.left = np.where(in_window & ~contact[:, j], 0, self.left)  # separated: the blow is over
            on = in_window & contact[:, j]
            self.pulse_peak = np.where(on & (self.phase == IMPACT), np.maximum(self.pulse_peak, fmag[:, j]), self.pulse_peak)
            hit = on & (self.phase == IMPACT)
            # the substep whose force fell under PULSE_END of the peak is the pulse's last
            self.phase = np.where(hit & (fmag[:, j] < PULSE_END * self.pulse_peak), PRESSING, self.phase)
            impulse += force[:, j] * (on * dt)[:, None]
            impact += force[:, j] * (hit * dt)[:, None]
            contact_time += on * dt
            impact_time += hit * dt
            self.left = np.maximum(self.left - on, 0)
            self.phase = np.where(self.left > 0, self.phase, NONE)
        over = open_ & (self.left == 0)  # (also when its contact ended exactly at the last step's end)
        self.armed |= (self.left == 0) & ((head - nail) @ self.axis >= self.clear_height)
        return {"knock": knock, "over": over, "impulse": impulse, "impact_impulse": impact,
                "pressing_impulse": impulse - impact, "impact_time": impact_time, "contact_time": contact_time}

    def _closing_speed(self, contact: np.ndarray, head_sub: np.ndarray) -> np.ndarray:
        """The head's speed toward the nail (N,) m/s, against its axis, over the substep before the
        step's first contact."""
        heads = np.concatenate([self.head_hist, head_sub], axis=1)
        k = np.argmax(contact, axis=1) + 2  # the first contact's index in ``heads``
        rows = np.arange(len(k))
        return (heads[rows, k - 2] - heads[rows, k - 1]) @ self.axis / self.timestep

    def impact(self, fmag: np.ndarray, head: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Head speed (N,) m/s and joint speeds as fractions of their limits (N, 7) over the substep
        before the first head-nail contact of this step (0 where the head does not touch);
        ``head (N, nsub, 3)`` m and ``qvel (N, nsub, 7)`` rad/s at every substep."""
        touching = fmag > CONTACT_FORCE
        hit = touching.any(axis=1)
        k = np.argmax(touching, axis=1) + 2  # the first contact's index in the history below
        heads = np.concatenate([self.head_hist, head], axis=1)
        qvels = np.concatenate([self.qvel_hist, qvel], axis=1)
        rows = np.arange(len(k))
        speed = np.linalg.norm(heads[rows, k - 1] - heads[rows, k - 2], axis=1) / self.timestep
        frac = np.abs(qvels[rows, k - 1]) / self.velocity_limit
        self.remember(head, qvel)
        return np.where(hit, speed, 0.0), np.where(hit[:, None], frac, 0.0)

    def remember(self, head: np.ndarray, qvel: np.ndarray) -> None:
        """Keep the last two substeps of ``head (N, nsub, 3)`` m and ``qvel (N, nsub, 7)`` rad/s for
        the next step's closing and impact speeds (:meth:`impact` does it itself)."""
        if head.shape[1] >= 2:
            self.head_hist, self.qvel_hist = head[:, -2:].copy(), qvel[:, -2:].copy()
        else:
            self.head_hist = np.concatenate([self.head_hist, head], axis=1)[:, -2:].copy()
            self.qvel_hist = np.concatenate([self.qvel_hist, qvel], axis=1)[:, -2:].copy()
