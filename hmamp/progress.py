"""Progress bars for long work (tqdm, on stderr)."""

from __future__ import annotations

from tqdm import tqdm


def bar(total: int | None, desc: str, unit: str = "it", disable: bool = False) -> tqdm:
    return tqdm(total=total, desc=desc, unit=unit, dynamic_ncols=True, disable=disable, leave=False)
