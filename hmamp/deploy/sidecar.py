"""The JSON sidecar of an exported policy: everything a controller needs and nothing it must guess.

Written beside ``policy.onnx`` as ``policy.onnx.json``. Units are SI (m, rad, rad/s, rad/s^2,
N*m, s, N) and named in the file. A loader refuses a sidecar of another format or version, or
one whose model hash does not match the ONNX file beside it.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np

from hmamp.errors import UserError
from hmamp.sim import gen3
from hmamp.sim.arm import REFERENCE_SPEED_FRACTION
from hmamp.sim.env_config import EnvConfig
from hmamp.sim.observation import OBS_UNITS
from hmamp.sim.scene import TABLE_Z
from hmamp.tasks.hammer.scene import ASSET, NAIL_HEAD_Z
from hmamp.sim.task_space import DAMPING

SIDECAR_FORMAT = "hmamp-onnx-policy"
SIDECAR_VERSION = 1

ACTION_MEANING = {
    "cartesian": "a (6,): the hammer head's linear velocity head_speed*a[:3] m/s and the hammer's angular "
                 "velocity turn_rate*a[3:] rad/s (base frame), turned into joint velocities by damped least "
                 "squares on the head site Jacobian (lambda^2 = jacobian_damping) plus null_gain*(home - q_ref) "
                 "in its null space, then scaled as a whole into reference_speed_fraction * velocity limits and "
                 "the acceleration limits, integrated into the joint reference q_ref",
    "absolute": "a (7,): joint target q_des = home + action_scale * a (rad), approached by q_ref within "
                "reference_speed_fraction * velocity limits and the acceleration limits",
}


def sidecar_path(onnx_path: str | Path) -> Path:
    return Path(str(onnx_path) + ".json")


def env_config(config: dict):
    """The run's EnvConfig (its saved ``env`` section over today's defaults, unknown keys ignored)."""
    saved = dict((config or {}).get("env") or {})
    names = {f.name for f in dataclasses.fields(EnvConfig)}
    kw = {k: (tuple(v) if isinstance(v, list) else v) for k, v in saved.items() if k in names}
    return dataclasses.replace(EnvConfig(), **kw)


def scene_sha256() -> str:
    """sha256 of the shipped MJCF scene the policy was trained in (forward kinematics use it)."""
    return hashlib.sha256(ASSET.read_bytes()).hexdigest()


def robot_limits() -> dict[str, Any]:
    """Kinova Gen3 limits in joint order (``shared/robots/kinova_gen3.json``, baked in hmamp.sim.gen3)."""
    return {
        "position_lower": gen3.finite_or_none(gen3.POSITION_LOWER),  # rad, null: continuous
        "position_upper": gen3.finite_or_none(gen3.POSITION_UPPER),
        "velocity": [float(v) for v in gen3.VELOCITY_LIMIT],  # rad/s
        "acceleration": [float(v) for v in gen3.ACCELERATION_LIMIT],  # rad/s^2
        "torque": [float(v) for v in gen3.TORQUE_LIMIT],  # N*m
    }


def sidecar_dict(trained, onnx_name: str, onnx_sha256: str, parity: dict) -> dict[str, Any]:
    cfg = env_config(trained.config)
    offset, layout = 0, []
    for name, size in trained.obs_layout:
        layout.append({"name": name, "size": size, "offset": offset, "units": OBS_UNITS.get(name, "")})
        offset += size
    return {
        "format": SIDECAR_FORMAT,
        "version": SIDECAR_VERSION,
        "model": {"file": onnx_name, "sha256": onnx_sha256, "input": "obs", "output": "action",
                  "input_shape": ["batch", offset], "output_shape": ["batch", trained.action_dim],
                  "normalisation": "included in the graph: (obs - mean) / (std + eps)"},
        "observation": {"dim": offset, "layout": layout, "noise_in_training": {
            "positions_m": cfg.noise_pos if cfg.obs_noise else 0.0, "joints_rad": cfg.noise_joint if cfg.obs_noise else 0.0}},
        "action": {"mode": cfg.action_mode, "dim": trained.action_dim, "clip": cfg.action_clip,
                   "action_scale": cfg.action_scale,
                   "head_speed": cfg.head_speed, "turn_rate": cfg.turn_rate, "null_gain": cfg.null_gain,
                   "jacobian_damping": DAMPING, "reference_speed_fraction": REFERENCE_SPEED_FRACTION,
                   "meaning": ACTION_MEANING[cfg.action_mode],
                   "command": "the joint reference (q_ref rad, v_ref rad/s) at the end of each control period"},
        "joint_names": list(gen3.JOINT_NAMES),
        "home_qpos": [float(x) for x in gen3.HOME_QPOS],  # rad
        "control": {"rate_hz": 1.0 / cfg.control_dt, "dt_s": cfg.control_dt, "episode_steps": cfg.episode_steps,
                    "physics_timestep_s": cfg.timestep, "servo": cfg.gains,
                    "servo_kp": [float(x) for x in (gen3.TRACKING_KP if cfg.gains == "tracking" else gen3.PAPER_KP)],
                    "servo_kd": [float(x) for x in (gen3.TRACKING_KD if cfg.gains == "tracking" else gen3.PAPER_KD)],
                    "knock_force_N": cfg.knock_force},
        "limits": robot_limits(),
        "scene": {"sha256": scene_sha256(), "table_z_m": TABLE_Z, "nail_head_z_m": NAIL_HEAD_Z,
                  "nail_x_m": list(cfg.nail_x), "nail_y_m": list(cfg.nail_y), "frame": "robot base, z up, +x forward"},
        "provenance": {"policy_file": str(trained.source), "commit": trained.commit, "config_sha256": trained.config_hash,
                       "exported_utc": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")},
        "parity": parity,
    }


def load_sidecar(onnx_path: str | Path) -> tuple[bytes, dict[str, Any]]:
    """``(onnx bytes, sidecar)`` of an exported policy, checked against each other."""
    p = Path(onnx_path)
    side = sidecar_path(p)
    if not p.is_file():
        raise UserError("policy file not found", str(p))
    if not side.is_file():
        raise UserError("sidecar not found (hmamp export writes POLICY.onnx.json beside it)", str(side))
    try:
        meta = json.loads(side.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise UserError(f"cannot read sidecar: {e}", str(side)) from None
    if not isinstance(meta, dict) or meta.get("format") != SIDECAR_FORMAT:
        raise UserError("not an hmamp policy sidecar", str(side))
    if meta.get("version") != SIDECAR_VERSION:
        raise UserError(f"unsupported sidecar version {meta.get('version')!r}", str(side))
    model = p.read_bytes()
    try:
        if hashlib.sha256(model).hexdigest() != meta["model"]["sha256"]:
            raise UserError("the ONNX file is not the one this sidecar was written for (sha256 differs)", str(p))
        for key in ("observation", "action", "joint_names", "home_qpos", "control", "limits", "scene"):
            meta[key]
        if len(meta["joint_names"]) != 7 or len(meta["home_qpos"]) != 7:
            raise UserError("sidecar must name 7 joints with 7 home angles", str(side))
        if not np.isfinite(np.asarray(meta["home_qpos"], float)).all():
            raise UserError("sidecar home pose is not finite", str(side))
    except (KeyError, TypeError) as e:
        raise UserError(f"malformed sidecar: missing {e}", str(side)) from None
    return model, meta
