"""The safety layer's limits: Kinova's joint figures and the hammering workspace (SI units).

Joint figures come from the exported sidecar, which copies Kinova's Gen3 figures
(``shared/robots/kinova_gen3.json``: position ranges and torques from GEN3_URDF_V12,
velocities and accelerations from Kinova's ros2_kortex motion-planning limits).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

POSITION_MARGIN = 0.05  # rad kept inside each limited joint's range (about 2.9 deg)
VELOCITY_FRACTION = 0.80  # of Kinova's joint speed limits: room for the servo's tracking overshoot (up to 1.18x; docs/EXPERIMENTS.md)


@dataclass(frozen=True)
class SafetyLimits:
    """What leaves the safety layer stays inside all of these.

    Joints (7,): ``q_lo``/``q_hi`` rad (margin applied; +-inf for continuous joints), ``v_max``
    rad/s, ``a_max`` rad/s^2, ``tau_max`` N*m (estimated from the model). Hammer head (site
    'head', robot base frame, m): inside ``box_lo``..``box_hi``; at least ``floor_clearance``
    above the table, except in the *strike zone* (within ``strike_radius`` horizontally of the
    nail) where the nail and its block stop the head, so the command (which leads the arm, and
    must reach into the nail to strike it) may aim down to ``strike_depth`` below the table top;
    below ``slow_height`` above the table, outside that zone, at most ``slow_speed`` m/s. Every
    other robot keypoint stays ``body_clearance`` above the table (the strike floor in the zone).
    """

    dt: float
    q_lo: np.ndarray
    q_hi: np.ndarray
    v_max: np.ndarray
    a_max: np.ndarray
    tau_max: np.ndarray
    table_z: float
    nail: np.ndarray  # (3,) nail head at depth 0, m
    box_lo: np.ndarray = field(default_factory=lambda: np.array([0.10, -0.55, -1.0]))
    box_hi: np.ndarray = field(default_factory=lambda: np.array([1.00, 0.55, 0.75]))
    floor_clearance: float = 0.08
    strike_radius: float = 0.08
    strike_depth: float = 0.30
    slow_height: float = 0.12
    slow_speed: float = 0.5
    body_clearance: float = 0.05

    @property
    def strike_floor(self) -> float:
        """Lowest commanded head height in the strike zone, m."""
        return self.table_z - self.strike_depth

    @classmethod
    def from_sidecar(cls, meta: dict, nail_xy, margin: float = POSITION_MARGIN, velocity_fraction: float = VELOCITY_FRACTION,
                     **kw) -> "SafetyLimits":
        lim = meta["limits"]
        lo = np.array([-np.inf if x is None else x + margin for x in lim["position_lower"]], float)
        hi = np.array([np.inf if x is None else x - margin for x in lim["position_upper"]], float)
        nail = np.array([float(nail_xy[0]), float(nail_xy[1]), float(meta["scene"]["nail_head_z_m"])])
        return cls(dt=float(meta["control"]["dt_s"]), q_lo=lo, q_hi=hi, v_max=velocity_fraction * np.asarray(lim["velocity"], float),
                   a_max=np.asarray(lim["acceleration"], float), tau_max=np.asarray(lim["torque"], float),
                   table_z=float(meta["scene"]["table_z_m"]), nail=nail, **kw)

    def describe(self) -> dict:
        """The limits as plain data (for traces and the README)."""
        f = lambda a: [None if not np.isfinite(x) else round(float(x), 4) for x in a]  # noqa: E731
        return {"q_lo_rad": f(self.q_lo), "q_hi_rad": f(self.q_hi), "v_max_rad_s": f(self.v_max),
                "a_max_rad_s2": f(self.a_max), "tau_max_Nm": f(self.tau_max), "head_box_m": [f(self.box_lo), f(self.box_hi)],
                "head_floor_m": self.table_z + self.floor_clearance, "strike_zone_radius_m": self.strike_radius,
                "strike_floor_m": self.strike_floor, "slow_below_m": self.table_z + self.slow_height,
                "slow_speed_m_s": self.slow_speed, "body_floor_m": self.table_z + self.body_clearance,
                "nail_m": f(self.nail)}
