"""The report's figures: training curves from ``metrics.csv``, head paths, the nail force.

Each function draws one PNG with matplotlib (Agg backend) from evaluation documents
(``hmamp evaluate --json``) or run folders.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from hmamp.learn.logger import read_metrics

METHOD_ORDER = ("hmamp", "clone", "dppcp", "rl-noamp")
METHOD_LABEL = {"hmamp": "HMAMP", "clone": "HMAMP+clone", "dppcp": "DPPCP", "rl-noamp": "RL-noAMP"}
METHOD_COLOR = {"hmamp": "tab:blue", "clone": "tab:purple", "dppcp": "tab:orange", "rl-noamp": "tab:green"}


def ordered(evals: Sequence[dict]) -> list[dict]:
    """Evaluation documents in the report's method order."""
    rank = {m: i for i, m in enumerate(METHOD_ORDER)}
    return sorted(evals, key=lambda e: rank.get(e["method"], len(rank)))


# metrics.csv columns of the trainer, matched by name fragments (first match wins).
CURVE_COLUMNS = {
    "iteration": ("iteration", "iter", "step"),
    "reach": ("reward/distance", "reward/reach", "reach", "distance"),
    "force": ("reward/force", "knock_force", "force"),
    "disc_loss": ("amp/disc_loss", "disc_loss", "discriminator_loss", "amp_loss"),
    "grad_pen": ("amp/grad_penalty", "grad_penalty", "gradient_penalty", "grad_pen"),
}


def find_column(cols: dict[str, np.ndarray], role: str) -> str | None:
    names = list(cols)
    for frag in CURVE_COLUMNS[role]:
        for n in names:
            if n.lower() == frag:
                return n
    for frag in CURVE_COLUMNS[role]:
        for n in names:
            if frag in n.lower():
                return n
    return None




def _plt():
    import matplotlib  # optional: matplotlib, only for the report's figures

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # optional, as above (after the Agg backend is chosen)

    return plt


def _no_data(ax, text: str) -> None:
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, color="0.4")
    ax.set_xticks([])
    ax.set_yticks([])


def fig_curves(runs: Sequence[str | Path], roles: tuple[str, str], titles: tuple[str, str], path: Path) -> None:
    """Two panels of training curves (``roles`` of CURVE_COLUMNS) over the runs' iterations."""
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    logs = [(Path(r).name, read_metrics(r)) for r in runs]
    for ax, role, title in zip(axes, roles, titles):
        drawn = False
        for name, cols in logs:
            if cols is None:
                continue
            col = find_column(cols, role)
            if col is None:
                continue
            it_col = find_column(cols, "iteration")
            x = cols[it_col] if it_col else np.arange(len(cols[col]))
            ax.plot(x, cols[col], label=f"{name} ({col})")
            drawn = True
        ax.set_title(title)
        if drawn:
            ax.set_xlabel("iteration")
            ax.legend(fontsize=7)
            ax.grid(alpha=0.3)
        else:
            _no_data(ax, "no training log" if not any(c is not None for _, c in logs) else f"no {role} column in metrics.csv")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def fig_head_paths(evals: Sequence[dict], path: Path, max_paths: int = 10) -> None:
    """(c) Head paths in the strike plane (x forward toward the nail, z up), nail head at (0, 0)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    humans = next((e.get("human_paths") for e in evals if e.get("human_paths")), None) or []
    for i, h in enumerate(humans):
        h = np.asarray(h)
        ax.plot(h[:, 0], h[:, 2], color="k", lw=2, alpha=0.6, label="human clips" if i == 0 else None)
    for e in evals:
        color = METHOD_COLOR.get(e["method"], None)
        for i, tr in enumerate(e.get("traces", [])[:max_paths]):
            p = np.asarray(tr["head_path"])
            if p.size:
                ax.plot(p[:, 0], p[:, 2], color=color, alpha=0.5, lw=1, label=METHOD_LABEL.get(e["method"], e["method"]) if i == 0 else None)
    ax.plot([0], [0], "kv", ms=9, label="nail head")
    ax.set_xlabel("x in the strike plane, m (toward the nail)")
    ax.set_ylabel("z above the nail head, m")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("hammer-head paths to the knock")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def fig_nail_force(evals: Sequence[dict], path: Path) -> None:
    """(d) Nail force per control step up to the knock: step-mean |F| and peak |F|, mean over the
    trials that touched the nail. The impact lasts a few ms inside one 20 ms step, so each bar
    spans the control step it was measured in."""
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6), sharex=True)
    drawn = False
    for e in evals:
        color = METHOD_COLOR.get(e["method"], None)
        series: dict[float, list[tuple[float, float]]] = {}
        for tr in e.get("traces", []):
            if not tr["force_peak"] or max(tr["force_peak"]) <= 0:
                continue  # never touched the nail
            for t, fm, fp in zip(tr["force_t"], tr["force_mean"], tr["force_peak"]):
                series.setdefault(round(t, 4), []).append((float(np.linalg.norm(fm)), float(fp)))
        if not series:
            continue
        ts = np.array(sorted(series))
        dt = float(np.min(np.diff(ts))) if len(ts) > 1 else 0.02
        edges = np.append(ts - dt, ts[-1])
        mean = np.array([np.mean([v[0] for v in series[t]]) for t in ts])
        peak = np.array([np.mean([v[1] for v in series[t]]) for t in ts])
        label = METHOD_LABEL.get(e["method"], e["method"])
        axes[0].stairs(mean, edges, color=color, label=label, lw=1.5)
        axes[1].stairs(peak, edges, color=color, label=label, lw=1.5)
        drawn = True
    axes[0].set_title("step-mean nail force |∫F dt| / dt")
    axes[1].set_title("peak nail force within the step")
    for ax in axes:
        ax.set_xlabel("time to the end of the knock step, s")
        ax.set_ylabel("N")
        ax.grid(alpha=0.3)
        if drawn:
            ax.legend(fontsize=8)
        else:
            _no_data(ax, "no knocks in the evaluation traces")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ----------------------------------------------------------------------------------------- report


def fig_blow(evals: Sequence[dict], path: Path, max_trials: int = 5) -> None:
    """(e) The blow at physics-substep resolution: ``|F|`` on the nail against the time from the
    blow's first contact, one panel per method, up to ``max_trials`` trials each; the shaded span
    is each trial's impact phase (:mod:`hmamp.tasks.hammer.blows`), the rest of the contact is pressing."""
    plt = _plt()
    evals = [e for e in evals if any(tr.get("blow_t") for tr in e.get("traces", []))]
    fig, axes = plt.subplots(1, max(len(evals), 1), figsize=(3.6 * max(len(evals), 1), 3.4), sharey=True, squeeze=False)
    for ax, e in zip(axes[0], evals):
        color = METHOD_COLOR.get(e["method"], None)
        shown = [tr for tr in e["traces"] if tr.get("blow_t")][:max_trials]
        for tr in shown:
            t = np.asarray(tr["blow_t"]) * 1000.0  # each substep's end, ms
            ax.plot(t, tr["blow_force"], color=color, lw=1, alpha=0.8, drawstyle="steps-pre")
            impact = tr.get("impact_duration") or 0.0
            if impact > 0:
                ax.axvspan(0.0, impact * 1000.0, color=color, alpha=0.08)  # from the first contact substep's start
        ax.set_title(METHOD_LABEL.get(e["method"], e["method"]))
        ax.set_xlabel("time from first contact, ms")
        ax.set_xlim(-5, 25)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("nail force |F|, N (shaded: impact)")
    if not evals:
        _no_data(axes[0][0], "no blows in the evaluation traces")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
