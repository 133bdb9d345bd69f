"""Run an exported policy with onnxruntime alone (no torch at deploy time)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hmamp.deploy.sidecar import load_sidecar
from hmamp.errors import UserError


def session(model: bytes):
    """An onnxruntime CPU session of ``model`` on one thread (a 50 Hz loop needs no more)."""
    try:
        import onnxruntime as ort  # optional: onnxruntime (heavy; without it the UserError below)
    except ImportError:
        raise UserError("onnxruntime is not installed: pip install onnxruntime", "deploy") from None
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    opts.inter_op_num_threads = 1
    opts.log_severity_level = 3
    try:
        return ort.InferenceSession(model, sess_options=opts, providers=["CPUExecutionProvider"])
    except Exception as e:  # onnxruntime raises its own types for a bad model
        raise UserError(f"cannot load the ONNX model: {str(e).splitlines()[0][:160]}", "policy") from None


class OnnxPolicy:
    """``policy.onnx`` + its sidecar: ``act(obs (obs_dim,)) -> action (action_dim,)`` float32."""

    def __init__(self, path: str | Path) -> None:
        model, self.meta = load_sidecar(path)
        self.sess = session(model)
        self.obs_dim = int(self.meta["observation"]["dim"])
        self.action_dim = int(self.meta["action"]["dim"])
        self.input = self.meta["model"]["input"]
        self.output = self.meta["model"]["output"]
        shape = self.sess.get_inputs()[0].shape
        if shape[-1] != self.obs_dim:
            raise UserError(f"ONNX input has {shape[-1]} values, the sidecar says {self.obs_dim}", str(path))

    def act(self, obs: np.ndarray) -> np.ndarray:
        x = np.asarray(obs, np.float32).reshape(1, self.obs_dim)
        return self.sess.run([self.output], {self.input: x})[0][0]
