"""A quick run's losses and rewards over 5 iterations, pinned to a recording
(tests/data/quick_baseline.json): a refactor must not change what the learner computes.

Recorded before the learning package was split up (commit a32e488); the split (961ece7) matched
it. Re-recorded since, on purpose, when learning was corrected (time-outs no longer
bootstrapped, the force term paid once per blow, the clip tracker in the strike-plane frame),
and when a blow whose contact ends with its step was made to end the episode (f898c70):
``python tests/test_refactor_baseline.py`` writes the file anew; do that only for a change that
is meant to change the numbers, and say so in its commit.

The tolerance is 1 % (plus 1e-5 absolute): the float kernels torch picks differ by CPU (AVX2
against AVX-512/AMX), and on a machine with AVX-512 and AMX the same code drifted from the
recording by up to 0.14 % within 5 iterations (the PPO surrogate), while GAE's lambda moved
from 0.95 to 0.94 already breaks the 1 % at the first iteration (checked 2026-12-20)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from hmamp.fileio import write_json
from hmamp.learn.presets import preset
from hmamp.learn.train import make_runner

BASELINE = Path(__file__).parent / "data" / "quick_baseline.json"
ITERATIONS = 5
RELATIVE, ABSOLUTE = 1e-2, 1e-5


def matches(got: float, recorded: float) -> bool:
    """Within the recording's tolerance (the module docstring says why it is this wide)."""
    return got == pytest.approx(recorded, rel=RELATIVE, abs=ABSOLUTE)


def recipes():
    quick = preset("quick")
    quick.env.threads, quick.torch_threads = 1, 1
    # the cpu recipe's machinery at a tiny size: cartesian actions, warm start, anchor, the style
    # paid at the knock, head features, a critic rate of its own, reference starts
    clone = preset("quick")
    clone.torch_threads = 1
    clone.env = dataclasses.replace(preset("clone").env, num_envs=16, threads=1, start_pose_fraction=0.5)
    m = clone.motion
    m.features, m.history, m.upswing_height, m.time_scale = "head", 40, 0.275, 3.0
    clone.amp.grad_penalty, clone.amp.learning_rate, clone.amp.num_updates = 40.0, 2e-5, 1
    clone.style_payout, clone.style_weight = "knock", 12.0
    clone.bc.steps, clone.bc.episodes, clone.bc.anchor_steps, clone.bc.anchor_learning_rate = 50, 16, 1, 1e-5
    clone.bc.critic_iterations = 2
    p = clone.ppo
    p.init_std, p.noise_correlation, p.learning_rate, p.critic_learning_rate = 0.1, 0.9, 2e-5, 5e-4
    p.actor_hidden_dims = p.critic_hidden_dims = (64, 32)
    clone.amp.hidden_dims = (64, 32)
    return {"quick": quick, "clone": clone}


@pytest.mark.parametrize("name", ["quick", "clone"])
def test_quick_run_matches_the_recording(name):
    want = json.loads(BASELINE.read_text())[name]
    runner = make_runner(recipes()[name], progress=False)
    for it in range(ITERATIONS):
        stats = runner.step()
        for key, value in want[it].items():
            assert matches(stats[key], value), f"iteration {it + 1}: {key}"


def test_the_recording_tells_a_changed_learner():
    """The tolerance is not so loose that a small change in what the learner computes passes."""
    cfg = recipes()["quick"]
    cfg.ppo.lam = 0.94
    stats = make_runner(cfg, progress=False).step()
    want = json.loads(BASELINE.read_text())["quick"][0]
    assert not all(matches(stats[k], v) for k, v in want.items())


def record() -> None:
    out = {}
    for name, cfg in recipes().items():
        runner = make_runner(cfg, progress=False)
        rows = [runner.step() for _ in range(ITERATIONS)]
        out[name] = [{k: v for k, v in r.items() if k.split("/")[0] in ("reward", "ppo", "amp", "bc") and isinstance(v, float)}
                     for r in rows]
    write_json(BASELINE, out)


if __name__ == "__main__":
    record()
