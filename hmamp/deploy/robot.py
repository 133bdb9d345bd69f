"""The robot interface the deploy loop drives: read state with a timestamp, send a joint command, stop.

Two implementations: :class:`hmamp.deploy.sim_client.SimRobot` (the MuJoCo scene in its own
process, over sockets on 127.0.0.1) and :class:`hmamp.deploy.kortex.KortexRobot` (a Kinova Gen3
through Kinova's Kortex API). Angles in rad, velocities rad/s, torques N*m, times s
(``time.monotonic`` of this process), joint order :data:`hmamp.sim.gen3.JOINT_NAMES`.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass, field

import numpy as np

from hmamp.errors import UserError


@dataclass
class RobotState:
    """One reading of the arm. ``stamp`` is when it was received (monotonic s); ``seq`` grows
    with every fresh reading; ``force`` is the head-nail contact force, N, where known (NaN if not)."""

    stamp: float
    seq: int
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray = field(default_factory=lambda: np.full(7, np.nan))
    force: float = float("nan")

    def finite(self) -> bool:
        return bool(np.isfinite(self.q).all() and np.isfinite(self.qd).all())


@dataclass(frozen=True)
class RobotInfo:
    """What the robot says about itself; the loop refuses a policy whose sidecar disagrees."""

    name: str
    joint_names: tuple[str, ...]
    position_lower: tuple[float | None, ...]  # rad, None: continuous
    position_upper: tuple[float | None, ...]
    velocity: tuple[float, ...]  # rad/s
    torque: tuple[float, ...]  # N*m


class RobotError(RuntimeError):
    """The link to the robot failed (connection lost, refused, timed out)."""


class Robot(abc.ABC):
    """A 7-joint arm commanded once per control period."""

    @abc.abstractmethod
    def info(self) -> RobotInfo: ...

    @abc.abstractmethod
    def read_state(self) -> RobotState | None:
        """The newest state received (never blocks); None before the first one."""

    @abc.abstractmethod
    def wait(self, deadline: float) -> None:
        """Block until ``deadline`` (monotonic s) or until a state arrives, whichever is first."""

    @abc.abstractmethod
    def send(self, q: np.ndarray, v: np.ndarray) -> None:
        """Command the joint reference: be at ``q`` moving at ``v`` one control period from now."""

    @abc.abstractmethod
    def stop(self) -> None:
        """Ask the arm itself to stop and hold (best effort: must not raise)."""

    def close(self) -> None:
        """Release connections (best effort)."""


def check_compatible(meta: dict, info: RobotInfo) -> None:
    """Raise UserError when the sidecar's joint order or limits disagree with the robot's."""
    lim = meta["limits"]
    if tuple(meta["joint_names"]) != tuple(info.joint_names):
        raise UserError(f"joint order differs: policy {meta['joint_names']} vs robot {list(info.joint_names)}", info.name)
    for key, robot in (("position_lower", info.position_lower), ("position_upper", info.position_upper),
                       ("velocity", info.velocity), ("torque", info.torque)):
        mine = lim[key]
        if len(mine) != len(robot):
            raise UserError(f"{key} limits: {len(mine)} joints in the policy, {len(robot)} on the robot", info.name)
        for i, (a, b) in enumerate(zip(mine, robot)):
            if (a is None) != (b is None) or (a is not None and abs(float(a) - float(b)) > 1e-3):
                raise UserError(f"{key} limit of {info.joint_names[i]} differs: policy {a} vs robot {b}", info.name)
