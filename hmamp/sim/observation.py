"""The policy's observation: one layout and one builder, shared by the simulator and the robot.

:class:`hmamp.tasks.hammer.env.HammerEnv` fills it from MuJoCo's sensors; the deploy loop
(:mod:`hmamp.deploy`) fills it from joint encoders through :class:`EncoderObservation`, which
runs the same scene's forward kinematics. Both call :func:`build_observation`, so the layout
exists once. Units: m (positions, world = robot base frame), rad (joint angles, relative to the
home pose), rad/s (joint velocities), unitless (rotation columns, actions, episode phase).
"""

from __future__ import annotations

import mujoco
import numpy as np

OBS_LAYOUT = (
    ("head_pos", 3),
    ("nail_pos", 3),
    ("head_to_nail", 3),
    ("joint_pos", 7),  # relative to the default pose
    ("joint_vel", 7),
    ("ee_rot6d", 6),  # first two columns of the gripper rotation matrix
    ("prev_action", 7),
    ("time", 1),  # step / episode_steps
)

# What each entry means, for the exported sidecar (a controller must not guess).
OBS_UNITS = {
    "head_pos": "m, hammer face centre (site 'head'), robot base frame",
    "nail_pos": "m, nail head, robot base frame",
    "head_to_nail": "m, nail_pos - head_pos",
    "joint_pos": "rad, joint angle minus the home pose, joint order as 'joint_names'",
    "joint_vel": "rad/s, joint velocity",
    "ee_rot6d": "unitless, gripper frame (site 'ee') x axis then y axis in the base frame",
    "prev_action": "unitless, the policy's previous raw output (0 at the start)",
    "time": "unitless, control steps since the start / episode_steps",
}


def obs_layout(action_dim: int = 7) -> tuple[tuple[str, int], ...]:
    """The observation layout for actions of ``action_dim`` (7 joint targets, 6 in cartesian mode)."""
    return tuple((name, action_dim if name == "prev_action" else size) for name, size in OBS_LAYOUT)


def build_observation(head, nail, joint_pos, joint_vel, ee_x, ee_y, prev_action, phase) -> np.ndarray:
    """The observation ``(N, obs_dim)`` float32 in :data:`OBS_LAYOUT` order.

    ``head``, ``nail`` (N, 3) m; ``joint_pos`` (N, 7) rad relative to home; ``joint_vel`` (N, 7)
    rad/s; ``ee_x``, ``ee_y`` (N, 3); ``prev_action`` (N, action_dim); ``phase`` (N,) step /
    episode_steps.
    """
    head = np.asarray(head, np.float64)
    nail = np.asarray(nail, np.float64)
    obs = np.concatenate(
        [head, nail, nail - head, joint_pos, joint_vel, ee_x, ee_y, prev_action, np.asarray(phase, np.float64).reshape(-1, 1)],
        axis=1,
    )
    return obs.astype(np.float32)


class EncoderObservation:
    """Observations from joint encoders: the head and gripper pose by forward kinematics of the
    scene ``model`` (the one the policy was trained in), the nail where the user says it is.

    ``home`` (7,) rad is the pose ``joint_pos`` is relative to; ``episode_steps`` scales ``time``.
    """

    def __init__(self, model: mujoco.MjModel, home: np.ndarray, episode_steps: int) -> None:
        self.model = model
        self.data = mujoco.MjData(model)
        self.home = np.asarray(home, np.float64)
        self.episode_steps = int(episode_steps)
        self._head = model.site("head").id
        self._ee = model.site("ee").id

    def kinematics(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(head (3,), ee_x (3,), ee_y (3,))`` at joint angles ``q`` (7,) rad."""
        d = self.data
        d.qpos[:7] = q
        mujoco.mj_kinematics(self.model, d)
        rot = d.site_xmat[self._ee].reshape(3, 3)
        return d.site_xpos[self._head].copy(), rot[:, 0].copy(), rot[:, 1].copy()

    def __call__(self, q, qd, nail, prev_action, step: int) -> np.ndarray:
        """One observation ``(obs_dim,)`` float32 from joint angles ``q`` (7,) rad, velocities
        ``qd`` (7,) rad/s, the nail head ``nail`` (3,) m and the previous action."""
        q = np.asarray(q, np.float64)
        head, ex, ey = self.kinematics(q)
        obs = build_observation(head[None], np.asarray(nail, np.float64)[None], (q - self.home)[None],
                                np.asarray(qd, np.float64)[None], ex[None], ey[None],
                                np.asarray(prev_action, np.float64)[None], [step / self.episode_steps])
        return obs[0]
