"""The blow's two phases on the real scene nail (benchmarks/drop_test.py's world: the shipped
block and nail, a free 0.45 kg hammer head): a dropped head's impact impulse is the momentum it
lost; a head pressed at rest has no impact, only a growing pressing impulse."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from hmamp.tasks.hammer.blows import BLOW_WINDOW, REST_SPEED
from hmamp.sim.scene import HEAD_MASS

_spec = importlib.util.spec_from_file_location("drop_test", Path(__file__).resolve().parents[1] / "benchmarks" / "drop_test.py")
drop_test = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(drop_test)


@pytest.fixture(scope="module")
def world():
    return drop_test.drop_world()


@pytest.mark.parametrize("speed", [1.4, 3.1, 7.0])
def test_a_dropped_head_gives_its_lost_momentum_as_impact_impulse(world, speed):
    r = drop_test.run(world, speed, steps=8)
    fz = np.linalg.norm(r["force"], axis=1)
    first = int(np.argmax(fz > 1.0))
    m_dv = HEAD_MASS * (r["vz"][first:].max() - r["vz"][first - 1])  # before contact -> rebound
    impact = r["impact"].sum(axis=0)
    assert m_dv > HEAD_MASS * speed  # it stopped and bounced
    assert np.linalg.norm(impact) == pytest.approx(m_dv, rel=0.10)
    assert impact[2] < 0  # N*s, down on the nail
    assert 0 < r["impact_time"].sum() <= 0.006  # s: an impact lasts milliseconds


def test_a_pressed_head_at_rest_has_no_impact_and_a_growing_pressing_impulse(world):
    # one Blows step per 2 ms substep: 30 to settle on the nail under the head's weight, then a
    # press growing from 30 to 120 N for the blow's whole window
    window = int(round(BLOW_WINDOW / world.opt.timestep))
    push = np.concatenate([np.zeros(30), np.linspace(30.0, 120.0, window)])
    r = drop_test.run(world, 0.0, steps=len(push), push=push, gap=0.0, nsub=1)
    assert np.abs(r["vz"][20:30]).max() < REST_SPEED  # m/s: settled before the press
    assert (r["impact"] == 0).all() and r["impact_time"].sum() == 0
    pressing = -r["pressing"][:, 2]
    assert pressing[:30].sum() == 0  # 4.4 N of weight is no blow
    assert (np.diff(np.cumsum(pressing[30:])) > 0).all()  # N*s: grows at every substep of the press
    assert pressing.sum() == pytest.approx(np.linalg.norm(r["contact"].sum(axis=0)), rel=1e-6)
    assert pressing.sum() > 0.9 * push[30:].sum() * world.opt.timestep  # the push is on the nail
    assert r["depth"][-1] < 1e-4  # m: the press stays below the nail's friction
