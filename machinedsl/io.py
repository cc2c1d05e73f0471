"""Safe output files: never overwrite without ``force``; write to a temporary file, then rename.

An interrupted run leaves either the old file or the new one, never half of one.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from machinedsl.errors import MachineDSLError


def check_writable(path: str | Path, force: bool = False) -> Path:
    """The output path, refusing an existing file unless ``force`` (MachineDSLError, exit 2)."""
    path = Path(path)
    if path.exists() and not force:
        raise MachineDSLError(f"{path} exists — pass --force to overwrite it")
    if path.exists() and path.is_dir():
        raise MachineDSLError(f"{path} is a folder, not a file")
    return path


def atomic_write(path: str | Path, data: str | bytes, force: bool = False) -> Path:
    """Write ``data`` to ``path`` through a temporary file in the same folder and an atomic rename."""
    path = check_writable(path, force)
    path.parent.mkdir(parents=True, exist_ok=True)
    mode_bits = path.stat().st_mode & 0o777 if path.exists() else _default_mode()
    mode = "wb" if isinstance(data, bytes) else "w"
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, mode, **({} if isinstance(data, bytes) else {"encoding": "utf-8", "newline": "\n"})) as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, mode_bits)  # mkstemp makes 0600; give the file the mode a plain open() would
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return path


def _default_mode() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def read_bytes(path: str | Path, what: str = "file") -> bytes:
    """A file's bytes; a missing, folder or unreadable path is a one-line MachineDSLError naming it."""
    path = Path(path)
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise MachineDSLError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise MachineDSLError(f"{path}: is a folder, not a {what}") from None
    except OSError as err:
        raise MachineDSLError(f"{path}: cannot read ({err.strerror or err})") from None


def decode_text(data: bytes, path: str | Path, what: str = "file") -> str:
    """UTF-8 text (a BOM dropped); other bytes are a MachineDSLError naming the line and column of the first bad one."""
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        line = data[: err.start].count(b"\n") + 1
        column = err.start - (data.rfind(b"\n", 0, err.start) + 1) + 1
        raise MachineDSLError(f"{path}:{line}:{column}: the {what} is not UTF-8 text — save it as UTF-8") from None


def read_text(path: str | Path, what: str = "file") -> str:
    """``read_bytes`` then ``decode_text``."""
    return decode_text(read_bytes(path, what), path, what)
