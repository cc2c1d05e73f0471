"""Files: an interrupted write leaves the old file intact; nothing is overwritten without --force."""

from __future__ import annotations

import contextlib
import io
import os
import signal
import subprocess
import sys
from pathlib import Path

from conftest import MACHINES

from machinedsl.cli import main

OLD = "the old contents, which must survive\n"

# A child that runs the real command but stalls once the new data sits in the temporary file (at fsync).
STALL_AT_FSYNC = """\
import os, sys, time
def stalled_fsync(fd):
    print("in temp file", flush=True)
    time.sleep(120)
os.fsync = stalled_fsync
from machinedsl.cli import main
raise SystemExit(main(sys.argv[1:]))
"""

# A child that writes 64 MB through atomic_write, slowly, in 64 kB pieces.
SLOW_LARGE_WRITE = """\
import os, sys, time
real_fdopen = os.fdopen
class Slow:
    def __init__(self, f): self.f = f
    def __enter__(self): return self
    def __exit__(self, *exc): return self.f.__exit__(*exc)
    def fileno(self): return self.f.fileno()
    def flush(self): self.f.flush()
    def write(self, data):
        for i in range(0, len(data), 1 << 16):
            self.f.write(data[i:i + (1 << 16)])
            self.f.flush()
            if i == 1 << 20:
                print("part written", flush=True)
            time.sleep(0.001)
os.fdopen = lambda *a, **k: Slow(real_fdopen(*a, **k))
from machinedsl.io import atomic_write
atomic_write(sys.argv[1], "x" * (64 << 20), force=True)
print("done", flush=True)
"""


def start(code: str, *argv: str) -> subprocess.Popen:
    child = subprocess.Popen([sys.executable, "-c", code, *argv], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True)
    return child


def temp_files(folder: Path, target: Path) -> list[Path]:
    return [p for p in folder.iterdir() if p != target]


def test_a_run_killed_mid_write_leaves_the_old_file(tmp_path):
    target = tmp_path / "out.machine"
    target.write_text(OLD, encoding="utf-8")
    child = start(STALL_AT_FSYNC, "fmt", str(MACHINES / "vmc3.machine"), "-o", str(target), "--force")
    assert child.stdout.readline() == "in temp file\n"
    (temp,) = temp_files(tmp_path, target)  # the new text is on disk, beside the target
    assert temp.name.startswith(".out.machine.") and temp.name.endswith(".tmp")
    assert temp.read_text(encoding="utf-8").startswith("# Three-axis vertical machining centre")
    child.send_signal(signal.SIGKILL)
    child.wait()
    assert child.returncode == -signal.SIGKILL
    assert target.read_text(encoding="utf-8") == OLD


def test_an_interrupted_run_leaves_the_old_file_and_no_temporary_file(tmp_path):
    target = tmp_path / "out.machine"
    target.write_text(OLD, encoding="utf-8")
    child = start(STALL_AT_FSYNC, "fmt", str(MACHINES / "vmc3.machine"), "-o", str(target), "--force")
    assert child.stdout.readline() == "in temp file\n"
    child.send_signal(signal.SIGINT)
    _, err = child.communicate()
    assert child.returncode == 130 and "Traceback" not in err and "interrupted" in err
    assert target.read_text(encoding="utf-8") == OLD
    assert temp_files(tmp_path, target) == []


def test_a_large_write_killed_half_way(tmp_path):
    target = tmp_path / "big.txt"
    target.write_text(OLD, encoding="utf-8")
    child = start(SLOW_LARGE_WRITE, str(target))
    assert child.stdout.readline() == "part written\n"
    child.send_signal(signal.SIGKILL)
    child.wait()
    (temp,) = temp_files(tmp_path, target)
    assert 0 < temp.stat().st_size < 64 << 20  # killed while writing
    assert target.read_text(encoding="utf-8") == OLD


def test_the_large_write_completes_when_not_killed(tmp_path):
    """The same child, left alone, replaces the file (the test above is not passing by accident)."""
    target = tmp_path / "big.txt"
    target.write_text(OLD, encoding="utf-8")
    child = start(SLOW_LARGE_WRITE, str(target))
    out, _ = child.communicate()
    assert child.returncode == 0 and out.endswith("done\n")
    assert target.stat().st_size == 64 << 20 and temp_files(tmp_path, target) == []


def run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(argv)
    return rc, out.getvalue(), err.getvalue()


def test_fmt_o_does_not_overwrite_without_force(tmp_path):
    target = tmp_path / "out.machine"
    target.write_text(OLD, encoding="utf-8")
    rc, out, err = run(["fmt", str(MACHINES / "vmc3.machine"), "-o", str(target)])
    assert rc == 2 and out == ""
    assert err == f"machinedsl fmt: {target} exists — pass --force to overwrite it\n"
    assert target.read_text(encoding="utf-8") == OLD
    assert temp_files(tmp_path, target) == []
    rc, _, _ = run(["fmt", str(MACHINES / "vmc3.machine"), "-o", str(target), "--force"])
    assert rc == 0 and target.read_text(encoding="utf-8").startswith("# Three-axis vertical machining centre")


def test_fmt_o_into_a_folder_is_refused(tmp_path):
    rc, _, err = run(["fmt", str(MACHINES / "vmc3.machine"), "-o", str(tmp_path), "--force"])
    assert rc == 2 and "is a folder" in err and os.listdir(tmp_path) == []
