"""Per-trial metrics of one strike, from the simulation's own per-control-step signals.

Every function takes the arrays of ONE trial, step-major (``T`` control steps), in SI units:
``impulse (T, 3)`` N*s of nail contact force integrated over each step's physics substeps;
the first blow's parts (:mod:`hmamp.tasks.hammer.blows`, which defines them): ``blow_impulse (T, 3)`` N*s
over its whole contact (at most ``BLOW_WINDOW``, may run over two steps), ``impact_impulse`` and
``pressing_impulse (T, 3)`` N*s over its impact phase (the first force pulse) and the pressing
after it, ``impact_time`` and ``contact_time (T,)`` s; ``peak_force (T,)`` N; the arm's work over
each step's substeps ``energy (T,)`` J of ``sum_i |tau_i omega_i| dt``, ``energy_signed`` of
``sum_i tau_i omega_i dt``, ``energy_positive`` of ``sum_i max(tau_i omega_i, 0) dt``;
``impact_speed (T,)`` m/s and ``impact_qvel_fraction (T, 7)`` (non-zero in the step the head
first touches), ``torque (T, 7)`` N*m, ``head_pos (T, 3)`` m, ``nail_depth (T,)`` m.

The *knock* is the first contact episode: the run of consecutive steps whose peak head-nail
force exceeds ``contact_threshold``, starting at the first such step.  A trial without contact
has impulses 0 and efficiencies 0; the metrics that only exist with a knock (vertical force
ratio, time to knock, Frechet distance to the knock, the speeds at contact) are NaN there, and
so are those whose signal a trace lacks (the deploy loop's has no blow phases).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Sequence

import mujoco
import numpy as np

from hmamp.eval.frechet import frechet_distance
from hmamp.sim.scene import HEAD_MASS

CONTACT_THRESHOLD = 1.0  # N: a peak force above this in a step counts as contact
BACKSWING_RISE = 0.15  # m: the head rising this far above its start height is a backswing


def contact_span(peak_force: np.ndarray, threshold: float = CONTACT_THRESHOLD) -> tuple[int, int] | None:
    """Steps ``[start, stop)`` of the first contact episode, or None if the head never touched.

    ``start`` is the first step with ``peak_force > threshold``; the episode runs while the
    following steps stay in contact.
    """
    touching = np.asarray(peak_force, dtype=np.float64) > threshold
    if not touching.any():
        return None
    start = int(np.argmax(touching))
    after = np.flatnonzero(~touching[start:])
    stop = start + int(after[0]) if after.size else touching.size
    return start, stop


def span_impulse(impulse: np.ndarray, span: tuple[int, int] | None) -> float:
    """Impulse ``I = || integral F_nail dt ||`` over the steps of ``span``, N*s.

    ``I = || sum_{t in span} impulse_t ||`` (each ``impulse_t`` is already ``integral F dt`` over
    step t's substeps). 0 without contact.
    """
    if span is None:
        return 0.0
    return float(np.linalg.norm(np.asarray(impulse, dtype=np.float64)[span[0] : span[1]].sum(axis=0)))


def vertical_force_ratio(impulse: np.ndarray, span: tuple[int, int] | None, axis=(0.0, 0.0, 1.0)) -> float:
    """Normal force ratio ``integral |F . a| dt / integral ||F|| dt`` over the contact, in [0, 1],
    ``a`` the nail's ``axis`` (unit; vertical for a table nail, the paper's vertical force ratio).

    Per step, ``integral |F . a| dt ~ |impulse . a|`` and ``integral ||F|| dt ~ ||impulse||`` (exact
    when the force keeps its direction within a step, which it does during a 2-6 ms impact).
    NaN without contact.
    """
    if span is None:
        return float("nan")
    imp = np.asarray(impulse, dtype=np.float64)[span[0] : span[1]]
    total = float(np.linalg.norm(imp, axis=1).sum())
    return float(np.abs(imp @ np.asarray(axis, np.float64)).sum() / total) if total > 0 else float("nan")


def joint_work(torque: np.ndarray, qvel: np.ndarray, dt: float) -> float:
    """Arm energy from sampled torques and joint speeds: ``E = sum_t sum_i |tau_i omega_i| dt``, J.

    The rectangle rule on ``(T, n_joints)`` samples ``dt`` seconds apart.
    """
    power = np.abs(np.asarray(torque, dtype=np.float64) * np.asarray(qvel, dtype=np.float64))
    return float(power.sum() * dt)


def arm_energy(energy: np.ndarray, span: tuple[int, int] | None) -> float:
    """Arm energy from the start to the knock, J: ``sum_{t <= knock step} energy_t`` of a
    per-step energy (``|tau omega|``: what motors without recovery spend; or the paper's signed
    ``tau omega``); the whole trial when there is no knock.
    """
    e = np.asarray(energy, dtype=np.float64)
    stop = e.size if span is None else span[0] + 1
    return float(e[:stop].sum())


def efficiency(impulse_ns: float, energy_j: float) -> float:
    """Energy efficiency ``eta = I / E``, s/m (N*s / J); 0 when no energy was spent, NaN when
    either is unknown."""
    if not (np.isfinite(impulse_ns) and np.isfinite(energy_j)):
        return float("nan")
    return float(impulse_ns / energy_j) if energy_j > 0 else 0.0


def depth_driven(depth: np.ndarray, span: tuple[int, int] | None) -> float:
    """How far the nail went in over the steps of ``span``, m: ``depth`` at its last step minus
    before its first (0 before step 0). 0 without contact."""
    if span is None:
        return 0.0
    d = np.asarray(depth, dtype=np.float64)
    before = d[span[0] - 1] if span[0] > 0 else 0.0
    return float(d[span[1] - 1] - before)


def _blow_part(signals: dict[str, np.ndarray], name: str, span: tuple[int, int] | None) -> float:
    """``|| sum ||`` of the blow-phase impulse ``name`` over ``span``, N*s (NaN without the signal)."""
    return span_impulse(signals[name], span) if name in signals else float("nan")


def _blow_time(signals: dict[str, np.ndarray], name: str, span: tuple[int, int] | None) -> float:
    """The blow-phase time ``name`` summed over ``span``, s (NaN without the signal, 0 without contact)."""
    if name not in signals:
        return float("nan")
    return float(np.sum(np.asarray(signals[name], np.float64)[span[0]:span[1]])) if span else 0.0


def head_path_to_knock(
    head_start: np.ndarray,
    head_pos: np.ndarray,
    span: tuple[int, int] | None,
    rotation: np.ndarray,
    target: np.ndarray,
) -> np.ndarray:
    """Hammer-head path from the start to the knock in the strike-plane frame, ``(K, 3)`` m.

    ``p_k = R (x_k - x_c)``: ``R`` the strike-plane rotation (target on +x), ``x_c`` the nail head.
    The path is the start position then the head after every step up to and including the knock
    step (the whole trial without a knock).
    """
    stop = len(head_pos) if span is None else span[0] + 1
    path = np.concatenate([np.asarray(head_start, np.float64)[None], np.asarray(head_pos, np.float64)[:stop]])
    return (path - np.asarray(target, np.float64)) @ np.asarray(rotation, np.float64).T


def mean_frechet(path: np.ndarray, human_paths: Sequence[np.ndarray]) -> float:
    """Mean over the human clips of the discrete Frechet distance to ``path``, m.

    ``F = (1/C) sum_c d_F(path, human_c)``; both in the strike-plane frame relative to the
    struck point. NaN without human paths.
    """
    if not human_paths:
        return float("nan")
    return float(np.mean([frechet_distance(path, h) for h in human_paths]))


def frechet_floor(start: np.ndarray, human_paths: Sequence[np.ndarray]) -> float:
    """The least :func:`mean_frechet` any path from ``start`` can score, m: the mean distance from
    ``start`` to the human paths' first points (the discrete Frechet distance pairs the first
    points). Where the arm starts away from where the clips start, this floor is what a path that
    follows the clips' shape still scores. NaN without human paths.
    """
    if not human_paths:
        return float("nan")
    start = np.asarray(start, np.float64)
    return float(np.mean([np.linalg.norm(start - np.asarray(h, np.float64)[0]) for h in human_paths]))


class ArmMechanics:
    """The arm's potential and kinetic energy (J, with the gripper and hammer; MuJoCo's
    ``mj_energyPos`` / ``mj_energyVel``, the nail held at depth 0 and at rest) at joint states."""

    def __init__(self, model) -> None:
        self.model, self.data, self.mujoco = model, mujoco.MjData(model), mujoco

    def __call__(self, qpos: np.ndarray, qvel: np.ndarray) -> tuple[float, float]:
        """``(potential, kinetic)`` J at ``qpos (7,)`` rad and ``qvel (7,)`` rad/s."""
        mj, d = self.mujoco, self.data
        d.qpos[:], d.qvel[:] = 0.0, 0.0
        d.qpos[:7], d.qvel[:7] = qpos, qvel
        mj.mj_forward(self.model, d)
        mj.mj_energyPos(self.model, d)
        mj.mj_energyVel(self.model, d)
        return float(d.energy[0]), float(d.energy[1])


def energy_to_knock(mechanics: ArmMechanics, start: tuple[np.ndarray, np.ndarray], qpos: np.ndarray,
                    qvel: np.ndarray, span: tuple[int, int] | None) -> tuple[float, float]:
    """Where the arm's work went by the knock, J: ``(potential change, kinetic energy gained)``
    from the ``start`` state ``(qpos, qvel)`` to the end of the step before the contact step
    (``qpos``, ``qvel (T, 7)`` at every step's end); NaN without a knock."""
    if span is None:
        return float("nan"), float("nan")
    p0, k0 = mechanics(*start)
    p1, k1 = mechanics(qpos[span[0] - 1], qvel[span[0] - 1]) if span[0] > 0 else (p0, k0)
    return p1 - p0, k1 - k0


@dataclass
class TrialMetrics:
    """The metrics of one trial (SI units; NaN where the trial has no knock)."""

    success: bool  # the environment reported a knock
    impact_impulse: float  # N*s, the first blow's impact phase (hmamp.tasks.hammer.blows): the blow itself
    pressing_impulse: float  # N*s, the rest of its contact: the arm pushing on the stopped head
    contact_impulse: float  # N*s, its whole contact (<= BLOW_WINDOW): impact + pressing
    peak_force: float  # N, the largest head-nail force of the blow
    impact_duration: float  # s, the impact phase
    contact_duration: float  # s, the blow's contact (<= BLOW_WINDOW)
    impact_momentum: float  # N*s, the hammer head's own momentum (HEAD_MASS * speed) just before contact
    struck_mass: float  # kg, impact_impulse / impact_speed: the mass the blow brings (the head alone: ~HEAD_MASS)
    depth_per_blow: float  # m, the nail driven by the blow
    arm_energy_positive: float  # J, start to knock, sum max(tau omega, 0) dt: what motors draw
    arm_energy: float  # J, start to knock, sum |tau omega| dt
    arm_energy_signed: float  # J, start to knock, the paper's E = sum tau omega dt
    potential_change: float  # J, the arm's (and hammer's) potential energy at the knock minus at the start
    kinetic_at_contact: float  # J, the arm's kinetic energy just before the contact step, less at the start
    efficiency: float  # s/m, impact_impulse / arm_energy_positive
    efficiency_abs: float  # s/m, impact_impulse / arm_energy
    efficiency_signed: float  # s/m, impact_impulse / arm_energy_signed (the paper's eta; NaN if E <= 0)
    impact_speed: float  # m/s, the head's speed as it first touches the nail
    impact_joint_speed: float  # the largest |qd_i| / limit_i then
    vertical_ratio: float  # 1
    frechet: float  # m, mean over human clips
    frechet_floor: float  # m, the least `frechet` a path from this trial's start can score
    arm_frechet: float  # rad, the 9 arm and tool angles' Frechet distance, mean over human clips
    time_to_knock: float  # s
    nail_depth: float  # m, deepest the nail was driven in the trial
    peak_torque: float  # N*m, largest |tau_i| in the trial
    backswing: bool  # head rose >= BACKSWING_RISE above its start height before the knock
    head_rise: float  # m, highest head height above its start before the knock

    def as_dict(self) -> dict:
        return asdict(self)


def _at(signals: dict[str, np.ndarray], name: str, step: int | None) -> float:
    """The largest value of signal ``name`` at ``step`` (NaN without it or without a knock)."""
    if step is None or name not in signals:
        return float("nan")
    return float(np.max(np.asarray(signals[name])[step]))


def trial_metrics(
    signals: dict[str, np.ndarray],
    success: bool,
    control_dt: float,
    head_start: np.ndarray,
    rotation: np.ndarray,
    target: np.ndarray,
    human_paths: Sequence[np.ndarray] = (),
    contact_threshold: float = CONTACT_THRESHOLD,
) -> tuple[TrialMetrics, np.ndarray, tuple[int, int] | None]:
    """All metrics of one trial; also returns the strike-plane head path and the contact span.

    ``signals`` holds the per-step arrays named in the module docstring; ``head_start (3,)`` is
    the head position before the first step; ``rotation (3, 3)`` the strike-plane rotation;
    ``target (3,)`` the nail head; ``control_dt`` s.
    """
    span = contact_span(signals["peak_force"], contact_threshold)
    if "blow_impulse" in signals:  # the env's blow window: nothing outside the blow is in it
        blow = signals["blow_impulse"]
        blow_span = None if span is None else (span[0], len(blow))
    else:  # a trace without it (the deploy loop's): the first contact episode
        blow, blow_span = signals["impulse"], span
    contact = span_impulse(blow, blow_span)
    impact = _blow_part(signals, "impact_impulse", blow_span)
    pressing = _blow_part(signals, "pressing_impulse", blow_span)
    energy = arm_energy(signals["energy"], span)
    positive = arm_energy(signals["energy_positive"], span) if "energy_positive" in signals else float("nan")
    signed = arm_energy(signals["energy_signed"], span) if "energy_signed" in signals else float("nan")
    at_contact = span[0] if span is not None else None
    speed = _at(signals, "impact_speed", at_contact)
    path = head_path_to_knock(head_start, signals["head_pos"], span, rotation, target)
    stop = len(signals["head_pos"]) if span is None else span[0] + 1
    axis = np.asarray(rotation, np.float64)[2]  # the nail's outward axis: the wind-up draws the head back along it
    drawn_back = (np.asarray(signals["head_pos"], np.float64)[:stop] - np.asarray(head_start, np.float64)) @ axis
    rise = float(np.max(drawn_back)) if stop else 0.0
    depth = np.asarray(signals["nail_depth"], dtype=np.float64)
    m = TrialMetrics(
        success=bool(success),
        impact_impulse=impact,
        pressing_impulse=pressing,
        contact_impulse=contact,
        peak_force=float(np.max(signals["peak_force"][blow_span[0]:blow_span[1]])) if blow_span else 0.0,
        impact_duration=_blow_time(signals, "impact_time", blow_span),
        contact_duration=_blow_time(signals, "contact_time", blow_span),
        impact_momentum=HEAD_MASS * speed,
        struck_mass=impact / speed if speed > 0 else float("nan"),
        depth_per_blow=depth_driven(depth, blow_span),
        arm_energy_positive=positive,
        arm_energy=energy,
        arm_energy_signed=signed,
        potential_change=float("nan"),  # needs the arm's model: hmamp.eval.evaluate.run_trials
        kinetic_at_contact=float("nan"),
        efficiency=efficiency(impact, positive),
        efficiency_abs=efficiency(impact, energy),
        # the paper's eta is undefined where the arm got back more than it spent (E <= 0)
        efficiency_signed=impact / signed if np.isfinite(signed) and signed > 0 else float("nan"),
        impact_speed=speed,
        impact_joint_speed=_at(signals, "impact_qvel_fraction", at_contact),
        vertical_ratio=vertical_force_ratio(blow, blow_span, axis),
        frechet=mean_frechet(path, human_paths) if span is not None else float("nan"),
        frechet_floor=frechet_floor(path[0], human_paths) if span is not None else float("nan"),
        arm_frechet=float("nan"),  # needs the keypoints: hmamp.eval.evaluate.run_trials
        time_to_knock=(span[0] + 1) * control_dt if span is not None else float("nan"),
        nail_depth=float(depth.max()) if depth.size else 0.0,
        peak_torque=float(np.abs(np.asarray(signals["torque"])).max()) if len(signals["torque"]) else 0.0,
        backswing=rise >= BACKSWING_RISE,
        head_rise=max(rise, 0.0),
    )
    return m, path, span
