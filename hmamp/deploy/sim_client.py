"""``--robot sim``: the :class:`~hmamp.deploy.robot.Robot` that drives :mod:`hmamp.deploy.sim_robot`.

It starts the sim robot as a child process and talks to it only over 127.0.0.1 sockets, as it
would to a real arm: commands and state on UDP, configuration on TCP.
"""

from __future__ import annotations

import json
import os
import select
import socket
import subprocess
import sys
import time

import numpy as np

from hmamp.deploy import wire
from hmamp.deploy.robot import Robot, RobotError, RobotInfo, RobotState


class SimRobot(Robot):
    def __init__(self, perturb: bool = True, realtime: bool = False, start_timeout: float = 30.0) -> None:
        cmd = [sys.executable, "-m", "hmamp.deploy.sim_robot"] + ([] if perturb else ["--no-perturb"])
        cmd += ["--realtime"] if realtime else []
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        self.process = subprocess.Popen(cmd, stdout=subprocess.PIPE, stdin=subprocess.DEVNULL, env=env)
        ready, _, _ = select.select([self.process.stdout], [], [], start_timeout)
        line = self.process.stdout.readline() if ready else b""
        if not line:
            self.process.kill()
            raise RobotError("the sim robot process did not start")
        ports = json.loads(line)
        self.tcp = socket.create_connection((wire.HOST, ports["tcp"]), timeout=5.0)
        self.ctl = wire.JsonLines(self.tcp)
        self.udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.udp.bind((wire.HOST, 0))
        self.udp.setblocking(False)
        self.server_udp = (wire.HOST, ports["udp"])
        self._state: RobotState | None = None
        self._seq = 0
        self._first_seq = 0
        self._info: RobotInfo | None = None
        self._force = 0.0  # peak head-nail force (N) of the states received since the last command

    def request(self, obj: dict, timeout: float = 5.0) -> dict:
        try:
            self.ctl.send(obj)
            return self.ctl.recv(timeout)
        except (OSError, ConnectionError, ValueError) as e:
            raise RobotError(f"sim robot control link: {e}") from None

    def info(self) -> RobotInfo:
        if self._info is None:
            r = self.request({"cmd": "info"})
            self._info = RobotInfo(r["name"], tuple(r["joint_names"]), tuple(r["position_lower"]), tuple(r["position_upper"]),
                                   tuple(r["velocity"]), tuple(r["torque"]))
        return self._info

    def reset(self, nail_xy, seed: int) -> dict:
        """New episode: the arm at home, the nail at ``nail_xy`` (m), a fresh perturbation from ``seed``."""
        r = self.request({"cmd": "reset", "nail_xy": [float(nail_xy[0]), float(nail_xy[1])], "seed": int(seed),
                          "client_udp_port": self.udp.getsockname()[1]})
        self._state = None
        self._force = 0.0
        self._first_seq = int(r["first_seq"])  # states of the previous episode may still be queued
        return r["perturbation"]

    def episode(self) -> dict:
        """The robot-side record of the episode so far (violations, knock, per-period signals)."""
        return self.request({"cmd": "episode"}, timeout=10.0)

    def _drain(self) -> None:
        while True:
            try:
                buf = self.udp.recv(4096)
            except BlockingIOError:
                return
            except OSError:
                return
            s = wire.unpack_state(buf)
            if s is not None and s[0] >= self._first_seq:
                seq, _, q, qd, tau, force = s
                self._force = max(self._force, force)
                self._state = RobotState(time.monotonic(), seq, q, qd, tau, self._force)

    def read_state(self) -> RobotState | None:
        self._drain()
        return self._state

    def wait(self, deadline: float) -> None:
        timeout = deadline - time.monotonic()
        if timeout > 0:
            select.select([self.udp], [], [], timeout)

    def send(self, q: np.ndarray, v: np.ndarray) -> None:
        self._seq += 1
        self._force = 0.0
        try:
            self.udp.sendto(wire.pack_command(self._seq, time.monotonic(), q, v), self.server_udp)
        except OSError as e:
            raise RobotError(f"sim robot command link: {e}") from None

    def stop(self) -> None:
        try:
            self.request({"cmd": "stop"}, timeout=0.5)
        except RobotError:
            pass

    def close(self) -> None:
        try:
            self.request({"cmd": "quit"}, timeout=1.0)
        except RobotError:
            pass
        for s in (self.tcp, self.udp):
            try:
                s.close()
            except OSError:
                pass
        try:
            self.process.wait(timeout=2.0)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
