"""Blows on the nail: counting them, each one's impulse over its whole contact, the impact speeds.

A blow is knocked in the control step whose peak head-nail force first passes ``knock_force``
while the head is *armed*; its impulse is the contact force integrated from its first contact
substep until the contact separates, for at most ``BLOW_WINDOW`` s (an impact here lasts 2-6 ms;
a longer contact is the arm pressing, not the blow), which may run into the next control step.
The head is armed at an episode's start and again once it has lifted ``clear_height`` above the
nail head after a blow, so a hammer resting on the nail is no second blow.
"""

from __future__ import annotations

import numpy as np

CONTACT_FORCE = 1.0  # N: a head-nail force above this is contact
BLOW_WINDOW = 0.02  # s: a blow's impulse is integrated at most this long from its first contact


class Blows:
    """The blow state of ``n`` envs.

    Args:
        n: envs.  velocity_limit: (7,) rad/s, the joints' speed limits.  knock_force: N.
        clear_height: m.  timestep: s, the physics substep.
    """

    def __init__(self, n: int, velocity_limit: np.ndarray, knock_force: float, clear_height: float,
                 timestep: float) -> None:
        self.velocity_limit, self.knock_force, self.clear_height = velocity_limit, knock_force, clear_height
        self.timestep = timestep
        self.window = int(round(BLOW_WINDOW / timestep))  # substeps
        self.count = np.zeros(n, np.int64)  # blows counted this episode
        self.left = np.zeros(n, np.int64)  # substeps left in the current blow's window
        self.armed = np.ones(n, bool)
        self.head_hist = np.zeros((n, 2, 3))  # the head at the last two substeps, m
        self.qvel_hist = np.zeros((n, 2, 7))  # the joint speeds there, rad/s

    def reset(self, ids: np.ndarray, head: np.ndarray, qvel: np.ndarray) -> None:
        """Episodes ``ids`` start with the head at ``head (k, 3)`` m, joints at ``qvel (k, 7)`` rad/s."""
        self.count[ids] = 0
        self.left[ids] = 0
        self.armed[ids] = True
        self.head_hist[ids] = head[:, None, :]
        self.qvel_hist[ids] = qvel[:, None, :]

    def step(self, force: np.ndarray, fmag: np.ndarray, head: np.ndarray, nail: np.ndarray,
             stopped: np.ndarray) -> dict[str, np.ndarray]:
        """One control step: ``force (N, nsub, 3)`` and ``fmag (N, nsub)`` N at every substep,
        ``head``, ``nail (N, 3)`` m at its end, ``stopped`` envs (a failure) knock nothing.
        Returns ``knock`` (a blow starts), ``over`` (a blow's window closed) and the blows'
        ``impulse (N, 3)`` N*s in this step."""
        nsub = fmag.shape[1]
        contact = fmag > CONTACT_FORCE
        knock = (fmag.max(axis=1) >= self.knock_force) & self.armed & ~stopped
        self.count += knock
        self.armed &= ~knock
        idx = np.arange(nsub)[None, :]
        start = np.where(knock, np.argmax(contact, axis=1), 0)  # where the blow's window opens
        self.left = np.where(knock, self.window, self.left)
        open_ = knock | (self.left > 0)  # a blow's window is open in this step
        active = open_[:, None] & (idx >= start[:, None])
        separated = active & ~contact
        first_gap = np.where(separated.any(axis=1), np.argmax(separated, axis=1), nsub)
        window = active & (idx < first_gap[:, None]) & (idx < (start + self.left)[:, None])
        self.left = np.where(first_gap < nsub, 0, np.maximum(self.left - window.sum(axis=1), 0))
        impulse = (force * window[..., None]).sum(axis=1) * self.timestep
        over = open_ & (self.left == 0)  # (also when its contact ended exactly at the last step's end)
        self.armed |= (self.left == 0) & (head[:, 2] - nail[:, 2] >= self.clear_height)
        return {"knock": knock, "over": over, "impulse": impulse}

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
        self.head_hist, self.qvel_hist = heads[:, -2:].copy(), qvels[:, -2:].copy()
        return np.where(hit, speed, 0.0), np.where(hit[:, None], frac, 0.0)
