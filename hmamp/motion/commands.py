"""``hmamp motion ...``: the motion group gathers the clip commands and the video commands."""

from __future__ import annotations

import argparse
import importlib


def register(sub: argparse._SubParsersAction) -> None:
    group = sub.add_parser("motion", help="reference clips: inspect, extract from video")
    gsub = group.add_subparsers(dest="command", metavar="<command>", required=True)
    for name in ("hmamp.motion.clip_commands", "hmamp.motion.video_commands"):
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as e:
            if e.name == name:
                continue
            raise
        module.register(gsub)
