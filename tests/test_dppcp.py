"""DPPCP: its plan respects the joint speed limits, and it knocks the nail on random placements."""

from __future__ import annotations

import numpy as np
import pytest

from hmamp.baselines.dppcp import DifferentialIK, DPPCPConfig, DPPCPController, joint_schedule, plan
from hmamp.eval.evaluate import nail_placements, run_trials
from hmamp.sim import gen3
from hmamp.sim.env_config import EnvConfig
from hmamp.tasks.hammer.env import HammerEnv


@pytest.fixture(scope="module")
def model():
    return HammerEnv(EnvConfig(num_envs=1)).model


def test_ik_follows_the_path_with_the_face_down_and_within_speed_limits(model):
    cfg = DPPCPConfig()
    ik = DifferentialIK(model, gen3.HOME_QPOS, cfg)
    target = np.array([0.5, 0.15, -0.13])
    segments = plan(ik, target, cfg, gen3.VELOCITY_LIMIT)
    for seg in segments:
        for f, q in zip(np.linspace(0, 1, cfg.grid), seg.q_grid):
            ik.set_q(q)
            assert np.linalg.norm(ik.head() - (seg.p0 + f * (seg.p1 - seg.p0))) < 2e-3
            normal = ik.face_normal()
            assert normal[2] < -0.99  # face down
    q = joint_schedule(segments, cfg.pause, np.arange(153) * 0.02)
    speed = np.abs(np.diff(q, axis=0)).max(axis=0) / 0.02
    assert np.all(speed <= gen3.VELOCITY_LIMIT)
    # the via point is straight above the nail, and the stroke ends below the nail head
    np.testing.assert_allclose(segments[1].p0[:2], target[:2])
    assert segments[1].p1[2] < target[2]


@pytest.mark.parametrize("arm", ["gen3", "unlimited"])
def test_dppcp_knocks_the_nail_on_random_placements(arm):
    cfg = EnvConfig(num_envs=20, arm=arm)
    placements = nail_placements(cfg, 20, seed=123)
    trials = run_trials(DPPCPController(), cfg, placements, seed=123, human_paths=[], show_progress=False)
    hits = np.mean([t.metrics.success for t in trials])
    assert hits >= 0.95, f"DPPCP knocked {hits:.0%} of 20 placements"
    assert all(t.metrics.impact_impulse > 0 for t in trials if t.metrics.success)
    assert np.nanmean([t.metrics.vertical_ratio for t in trials]) > 0.8  # it comes down, not sideways
    assert not any(t.metrics.backswing for t in trials)
