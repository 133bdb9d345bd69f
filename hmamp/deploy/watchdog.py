"""The watchdog: the reasons the loop must stop, checked every control period (and between).

Any of them engages the safety layer's controlled stop (decelerate within limits, then hold),
logged with its reason:

* no fresh robot state for ``stale_periods`` (1.8) control periods, so the stop engages
  within two periods of the last state the robot sent;
* a NaN or infinite value in the robot state or the policy's output;
* the loop falling behind: a period started more than ``behind_periods`` (1) late;
* the measured joints more than ``max_tracking_error`` (0.35 rad) away from the command.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hmamp.deploy.robot import RobotState


@dataclass
class Watchdog:
    dt: float  # s, control period
    stale_periods: float = 1.8  # < 2: the stop engages within two periods of the last state
    behind_periods: float = 1.0
    max_tracking_error: float = 0.35  # rad; 3 periods of latency at full speed lag ~0.1 rad
    check_tracking: bool = True

    @property
    def stale_after(self) -> float:
        """Seconds without a fresh state after which the loop stops."""
        return self.stale_periods * self.dt

    def state(self, state: RobotState | None, now: float) -> str | None:
        if state is None or now - state.stamp > self.stale_after:
            return f"no fresh robot state for {self.stale_periods:g} control periods"
        if not state.finite():
            return "non-finite robot state"
        return None

    def lateness(self, late: float) -> str | None:
        if late > self.behind_periods * self.dt:
            return f"loop fell behind ({late * 1e3:.1f} ms late)"
        return None

    def action(self, action: np.ndarray) -> str | None:
        return None if np.isfinite(action).all() else "non-finite policy output"

    def tracking(self, q_meas: np.ndarray, q_cmd: np.ndarray) -> str | None:
        if not self.check_tracking:
            return None
        err = float(np.max(np.abs(np.asarray(q_meas) - np.asarray(q_cmd))))
        return f"tracking error {err:.3f} rad" if err > self.max_tracking_error else None
