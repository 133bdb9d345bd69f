"""The sim robot: the MuJoCo hammering scene in its own process, in real time, behind sockets.

``python -m hmamp.deploy.sim_robot`` binds TCP and UDP ports on 127.0.0.1, prints them as one
JSON line, then steps the physics against the wall clock in chunks of ``CHUNK`` substeps (4 ms)
and streams the state after each chunk (250 Hz). A command ``(q, v)`` is applied
``latency`` control periods after it arrives and drives the same servo as
:class:`hmamp.tasks.hammer.env.HammerEnv` (PD with velocity feedforward, gravity compensation, torque
clamps, speed governor) to be at ``q`` moving at ``v`` one control period later; with no newer command by then it
brakes on along the last one, within the acceleration limit, to rest (a robot whose command
stream stops, stops, and a late command finds the arm where its stop put it). Commands are applied at the substep (2 ms) they
fall due.

Each ``reset`` draws a perturbation from its seed: link, gripper and hammer masses x U(0.9, 1.1)
(gravity compensated for the nominal masses only), hammer/nail friction U(0.5, 1.25), PD gains
x U(0.9, 1.1), command latency of 1-3 control periods, Gaussian encoder noise. Limit
violations are counted here, at the robot, at every physics substep: those before the first
contact (free motion) apart from those after it (a blow or a collision whips the joints).
"""

from __future__ import annotations

import argparse
import json
import select
import socket
import sys
import time
from dataclasses import dataclass

import mujoco
import numpy as np

from hmamp.deploy import wire
from hmamp.deploy.safety import brake_step
from hmamp.sim import gen3
from hmamp.tasks.hammer.env import FAILURE_CONTACTS
from hmamp.sim.scene import TABLE_Z
from hmamp.tasks.hammer.scene import load_model

CHUNK = 2  # physics substeps per state message (2 x 2 ms)
NOISE_Q = 0.002  # rad, encoder noise (std)
NOISE_QD = 0.01  # rad/s


class SimArm:
    """The physics and the robot-side bookkeeping of one episode (no sockets)."""

    def __init__(self, control_dt: float = 0.02) -> None:
        self.model = load_model()
        self.nominal = {k: getattr(self.model, k).copy() for k in ("body_mass", "body_inertia", "body_gravcomp",
                                                                   "geom_friction", "actuator_gainprm", "actuator_biasprm")}
        self.data = mujoco.MjData(self.model)
        self.dt_phys = float(self.model.opt.timestep)
        self.control_dt = control_dt
        self.nsub = int(round(control_dt / self.dt_phys))
        m = self.model
        self.robot_bodies = np.arange(m.body("base_link").id, m.body("hammer").id + 1)
        self.fric_geoms = np.array([m.geom("hammer_head").id, m.geom("nail").id])
        adr = lambda n: slice(int(m.sensor(n).adr[0]), int(m.sensor(n).adr[0] + m.sensor(n).dim[0]))  # noqa: E731
        self.s_head, self.s_force, self.s_depth = adr("head"), adr("head_nail"), adr("nail_depth")
        self.s_fail = [adr(n).start for n in ("self_contact", "world_contact", "block_contact")]
        self.s_tau = slice(adr("tau_joint_1").start, adr("tau_joint_7").stop)
        self.q_lo, self.q_hi = gen3.POSITION_LOWER.copy(), gen3.POSITION_UPPER.copy()
        self.kp = gen3.TRACKING_KP.copy()
        self.kd = gen3.TRACKING_KD.copy()
        self.rng = np.random.default_rng(0)
        self.reset((0.6, 0.0), seed=0, perturb=False)

    def reset(self, nail_xy, seed: int, perturb: bool = True) -> dict:
        m, d = self.model, self.data
        self.rng = rng = np.random.default_rng([seed, 0x53494D])
        for k, v in self.nominal.items():
            getattr(m, k)[:] = v
        mass = rng.uniform(0.9, 1.1, len(self.robot_bodies)) if perturb else np.ones(len(self.robot_bodies))
        m.body_mass[self.robot_bodies] *= mass
        m.body_inertia[self.robot_bodies] *= mass[:, None]
        m.body_gravcomp[self.robot_bodies] = 1.0 / mass  # the controller knows the nominal masses only
        fric = rng.uniform(0.5, 1.25, 2) if perturb else np.ones(2)
        m.geom_friction[self.fric_geoms, 0] = fric
        gain = rng.uniform(0.9, 1.1, 7) if perturb else np.ones(7)
        self.kp_i, self.kd_i = self.kp * gain, self.kd * gain
        m.actuator_gainprm[:7, 0] = self.kp_i
        m.actuator_biasprm[:7, 1] = -self.kp_i
        m.actuator_biasprm[:7, 2] = -self.kd_i
        self.latency_steps = int(rng.integers(1, 4)) if perturb else 1
        self.noise = (NOISE_Q, NOISE_QD) if perturb else (0.0, 0.0)
        mujoco.mj_resetData(m, d)
        d.qpos[:7] = gen3.HOME_QPOS
        d.act[:7] = gen3.HOME_QPOS
        d.mocap_pos[0] = [nail_xy[0], nail_xy[1], TABLE_Z]
        d.ctrl[7:] = 1.0  # speed governor on, as in training
        mujoco.mj_forward(m, d)
        self.line = None  # (t_end, q, v) of the command being executed
        self.queue: list[tuple[float, np.ndarray, np.ndarray]] = []
        self.violations = {"position": 0, "velocity": 0, "torque": 0, **{f"contact_{c}": 0 for c in FAILURE_CONTACTS}}
        self.impact_violations = {"position": 0, "velocity": 0, "torque": 0}  # after the first contact
        self.impact_contacts = {f"contact_{c}": 0 for c in FAILURE_CONTACTS}  # after the knock, e.g. the head on the block
        self.touched = False
        self.worst = {"velocity_ratio": 0.0, "torque_ratio": 0.0, "velocity_ratio_impact": 0.0, "torque_ratio_impact": 0.0}
        self.signals: dict[str, list] = {}
        self._period: list[np.ndarray] = []
        self.knocked = False
        self.knock_time = None
        self.t = 0.0
        self.head0 = d.sensordata[self.s_head].copy()
        self.nail = d.site_xpos[m.site("nail_head").id].copy()
        return {"mass_scale": mass.round(4).tolist(), "friction": fric.round(4).tolist(), "gain_scale": gain.round(4).tolist(),
                "latency_periods": self.latency_steps, "encoder_noise_rad": self.noise[0], "encoder_noise_rad_s": self.noise[1]}

    def command(self, now: float, q: np.ndarray, v: np.ndarray) -> None:
        """Queue a command received at physics time ``now`` (s); it applies ``latency_steps``
        control periods later."""
        if np.isfinite(q).all() and np.isfinite(v).all():
            self.queue.append((now + self.latency_steps * self.control_dt, q, v))

    def hold(self) -> None:
        """Stop request: drop queued commands, hold where the arm is."""
        self.queue.clear()
        self.line = None
        self.data.ctrl[:7] = 0.0
        self.data.act[:7] = np.clip(self.data.qpos[:7], self.q_lo, self.q_hi)

    def _apply(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """A command applied at ``t``, as HammerEnv applies its reference each control step: the
        servo set point restarts from ``q - v*dt`` and moves at ``v`` for one control period to
        ``q``, leading by ``kd/kp * v`` (velocity feedforward through the PD); then it holds."""
        d = self.data
        lead = (self.kd_i / self.kp_i) * v
        d.act[:7] = np.clip(q - v * self.control_dt + lead, self.q_lo, self.q_hi)
        d.ctrl[:7] = v
        self.line = (t + self.control_dt, q, v)

    def _servo(self, t: float) -> None:
        """At the end of a command's period with nothing newer due, keep braking along the last
        command: the controlled stop from its ``(q, v)`` (:func:`hmamp.deploy.safety.brake_step`,
        within the acceleration limit), one period at a time, then hold. A late command stream
        then never stops the arm dead (which the servo would overshoot when the stream resumes)."""
        if self.line is None or t < self.line[0] - 1e-9:
            return
        _, q, v = self.line
        v_next = brake_step(v, gen3.ACCELERATION_LIMIT, self.control_dt)
        if np.any(v_next):
            self._apply(t, q + v_next * self.control_dt, v_next)
        else:  # at rest: hold at q
            self.data.ctrl[:7] = 0.0
            self.data.act[:7] = np.clip(q, self.q_lo, self.q_hi)
            self.line = None

    def chunk(self) -> float:
        """Step CHUNK substeps, applying each command when due; returns the peak head-nail force (N).

        Times are the physics' own (``self.t``, s since the reset): a process that falls behind
        the wall clock (an overrun) slips as a whole, its servo's periods never cut short."""
        d, m = self.data, self.model
        peak = 0.0
        for _ in range(CHUNK):
            t = self.t
            if self.queue and self.queue[0][0] <= t:
                due = [c for c in self.queue if c[0] <= t]
                self.queue = self.queue[len(due):]
                self._apply(t, due[-1][1], due[-1][2])
            self._servo(t)
            mujoco.mj_step(m, d)
            self.t += self.dt_phys
            peak = max(peak, self._account())
        return peak

    def _account(self) -> float:
        d, s = self.data, self.data.sensordata
        q, qd = d.qpos[:7], d.qvel[:7]
        tau = s[self.s_tau]
        force = s[self.s_force][1:]
        f = float(np.linalg.norm(force))
        vr = float((np.abs(qd) / gen3.VELOCITY_LIMIT).max())
        tr = float((np.abs(tau) / gen3.TORQUE_LIMIT).max())
        contact = [bool(s[i] > 0) for i in self.s_fail]
        # before the first contact of any kind (the nail, or the block/table/base on a miss) the
        # motion is the servo's and the safety layer's; after it, a blow or a collision drives the
        # joints, and what follows is counted apart
        for c, hit in zip(FAILURE_CONTACTS, contact):  # as HammerEnv: a contact before the knock fails it
            (self.violations if not self.knocked else self.impact_contacts)[f"contact_{c}"] += int(hit)
        self.touched |= f > 1.0 or any(contact)  # the substep a contact starts in is the contact's
        before = not self.touched
        w = "" if before else "_impact"
        self.worst["velocity_ratio" + w] = max(self.worst["velocity_ratio" + w], vr)
        self.worst["torque_ratio" + w] = max(self.worst["torque_ratio" + w], tr)
        v = self.violations if before else self.impact_violations
        v["position"] += int(np.any(q < self.q_lo) or np.any(q > self.q_hi))
        v["velocity"] += int(vr > 1.0)
        v["torque"] += int(tr > 1.0 + 1e-9)
        if f >= 20.0 and not self.knocked:
            self.knocked, self.knock_time = True, self.t
        self._period.append(np.concatenate([force, [f], tau, qd, s[self.s_head], [s[self.s_depth.start]]]))
        if len(self._period) == self.nsub:  # one control period: the signals HammerEnv.step gives
            p = np.array(self._period)
            self._period = []
            sig = {"impulse": p[:, 0:3].sum(0) * self.dt_phys, "peak_force": p[:, 3].max(), "force_trace": p[:, 3],
                   "energy": np.abs(p[:, 4:11] * p[:, 11:18]).sum() * self.dt_phys, "torque": p[:, 4:11].mean(0),
                   "qvel": p[-1, 11:18], "peak_qvel": np.abs(p[:, 11:18]).max(0), "head_pos": p[-1, 18:21], "nail_depth": p[-1, 21]}
            for k, v in sig.items():
                self.signals.setdefault(k, []).append(np.asarray(v).tolist())
        return f

    def observe(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        d = self.data
        nq, nqd = self.noise
        return (d.qpos[:7] + self.rng.normal(0, nq, 7) if nq else d.qpos[:7].copy(),
                d.qvel[:7] + self.rng.normal(0, nqd, 7) if nqd else d.qvel[:7].copy(),
                d.sensordata[self.s_tau].copy())

    def episode(self) -> dict:
        return {"knocked": self.knocked, "knock_time": self.knock_time, "violations": dict(self.violations), "impact_violations": dict(self.impact_violations),
                "impact_contacts": dict(self.impact_contacts),
                "worst": dict(self.worst), "head_start": self.head0.tolist(), "nail": self.nail.tolist(),
                "control_dt": self.control_dt, "signals": self.signals, "sim_time": self.t}


@dataclass
class _Session:
    """What the server keeps between requests: the controller's UDP address, whether an episode
    runs, the wall time of the next chunk (monotonic s) and the chunks it fell behind by."""

    client: tuple[str, int] | None = None
    running: bool = False
    next_t: float = 0.0
    overruns: int = 0
    seq: int = 0  # the last state message's number


def _answer(req: dict, arm: SimArm, ctl: wire.JsonLines, session: _Session, perturb: bool) -> bool:
    """Answer one control request; False on ``quit``."""
    op = req.get("cmd")
    if op == "info":
        ctl.send({"name": "sim", "joint_names": list(gen3.JOINT_NAMES),
                  "position_lower": gen3.finite_or_none(gen3.POSITION_LOWER),
                  "position_upper": gen3.finite_or_none(gen3.POSITION_UPPER),
                  "velocity": gen3.VELOCITY_LIMIT.tolist(), "torque": gen3.TORQUE_LIMIT.tolist()})
    elif op == "reset":
        session.client = (wire.HOST, int(req["client_udp_port"]))
        out = arm.reset(req["nail_xy"], int(req["seed"]), perturb and bool(req.get("perturb", True)))
        session.running, session.next_t, session.overruns = True, time.monotonic(), 0
        ctl.send({"ok": True, "perturbation": out, "first_seq": session.seq + 1})
    elif op == "stop":
        arm.hold()
        ctl.send({"ok": True})
    elif op == "episode":
        ctl.send({**arm.episode(), "overruns": session.overruns})
    elif op == "quit":
        ctl.send({"ok": True})
        return False
    else:
        ctl.send({"error": f"unknown request {op!r}"})
    return True


def serve(perturb: bool = True) -> None:
    arm = SimArm()
    tcp = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    tcp.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    tcp.bind((wire.HOST, 0))
    tcp.listen(1)
    udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    udp.bind((wire.HOST, 0))
    udp.setblocking(False)
    print(json.dumps({"tcp": tcp.getsockname()[1], "udp": udp.getsockname()[1]}), flush=True)
    conn, _ = tcp.accept()
    ctl = wire.JsonLines(conn)
    session = _Session(next_t=time.monotonic())
    chunk_dt = CHUNK * arm.dt_phys
    while True:
        timeout = max(0.0, session.next_t - time.monotonic()) if session.running else 0.5
        readable, _, _ = select.select([conn, udp], [], [], timeout)
        if udp in readable:
            while True:
                try:
                    buf = udp.recv(4096)
                except BlockingIOError:
                    break
                cmd = wire.unpack_command(buf)
                if cmd is not None and session.running:
                    arm.command(arm.t, cmd[2], cmd[3])  # received now, in the physics' time
        if conn in readable:
            data = conn.recv(65536)
            if not data:
                return
            for req in ctl.lines(data):
                if not _answer(req, arm, ctl, session, perturb):
                    return
        if session.running and time.monotonic() >= session.next_t:
            force = arm.chunk()
            q, qd, tau = arm.observe()
            session.seq += 1
            if session.client is not None:
                try:
                    udp.sendto(wire.pack_state(session.seq, arm.t, q, qd, tau, force), session.client)
                except OSError:
                    pass
            session.next_t += chunk_dt
            if time.monotonic() - session.next_t > chunk_dt:  # fell behind by a whole chunk: count, keep wall time
                session.overruns += 1
                session.next_t = time.monotonic()


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m hmamp.deploy.sim_robot")
    p.add_argument("--no-perturb", action="store_true", help="nominal physics, 1 period latency, no noise")
    p.add_argument("--realtime", action="store_true", help="ask for SCHED_FIFO scheduling (as a robot controller runs)")
    args = p.parse_args(argv)
    if args.realtime:
        from hmamp.deploy.loop import request_realtime

        request_realtime()
    try:
        serve(perturb=not args.no_perturb)
    except (KeyboardInterrupt, BrokenPipeError, ConnectionError):
        pass
    return 0


if __name__ == "__main__":
    sys.exit(main())
