"""Offscreen rendering with MuJoCo's renderer (``MUJOCO_GL=egl``, falling back to ``osmesa``)."""

from __future__ import annotations

import os
from pathlib import Path

import imageio_ffmpeg
import mujoco
import numpy as np

from hmamp.errors import UserError
from hmamp.fileio import atomic_path

WIDTH, HEIGHT = 640, 480


def _renderer(model: mujoco.MjModel, width: int = WIDTH, height: int = HEIGHT) -> mujoco.Renderer:
    os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        return mujoco.Renderer(model, height, width)
    except Exception as first:  # noqa: BLE001 - GL back ends fail in many ways
        raise UserError(f"no OpenGL for offscreen rendering ({type(first).__name__}: {str(first).splitlines()[0] if str(first) else ''}); "
                        "install libegl1 or libosmesa6 and set MUJOCO_GL=egl or osmesa", f"MUJOCO_GL={os.environ.get('MUJOCO_GL')}") from None


def frame(env, index: int = 0, renderer: mujoco.Renderer | None = None, camera: str = "side"):
    """An RGB frame (H, W, 3) uint8 of env ``index`` of an ArmEnv; returns (image, renderer)."""
    be = env.backend
    model = be.models[index]
    renderer = renderer or _renderer(model)
    data = mujoco.MjData(model)
    data.qpos[:] = be.qpos[index]
    _place_mocap(model, data)
    mujoco.mj_forward(model, data)
    renderer.update_scene(data, camera=camera)
    return renderer.render(), renderer


def _place_mocap(model: mujoco.MjModel, data: mujoco.MjData, mocap_pos: np.ndarray | None = None) -> None:
    """The scene's mocap bodies where the model has them, the first at ``mocap_pos`` (3,) m if given."""
    for body in np.flatnonzero(model.body_mocapid >= 0):
        data.mocap_pos[model.body_mocapid[body]] = model.body_pos[body]
    if mocap_pos is not None:
        data.mocap_pos[0] = mocap_pos


def render_episode(env_or_model, qpos_sequence: np.ndarray, path: str | Path, fps: int = 50,
                   mocap_pos: np.ndarray | None = None, camera: str = "side") -> Path:
    """Write an MP4 of joint configurations ``qpos_sequence`` (T, 7 or nq) of the scene.

    ``env_or_model`` is an ArmEnv (its env 0's model) or an MjModel; ``mocap_pos`` (3,) m places
    the task's first mocap body (default: where the model has it; an env's model holds where its
    episode put the task's objects)."""
    model = env_or_model.backend.models[0] if hasattr(env_or_model, "backend") else env_or_model
    qpos_sequence = np.asarray(qpos_sequence, np.float64)
    if qpos_sequence.ndim != 2 or qpos_sequence.shape[1] not in (7, model.nq):
        raise UserError(f"qpos_sequence must be (T, 7) or (T, {model.nq}), got {qpos_sequence.shape}", "render_episode")
    renderer = _renderer(model)
    data = mujoco.MjData(model)
    _place_mocap(model, data, mocap_pos)
    path = Path(path)
    with atomic_path(path) as tmp:
        writer = imageio_ffmpeg.write_frames(str(tmp), (WIDTH, HEIGHT), fps=fps, macro_block_size=1, output_params=["-f", "mp4"])
        writer.send(None)
        try:
            for q in qpos_sequence:
                data.qpos[: len(q)] = q
                mujoco.mj_forward(model, data)
                renderer.update_scene(data, camera=camera)
                writer.send(np.ascontiguousarray(renderer.render()))
        finally:
            writer.close()
            renderer.close()
    return path
