"""Looks at a policy during training: its knocks, wind-up and Frechet distances on fresh nails.

One code path for ``hmamp train``'s best checkpoint (``look.*``, :class:`BestCheckpoint`) and
``benchmarks/time_to_skill.py``'s evaluations (:func:`look`).
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import sys
from pathlib import Path

import numpy as np

from hmamp.eval import evaluate as ev
from hmamp.eval.metrics import BACKSWING_RISE
from hmamp.errors import UserError
from hmamp.fileio import write_json
from hmamp.learn.policy import load_policy
from hmamp.motion.clip import ARM_START_HEIGHT

BEST_POLICY = ev.BEST_POLICY  # kept in evaluate, which finds it in run folders
LOOKS_FILE = "looks.json"
SKILL_KNOCKS = 0.95  # the skill's knock rate on fresh nails from the home pose
SKILL_SWING = 0.95  # and its wind-up rate (head rise >= BACKSWING_RISE before the knock)


def look(runner, policy_path: Path, trials: int, seed: int, humans) -> dict[str, float]:
    """Export ``runner``'s policy to ``policy_path`` and play ``trials`` episodes from the home
    pose on nails of placement ``seed`` (the training env's settings); ``humans`` as
    :func:`hmamp.eval.evaluate.human_reference` returns them."""
    runner.export(policy_path)
    e = look_at_policy(policy_path, runner.cfg.env, trials, seed, humans, runner.obs_layout)
    return {"iteration": runner.iteration, "train_minutes": runner.elapsed_s / 60.0,
            "env_steps": runner.total_steps, **e}


def look_at_policy(policy_path: Path, env_cfg, trials: int, seed: int, humans, obs_layout=None) -> dict[str, float]:
    """:func:`look`'s rates and distances for a saved ``policy.pt`` in envs of ``env_cfg``."""
    env_cfg = dataclasses.replace(env_cfg, num_envs=min(trials, 100))
    controller = ev.PolicyController(load_policy(policy_path, obs_layout=obs_layout))
    placements = ev.nail_placements(env_cfg, trials, seed)
    result = ev.run_trials(controller, env_cfg, placements, seed, humans[0], show_progress=False, human_angles=humans[1])
    success = np.array([t.metrics.success for t in result], dtype=bool)
    rise = np.array([t.metrics.head_rise for t in result])
    frechet = np.array([t.metrics.frechet for t in result], dtype=np.float64)
    floor = np.array([t.metrics.frechet_floor for t in result], dtype=np.float64)
    knocked = np.isfinite(frechet)
    knock_s = np.array([t.metrics.time_to_knock for t in result], dtype=np.float64)[success]
    return {
        "success": float(success.mean()),
        "swing": float((rise >= BACKSWING_RISE).mean()),
        "head_rise_median_m": float(np.median(rise)),
        # s from the start to the knock, median over the trials that knocked (NaN: none did)
        "knock_time_median_s": float(np.median(knock_s)) if len(knock_s) else float("nan"),
        "frechet_m": float(frechet[knocked].mean()) if knocked.any() else float("nan"),
        # the least the knocking trials could score from where the arm starts (metrics.frechet_floor)
        "frechet_floor_m": float(floor[knocked].mean()) if knocked.any() else float("nan"),
        "arm_frechet_rad": float(np.nanmean([t.metrics.arm_frechet for t in result])) if knocked.any() else float("nan"),
        "impulse_ns": float(np.mean([t.metrics.impact_impulse for t in result])),
    }


def score(e: dict[str, float], style: bool = True) -> tuple[float, float, float]:
    """Higher is better: min(knock rate, backswing rate), then their sum (a policy that winds up
    but does not knock yet beats one that does neither), then the lower head-path Frechet. For a
    run without the style reward (``style=False``: RL-noAMP, the style-0 control), which nothing
    pays to wind up, the knock rate alone, then the lower Frechet (else a look that winds up by
    chance in 2 % of its nails would beat every later one that never does)."""
    frechet = e["frechet_m"]  # NaN, or None as read from looks.json: no trial knocked
    defined = frechet is not None and np.isfinite(frechet)
    if not style:
        return e["success"], e["success"], -frechet if defined else -np.inf
    return min(e["success"], e["swing"]), e["success"] + e["swing"], -frechet if defined else -np.inf


def knocks_with_swing(e: dict[str, float]) -> bool:
    """Whether look ``e`` knocks and winds up at the skill's rates (both >= 95 %)."""
    return e["success"] >= SKILL_KNOCKS and e["swing"] >= SKILL_SWING


def read_looks(path: Path) -> list[dict]:
    """The looks recorded in ``path`` (``looks.json``; none if it is absent)."""
    if not path.exists():
        return []
    try:
        looks = json.loads(path.read_text())["looks"]
        return [{k: float("nan") if v is None else v for k, v in e.items()} for e in looks]  # null: undefined
    except (ValueError, KeyError, TypeError):
        raise UserError(f"not a {LOOKS_FILE} of hmamp train (delete it to start the looks afresh)", str(path)) from None


def train_with_looks(runner, out_dir: str | Path) -> dict[str, float]:
    """``runner.learn()``, with the looks its config asks for (``look.every``)."""
    return runner.learn(BestCheckpoint(runner, out_dir) if runner.cfg.look.every > 0 else None)


class BestCheckpoint:
    """``runner.learn``'s per-iteration hook: every ``cfg.look.every`` iterations a look; the best
    policy so far is kept as ``policy_best.pt``, every look in ``looks.json`` (both atomic, and
    read back on resume). Returns the last look's rates for the progress line, and warns once
    when ``cfg.look.warn_after_steps`` env steps have passed without a look that
    :func:`knocks_with_swing`."""

    def __init__(self, runner, out_dir: str | Path):
        self.cfg, self.out = runner.cfg.look, Path(out_dir)
        self.score = lambda e: score(e, style=runner.cfg.style_weight > 0)
        self.humans = ev.human_reference(runner.cfg.motion.clips or None, ARM_START_HEIGHT)
        path = self.out / LOOKS_FILE
        # a resumed run keeps its looks: each was of a policy the run made, policy_best.pt among them
        self.looks = read_looks(path)
        self.best = max(self.looks, key=self.score) if self.looks else None

    def __call__(self, runner) -> dict[str, str]:
        if self.cfg.every <= 0 or runner.iteration % self.cfg.every or not runner.ranks.is_main:
            return self.progress()
        candidate = self.out / f".{BEST_POLICY}.look"
        e = look(runner, candidate, self.cfg.trials, self.cfg.seed, self.humans)
        self.looks.append(e)
        if self.best is None or self.score(e) > self.score(self.best):
            self.best = e
            shutil.move(candidate, self.out / BEST_POLICY)  # a rename: atomic on one file system
        else:
            candidate.unlink()
        warn = self.cfg.warn_after_steps
        if warn > 0 and runner.total_steps >= warn and not any(knocks_with_swing(x) for x in self.looks) \
                and not any(x.get("warned") for x in self.looks):
            e["warned"] = True  # kept in looks.json: a resumed run does not warn again
            print(f"hmamp: warning: no look has knocked and wound up in >= {SKILL_KNOCKS:.0%} of its nails after "
                  f"{runner.total_steps / 1e6:.1f} M env steps; the runs of this recipe that got there had both "
                  f"by {warn / 1e6:.1f} M (look.warn_after_steps): this one may not (try another --seed)",
                  file=sys.stderr, flush=True)
        write_json(self.out / LOOKS_FILE, {"best": self.best, "looks": self.looks})
        if runner.progress:
            print(f"look at it {e['iteration']}: knocks {e['success']:.0%}, backswing {e['swing']:.0%}, "
                  f"Frechet {e['frechet_m']:.3f} m; best: it {self.best['iteration']}", flush=True)
        return self.progress()

    def progress(self) -> dict[str, str]:
        """The last look's knock and wind-up rates, for the progress line (none before the first look)."""
        if not self.looks:
            return {}
        e = self.looks[-1]
        return {"look": f"knocks {e['success']:.0%} wind-up {e['swing']:.0%}"}
