"""Shared by the deploy tests: the shipped HMAMP policy exported once per test session."""

from __future__ import annotations

from pathlib import Path

RUN = Path(__file__).resolve().parents[1] / "hmamp/data/runs/hmamp"
_CACHE: dict[str, tuple[Path, dict]] = {}


def exported(tmp_path_factory) -> tuple[Path, dict]:
    """``(policy.onnx path, sidecar)`` of the shipped HMAMP run, exported on first use."""
    if "hmamp" not in _CACHE:
        from hmamp.deploy.export import export

        out = tmp_path_factory.mktemp("deploy_export") / "hmamp.onnx"
        _CACHE["hmamp"] = (out, export(RUN, out))
    return _CACHE["hmamp"]
