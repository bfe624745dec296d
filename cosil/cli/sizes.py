"""Argument types shared by the commands."""

from __future__ import annotations

import argparse
import re


def frame_size(text: str) -> tuple[int, int]:
    m = re.fullmatch(r"(\d+)x(\d+)", text)
    if not m or int(m[1]) < 16 or int(m[2]) < 16:
        raise argparse.ArgumentTypeError(f"size = {text!r}; allowed: WIDTHxHEIGHT, each >= 16")
    return int(m[1]), int(m[2])
