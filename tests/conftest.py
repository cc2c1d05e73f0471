"""Shared fixtures: the shipped machines, and outside tools that must exist in CI."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
MACHINES = ROOT / "machines"
SHIPPED = sorted(p.stem for p in MACHINES.glob("*.machine"))
IN_CI = os.environ.get("CI", "").lower() in ("1", "true", "yes")


def require_tool(name: str) -> str:
    """Path of an outside tool; in CI a missing tool fails the test loudly, elsewhere it skips it."""
    path = shutil.which(name)
    if path is None:
        if IN_CI:
            pytest.fail(f"{name} is not installed, and CI=true: .ci/run must install it")
        pytest.skip(f"{name} not installed (CI installs it)")
    return path


@pytest.fixture(scope="session")
def machine_paths() -> dict[str, Path]:
    return {name: MACHINES / f"{name}.machine" for name in SHIPPED}
