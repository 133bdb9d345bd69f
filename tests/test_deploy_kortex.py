"""The Kortex driver against a RECORDING STAND-IN of Kinova's API objects (no arm, no kortex_api).

What this tests: unit and angle conversions, the sessions and the call sequence the driver
makes, the speeds it sends, the enable step, the dry run and the operator stop. What it cannot
test: anything about a real Gen3 (its servo, its timing, its faults). The stand-in arm below is
a kinematic integrator of the commanded joint speeds, nothing more.
"""

from __future__ import annotations

import os
import signal
import threading
import time
from types import SimpleNamespace

import numpy as np
import pytest

from deploy_helpers import exported
from hmamp.deploy.kortex import KortexRobot, to_deg, to_rad
from hmamp.errors import UserError
from hmamp.sim import gen3


class StandIn:
    """Stand-in for kortex_api: records every call; its 'arm' integrates commanded speeds."""

    SINGLE_LEVEL_SERVOING = "SINGLE_LEVEL_SERVOING"

    def __init__(self, q0=None) -> None:
        self.calls: list[tuple] = []
        self.q = np.asarray(gen3.HOME_QPOS if q0 is None else q0, float).copy()  # rad
        self.speed = np.zeros(7)  # rad/s
        self.t = time.monotonic()
        self.lock = threading.Lock()
        rec = self

        class Transport:
            def connect(self, ip, port):
                rec.calls.append(("connect", type(self).__name__, ip, port))

            def disconnect(self):
                rec.calls.append(("disconnect", type(self).__name__))

        class TCPTransport(Transport):
            pass

        class UDPTransport(Transport):
            pass

        class RouterClient:
            def __init__(self, transport, callback):
                self.transport = transport

        class RouterClientSendOptions:
            timeout_ms = 0

        class SessionManager:
            def __init__(self, router):
                self.router = router

            def CreateSession(self, info):
                rec.calls.append(("CreateSession", type(self.router.transport).__name__, info.username, info.password,
                                  info.session_inactivity_timeout, info.connection_inactivity_timeout))

            def CloseSession(self, options):
                rec.calls.append(("CloseSession", type(self.router.transport).__name__, options.timeout_ms))

        class Entries(list):
            def add(self):
                e = SimpleNamespace(joint_identifier=None, value=None, duration=None)
                self.append(e)
                return e

        class JointSpeeds:
            def __init__(self):
                self.joint_speeds = Entries()

        class BaseClient:
            def __init__(self, router):
                rec.calls.append(("BaseClient", type(router.transport).__name__))

            def GetActuatorCount(self):
                return SimpleNamespace(count=7)

            def SetServoingMode(self, mode):
                rec.calls.append(("SetServoingMode", mode.servoing_mode))

            def SendJointSpeedsCommand(self, msg):
                rec.calls.append(("SendJointSpeedsCommand", [(e.joint_identifier, e.value, e.duration) for e in msg.joint_speeds]))
                with rec.lock:
                    rec.integrate()
                    rec.speed = np.deg2rad([e.value for e in msg.joint_speeds])

            def Stop(self):
                rec.calls.append(("Stop",))
                with rec.lock:
                    rec.integrate()
                    rec.speed[:] = 0.0

        class BaseCyclicClient:
            def __init__(self, router):
                rec.calls.append(("BaseCyclicClient", type(router.transport).__name__))

            def RefreshFeedback(self):
                with rec.lock:
                    rec.integrate()
                    acts = [SimpleNamespace(position=float(d), velocity=float(v), torque=0.0)
                            for d, v in zip(to_deg(rec.q), np.rad2deg(rec.speed))]
                return SimpleNamespace(actuators=acts)

        self.api = SimpleNamespace(
            TCPTransport=TCPTransport, UDPTransport=UDPTransport, RouterClient=RouterClient,
            RouterClientSendOptions=RouterClientSendOptions, SessionManager=SessionManager, BaseClient=BaseClient,
            BaseCyclicClient=BaseCyclicClient,
            Base_pb2=SimpleNamespace(ServoingModeInformation=lambda: SimpleNamespace(servoing_mode=None),
                                     SINGLE_LEVEL_SERVOING=self.SINGLE_LEVEL_SERVOING, JointSpeeds=JointSpeeds),
            Session_pb2=SimpleNamespace(CreateSessionInfo=lambda: SimpleNamespace()))

    def integrate(self) -> None:
        now = time.monotonic()
        self.q = self.q + self.speed * (now - self.t)
        self.t = now

    def sent(self) -> np.ndarray:
        """The joint speeds sent, rad/s, (n, 7)."""
        return np.array([[np.deg2rad(v) for _, v, _ in c[1]] for c in self.calls if c[0] == "SendJointSpeedsCommand"])


def test_angle_conversions():
    # Kinova reports 0-360 deg; joint 3 sits at 180 deg at home, where a naive wrap would flip sign
    np.testing.assert_allclose(to_rad([179.9, 180.1], [np.pi, np.pi]), np.deg2rad([179.9, 180.1]))
    np.testing.assert_allclose(to_rad([359.9, 0.1], [0.0, 0.0]), np.deg2rad([-0.1, 0.1]))
    np.testing.assert_allclose(to_rad([10.0], [2 * np.pi]), [2 * np.pi + np.deg2rad(10.0)])  # continuous joint, 2nd turn
    np.testing.assert_allclose(to_deg([-0.1, np.pi, 2 * np.pi + 0.1]), [360 - np.rad2deg(0.1), 180.0, np.rad2deg(0.1)])
    q = gen3.HOME_QPOS + np.linspace(-0.4, 0.4, 7)
    np.testing.assert_allclose(to_rad(to_deg(q), gen3.HOME_QPOS), q, atol=1e-12)


def test_sessions_servoing_mode_and_close():
    k = StandIn()
    robot = KortexRobot("192.168.1.10", "admin", "secret", api=k.api)
    robot.close()
    c = k.calls
    assert c[0] == ("connect", "TCPTransport", "192.168.1.10", 10000)
    assert ("CreateSession", "TCPTransport", "admin", "secret", 10000, 2000) in c
    assert ("connect", "UDPTransport", "192.168.1.10", 10001) in c
    assert ("CreateSession", "UDPTransport", "admin", "secret", 10000, 2000) in c
    assert ("BaseClient", "TCPTransport") in c and ("BaseCyclicClient", "UDPTransport") in c
    assert ("SetServoingMode", StandIn.SINGLE_LEVEL_SERVOING) in c
    assert [x for x in c if x[0] in ("CloseSession", "disconnect")] == [
        ("CloseSession", "TCPTransport", 1000), ("CloseSession", "UDPTransport", 1000),
        ("disconnect", "TCPTransport"), ("disconnect", "UDPTransport")]


def first_state(robot):
    """The adapter's first feedback (within a second)."""
    deadline = time.monotonic() + 1.0
    while robot.read_state() is None and time.monotonic() < deadline:
        robot.wait(deadline)
    return robot.read_state()


def test_speeds_sent_in_degrees_within_limits():
    k = StandIn()
    robot = KortexRobot("10.0.0.2", api=k.api)
    try:
        state = first_state(robot)
        np.testing.assert_allclose(state.q, gen3.HOME_QPOS, atol=1e-9)  # 0-360 deg read back as the home pose
        robot.send(state.q, np.r_[0.2, 0, 0, 0, 0, 0, 0])
        (_, entries), = [c for c in k.calls if c[0] == "SendJointSpeedsCommand"]
        assert [e[0] for e in entries] == list(range(7)) and all(e[2] == 0 for e in entries)
        assert entries[0][1] == pytest.approx(np.rad2deg(0.172), abs=0.05)  # 0.2 rad/s, capped at a_max*dt = 0.172
        for _ in range(30):
            robot.send(state.q + 5.0, np.full(7, 50.0))  # far and fast: capped
        s = k.sent()
        assert np.all(np.abs(s) <= robot.v_max + 1e-9)
        assert np.all(np.abs(np.diff(s, axis=0)) <= robot.a_max * robot.dt + 1e-9)
        robot.stop()
        assert k.calls[-1] == ("Stop",)
    finally:
        robot.close()


def test_a_starved_loop_finds_the_arm_braking_on_its_last_speeds():
    k = StandIn()
    robot = KortexRobot("10.0.0.2", api=k.api)
    try:
        q = first_state(robot).q
        for _ in range(6):
            robot.send(q, np.full(7, 0.9))  # ramps up at a_max * dt a command
        n = len(k.sent())
        time.sleep(0.4)  # no command for 20 periods
        s = k.sent()
        tail = np.abs(s[n - 1:, 0])
        assert len(tail) > 3 and tail[0] > 0.8 and tail[-1] == 0.0  # braked to rest, on its own
        assert np.all(np.diff(tail) <= 1e-12) and np.all(-np.diff(tail) <= robot.a_max[0] * robot.dt + 1e-9)
    finally:
        robot.close()


def deploy_args(**kw):
    a = dict(ip="192.168.1.10", username="admin", password="admin", nail=(0.6, 0.0), dry_run=False, speed_fraction=0.85,
             realtime=False, trace=None, json=None, observe="reference")
    a.update(kw)
    return SimpleNamespace(**a)


@pytest.fixture(scope="module")
def policy(tmp_path_factory):
    from hmamp.deploy.runtime import OnnxPolicy

    return OnnxPolicy(exported(tmp_path_factory)[0])


@pytest.mark.parametrize("dry_run", [True, False])
def test_one_strike_enable_and_operator_stop(policy, dry_run, tmp_path):
    from hmamp.deploy.real import deploy_kortex

    k = StandIn()
    asked = []

    def prompt(text):
        asked.append(text)
        threading.Timer(0.8, os.kill, (os.getpid(), signal.SIGINT)).start()  # the operator presses Ctrl-C
        return "enable"

    trace = tmp_path / "trace.json"
    assert deploy_kortex(deploy_args(dry_run=dry_run, trace=str(trace)), policy, api=k.api, prompt=prompt, out=lambda *_: None) == 0
    import json

    doc = json.loads(trace.read_text())
    assert asked and doc["stop_reason"] == "operator stop"
    sent = k.sent()
    if dry_run:
        assert len(sent) == 0  # nothing reached the arm
    else:
        assert len(sent) > 30 and np.abs(sent).max() > 0.05  # it moved, then braked
        assert np.all(np.abs(np.diff(sent, axis=0)) <= 8.6 * 0.02 + 1e-9)
    assert ("Stop",) in k.calls and k.calls[-1][0] == "disconnect"


def test_refuses_to_start_away_from_home(policy):
    from hmamp.deploy.real import deploy_kortex

    k = StandIn(q0=gen3.HOME_QPOS + np.r_[0, 0.2, 0, 0, 0, 0, 0])
    with pytest.raises(UserError, match="home pose"):
        deploy_kortex(deploy_args(), policy, api=k.api, prompt=lambda _: "enable", out=lambda *_: None)
    assert not k.sent().size and ("Stop",) in k.calls


def test_no_enable_no_motion(policy):
    from hmamp.deploy.real import deploy_kortex

    k = StandIn()
    assert deploy_kortex(deploy_args(), policy, api=k.api, prompt=lambda _: "no", out=lambda *_: None) == 0
    assert not k.sent().size
