"""``WallNailEnv``: the hammer task turned a quarter: the nail sticks out of a vertical board
toward the arm, along -x. Everything the hammer task does along the nail's axis (the blows, the
aim term, the wind-up the metrics see, the strike frame of the style features) follows
:attr:`target_axis`; what differs is here: the scene, where the nail goes, where the arm starts.

A placement is the nail's place on the board's face: its y (``EnvConfig.nail_y``) and its height
z (:data:`NAIL_Z`), m in the robot base frame. ``EnvConfig.nail_x`` does not apply (the board
stands at :data:`.scene.BOARD_X`).
"""

from __future__ import annotations

import numpy as np

from hmamp.motion.features import strike_plane_rotation
from hmamp.sim.env_config import EnvConfig
from hmamp.tasks.hammer.env import HammerEnv
from hmamp.tasks.hammer.start_poses import NUM_RADII, motion_start_poses
from hmamp.tasks.wall_nail.scene import BOARD_X, NAIL_HEAD_X, load_model

NAIL_Z = (0.15, 0.35)  # m: the nail's height range on the board (0.35-0.55 m above the table)
AXIS = np.array([-1.0, 0.0, 0.0])  # the nail's outward axis: toward the arm
# rad: the head 0.25 m in front of a nail at 0.25 m, face toward the board, handle hanging down
# (the hammer task's start turned as the strike frame turns; tests/test_wall_nail.py checks it)
HOME_QPOS = np.array([-0.038, -0.0102, 3.1823, -2.3927, 3.1453, -0.8117, 1.5686])
HOME_DISTANCE = 0.25  # m from the nail head along its axis, at the home pose
NAIL_Y_ROWS = 5  # reference-start rows across the board (with NUM_RADII heights): 0.1 m apart


class WallNailEnv(HammerEnv):
    """Batched wall-nail environments (the hammer task's step, blows and reward)."""

    HOME_QPOS = HOME_QPOS
    target_axis = AXIS
    PLACEMENT = ("nail_y", "nail_z")
    FAILURE_CONTACTS = ("self", "table", "board")
    CONTACT_SENSORS = ("self", "world", "board")

    @staticmethod
    def load_scene():
        return load_model()

    @classmethod
    def placements(cls, cfg: EnvConfig, n: int, seed: int) -> np.ndarray:
        """``(n, 2)`` placements (nail y, z), uniform over the board's nail region, from ``seed`` only."""
        rng = np.random.default_rng([seed, 0x4E41494C])
        return np.stack([rng.uniform(*cfg.nail_y, n), rng.uniform(*NAIL_Z, n)], axis=1)

    def _draw_placements(self, k: int) -> np.ndarray:
        return np.stack([self.rng.uniform(*self.cfg.nail_y, k), self.rng.uniform(*NAIL_Z, k)], axis=1)

    def _place(self, ids: np.ndarray, placement: np.ndarray) -> None:
        """The nail's mount on the board's face at (y, z)."""
        self.backend.set_body_pos(ids, "nail_mount", np.column_stack([np.full(len(ids), BOARD_X), placement]))

    def use_reference_starts(self, clips: list, time_scale: float) -> None:
        """Reference starts from ``clips`` in the wall's strike frame, one table row per nail of a
        grid over the board's nail region (y, z). Every wall nail has the same strike frame, so a
        row serves the nails nearest it as it is: turning joint 1 toward a nail off the centre line,
        as the table's rows do, would tilt the hammer off the nail's axis."""
        ys, zs = np.meshgrid(np.linspace(*self.cfg.nail_y, NAIL_Y_ROWS), np.linspace(*NAIL_Z, NUM_RADII), indexing="ij")
        places = np.column_stack([ys.ravel(), zs.ravel()])
        nails = np.column_stack([np.full(len(places), NAIL_HEAD_X), places])
        frame = strike_plane_rotation(np.zeros(3), nails[0], self.target_axis).T  # the same for every row
        self.set_start_poses(motion_start_poses(self.model, self.cfg, clips, time_scale, places, nails, frame,
                                                self.HOME_QPOS))

    def _start_pose_keys(self, placement: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return placement, np.zeros(len(placement))
