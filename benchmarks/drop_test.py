"""The nail, calibrated: the hammer's head dropped onto the scene's nail (a benchmark, not a test).

The world is the shipped scene less the robot: its wooden block and nail (slide joint, friction
loss, damping, armature, contacts, timestep: everything as the arm meets them) and a free body
that is the hammer's head (its geom, contact parameters and 0.45 kg). The head starts just above
the nail head at the speed of a fall from each height and falls onto it; the blow is split by
:class:`hmamp.tasks.hammer.blows.Blows` exactly as in ``HammerEnv``. Printed per drop: the speed at
contact, the impact impulse beside the momentum the head lost (m*dv), the peak and the mean
force over the impact, its duration, the depth the nail went in, and the depth a nail of the
textbook case would go (0.45 kg at 7 m/s drives it 1.0 cm: 1,100 N average resistance).

    python benchmarks/drop_test.py [--heights 0.05 0.1 0.2 0.3 0.5 2.5]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import mujoco
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hmamp.sim.scene import HEAD_MASS  # noqa: E402
from hmamp.tasks.hammer import scene  # noqa: E402
from hmamp.tasks.hammer.blows import Blows  # noqa: E402

G = 9.81  # m/s^2
NSUB = 10  # physics substeps per control step, as HammerEnv at 50 Hz
GAP = 0.02  # m between the face and the nail head at the release
TEXTBOOK = {"mass": 0.45, "speed": 7.0, "depth": 0.010, "duration": 2.86e-3, "force": 1100.0}
NAIL_TOP = scene.NAIL_HEAD_Z  # m, at depth 0


def drop_world() -> mujoco.MjModel:
    """The shipped scene with the robot replaced by a free hammer head above the nail."""
    shipped = scene.load_model()
    face = shipped.geom("hammer_head")
    sensor = shipped.sensor("head_nail")
    spec = mujoco.MjSpec.from_file(str(scene.ASSET))
    spec.delete(spec.body("base_link"))
    for element in [*spec.sensors, *spec.actuators, *spec.excludes, *spec.keys]:
        if not (element in spec.sensors and element.name in ("nail_depth", "nail_head")):
            spec.delete(element)
    head = spec.worldbody.add_body(name="head", pos=[0.6, 0.0, NAIL_TOP + face.size[2] + GAP])
    head.add_freejoint(name="head_free")
    head.add_geom(name="hammer_head", type=mujoco.mjtGeom.mjGEOM_BOX, size=face.size, mass=HEAD_MASS,
                  solref=face.solref, solimp=face.solimp, friction=face.friction)
    spec.add_sensor(name="head_nail", type=mujoco.mjtSensor.mjSENS_CONTACT, objtype=mujoco.mjtObj.mjOBJ_GEOM,
                    objname="hammer_head", reftype=mujoco.mjtObj.mjOBJ_GEOM, refname="nail",
                    intprm=shipped.sensor_intprm[sensor.id], dim=sensor.dim[0])
    return spec.compile()


def run(model: mujoco.MjModel, speed: float, steps: int, push: np.ndarray | None = None,
        gap: float = GAP, nsub: int = NSUB) -> dict[str, np.ndarray]:
    """Release the head ``gap`` m above the nail at ``speed`` m/s downward and run ``steps`` steps
    of ``nsub`` physics substeps (a control step by default), the head pushed down by
    ``push[step]`` N (none by default); the blow through :class:`Blows`, one call a step.

    Returns per step ``impact`` / ``pressing`` / ``contact`` impulse (3,) N*s, ``impact_time`` s,
    and per substep ``force`` (3,) N on the nail, head ``vz`` m/s, nail ``depth`` m."""
    data = mujoco.MjData(model)
    free = model.joint("head_free").dofadr[0]
    data.qpos[model.joint("head_free").qposadr[0] + 2] += gap - GAP
    data.qvel[free + 2] = -speed
    mujoco.mj_forward(model, data)
    body = model.body("head").id
    face = np.array([0.0, 0.0, model.geom("hammer_head").size[2]])  # the striking face below the centre
    adr = model.sensor("head_nail").adr[0]
    blows = Blows(1, np.ones(7), knock_force=20.0, clear_height=0.05, timestep=model.opt.timestep)
    blows.reset(np.arange(1), (data.xpos[body] - face)[None], np.zeros((1, 7)))
    out: dict[str, list] = {k: [] for k in ("impact", "pressing", "contact", "impact_time", "force", "vz", "depth")}
    for t in range(steps):
        force, heads = np.zeros((nsub, 3)), np.zeros((nsub, 3))
        for j in range(nsub):
            data.xfrc_applied[body, 2] = -(push[t] if push is not None else 0.0)
            mujoco.mj_step(model, data)
            force[j] = data.sensordata[adr + 1 : adr + 4]
            heads[j] = data.xpos[body] - face
            out["vz"].append(float(data.qvel[free + 2]))
            out["depth"].append(float(data.qpos[model.joint("nail_depth").qposadr[0]]))
        out["force"] += list(force)
        nail = np.array([[0.6, 0.0, NAIL_TOP - out["depth"][-1]]])
        b = blows.step(force[None], np.linalg.norm(force, axis=1)[None], heads[-1:], nail, np.zeros(1, bool), heads[None])
        blows.impact(np.linalg.norm(force, axis=1)[None], heads[None], np.zeros((1, nsub, 7)))
        for key, name in (("impact", "impact_impulse"), ("pressing", "pressing_impulse"), ("contact", "impulse")):
            out[key].append(b[name][0])
        out["impact_time"].append(float(b["impact_time"][0]))
    return {k: np.asarray(v) for k, v in out.items()}


def drop(model: mujoco.MjModel, height: float, steps: int = 15) -> dict[str, float]:
    """One drop from ``height`` m (released GAP above the nail at the speed of a fall from
    ``height - GAP``): the figures of the table (SI units)."""
    speed = float(np.sqrt(2 * G * max(height - GAP, 0.0)))
    r = run(model, speed, steps)
    fz = np.linalg.norm(r["force"], axis=1)
    first = int(np.argmax(fz > 1.0))
    duration = float(r["impact_time"].sum())
    v_in = -r["vz"][first - 1]  # m/s, at the end of the substep before the contact
    impact = float(np.linalg.norm(r["impact"].sum(axis=0)))
    return {
        "height": height, "speed": v_in, "impact": impact,
        # the head's whole change of momentum: from before the contact to its rebound's top speed
        "m_dv": HEAD_MASS * (r["vz"][first:].max() - r["vz"][first - 1]),
        "peak": float(fz.max()), "mean_force": impact / duration if duration else float("nan"),
        "duration": duration, "depth": float(r["depth"][-1]),
        "textbook_depth": 0.5 * TEXTBOOK["mass"] * v_in**2 / TEXTBOOK["force"],
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--heights", type=float, nargs="+", default=[0.05, 0.1, 0.2, 0.3, 0.5, 2.5], help="m")
    args = p.parse_args(argv)
    model = drop_world()
    print("| drop height m | speed at contact m/s | impact impulse N·s | m·Δv N·s | peak force N | mean impact force N "
          "| impact ms | depth mm | textbook nail's depth mm |")
    print("|---|---|---|---|---|---|---|---|---|")
    for h in args.heights:
        d = drop(model, h)
        print(f"| {h:g} | {d['speed']:.2f} | {d['impact']:.3f} | {d['m_dv']:.3f} | {d['peak']:.0f} | {d['mean_force']:.0f} "
              f"| {d['duration'] * 1e3:.0f} | {d['depth'] * 1e3:.2f} | {d['textbook_depth'] * 1e3:.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
