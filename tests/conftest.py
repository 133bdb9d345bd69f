"""Shared test fixtures."""

from pathlib import Path

import pytest

PUBLISHED_CLIPS = Path(__file__).resolve().parents[2] / "shared/datasets/hammer_motions"


@pytest.fixture
def published_clips() -> Path:
    """The five published human clips (read from ../shared, never copied into the repo)."""
    if not sorted(PUBLISHED_CLIPS.glob("*.json")):
        pytest.skip(f"published clips not found at {PUBLISHED_CLIPS}")
    return PUBLISHED_CLIPS
