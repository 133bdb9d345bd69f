"""Argument types and checks the commands share: each turns bad input into one UserError line."""

from __future__ import annotations

import math
from pathlib import Path

from hmamp.errors import UserError
from hmamp.fileio import ensure_writable_dir


def positive_int(name: str):
    """An argparse type: a whole number >= 1 for option ``name``."""
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise UserError(f"expected a whole number, got {text!r}", name) from None
        if v < 1:
            raise UserError(f"must be at least 1, got {v}", name)
        return v

    return parse


def finite_float(name: str, minimum: float | None = None):
    """An argparse type: a finite number for option ``name``, at least ``minimum`` if given."""
    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise UserError(f"expected a number, got {text!r}", name) from None
        if not math.isfinite(v):
            raise UserError(f"must be finite, got {text}", name)
        if minimum is not None and v < minimum:
            raise UserError(f"must be at least {minimum:g}, got {text}", name)
        return v

    return parse


def check_output_file(path: str | None, option: str) -> None:
    """Fail before any work when an output file's folder cannot be created or written."""
    if path is None:
        return
    p = Path(path)
    if p.is_dir():
        raise UserError("is a folder, expected a file path", option)
    try:
        ensure_writable_dir(p.parent if str(p.parent) else ".")
    except UserError as e:
        raise UserError(e.what, f"{option} {path}") from None
