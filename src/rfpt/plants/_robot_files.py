"""The robot files shipped with rfpt (package data)."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from .._validate import choice

ASSETS = ("arm2.urdf", "arm2.xml", "arm6.urdf")
"""``arm2``: the Slotine-Li benchmark arm, exact values (docs/robots.md §3); ``arm6``: the
6-joint arm of docs/robots.md §4."""


def asset_path(name: str) -> Path:
    """Path of a shipped robot file (one of ``ASSETS``)."""
    choice("asset", name, ASSETS)
    return Path(str(resources.files("rfpt.plants") / "robots" / name))
