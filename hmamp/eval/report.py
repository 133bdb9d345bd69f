"""``hmamp report``: the comparison table beside the authors' Table I, five figures, videos.

Everything is written into a temporary folder beside ``out`` and renamed into place at the end,
so an interrupted report leaves the previous one (or none), never half of one.

Figures (PNG, matplotlib Agg):
  (a) ``training_rewards.png``  reach (distance) reward and knock-force reward per iteration
  (b) ``discriminator.png``     discriminator loss and gradient penalty per iteration
  (c) ``head_paths.png``        hammer-head paths of each method and the human clips, strike plane x-z
  (d) ``nail_force.png``        nail force over time around the knock
  (e) ``blow.png``              the blow at substep resolution, the impact phase marked
"""

from __future__ import annotations

import dataclasses
import html
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any, Sequence

import mujoco
import numpy as np

from hmamp.errors import UserError
from hmamp.fileio import ensure_writable_dir
from hmamp.eval import evaluate as ev
from hmamp.eval.evaluate import METRIC_ROWS
from hmamp.eval.figures import METHOD_LABEL, METHOD_ORDER, fig_blow, fig_curves, fig_head_paths, fig_nail_force, ordered
from hmamp.sim.env_config import EnvConfig

# SPEC section 8: the authors' Table I, in their units (only ratios carry over).
from hmamp.tasks import make_env
AUTHORS_TABLE = {
    "knock_impulse": {"hmamp": 4238.0, "dppcp": 2351.0, "rl-noamp": 2507.0},
    "efficiency": {"hmamp": 1.56, "dppcp": 1.34, "rl-noamp": 1.26},
    "vertical_ratio": {"hmamp": 0.99, "dppcp": 0.99, "rl-noamp": 0.91},
    "frechet": {"hmamp": 0.29, "dppcp": 0.88, "rl-noamp": 1.36},
}
# (our metric, label, display unit, scale, the paper's row it is set against or None)
TABLE_ROWS = (
    ("impact_impulse", "knock impulse: the impact", "N·s", 1.0, "knock_impulse"),
    ("contact_impulse", "knock impulse: whole contact (≤20 ms)", "N·s", 1.0, "knock_impulse"),
    ("peak_force", "peak nail force", "N", 1.0, None),
    ("depth_per_blow", "nail depth per blow", "mm", 1000.0, None),
    ("impact_speed", "head speed at contact", "m/s", 1.0, None),
    ("efficiency", "energy efficiency I_impact / E_positive", "s/m", 1.0, "efficiency"),
    ("efficiency_signed", "energy efficiency I_impact / E_signed (paper's E)", "s/m", 1.0, "efficiency"),
    ("vertical_ratio", "vertical force ratio", "", 1.0, "vertical_ratio"),
    ("frechet", "Fréchet distance", "m", 1.0, "frechet"),
)

def load_eval(path: str | Path) -> dict[str, Any]:
    """Read one ``hmamp evaluate --json`` file (data only; a bad file is a UserError)."""
    p = Path(path)
    try:
        doc = json.loads(p.read_text())
    except FileNotFoundError:
        raise UserError("evaluation file not found", str(p)) from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise UserError(f"cannot read evaluation file: {e}", str(p)) from None
    if not isinstance(doc, dict) or doc.get("format") != "hmamp-eval" or "summary" not in doc:
        raise UserError("not an hmamp evaluation file (write one with hmamp evaluate --json)", str(p))
    return doc


def _num(v: Any) -> float:
    return float(v) if isinstance(v, (int, float)) and v is not None else float("nan")


def _fmt(v: float, digits: int = 3) -> str:
    if not math.isfinite(v):
        return "–"
    return f"{v:.{digits}g}" if abs(v) < 1000 else f"{v:.0f}"


def table_i(evals: Sequence[dict]) -> list[list[str]]:
    """Table I's layout, each method's column ours beside the paper's: ``value (x ratio to DPPCP)``."""
    by = {e["method"]: e for e in evals}
    methods = [m for m in METHOD_ORDER if m in by or m in AUTHORS_TABLE["frechet"]]
    header = ["metric"]
    for m in methods:
        header += [f"{METHOD_LABEL[m]} ours", f"{METHOD_LABEL[m]} paper"]
    rows = [header]
    for key, label, unit, scale, paper_key in TABLE_ROWS:
        row = [f"{label} ({unit})" if unit else label]
        base = _num(by["dppcp"]["summary"].get(key, {}).get("mean")) if "dppcp" in by else float("nan")
        paper = AUTHORS_TABLE.get(paper_key, {})
        for m in methods:
            if m in by:
                s = by[m]["summary"].get(key, {"mean": None, "ci95": None})
                mean, ci = _num(s["mean"]), _num(s["ci95"])
                cell = _fmt(mean * scale) + (f" ± {_fmt(ci * scale, 2)}" if math.isfinite(ci) else "")
                if math.isfinite(base) and base != 0 and math.isfinite(mean):
                    cell += f" (×{mean / base:.2f})"
            else:
                cell = "not evaluated"
            row += [cell, f"{_fmt(paper[m])} (×{paper[m] / paper['dppcp']:.2f})" if m in paper else "–"]
        rows.append(row)
    return rows


def full_table(evals: Sequence[dict]) -> list[list[str]]:
    """Every metric of every method, mean ± 95 % CI (display units)."""
    rows = [["metric", "unit"] + [METHOD_LABEL.get(e["method"], e["method"]) for e in evals]]
    for key, label, unit, scale in METRIC_ROWS:
        row = [label, unit]
        for e in evals:
            s = e["summary"].get(key, {"mean": None, "ci95": None, "n": 0})
            mean, ci = _num(s["mean"]) * scale, _num(s["ci95"]) * scale
            row.append(_fmt(mean) + (f" ± {_fmt(ci, 2)}" if math.isfinite(ci) else "") + f" (n={s['n']})")
        rows.append(row)
    return rows


def markdown_table(rows: list[list[str]]) -> str:
    out = ["| " + " | ".join(rows[0]) + " |", "|" + "---|" * len(rows[0])]
    out += ["| " + " | ".join(r) + " |" for r in rows[1:]]
    return "\n".join(out)


def html_table(rows: list[list[str]]) -> str:
    head = "".join(f"<th>{html.escape(c)}</th>" for c in rows[0])
    body = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>" for r in rows[1:])
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _page(evals: Sequence[dict], runs: Sequence[str | Path], videos: dict[str, str], notes: list[str]) -> tuple[str, str]:
    t1 = table_i(evals)
    full = full_table(evals)
    settings = [
        f"* {METHOD_LABEL.get(e['method'], e['method'])}: {e['trials']} trials, seed {e['seed']}, source `{e['source']}`, env {json.dumps(e.get('env', {}))}"
        for e in evals
    ]
    figs = [
        ("(a) training curves: reach (distance) reward and knock-force reward", "training_rewards.png"),
        ("(b) discriminator loss and gradient penalty", "discriminator.png"),
        ("(c) hammer-head paths against the human clips, strike plane", "head_paths.png"),
        ("(d) nail force over time at the knock", "nail_force.png"),
        ("(e) the blow: nail force at every 2 ms physics substep from first contact, impact phase shaded", "blow.png"),
    ]
    md = ["# HMAMP evaluation report", ""]
    md += ["## Table I, ours beside the authors'", "",
           "Units differ from the paper's (theirs are not SI): compare the ratios to DPPCP (×) in brackets.", "",
           markdown_table(t1), "", "## Every metric (mean ± 95 % CI over trials)", "", markdown_table(full), ""]
    md += ["Trials:", "", *settings, ""]
    if runs:
        md += ["Training runs: " + ", ".join(f"`{r}`" for r in runs), ""]
    md += [n for n in notes] + ([""] if notes else [])
    md += ["## Figures", ""]
    for title, f in figs:
        md += [f"### {title}", "", f"![{title}]({f})", ""]
    if videos:
        md += ["## Videos", ""] + [f"* [{METHOD_LABEL.get(m, m)}]({v})" for m, v in videos.items()] + [""]

    h = ["<!doctype html><html><head><meta charset='utf-8'><title>HMAMP evaluation report</title>",
         "<style>body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em}"
         "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #ccc;padding:3px 8px;text-align:right}"
         "td:first-child,th:first-child{text-align:left}img{max-width:100%}video{max-width:48%;margin:4px}</style></head><body>",
         "<h1>HMAMP evaluation report</h1><h2>Table I, ours beside the authors'</h2>",
         "<p>Units differ from the paper's (theirs are not SI): compare the ratios to DPPCP (×) in brackets.</p>", html_table(t1),
         "<h2>Every metric (mean ± 95 % CI over trials)</h2>", html_table(full), "<ul>"]
    h += [f"<li>{html.escape(s[2:])}</li>" for s in settings] + ["</ul>"]
    h += [f"<p>{html.escape(n)}</p>" for n in notes]
    h += ["<h2>Figures</h2>"] + [f"<h3>{html.escape(t)}</h3><img src='{f}' alt='{html.escape(t)}'>" for t, f in figs]
    if videos:
        h += ["<h2>Videos</h2>"] + [
            f"<figure style='display:inline-block'><video src='{v}' controls loop muted></video><figcaption>{html.escape(METHOD_LABEL.get(m, m))}</figcaption></figure>"
            for m, v in videos.items()
        ]
    h += ["</body></html>"]
    return "\n".join(md) + "\n", "\n".join(h) + "\n"


def check_report_folder(out: Path) -> Path:
    """Refuse ``out`` unless it is new, empty or a previous report; return its (writable) parent."""
    if out.exists() and not (out.is_dir() and (not any(out.iterdir()) or (out / "index.md").is_file())):
        raise UserError("exists and is not a previous report; choose another folder", str(out))
    return ensure_writable_dir(out.resolve().parent)


def write_report(
    runs: Sequence[str | Path],
    out: str | Path,
    eval_files: Sequence[str | Path] = (),
    evals: Sequence[dict] | None = None,
    videos: bool = True,
    notes: Sequence[str] = (),
) -> Path:
    """Write ``out/index.md``, ``out/index.html``, the PNGs and (``videos``) one MP4 per method."""
    for r in runs:
        if not Path(r).is_dir():
            raise UserError("run folder not found", str(r))
    docs = ordered(list(evals or []) + [load_eval(p) for p in eval_files])
    if not docs:
        raise UserError("nothing to report: give evaluation files", "--eval")
    out = Path(out)
    parent = check_report_folder(out)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=parent))
    try:
        fig_curves(runs, ("reach", "force"), ("reach (distance) reward", "knock-force reward"), tmp / "training_rewards.png")
        fig_curves(runs, ("disc_loss", "grad_pen"), ("discriminator loss", "gradient penalty"), tmp / "discriminator.png")
        fig_head_paths(docs, tmp / "head_paths.png")
        fig_nail_force(docs, tmp / "nail_force.png")
        fig_blow(docs, tmp / "blow.png")
        for e in docs:
            (tmp / f"eval_{e['method']}.json").write_text(json.dumps(e) + "\n")
        made: dict[str, str] = {}
        page_notes = list(notes)
        if videos:
            for e in docs:
                name = f"{e['method']}.mp4"
                why = render_video(tmp / f"eval_{e['method']}.json", tmp / name)
                if why is None:
                    made[e["method"]] = name
                else:
                    page_notes.append(f"No video for {METHOD_LABEL.get(e['method'], e['method'])}: {why}.")
        md, page = _page(docs, runs, made, page_notes)
        (tmp / "index.md").write_text(md)
        (tmp / "index.html").write_text(page)
        os.chmod(tmp, 0o755)
        if out.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old.", dir=parent))
            os.replace(out, old / out.name)
            os.replace(tmp, out)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, out)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return out


# ------------------------------------------------------------------------------------------ video


def strike_video(doc: dict, path: Path, size: tuple[int, int] = (480, 360), tail_s: float = 0.4) -> str | None:
    """Replay the first trial of an evaluation in one environment and write it as an MP4.

    Returns None on success, else why there is no video (no GL, no ffmpeg, no controller).
    """
    try:
        import imageio_ffmpeg  # optional here: without it the report says so instead of a video
    except ImportError as e:
        return f"missing {e.name}"

    if not doc.get("per_trial"):
        return "no trials"
    env_keys = {f.name for f in dataclasses.fields(EnvConfig)}
    settings = {k: v for k, v in doc.get("env", {}).items() if k in env_keys}
    env = make_env(dataclasses.replace(EnvConfig(), **{**settings, "num_envs": 1}))
    try:
        policy = None if doc["method"] == "dppcp" else doc.get("source")
        controller, _ = ev.make_controller(doc["method"], env.obs_layout, policy=policy)
    except UserError as e:
        return e.line()
    first = doc["per_trial"][0]
    obs = env.reset(seed=int(doc.get("seed", 0)), placement=np.array([[first[k] for k in env.PLACEMENT]]))
    controller.reset(env)
    try:
        renderer = mujoco.Renderer(env.model, height=size[1], width=size[0])
    except Exception as e:  # no OpenGL context on this machine
        return f"no offscreen OpenGL ({type(e).__name__}: {str(e)[:80]}); set MUJOCO_GL=egl or osmesa"
    data = mujoco.MjData(env.model)
    camera = mujoco.MjvCamera()
    camera.lookat[:] = [first["nail_x"] * 0.6, first["nail_y"] * 0.5, 0.05]
    camera.distance, camera.azimuth, camera.elevation = 1.6, 120.0, -15.0
    fps = int(round(1.0 / env.cfg.control_dt))
    frames: list[np.ndarray] = []

    def grab() -> None:
        be = env.backend
        mujoco.mj_setState(be.models[0], data, be._state[0], be._spec)
        model = be.models[0]
        for b in np.flatnonzero(model.body_mocapid >= 0):
            data.mocap_pos[model.body_mocapid[b]] = model.body_pos[b]
        mujoco.mj_forward(model, data)
        renderer.update_scene(data, camera)
        frames.append(renderer.render().copy())

    grab()
    for _ in range(env.cfg.episode_steps):
        obs, _, term, trunc, _ = env.step(controller.act(obs, env))
        if term[0] or trunc[0]:
            break  # the env has auto-reset: keep the last pre-reset frame
        grab()
    frames += [frames[-1]] * int(tail_s * fps)
    renderer.close()
    writer = imageio_ffmpeg.write_frames(str(path), size, fps=fps, quality=6, macro_block_size=8)
    writer.send(None)
    for f in frames:
        writer.send(np.ascontiguousarray(f))
    writer.close()
    return None


def render_video(eval_json: Path, mp4: Path) -> str | None:
    """:func:`strike_video` of an evaluation file; None on success, else why there is no video.

    MuJoCo picks its OpenGL platform when it is first imported. If this process's MuJoCo has no
    offscreen context (imported without ``MUJOCO_GL``, so it tried a window system), the video
    is made in a fresh Python process with ``MUJOCO_GL=egl``.
    """
    if "mujoco" not in sys.modules:
        os.environ.setdefault("MUJOCO_GL", "egl")
    why = strike_video(json.loads(Path(eval_json).read_text()), Path(mp4))
    if why is None or not why.startswith("no offscreen OpenGL"):
        return why
    env = {**os.environ, "MUJOCO_GL": "egl"}
    cmd = [sys.executable, "-m", "hmamp.eval.report", str(eval_json), str(mp4)]
    done = subprocess.run(cmd, env=env, capture_output=True, text=True)
    if done.returncode != 0:
        lines = (done.stderr or done.stdout).strip().splitlines()
        return lines[-1][:200] if lines else f"renderer exited with {done.returncode}"
    return done.stdout.strip() or None


if __name__ == "__main__":  # python -m hmamp.eval.report EVAL_JSON OUT_MP4 (used by render_video)
    reason = strike_video(json.loads(Path(sys.argv[1]).read_text()), Path(sys.argv[2]))
    if reason:
        print(reason)
