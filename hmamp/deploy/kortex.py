"""``--robot kortex``: a Kinova Gen3 through Kinova's Kortex API (``kortex_api``, Kinova's wheel).

UNTESTED ON A REAL ARM. Its unit conversions and call sequence are tested against a recording
stand-in of the API's client objects (``tests/test_deploy_kortex.py``), nothing more.

Facts taken from Kinova's Kortex documentation and Python examples (utilities.py,
102-Movement_high_level/04-send_joint_speeds.py): a TCP session on port 10000 for Base
commands and a UDP session on port 10001 for the 1 kHz BaseCyclic feedback, each opened with
``Session_pb2.CreateSessionInfo`` through a ``SessionManager``; high-level control in
``SINGLE_LEVEL_SERVOING`` with ``Base.SendJointSpeedsCommand`` (``JointSpeeds`` entries
``joint_identifier`` 0-6, ``value`` deg/s, ``duration`` 0); ``Base.Stop()``; feedback
``BaseCyclic.RefreshFeedback().actuators[i].position`` (deg, 0-360), ``.velocity`` (deg/s),
``.torque`` (N*m).

Kinova's units and angle convention are converted in one place, :func:`to_rad` / :func:`to_deg`.
The command sent is the safety layer's velocity plus a bounded pull toward its position
(``POSITION_GAIN``), clipped again to the same velocity and acceleration limits.
"""

from __future__ import annotations

import importlib
import threading
import time
from types import SimpleNamespace

import numpy as np

from hmamp.deploy.limits import VELOCITY_FRACTION
from hmamp.deploy.safety import brake_step
from hmamp.deploy.robot import Robot, RobotError, RobotInfo, RobotState
from hmamp.errors import UserError

TCP_PORT = 10000  # Kinova: Base and configuration services
UDP_PORT = 10001  # Kinova: BaseCyclic real-time feedback
POSITION_GAIN = 2.0  # 1/s, pull of the speed command toward the commanded position
FEEDBACK_PERIOD = 0.004  # s between RefreshFeedback calls
INSTALL_HINT = ("kortex_api is not installed: it is not on PyPI; download Kinova's kortex_api wheel "
                "(Kinova Artifactory, see Kinovarobotics/Kinova-kortex2_Gen3_G3L) and pip install it")


def import_kortex() -> SimpleNamespace:
    """Kinova's modules, or one UserError saying how to install them."""
    import collections
    import collections.abc

    # Kinova's examples patch these for Python >= 3.10 (its protobuf predates their removal)
    for name in ("MutableMapping", "MutableSequence"):
        if not hasattr(collections, name):
            setattr(collections, name, getattr(collections.abc, name))
    try:
        mods = {name: importlib.import_module(f"kortex_api.{path}") for name, path in (
            ("tcp", "TCPTransport"), ("udp", "UDPTransport"), ("router", "RouterClient"), ("session", "SessionManager"),
            ("base", "autogen.client_stubs.BaseClientRpc"), ("cyclic", "autogen.client_stubs.BaseCyclicClientRpc"),
            ("Base_pb2", "autogen.messages.Base_pb2"), ("Session_pb2", "autogen.messages.Session_pb2"))}
    except ImportError:
        raise UserError(INSTALL_HINT, "--robot kortex") from None
    return SimpleNamespace(
        TCPTransport=mods["tcp"].TCPTransport, UDPTransport=mods["udp"].UDPTransport,
        RouterClient=mods["router"].RouterClient, RouterClientSendOptions=mods["router"].RouterClientSendOptions,
        SessionManager=mods["session"].SessionManager, BaseClient=mods["base"].BaseClient,
        BaseCyclicClient=mods["cyclic"].BaseCyclicClient, Base_pb2=mods["Base_pb2"], Session_pb2=mods["Session_pb2"])


def to_rad(deg, reference) -> np.ndarray:
    """Kinova joint angles (deg, 0-360) -> rad, each the turn nearest ``reference`` (rad)."""
    ref = np.asarray(reference, float)
    raw = np.deg2rad(np.asarray(deg, float))
    return ref + (raw - ref + np.pi) % (2 * np.pi) - np.pi


def to_deg(rad) -> np.ndarray:
    """rad -> Kinova's convention, deg in [0, 360)."""
    return np.rad2deg(np.asarray(rad, float)) % 360.0


class KortexRobot(Robot):
    """A Gen3 at ``ip``. ``api`` is :func:`import_kortex`'s namespace (a stand-in in tests)."""

    def __init__(self, ip: str, username: str = "admin", password: str = "admin", api: SimpleNamespace | None = None,
                 home: np.ndarray | None = None, v_max: np.ndarray | None = None, a_max: np.ndarray | None = None,
                 dt: float = 0.02) -> None:
        from hmamp.sim import gen3

        self.k = api or import_kortex()
        self.ip = ip
        self.reference = np.asarray(gen3.HOME_QPOS if home is None else home, float).copy()
        self.v_max = VELOCITY_FRACTION * gen3.VELOCITY_LIMIT if v_max is None else np.asarray(v_max, float)
        self.a_max = gen3.ACCELERATION_LIMIT if a_max is None else np.asarray(a_max, float)
        self.dt = dt
        self._sent, self._sent_at = np.zeros(7), 0.0
        self._send_lock = threading.Lock()  # the loop's commands and the feedback thread's braking
        self._state: RobotState | None = None
        self._seq = 0
        self._lock = threading.Lock()
        self._fresh = threading.Event()
        self._running = False
        self._sessions = []
        self._transports = []
        k = self.k
        try:
            routers = []
            for transport_cls, port in ((k.TCPTransport, TCP_PORT), (k.UDPTransport, UDP_PORT)):
                transport = transport_cls()
                router = k.RouterClient(transport, lambda err: None)
                transport.connect(ip, port)
                info = k.Session_pb2.CreateSessionInfo()
                info.username, info.password = username, password
                info.session_inactivity_timeout = 10000  # ms
                info.connection_inactivity_timeout = 2000  # ms
                manager = k.SessionManager(router)
                manager.CreateSession(info)
                self._transports.append(transport)
                self._sessions.append(manager)
                routers.append(router)
            self.base = k.BaseClient(routers[0])
            self.cyclic = k.BaseCyclicClient(routers[1])
            count = self.base.GetActuatorCount().count
            if count != 7:
                raise RobotError(f"the arm has {count} actuators, the policy drives 7")
            mode = k.Base_pb2.ServoingModeInformation()
            mode.servoing_mode = k.Base_pb2.SINGLE_LEVEL_SERVOING
            self.base.SetServoingMode(mode)
        except RobotError:
            self.close()
            raise
        except Exception as e:  # Kortex raises its own exception types (KServerException, KException)
            self.close()
            raise RobotError(f"cannot connect to the Gen3 at {ip}: {e}") from None
        self._running = True
        self._thread = threading.Thread(target=self._feedback, name="kortex-feedback", daemon=True)
        self._thread.start()

    def _feedback(self) -> None:
        while self._running:
            try:
                fb = self.cyclic.RefreshFeedback()
                acts = fb.actuators
                deg = [acts[i].position for i in range(7)]
                with self._lock:
                    q = to_rad(deg, self.reference)
                    self.reference = q
                    self._seq += 1
                    self._state = RobotState(time.monotonic(), self._seq, q,
                                             np.deg2rad([acts[i].velocity for i in range(7)]),
                                             np.array([acts[i].torque for i in range(7)], float))
                self._fresh.set()
            except Exception:  # a lost link shows as stale state; the watchdog stops the loop
                pass
            try:
                self._brake_if_starved(time.monotonic())
            except RobotError:
                pass
            time.sleep(FEEDBACK_PERIOD)

    def info(self) -> RobotInfo:
        from hmamp.sim import gen3  # Kinova's published Gen3 figures (the API exposes no limits query we rely on)

        return RobotInfo("kortex", gen3.JOINT_NAMES, tuple(gen3.finite_or_none(gen3.POSITION_LOWER)),
                         tuple(gen3.finite_or_none(gen3.POSITION_UPPER)), tuple(gen3.VELOCITY_LIMIT),
                         tuple(gen3.TORQUE_LIMIT))

    def read_state(self) -> RobotState | None:
        with self._lock:
            return self._state

    def wait(self, deadline: float) -> None:
        self._fresh.clear()
        timeout = deadline - time.monotonic()
        if timeout > 0:
            self._fresh.wait(timeout)

    def speeds(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The joint speeds (rad/s) sent for the command ``(q, v)``: ``v`` plus a pull toward ``q``,
        inside the velocity limits and within ``a_max`` of the last speeds sent."""
        state = self.read_state()
        pull = POSITION_GAIN * (np.asarray(q) - state.q) if state is not None else 0.0
        s = np.clip(np.asarray(v) + pull, -self.v_max, self.v_max)
        s = np.clip(s, self._sent - self.a_max * self.dt, self._sent + self.a_max * self.dt)
        return s

    def send(self, q: np.ndarray, v: np.ndarray) -> None:
        with self._send_lock:
            self._send_speeds(self.speeds(q, v))

    def _brake_if_starved(self, now: float) -> None:
        """A joint speed command holds until the next one: when none came for a control period
        (the loop starved), the feedback thread brakes on from the last speeds sent
        (:func:`hmamp.deploy.safety.brake_step`), one period at a time, down to rest."""
        with self._send_lock:
            if np.any(self._sent) and now - self._sent_at >= self.dt:
                self._send_speeds(brake_step(self._sent, self.a_max, self.dt))

    def _send_speeds(self, s: np.ndarray) -> None:
        msg = self.k.Base_pb2.JointSpeeds()
        for i, value in enumerate(np.rad2deg(s)):
            entry = msg.joint_speeds.add()
            entry.joint_identifier = i
            entry.value = float(value)  # deg/s
            entry.duration = 0
        try:
            self.base.SendJointSpeedsCommand(msg)
        except Exception as e:
            raise RobotError(f"SendJointSpeedsCommand failed: {e}") from None
        self._sent, self._sent_at = s, time.monotonic()

    def stop(self) -> None:
        with self._send_lock:
            try:
                self.base.Stop()
            except Exception:
                pass
            self._sent = np.zeros(7)

    def close(self) -> None:
        self._running = False
        thread = getattr(self, "_thread", None)
        if thread is not None:
            thread.join(timeout=1.0)
        for manager in self._sessions:
            try:
                options = self.k.RouterClientSendOptions()
                options.timeout_ms = 1000
                manager.CloseSession(options)
            except Exception:
                pass
        for transport in self._transports:
            try:
                transport.disconnect()
            except Exception:
                pass
        self._sessions, self._transports = [], []
