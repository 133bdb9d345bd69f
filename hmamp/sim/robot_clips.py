"""The clips as the Gen3 plays them: the discriminator's reference on the robot's own arm.

The paper maps a person's keypoints straight onto the arm (SPEC 7). The Gen3's links are not a
person's: on the arm columns of :func:`hmamp.motion.features.amp_features` (upper arm, forearm,
elbow and wrist angles) no pose of the Gen3 comes near the retargeted person, so a discriminator
that sees them tells the arm from the clips whatever the policy does, and its style reward
saturates (docs/EXPERIMENTS.md, 2026-12-16, "the limit is the discriminator's").

Here each clip frame's hammer, the head's place relative to the strike point and the hammer's
pitch in the strike plane, is reached by the arm (:func:`hmamp.sim.scripted.solve_ik`), frame
after frame in time order, each pose warm-started from the last, for nails across the training
region; the clip's keypoints are replaced by the arm's own sites at those poses. The human motion
still reaches the policy only through the discriminator; what it judges is now a swing the arm
can perform, with the arm's redundancy resolved as the smallest joint motion from frame to frame.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from hmamp.motion.clip import FUNCTION, ROLES, Clip
from hmamp.motion.dataset import clip_features
from hmamp.sim import gen3
from hmamp.sim.scripted import solve_ik
from hmamp.sim.start_poses import tool_pitch

NUM_RADII = 4  # nail distances across the region the clips are played at
MAX_HEAD_ERROR = 0.07  # m: a clip the arm cannot follow closer than this at a radius is left out there
# the clip's roles -> the arm's keypoint sites (hip and shoulder both the arm's pivot)
ROLE_SITES = dict(zip(ROLES, ("kp_pivot", "kp_pivot", "kp_elbow", "kp_wrist", "grasp", "handle", "mid", "head")))


def arm_poses(model: mujoco.MjModel, head_targets: np.ndarray, pitches: np.ndarray) -> np.ndarray:
    """Joint angles (T, 7) rad that follow ``head_targets (T, 3)`` m (world) with the hammer
    pitched ``pitches (T,)`` rad, each frame's IK warm-started from the previous frame's pose
    (the first from the home pose)."""
    q, poses = gen3.HOME_QPOS.astype(np.float64), []
    for target, pitch in zip(head_targets, pitches):
        q = solve_ik(model, target, q, pitch=float(pitch))
        poses.append(q)
    return np.array(poses)


def site_positions(model: mujoco.MjModel, poses: np.ndarray) -> np.ndarray:
    """The arm's keypoints ``(T, 8, 3)`` m, in the clips' ``ROLES`` order, at joint angles ``poses (T, 7)``."""
    data = mujoco.MjData(model)
    ids = [model.site(ROLE_SITES[r]).id for r in ROLES]
    out = np.empty((len(poses), len(ROLES), 3))
    for t, q in enumerate(poses):
        data.qpos[:7] = q
        mujoco.mj_kinematics(model, data)
        out[t] = data.site_xpos[ids]
    return out


def gen3_clip(model: mujoco.MjModel, clip: Clip, radius: float, nail_head_z: float) -> tuple[Clip, float]:
    """``clip`` played by the arm on a nail ``radius`` m from the base on +x, its head at
    ``nail_head_z`` m: the same frame times, the arm's own keypoints (see the module docstring);
    and the largest distance (m) between the arm's head and the clip's over the frames."""
    f = clip_features(clip, clip.frame_duration)  # the clip's own frames, in its strike plane
    targets = np.array([radius, 0.0, nail_head_z]) + f[:, 14:17]
    keypoints = site_positions(model, arm_poses(model, targets, tool_pitch(f[:, 6:9])))
    error = float(np.linalg.norm(keypoints[:, FUNCTION] - targets, axis=1).max())
    return dataclasses.replace(clip, name=f"{clip.name} (Gen3, nail at {radius:.2f} m)", keypoints=keypoints), error


def gen3_clips(model: mujoco.MjModel, env_cfg, clips: list[Clip], num_radii: int = NUM_RADII) -> list[Clip]:
    """Every clip played by the arm (:func:`gen3_clip`) on nails at ``num_radii`` distances
    across ``env_cfg``'s nail region (:class:`hmamp.sim.env.EnvConfig`), where the arm's head
    keeps within ``MAX_HEAD_ERROR`` of the clip's path (near the base a person's wind-up is out of
    the arm's reach); each clip's weight is shared among its radii. Raises ``ValueError`` when
    the arm can follow a clip at no radius."""
    from hmamp.sim.env import NAIL_HEAD_Z

    x_lo, x_hi = env_cfg.nail_x
    y_far = max(abs(y) for y in env_cfg.nail_y)
    radii = np.linspace(x_lo, np.hypot(x_hi, y_far), num_radii)
    out = []
    for clip in clips:
        played = [p for p, error in (gen3_clip(model, clip, float(r), NAIL_HEAD_Z) for r in radii)
                  if error <= MAX_HEAD_ERROR]
        if not played:
            raise ValueError(f"the arm cannot follow clip {clip.name!r} within {MAX_HEAD_ERROR} m at any nail")
        out += [dataclasses.replace(p, weight=clip.weight / len(played)) for p in played]
    return out

