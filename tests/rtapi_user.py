"""Helpers for tests that run LinuxCNC's realtime layer (halrun, linuxcnc): rtapi refuses root, so they run as an
unprivileged user; one such run at a time on this machine (rtapi's shared memory and /tmp/linuxcnc.lock are
machine-wide), which a lock file serialises across test processes. No tests here."""

from __future__ import annotations

import fcntl
import os
import shutil
import subprocess
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
from conftest import IN_CI

USER = "mdslhal"
LOCK = Path("/tmp/machinedsl-rtapi.lock")


def require_root() -> None:
    """Creating the user and installing components needs root: fail in CI, skip elsewhere."""
    if os.geteuid() != 0:
        if IN_CI:
            pytest.fail("this test needs root (to create the unprivileged user and install the component)")
        pytest.skip("needs root to create the unprivileged user and install the component")


def user() -> str:
    """The unprivileged user the realtime runs use (created once)."""
    if subprocess.run(["id", USER], capture_output=True).returncode != 0:
        subprocess.run(["useradd", "-m", USER], check=True)
    return USER


@contextmanager
def user_folder() -> Iterator[Path]:
    """A fresh folder directly under /tmp that the user owns (pytest's own temporary folders sit in a root-only
    folder whose mode other pytest sessions reset at any time), removed afterwards."""
    folder = Path(tempfile.mkdtemp(prefix="machinedsl-rt-", dir="/tmp"))
    try:
        os.chmod(folder, 0o755)
        yield folder
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def give_to_user(folder: Path) -> None:
    """Make the user own ``folder`` and what is in it (it writes its logs, results and LinuxCNC's .var there)."""
    subprocess.run(["chown", "-R", user(), str(folder)], check=True)


@contextmanager
def realtime_lock() -> Iterator[None]:
    """Hold the machine-wide lock for one realtime run."""
    with open(LOCK, "a") as f:
        os.chmod(LOCK, 0o666)
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def live_processes() -> list[tuple[int, str]]:
    """(pid, command) of the user's processes that are alive (zombies left out: PID 1 here may not reap them)."""
    out = subprocess.run(["ps", "-u", user(), "-o", "pid=,stat=,args="], capture_output=True, text=True).stdout
    rows = []
    for line in out.splitlines():
        pid, stat, *args = line.split(None, 2)
        if not stat.startswith("Z"):
            rows.append((int(pid), " ".join(args)))
    return rows
