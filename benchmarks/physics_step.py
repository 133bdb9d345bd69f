"""Where one physics substep's time goes, and what a longer substep does to the blow (not a test).

    python benchmarks/physics_step.py [--steps 20000] [--trials 50] [--timesteps 0.002 0.004]

1. MuJoCo's own timers (``MjData.timer``) over ``--steps`` substeps of the scene under a random
   servo command, per stage in microseconds, and the step's time with the scene's contact options
   changed one at a time (cone, solver, Euler integration, robot link-link contacts off): what a
   cut would buy.
2. The shipped HMAMP policy and DPPCP on ``--trials`` nails at each ``--timesteps`` (substeps per
   control step = 0.02 s / timestep): knock rate, peak force, impact and contact impulse, head
   speed at contact and nail depth, with their 95 % intervals: whether a longer substep keeps
   the blow.

The timers are wall-clock: run it on an otherwise idle machine.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time

import mujoco
import numpy as np

from hmamp.eval import evaluate as ev
from hmamp.tasks.hammer.scene import load_model

STAGES = ("STEP", "FORWARD", "POSITION", "POS_KINEMATICS", "POS_COLLISION", "COL_BROAD", "COL_NARROW",
          "VELOCITY", "ACTUATION", "CONSTRAINT", "ADVANCE")


def timed(model: mujoco.MjModel, steps: int, seed: int = 0) -> tuple[float, dict[str, float]]:
    """Wall microseconds per ``mj_step`` and MuJoCo's per-stage timers over ``steps`` substeps."""
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    rng = np.random.default_rng(seed)
    data.ctrl[7:] = 1.0  # the speed governor on, as in training
    t0 = time.perf_counter()
    for k in range(steps):
        if k % 10 == 0:  # a new servo velocity every control step
            data.ctrl[:7] = rng.uniform(-0.5, 0.5, 7)
        mujoco.mj_step(model, data)
    wall = (time.perf_counter() - t0) / steps * 1e6
    stages = {}
    for name in STAGES:
        t = data.timer[getattr(mujoco.mjtTimer, f"mjTIMER_{name}")]
        stages[name.lower()] = t.duration / max(t.number, 1) * 1e6
    return wall, stages


def variants() -> dict[str, mujoco.MjModel]:
    out = {"as shipped": load_model()}
    m = load_model()
    m.opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    out["elliptic cone"] = m
    m = load_model()
    m.opt.solver = mujoco.mjtSolver.mjSOL_CG
    out["CG solver"] = m
    m = load_model()
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
    out["Euler"] = m
    m = load_model()
    for g in range(m.ngeom):  # robot geoms stop colliding with each other; the base still with the links
        if m.geom_contype[g] == 1 and m.geom(g).name != "base_link":
            m.geom_conaffinity[g] = 0
    out["no link-link contacts"] = m
    return out


BLOW_METRICS = ("success", "peak_force", "impact_impulse", "contact_impulse", "impact_speed", "nail_depth")


def fmt(v) -> str:
    return "-" if v is None or not np.isfinite(v) else f"{v:.3g}"


def blow(method: str, timestep: float, trials: int, seed: int) -> dict[str, dict[str, float]]:
    env_cfg = dataclasses.replace(ev.eval_env_config(min(trials, 50), clean=False), timestep=timestep)
    controller, _, env_cfg = ev.setup_controller(method, env_cfg)
    placements = ev.nail_placements(env_cfg, trials, seed)
    humans = ev.human_reference(None)
    result = ev.run_trials(controller, env_cfg, placements, seed, humans[0], show_progress=False, human_angles=humans[1])
    return ev.summarize(result)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=20000)
    p.add_argument("--trials", type=int, default=50)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--timesteps", type=float, nargs="+", default=[0.002, 0.004])
    args = p.parse_args(argv)

    print("MuJoCo timers per substep (us), the scene under a random servo command:")
    base = None
    for name, model in variants().items():
        wall, stages = timed(model, args.steps)
        base = base or wall
        detail = "  ".join(f"{k} {v:.2f}" for k, v in stages.items() if k != "step")
        print(f"  {name:22s} step {wall:6.2f} us ({wall / base:4.2f}x)  {detail}")
    print("\nthe blow at each substep (mean +- 95 % CI over the knocking trials):")
    for method in ("hmamp", "dppcp"):
        for dt in args.timesteps:
            s = blow(method, dt, args.trials, args.seed)
            row = "  ".join(f"{k} {fmt(s[k]['mean'])} +- {fmt(s[k]['ci95'])}" for k in BLOW_METRICS)
            print(f"  {method:6s} dt {dt * 1e3:.0f} ms ({round(0.02 / dt)} substeps): {row}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
