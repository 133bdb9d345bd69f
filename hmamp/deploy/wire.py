"""The sim robot's wire format (127.0.0.1 only): fixed binary UDP datagrams, JSON lines on TCP.

Like Kinova's arm (TCP 10000 for configuration, UDP 10001 for the real-time cycle) the sim robot
takes commands and streams state over UDP and answers control requests over TCP. Nothing is
unpickled: datagrams are ``struct``-packed floats, control messages JSON.
"""

from __future__ import annotations

import json
import socket
import struct

import numpy as np

HOST = "127.0.0.1"
COMMAND = struct.Struct("<4sQd7d7d")  # b"HCMD", seq, sent (s), q (rad), v (rad/s)
STATE = struct.Struct("<4sQd7d7d7dd")  # b"HSTA", seq, sim time (s), q, qd, tau (N*m), peak force (N)


def pack_command(seq: int, sent: float, q: np.ndarray, v: np.ndarray) -> bytes:
    return COMMAND.pack(b"HCMD", seq, sent, *np.asarray(q, float), *np.asarray(v, float))


def unpack_command(buf: bytes):
    """``(seq, sent, q, v)`` or None for a datagram that is not a command."""
    if len(buf) != COMMAND.size:
        return None
    tag, seq, sent, *vals = COMMAND.unpack(buf)
    if tag != b"HCMD":
        return None
    return seq, sent, np.array(vals[:7]), np.array(vals[7:14])


def pack_state(seq: int, t: float, q, qd, tau, force: float) -> bytes:
    return STATE.pack(b"HSTA", seq, t, *np.asarray(q, float), *np.asarray(qd, float), *np.asarray(tau, float), float(force))


def unpack_state(buf: bytes):
    """``(seq, t, q, qd, tau, force)`` or None."""
    if len(buf) != STATE.size:
        return None
    tag, seq, t, *vals = STATE.unpack(buf)
    if tag != b"HSTA":
        return None
    return seq, t, np.array(vals[:7]), np.array(vals[7:14]), np.array(vals[14:21]), vals[21]


class JsonLines:
    """Request/response JSON lines over a connected TCP socket."""

    def __init__(self, sock: socket.socket) -> None:
        self.sock = sock
        self.buf = b""

    def send(self, obj) -> None:
        self.sock.sendall((json.dumps(obj) + "\n").encode())

    def lines(self, data: bytes) -> list[dict]:
        self.buf += data
        out = []
        while b"\n" in self.buf:
            line, self.buf = self.buf.split(b"\n", 1)
            if line.strip():
                out.append(json.loads(line))
        return out

    def recv(self, timeout: float) -> dict:
        self.sock.settimeout(timeout)
        while True:
            got = self.lines(b"")
            if got:
                return got[0]
            data = self.sock.recv(65536)
            if not data:
                raise ConnectionError("connection closed")
            self.buf += data
