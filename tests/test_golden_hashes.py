"""Generated code is byte-identical across runs and machines: the sha256 of every output file of every target
for every shipped machine, rendered with default options (and once more with made-up values for the
parameters still to be fitted, since most targets refuse unfitted machines), against tests/golden/hashes.json.

The files of one machine (``TEXT_MACHINE``, vmc3) are kept as text under tests/golden/text/<target>/<variant>/,
so that a change of generated code shows as a diff in review; every other machine, and files over TEXT_LIMIT
characters (the rt-buffer and fanuc-grid tables, megabytes of numbers), are kept as a hash.

After a deliberate change of generated code, regenerate both and review the diff (``git diff tests/golden``):

    MACHINEDSL_UPDATE_GOLDEN=1 python -m pytest -q tests/test_golden_hashes.py

A target that refuses a machine (MachineDSLError) is recorded as ``refused: <message>``, so refusals are
golden too. The scaffold itself is tested with small dummy targets defined here.
"""

from __future__ import annotations

import difflib
import hashlib
import json
import os
import subprocess
import sys
import warnings
from pathlib import Path

from conftest import MACHINES, SHIPPED

from machinedsl.errors import MachineDSLError
from machinedsl.io import atomic_write
from machinedsl.language import load_machine
from machinedsl.model import Machine
from machinedsl.targets import Options, Target, available_targets, banner_lines

GOLDEN = Path(__file__).resolve().parent / "golden" / "hashes.json"
TEXT = Path(__file__).resolve().parent / "golden" / "text"
TEXT_MACHINE = "vmc3"
TEXT_LIMIT = 200_000
UPDATE = os.environ.get("MACHINEDSL_UPDATE_GOLDEN", "") == "1"


def shipped_machines() -> dict[str, Machine]:
    return {name: load_machine(MACHINES / f"{name}.machine") for name in SHIPPED}


def filled_values(machine: Machine) -> dict[str, float]:
    """A fixed, made-up value for every parameter still to be fitted (so targets that need values render)."""
    unknown = [p.symbol for p in machine.parameters if not p.known]
    return {symbol: (-1) ** k * 0.25 * (1 + k % 7) for k, symbol in enumerate(unknown)}


#: the options each target renders each machine with: the defaults, and — only when a target refuses them —
#: the defaults plus filled-in values (most targets need fitted values; time is spent only where it shows more)
VARIANTS = {"default": lambda machine: {},
            "values": lambda machine: dict(values=filled_values(machine))}


def output_hashes(targets: dict[str, Target], machines: dict[str, Machine]) -> dict[str, str]:
    """``{"target/machine/variant/file": sha256 hex}`` of every rendered file (``refused: ...`` for a refusal)."""
    return hashed(rendered(targets, machines))


def hashed(outputs: dict[str, str | bytes]) -> dict[str, str]:
    """sha256 of every file's bytes (UTF-8 for text); a refusal (a key without a file name) stays as it is."""
    return {k: v if k.count("/") == 2 else hashlib.sha256(v.encode("utf-8") if isinstance(v, str) else v).hexdigest()
            for k, v in outputs.items()}


def rendered(targets: dict[str, Target], machines: dict[str, Machine]) -> dict[str, str | bytes]:
    """``{"target/machine/variant/file": text or bytes}`` of every rendered file (``refused: ...`` for a refusal)."""
    hashes: dict[str, str | bytes] = {}
    for tname in sorted(targets):
        for mname in sorted(machines):
            for variant, options in VARIANTS.items():
                if variant != "default" and not hashes.get(f"{tname}/{mname}/default", "").startswith("refused"):
                    continue
                key = f"{tname}/{mname}/{variant}"
                try:
                    with warnings.catch_warnings():  # warnings (a table capped at the controller's size) are
                        warnings.simplefilter("ignore")  # the targets' own tests' business; bytes are ours
                        target = targets[tname]
                        files = target.render(machines[mname], target.Options(**options(machines[mname])))
                except MachineDSLError as err:
                    hashes[key] = f"refused: {err}"
                    continue
                for fname in sorted(files):
                    data = files[fname]
                    hashes[f"{key}/{fname}"] = data
    return hashes


def split_text(outputs: dict[str, str | bytes], machine: str) -> tuple[dict[str, str], dict[str, str | bytes]]:
    """The files of ``machine`` as ``{"target/variant/file": text}``, and everything else (refusals stay there)."""
    text, rest = {}, {}
    for key, data in outputs.items():
        target, mname, *tail = key.split("/")
        if mname == machine and isinstance(data, str) and len(tail) == 2 and len(data) <= TEXT_LIMIT:
            text[f"{target}/{tail[0]}/{tail[1]}"] = data
        else:
            rest[key] = data
    return text, rest


def text_differences(computed: dict[str, str], folder: Path, update: bool) -> list[str]:
    """A unified diff per changed file against ``folder`` (one line for a new or gone file); ``update`` rewrites."""
    on_disk = {p.relative_to(folder).as_posix(): p for p in folder.rglob("*") if p.is_file()} if folder.exists() else {}
    if update:
        for key in set(on_disk) - set(computed):
            on_disk[key].unlink()
        for key, text in computed.items():
            atomic_write(folder / key, text, force=True)
        return []
    lines = [f"new output (not in {folder.name}/): {k}" for k in sorted(set(computed) - set(on_disk))]
    lines += [f"output gone: {k}" for k in sorted(set(on_disk) - set(computed))]
    for key in sorted(set(computed) & set(on_disk)):
        old = on_disk[key].read_text(encoding="utf-8")
        if old != computed[key]:
            lines += list(difflib.unified_diff(old.splitlines(), computed[key].splitlines(), f"golden/{key}",
                                               f"now/{key}", lineterm="", n=1))
    return lines


def golden_differences(computed: dict[str, str], path: Path, update: bool) -> list[str]:
    """What differs from the golden file (one line each); with ``update`` the file is rewritten instead."""
    if update:
        atomic_write(path, json.dumps(computed, indent=1, sort_keys=True) + "\n", force=True)
        return []
    golden = json.loads(path.read_text(encoding="utf-8")) if path.exists() else {}
    lines = [f"new output (not in {path.name}): {k}" for k in sorted(set(computed) - set(golden))]
    lines += [f"output gone: {k}" for k in sorted(set(golden) - set(computed))]
    lines += [f"output changed: {k}" for k in sorted(set(golden) & set(computed)) if golden[k] != computed[k]]
    return lines


def undeclared_files(targets: dict[str, Target], machines: dict[str, Machine], outputs: dict[str, str | bytes]) -> list[str]:
    """Rendered files that the target's ``files`` patterns do not name (``Target.file_names``)."""
    out = []
    for key in outputs:
        if key.count("/") == 3:
            tname, mname, variant, fname = key.split("/")
            target, machine = targets[tname], machines[mname]
            if fname not in target.file_names(machine, target.Options(**VARIANTS[variant](machine))):
                out.append(key)
    return out


def test_every_target_output_matches_the_golden_hashes():
    targets, machines = available_targets(), shipped_machines()
    outputs = rendered(targets, machines)
    assert undeclared_files(targets, machines, outputs) == []  # every target declares the files it renders
    text, rest = split_text(outputs, TEXT_MACHINE)
    hashes = hashed(rest)
    differences = text_differences(text, TEXT, UPDATE) + golden_differences(hashes, GOLDEN, UPDATE)
    assert not differences, ("generated code changed; if that was meant, run MACHINEDSL_UPDATE_GOLDEN=1 "
                             "python -m pytest tests/test_golden_hashes.py and review the diff:\n"
                             + "\n".join(differences))


# ---- the scaffold, with dummy targets ---------------------------------------------------------------------------
class DummyTarget(Target):
    """Lists the machine's terms in file order (deterministic)."""

    name = "dummy"
    summary = "a test target"

    def render(self, machine, options):
        lines = ["# " + b for b in banner_lines(machine)] + [t.name for t in machine.terms]
        return {f"{machine.name}.txt": "\n".join(lines) + "\n", f"{machine.name}.bin": bytes([1, 2, 3])}


class SetOrderTarget(Target):
    """Iterates over a set of strings: its output depends on PYTHONHASHSEED (a nondeterminism to be caught)."""

    name = "set_order"

    def render(self, machine, options):
        return {"terms.txt": "\n".join({t.name for t in machine.terms}) + "\n"}


class RefusingTarget(Target):
    name = "refusing"

    def render(self, machine, options):
        if machine.name == "kr5":
            raise MachineDSLError("axis 'A1' cannot be a G65 argument")
        return {"ok.txt": "ok\n"}


def test_hashes_are_sha256_of_the_rendered_bytes():
    machines = {"vmc3": load_machine(MACHINES / "vmc3.machine")}
    hashes = output_hashes({"dummy": DummyTarget()}, machines)
    text = (MACHINES / "vmc3.machine").read_text(encoding="utf-8")
    assert set(hashes) == {"dummy/vmc3/default/vmc3.txt", "dummy/vmc3/default/vmc3.bin"}
    assert hashes["dummy/vmc3/default/vmc3.bin"] == hashlib.sha256(b"\x01\x02\x03").hexdigest()
    assert hashes["dummy/vmc3/default/vmc3.txt"] == hashlib.sha256(
        DummyTarget().render(machines["vmc3"], Options())["vmc3.txt"].encode("utf-8")).hexdigest()
    assert hashlib.sha256(text.encode()).hexdigest()[:16] in DummyTarget().render(machines["vmc3"], Options())[
        "vmc3.txt"]


def test_refusals_are_recorded():
    hashes = output_hashes({"refusing": RefusingTarget()}, shipped_machines())
    assert hashes["refusing/kr5/default"] == "refused: axis 'A1' cannot be a G65 argument"
    assert hashes["refusing/kr5/values"] == "refused: axis 'A1' cannot be a G65 argument"
    assert hashes["refusing/vmc3/default/ok.txt"] == hashlib.sha256(b"ok\n").hexdigest()
    assert "refusing/vmc3/values/ok.txt" not in hashes  # a second variant only where the defaults are refused


def test_update_then_compare(tmp_path):
    golden = tmp_path / "hashes.json"
    machines = shipped_machines()
    computed = output_hashes({"dummy": DummyTarget()}, machines)
    assert golden_differences(computed, golden, update=False) == [
        f"new output (not in hashes.json): {k}" for k in sorted(computed)]
    assert golden_differences(computed, golden, update=True) == []
    assert json.loads(golden.read_text(encoding="utf-8")) == computed
    assert golden_differences(computed, golden, update=False) == []

    class Changed(DummyTarget):
        def render(self, machine, options):
            files = super().render(machine, options)
            if machine.name == "ca_head5":
                files["ca_head5.txt"] += "one more line\n"
                files["extra.txt"] = "new\n"
            return files

    changed = output_hashes({"dummy": Changed()}, machines)
    assert golden_differences(changed, golden, update=False) == [
        "new output (not in hashes.json): dummy/ca_head5/default/extra.txt",
        "output changed: dummy/ca_head5/default/ca_head5.txt"]
    del changed["dummy/vmc3/default/vmc3.bin"]
    assert "output gone: dummy/vmc3/default/vmc3.bin" in golden_differences(changed, golden, update=False)


# ---- determinism across processes -----------------------------------------------------------------------------
# Only vmc3 and kr5 here, for time (every target for every machine takes about a minute); the golden file
# itself pins all bytes across processes (hashes written in one run, checked in another with its own seed).
RENDER_ALL = """\
import json, sys
sys.path.insert(0, {tests!r})
from test_golden_hashes import DummyTarget, SetOrderTarget, output_hashes, shipped_machines
from machinedsl.targets import available_targets
targets = dict(available_targets())
targets.update({{"dummy": DummyTarget(), "set_order": SetOrderTarget()}})
machines = {{k: v for k, v in shipped_machines().items() if k in ("vmc3", "kr5")}}
print(json.dumps(output_hashes(targets, machines), sort_keys=True))
"""


def render_in_subprocesses(*seeds: str) -> list[dict[str, str]]:
    """Render everything in one process per hash seed, side by side."""
    code = RENDER_ALL.format(tests=str(Path(__file__).resolve().parent))
    children = [subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                 text=True, env={**os.environ, "PYTHONHASHSEED": seed}) for seed in seeds]
    results = []
    for child in children:
        out, err = child.communicate()
        assert child.returncode == 0, err
        results.append(json.loads(out))
    return results


def test_output_is_the_same_under_different_hash_seeds():
    first, second = render_in_subprocesses("1", "2")
    assert set(first) == set(second)
    differing = sorted(k for k in first if first[k] != second[k])
    # every real target, and the deterministic dummy, give identical bytes
    assert [k for k in differing if not k.startswith("set_order/")] == []
    # the check can see nondeterminism: the set-ordered dummy differs for at least one machine
    assert any(k.startswith("set_order/") for k in differing)


def test_text_golden_shows_a_change_as_a_diff(tmp_path):
    machines = {"vmc3": load_machine(MACHINES / "vmc3.machine")}
    text, rest = split_text(rendered({"dummy": DummyTarget()}, machines), "vmc3")
    assert set(text) == {"dummy/default/vmc3.txt"} and set(rest) == {"dummy/vmc3/default/vmc3.bin"}
    assert text_differences(text, tmp_path, update=True) == []
    assert (tmp_path / "dummy" / "default" / "vmc3.txt").read_text() == text["dummy/default/vmc3.txt"]
    changed = {"dummy/default/vmc3.txt": text["dummy/default/vmc3.txt"].replace("EXX", "EXX changed")}
    diff = text_differences(changed, tmp_path, update=False)
    assert "-EXX" in diff and "+EXX changed" in diff and diff[0] == "--- golden/dummy/default/vmc3.txt"
    assert text_differences({}, tmp_path, update=False) == ["output gone: dummy/default/vmc3.txt"]


def test_a_file_a_target_does_not_declare_is_found():
    machines = {"vmc3": load_machine(MACHINES / "vmc3.machine")}

    class Declared(DummyTarget):
        files = ("{name}.txt",)

    outputs = rendered({"dummy": Declared()}, machines)
    assert undeclared_files({"dummy": Declared()}, machines, outputs) == ["dummy/vmc3/default/vmc3.bin"]
