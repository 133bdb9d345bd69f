"""The whole stack against the sim robot in its own process: a strike, a dry run, the watchdog
on a killed or frozen robot, and the refusals. (Speed and the 50-trial figures are a benchmark:
benchmarks/deploy_sim.py.)"""

from __future__ import annotations

import os
import signal
import threading
import time

import numpy as np
import pytest

from deploy_helpers import exported
from hmamp.cli import main
from hmamp.errors import UserError
from hmamp.sim import gen3

DT = 0.02


@pytest.fixture(scope="module")
def policy(tmp_path_factory):
    from hmamp.deploy.runtime import OnnxPolicy

    path, _ = exported(tmp_path_factory)
    return OnnxPolicy(path)


@pytest.fixture
def realtime():
    """SCHED_FIFO for this test's loop where Linux grants it (a 50 Hz loop on a shared 2-core
    machine otherwise meets stalls of tens of ms); restored after. Yields whether it was granted."""
    from hmamp.deploy.loop import request_realtime

    granted = request_realtime().startswith("SCHED_FIFO")
    yield granted
    if granted:
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))


def parts(meta, nail_xy):
    from hmamp.deploy.actions import ActionMap
    from hmamp.deploy.limits import SafetyLimits
    from hmamp.deploy.safety import SafetyLayer
    from hmamp.deploy.watchdog import Watchdog
    from hmamp.sim.observation import EncoderObservation
    from hmamp.tasks.hammer.scene import load_model

    model = load_model()
    limits = SafetyLimits.from_sidecar(meta, nail_xy)
    return dict(action_map=ActionMap(meta, model), safety=SafetyLayer(limits, model),
                observer=EncoderObservation(model, np.asarray(meta["home_qpos"]), 152), nail=limits.nail.copy(),
                watchdog=Watchdog(DT))


def assert_continuous(trace: dict) -> None:
    """Each velocity command within the acceleration limit (Kinova's, 8.6 rad/s² at every joint) of
    the one before. Where a loaded machine started a period late, the robot braked on by a
    period's step of its own in between (loop.coast), so that gap may hold one more step."""
    v = np.array(trace["v_cmd"])
    late = np.maximum(np.diff(trace["t"]) + np.array(trace["compute_ms"][1:]) / 1e3 - DT, 0.0)
    steps = 1 + np.ceil(late / DT - 1e-9)
    over = (np.abs(np.diff(v, axis=0)) / gen3.ACCELERATION_LIMIT).max(axis=1) / (DT * steps)
    assert over.max() <= 1.0 + 1e-6, [(i, round(float(over[i]), 3), trace["t"][i:i + 2]) for i in np.flatnonzero(over > 1.0 + 1e-6)]


def test_a_strike_on_the_sim_robot(policy, realtime):
    from hmamp.deploy.trials import run_sim_trials

    doc = run_sim_trials(policy, policy.meta, 1, seed=3, perturb=False, log=lambda *_: None, realtime=realtime)
    (rec,), s = doc["per_trial"], doc["summary"]
    assert rec["knocked"] and rec["backswing"] and rec["stop_reason"].startswith("knock")
    assert rec["limit_violations"] == 0 and rec["collisions"] == 0
    assert rec["perturbation"]["latency_periods"] == 1
    tr = doc["traces"][0]
    assert {"q", "qd", "q_des", "q_cmd", "v_cmd", "braking", "force", "late"} <= set(tr)
    assert_continuous(tr)  # what was sent is continuous
    assert s["periods"] > 50 and s["deadline_misses"] == 0


def test_a_starved_loop_lets_no_limit_violation_through(policy):
    """15 ms lost every 7th period (before the robot braked on along its last command and the
    loop resumed from where the arm is, these 4 trials counted 158 velocity violations)."""
    from hmamp.deploy.starve import StarvedPolicy
    from hmamp.deploy.trials import run_sim_trials

    starved = StarvedPolicy(policy, 7, 0.015)
    doc = run_sim_trials(starved, policy.meta, 4, seed=5, log=lambda *_: None)
    s = doc["summary"]
    # starved indeed: commands that left more than a period after the one before, so the robot's
    # last command ran out (not deadline misses: on an idle machine a 15 ms stall meets its deadline).
    # At least half the stalls: on a loaded machine fewer stalls leave a gap this wide than when idle.
    sent = [np.array(tr["t"]) + np.array(tr["compute_ms"]) / 1e3 for tr in doc["traces"]]
    stalls = starved.calls // 7
    assert stalls >= 4 * 10 and sum(int((np.diff(t) > 1.2 * DT).sum()) for t in sent) >= stalls // 2
    assert s["knock_rate"] >= 0.5  # a 15 ms stall is no stop (the watchdog stops a period late): it strikes
    assert s["limit_violations"] == 0, [r["violations"] for r in doc["per_trial"]]


def test_dry_run_sends_nothing(policy, realtime):
    from hmamp.deploy.trials import run_sim_trials

    doc = run_sim_trials(policy, policy.meta, 1, seed=3, dry_run=True, log=lambda *_: None, realtime=realtime)
    rec, tr = doc["per_trial"][0], doc["traces"][0]
    assert not rec["knocked"] and abs(rec["head_rise_m"]) < 0.005  # the arm stayed home
    q_cmd = np.array(tr["q_cmd"])
    assert np.abs(q_cmd - q_cmd[0]).max() > 0.3  # while the loop ran the policy and the safety layer


@pytest.mark.parametrize("fault", ["kill", "freeze"])
def test_watchdog_stops_within_two_periods(policy, fault, realtime):
    from hmamp.deploy.loop import run_episode
    from hmamp.deploy.sim_client import SimRobot

    robot = SimRobot(perturb=False, realtime=realtime)
    fault_at = {}

    def strike_fault() -> None:
        time.sleep(1.0)  # mid-swing: the wind-up is over, the knock comes after ~1.6 s
        fault_at["t"] = time.monotonic()
        os.kill(robot.process.pid, signal.SIGKILL if fault == "kill" else signal.SIGSTOP)

    try:
        robot.reset((0.6, 0.0), seed=0)
        time.sleep(0.05)
        p = parts(policy.meta, (0.6, 0.0))
        threading.Thread(target=strike_fault, daemon=True).start()
        ep = run_episode(robot, policy, episode_steps=152, **p)
    finally:
        if fault == "freeze":
            os.kill(robot.process.pid, signal.SIGCONT)
        robot.close()
    assert ep.stop_reason.startswith("no fresh robot state"), ep.stop_reason
    assert 0.0 < ep.stop_time - fault_at["t"] <= 2 * DT
    assert np.abs(np.array(ep.trace["v_cmd"])[-1]).max() == 0.0  # braked to rest, then held
    assert_continuous(ep.trace)
    assert np.abs(np.array(ep.trace["v_cmd"])).max() > 0.5  # it was swinging when the robot went away


def test_refuses_a_robot_that_disagrees(policy):
    from hmamp.deploy.robot import RobotInfo, check_compatible

    m = policy.meta
    lim = m["limits"]
    good = RobotInfo("r", tuple(m["joint_names"]), tuple(lim["position_lower"]), tuple(lim["position_upper"]),
                     tuple(lim["velocity"]), tuple(lim["torque"]))
    check_compatible(m, good)
    swapped = tuple(m["joint_names"][1::-1]) + tuple(m["joint_names"][2:])
    with pytest.raises(UserError, match="joint order"):
        check_compatible(m, RobotInfo("r", swapped, *[getattr(good, f) for f in ("position_lower", "position_upper", "velocity", "torque")]))
    faster = tuple(v * 1.5 for v in good.velocity)
    with pytest.raises(UserError, match="velocity limit of joint_1"):
        check_compatible(m, RobotInfo("r", good.joint_names, good.position_lower, good.position_upper, faster, good.torque))


def test_kortex_without_kortex_api_says_how_to_install(policy, capsys, monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_kortex(name, *a, **k):
        if name.startswith("kortex_api"):
            raise ImportError(name)
        return real_import(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_kortex)
    assert main(["deploy", "--robot", "kortex", "--nail", "0.6", "0", "whatever.onnx"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("hmamp: error: kortex_api is not installed") and "wheel" in err[0]
    assert main(["deploy", "--robot", "sim", "--ip", "10.0.0.1", "whatever.onnx"]) == 2
