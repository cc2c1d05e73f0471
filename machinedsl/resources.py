"""Where the grammar, templates and shipped machines are, installed or in a checkout."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

_CHECKOUT = Path(__file__).resolve().parent.parent


def resource_dir(name: str) -> Path:
    """The folder ``name`` (grammars, templates, machines) shipped with the package.

    A wheel carries them inside the package (``machinedsl/<name>``); a checkout or an
    editable install keeps them at the top level of the repository.
    """
    packaged = Path(str(resources.files("machinedsl") / name))
    if packaged.is_dir():
        return packaged
    top = _CHECKOUT / name
    if top.is_dir():
        return top
    raise FileNotFoundError(f"machinedsl resource folder {name!r} not found (looked in {packaged} and {top})")


def grammar_text(name: str = "machine.lark") -> str:
    return (resource_dir("grammars") / name).read_text(encoding="utf-8")


def machine_path(name: str) -> Path:
    """A shipped machine by file name or stem, e.g. ``vmc3`` or ``vmc3.machine``."""
    stem = name[:-8] if name.endswith(".machine") else name
    return resource_dir("machines") / f"{stem}.machine"
