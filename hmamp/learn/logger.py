"""Training logs: episode statistics, TensorBoard events and ``metrics.csv`` (written and read).

``metrics.csv`` holds the same scalars as the TensorBoard events, one row per iteration, so that
curves can be drawn without TensorBoard (``hmamp report`` reads it with :func:`read_metrics`).
"""

from __future__ import annotations

import csv
import io
import math
from collections import deque
from pathlib import Path

import numpy as np

from hmamp.fileio import write_text

METRICS_FILE = "metrics.csv"


class EpisodeStats:
    """Per-episode sums of the reward terms, length, success and failure causes; the means over
    the last ``max(100, num_envs)`` episodes that ended."""

    def __init__(self, num_envs: int) -> None:
        self.num_envs = num_envs
        self._terms: dict[str, np.ndarray] = {}
        self._length = np.zeros(num_envs, np.int64)
        self._recent: deque[dict[str, float]] = deque(maxlen=max(100, num_envs))

    def add(self, info: dict, done: np.ndarray, style: np.ndarray | None = None) -> None:
        """One control step's ``info`` (``HammerEnv.step``), ``done`` and style reward paid (N,)."""
        terms = dict(info.get("reward_terms", {}))
        if style is not None:
            terms["style"] = style
        for name, value in terms.items():
            acc = self._terms.setdefault(name, np.zeros(self.num_envs))
            acc += np.asarray(value, dtype=np.float64)
        self._length += 1
        for i in np.flatnonzero(done):
            ep = {f"episode/{k}": float(v[i]) for k, v in self._terms.items()}
            ep["episode/length"] = float(self._length[i])
            ep["episode/success"] = float(bool(info.get("success", np.zeros(self.num_envs, bool))[i]))
            if "failure" in info:
                ep["episode/failure"] = float(bool(info["failure"][i]))
            for kind, hit in info.get("failure_contacts", {}).items():
                ep[f"episode/failure_{kind}"] = float(bool(hit[i]))
            self._recent.append(ep)
            for v in self._terms.values():
                v[i] = 0.0
            self._length[i] = 0

    def restart(self) -> None:
        """Forget the episodes in flight (the envs were reset)."""
        self._length[:] = 0
        for v in self._terms.values():
            v[:] = 0.0

    def means(self) -> dict[str, float]:
        keys = sorted({k for ep in self._recent for k in ep})
        return {k: float(np.mean([ep[k] for ep in self._recent if k in ep])) for k in keys}


class RunLogger:
    """TensorBoard events and ``metrics.csv`` in a run folder, from iteration ``start`` on (rows
    and events a killed session wrote past its checkpoint are dropped)."""

    def __init__(self, run_dir: Path, start: int) -> None:
        from torch.utils.tensorboard import SummaryWriter  # optional: TensorBoard, only while training

        self.writer = SummaryWriter(log_dir=str(run_dir), purge_step=start)
        self.csv = MetricsCSV(run_dir / METRICS_FILE, keep_until=start - 1)

    def log(self, stats: dict[str, float], iteration: int) -> None:
        for k, v in stats.items():
            if k != "iteration" and isinstance(v, (int, float)) and math.isfinite(v):
                self.writer.add_scalar(k, v, iteration)
        self.csv.append(stats)

    def close(self) -> None:
        self.writer.flush()


class MetricsCSV:
    """``metrics.csv``: one row of scalars per iteration, for plots without TensorBoard.

    Rows are appended; when a row brings new columns (episode statistics appear once the first
    episodes end) the file is rewritten atomically with the wider header. Opening it keeps only
    the rows of iterations ``<= keep_until`` (a killed session may have logged past its checkpoint;
    a line cut by the kill is dropped).
    """

    def __init__(self, path: Path, keep_until: int) -> None:
        self.path = path
        self.rows: list[dict[str, str]] = []
        self.columns: list[str] = []
        if path.exists():
            with open(path, newline="") as f:
                reader = csv.DictReader(f)
                self.columns = list(reader.fieldnames or [])
                for row in reader:
                    try:
                        it = int(float(row.get("iteration") or "nan"))
                    except ValueError:
                        continue
                    if it <= keep_until and None not in row.values():
                        self.rows.append(row)
            self._rewrite()

    def append(self, stats: dict[str, float]) -> None:
        row = {k: repr(float(v)) if isinstance(v, float) else str(v) for k, v in stats.items()}
        self.rows.append(row)
        new = [k for k in row if k not in self.columns]
        if new or not self.path.exists():
            self.columns = (["iteration"] if "iteration" not in self.columns else []) + self.columns
            self.columns += [k for k in new if k not in self.columns]
            self._rewrite()
        else:
            with open(self.path, "a", newline="") as f:
                csv.DictWriter(f, self.columns, restval="").writerow(row)

    def _rewrite(self) -> None:
        buf = io.StringIO()
        writer = csv.DictWriter(buf, self.columns, restval="")
        writer.writeheader()
        writer.writerows(self.rows)
        write_text(self.path, buf.getvalue())


def read_metrics(run_dir: str | Path) -> dict[str, np.ndarray] | None:
    """A run's ``metrics.csv`` as named float columns (blank cells NaN); None when there is none."""
    p = Path(run_dir) / METRICS_FILE
    if not p.is_file():
        return None
    with open(p, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        return None
    cols: dict[str, np.ndarray] = {}
    for name in rows[0]:
        vals = []
        for r in rows:
            try:
                vals.append(float(r.get(name) or "nan"))
            except ValueError:
                vals.append(float("nan"))
        cols[name] = np.asarray(vals)
    return cols
