"""Every mill program of LinuxCNC's examples that LinuxCNC's interpreter accepts, compensated with its interpreter
in front, and checked by the real interpreter: the output is accepted by rs274, and its path, pushed through an
independent exact model of the erroneous machine (tests/reference.py, plain numpy), lands within 0.5 µm of the
input's path as LinuxCNC's interpreter reads it (tests/linuxcnc_path/path.py, the Python module ``gcode``).

The programs that move A or B run on a shipped machine that has the axis (b-index on hmc4b, daisy on trt_gear5);
splines and NURBS are the straight moves LinuxCNC makes of them; a rigid tap (G33.1) and a probe move (G38.n) are
one corrected move each, the tap's way back included. The programs whose later moves depend on where a probe
trips are refused, each at its line, with why."""

from __future__ import annotations

import os
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest
import reference as ref
from conftest import IN_CI, MACHINES, require_tool
from identify_helpers import M3_REFERENCE, m3_errors
from scipy.spatial import cKDTree

from machinedsl.compensate.gcode import compensate_gcode_file
from machinedsl.errors import MachineDSLError
from machinedsl.language import load_machine

EXAMPLES = Path("/usr/share/doc/linuxcnc/examples/nc_files")
PATH_SCRIPT = Path(__file__).parent / "linuxcnc_path" / "path.py"
NOT_MILL = re.compile(r"lathe|plasma|g76|threading", re.IGNORECASE)
FRAME = np.array([0.0, 0.0, -150.0])  # G54 of the parameter file, mm: the parts lie below the top of Z
PARAMETERS = "5220\t1.0\n5221\t0.0\n5222\t0.0\n5223\t-150.0\n"
TOOLS = "".join(f"T{n} P{n} Z0 D0 ;\n" for n in range(0, 21))
VALUES = {"EXX_a1": 6.0, "EXX_a2": -4.0, "EXX_a3": 2.5, "EYX_a1": 3.0, "EYX_a2": -2.0, "EYY_a1": -5.0,
          "EYY_a2": 3.5, "EYY_a3": 1.5, "EZY_a1": 2.0, "EZY_a2": -3.0, "EZZ_a1": 4.0, "EZZ_a2": 2.0, "EZZ_a3": -1.0,
          "EAX_c1": 0.02, "EA0Z_v": 25.0, "EB0Z_v": -20.0, "EC0X_v": 30.0}
#: the programs whose moves depend on where a probe trips (known only when they run): the file and line refused,
#: and why (x-trim probes in its subroutine touchoff.ngc, then sets G92 where the probe stopped)
PROBE_DEPENDENT = {"smartprobe.ngc": ("smartprobe.ngc", 38, "reads the probe result #5070"),
                   "tool-length-probe.ngc": ("tool-length-probe.ngc", 20, "reads the probe result #5063"),
                   "x-trim.ngc": ("touchoff.ngc", 5, "a probe in a subroutine's own file (called by x-trim.ngc)")}
SEGMENTS = 400  # output moves checked per program, at most (nodes and midpoints)
CALL = re.compile(r"^\s*\d+ N\S*\s+(STRAIGHT_TRAVERSE|STRAIGHT_FEED|STRAIGHT_PROBE|ARC_FEED|RIGID_TAP|SELECT_PLANE)"
                  r"\(([^)]*)\)")
PLANE = {"CANON_PLANE_XY": 1, "CANON_PLANE_YZ": 2, "CANON_PLANE_XZ": 3}


def system_python() -> str:
    probe = subprocess.run(["/usr/bin/python3", "-c", "import gcode"], capture_output=True)
    if probe.returncode != 0:
        if IN_CI:
            pytest.fail("LinuxCNC's Python module gcode is not importable by /usr/bin/python3, and CI=true")
        pytest.skip("LinuxCNC's Python module gcode is not installed (CI installs linuxcnc-uspace)")
    return "/usr/bin/python3"


def input_path(python: str, program: Path, tmp: Path) -> tuple[np.ndarray, str]:
    """Dense nominal path (N, 6) of the program in machine coordinates (x y z mm, a b c deg), from the machine at
    0: straight moves in steps of 0.05 mm and 0.02 deg at most."""
    (tmp / "in.var").write_text(PARAMETERS)
    out = subprocess.run([python, str(PATH_SCRIPT), str(program), str(tmp / "in.var"), str(tmp / "tools.tbl"),
                          "G53 G0 X0 Y0 Z0 A0 B0 C0"], capture_output=True, text=True, cwd=program.parent,
                         env={**os.environ, "HOME": str(tmp)}, timeout=300).stdout.splitlines()
    assert out and out[-1].startswith("E 0"), out[-3:]
    points = [np.zeros(6)]
    for line in out[:-1]:
        f = line.split()
        if f[0] == "L":
            end = np.array([float(v) for v in f[1:7]])
            d = end - points[-1]
            n = max(1, int(np.ceil(max(np.linalg.norm(d[:3]) / 0.05, np.abs(d[3:]).max() / 0.02))))
            points += list(points[-1] + np.outer(np.arange(1, n + 1) / n, d))
        else:
            end = np.array([float(v) for v in f[1:4]])
            arc = arc_points(points[-1][:3], end, np.array([float(v) for v in f[4:7]]), int(f[7]), int(f[8]))
            rot = np.array([float(v) for v in f[9:12]])
            assert np.allclose(rot, points[-1][3:]), "an arc that turns a rotary axis"
            points += [np.concatenate([p, rot]) for p in arc]
    return np.array(points), "\n".join(out)


def arc_points(start: np.ndarray, end: np.ndarray, centre: np.ndarray, plane: int, turns: int) -> list[np.ndarray]:
    """Points along an arc (helix), chords of sagitta below 1 nm."""
    i, j, k = {1: (0, 1, 2), 2: (1, 2, 0), 3: (2, 0, 1)}[plane]
    t0 = np.arctan2(start[j] - centre[j], start[i] - centre[i])
    t1 = np.arctan2(end[j] - centre[j], end[i] - centre[i])
    r0, r1 = np.hypot(start[i] - centre[i], start[j] - centre[j]), np.hypot(end[i] - centre[i], end[j] - centre[j])
    sweep = ((t1 - t0) if turns > 0 else (t0 - t1)) % (2 * np.pi)
    sweep = (2 * np.pi if sweep < 1e-12 else sweep) + 2 * np.pi * (abs(turns) - 1)
    step = 2 * np.sqrt(2 * 1e-6 / max(r0, r1, 1e-6))
    s = np.linspace(0, 1, max(2, int(np.ceil(sweep / step)) + 1))[1:]
    theta = t0 + np.sign(turns) * sweep * s
    r = r0 + (r1 - r0) * s
    p = np.outer(1 - s, start) + np.outer(s, end)
    p[:, i] = centre[i] + r * np.cos(theta)
    p[:, j] = centre[j] + r * np.sin(theta)
    return list(p)


def output_commands(program: Path, tmp: Path) -> np.ndarray:
    """The axis commands (N, 6) rs274 gives for the written program (mm and deg, machine coordinates), from 0 (a
    first line of this test's puts rs274 there: it starts at the program's 0)."""
    (tmp / "out.var").write_text("")
    start = " ".join(f"{a}{-v:g}" for a, v in zip("XYZ", FRAME))
    first, rest = program.read_text().split("\n", 1)
    assert first == "%"
    (tmp / "run.ngc").write_text(f"%\nG21 G90 G0 {start}\n" + rest)
    result = subprocess.run([require_tool("rs274"), "-t", str(tmp / "tools.tbl"), "-v", str(tmp / "out.var"), "-g",
                             str(tmp / "run.ngc")], capture_output=True, text=True, cwd=tmp, timeout=300,
                            env={**os.environ, "HOME": str(tmp)})
    assert result.returncode == 0, result.stderr[-500:]
    q = canonical_points(result.stdout, FRAME)
    assert np.allclose(q[0], 0.0)
    return q


def canonical_points(stdout: str, frame: np.ndarray, step: int = 8) -> np.ndarray:
    """The commands (N, 6) of rs274's straight moves (a probe to its target, a rigid tap to its bottom and back),
    and arcs sampled densely (mm and deg, machine coordinates: the program's plus ``frame``; every ``step``-th of
    the arcs' points of 1 nm sagitta)."""
    q: list[np.ndarray] = []
    plane = 1
    shift = np.concatenate([frame, np.zeros(3)])
    for m in filter(None, map(CALL.match, stdout.splitlines())):
        if m.group(1) == "SELECT_PLANE":
            plane = PLANE[m.group(2).strip()]
            continue
        v = [float(x) for x in m.group(2).split(",")]
        if m.group(1) == "RIGID_TAP":
            q += [np.concatenate([np.array(v[:3]) + frame, q[-1][3:]]), q[-1]]
            continue
        if m.group(1) != "ARC_FEED":
            q.append(np.array(v[:6]) + shift)
            continue
        i, j, k = {1: (0, 1, 2), 2: (1, 2, 0), 3: (2, 0, 1)}[plane]
        end, centre = np.zeros(3), q[-1][:3].copy()
        end[i], end[j], end[k] = v[0], v[1], v[5]
        centre[i], centre[j] = v[2], v[3]
        end += frame
        centre[[i, j]] += frame[[i, j]]
        rot = np.array(v[6:9])
        assert np.allclose(rot, q[-1][3:]), "an arc that turns a rotary axis"
        arc = arc_points(q[-1][:3], end + 0.0, centre, plane, int(v[4]))[::step] + [end]
        q += [np.concatenate([p, rot]) for p in arc]
    return np.array(q)


def distance_um(points: np.ndarray, path: np.ndarray, tree: cKDTree) -> np.ndarray:
    """Distance (µm) of each point to the polyline ``path`` (its segments next to the 8 nearest vertices)."""
    _, near = tree.query(points, k=min(8, len(path)))
    best = np.full(len(points), np.inf)
    for col in range(near.shape[1]):
        for shift in (-1, 0):
            a = np.clip(near[:, col] + shift, 0, len(path) - 2)
            p0, p1 = path[a], path[a + 1]
            d = p1 - p0
            t = np.clip(np.einsum("ij,ij->i", points - p0, d) / np.maximum(np.einsum("ij,ij->i", d, d), 1e-30), 0, 1)
            best = np.minimum(best, np.linalg.norm(points - (p0 + t[:, None] * d), axis=1))
    return best * 1000.0


def hmc4b() -> ref.Machine:
    """machines/hmc4b.machine restated: the Z carriage carries the B table; the X column carries the Y head."""
    return ref.Machine(
        tool=(ref.linear("X", (1, 0, 0)), ref.linear("Y", (0, 1, 0)), ref.fixed(at=(0, 0, 750 - 150.0))),
        workpiece=(ref.linear("Z", (0, 0, 1)), ref.rotary("B", (0, 1, 0)), ref.fixed(at=(0, 100, 0))),
        ranges={"X": (-350, 350), "Y": (0, 500), "Z": (0, 600), "B": (-180, 180)})


#: the machines with rotary axes: (file, reference, error values by symbol, the same errors for the reference)
ROTARY = {
    "hmc4b": ("hmc4b.machine", hmc4b(),
              {"EX0B_v": 25.0, "EZ0B_v": -10.0, "EA0B_v": 15.0, "EC0X_v": 20.0, "EB0Z_v": -15.0},
              ref.Errors(location={"B": ref.Small(ex=25.0, ez=-10.0, ea=15.0), "X": ref.Small(ec=20.0),
                                   "Z": ref.Small(eb=-15.0)})),
    "trt_gear5": ("trt_gear5.machine", ref.trt_gear5(150.0),
                  {"EC0X_v": 20.0, "EB0Z_v": -15.0, "EY0A_v": 15.0, "EZ0A_v": -10.0, "EB0A_v": 10.0, "EAX_c1": 0.02},
                  ref.Errors(location={"X": ref.Small(ec=20.0), "Z": ref.Small(eb=-15.0),
                                       "A": ref.Small(ey=15.0, ez=-10.0, eb=10.0)},
                             motion={"X": lambda q, d, t: ref.Small(ea=0.02 * q)})),
}
#: the programs that move a rotary axis, on a machine that has it
MACHINE_OF = {"b-index.ngc": "hmc4b", "daisy.ngc": "trt_gear5"}
AXES6 = "XYZABC"


def tool_points(machine: ref.Machine, q: np.ndarray, errors: ref.Errors = ref.NO_ERRORS) -> np.ndarray:
    """The tool's position (N, 3) in the workpiece frame (mm) at axis commands ``q`` (N, 6: x y z a b c)."""
    names = machine.axes
    columns = [AXES6.index(a) for a in names]
    return np.array([ref.pose(machine, dict(zip(names, row[columns])), errors)[:3, 3] for row in q])


def test_every_accepted_mill_example_is_compensated_within_half_a_micrometre(tmp_path, capsys):
    rs274 = require_tool("rs274")
    python = system_python()
    programs = sorted(p for p in EXAMPLES.glob("*.ngc") if not NOT_MILL.search(p.name))
    assert len(programs) > 30
    (tmp_path / "tools.tbl").write_text(TOOLS)
    (tmp_path / "run.var").write_text(PARAMETERS)
    vmc3 = load_machine(MACHINES / "vmc3.machine")
    errors = m3_errors(VALUES)
    # vmc3's nominal tool position is affine in the axis commands: its map, from the reference
    base = ref.pose(M3_REFERENCE, {"X": 0.0, "Y": 0.0, "Z": 0.0})[:3, 3]
    columns = np.array([ref.pose(M3_REFERENCE, dict(zip("XYZ", e)))[:3, 3] - base for e in np.eye(3)])
    accepted, compensated, refused, worst, kinds = [], [], [], 0.0, set()
    for program in programs:
        (tmp_path / "check.var").write_text(PARAMETERS)
        run = subprocess.run([rs274, "-t", str(tmp_path / "tools.tbl"), "-v", str(tmp_path / "check.var"), "-g",
                              str(program)], capture_output=True, text=True, cwd=program.parent, timeout=300,
                             env={**os.environ, "HOME": str(tmp_path)})
        moves = sum(1 for line in run.stdout.splitlines() if CALL.match(line) and "FEED" in line or "TRAV" in line)
        if run.returncode != 0 or moves == 0:
            continue  # LinuxCNC's interpreter does not accept it here (or it does not move)
        accepted.append(program.name)
        kinds |= {k for k in ("NURBS_FEED", "RIGID_TAP", "STRAIGHT_PROBE") if k in run.stdout}
        rotary = MACHINE_OF.get(program.name)
        if rotary is None:
            machine, values = vmc3, {p.symbol: 0.0 for p in vmc3.parameters} | VALUES
        else:
            file, reference, chosen, truth = ROTARY[rotary]
            machine = load_machine(MACHINES / file)
            values = {p.symbol: 0.0 for p in machine.parameters} | chosen
        out = tmp_path / f"{program.stem}.comp.ngc"
        try:
            compensate_gcode_file(machine, program, out, values, tol_um=0.5, force=True, interpreter="linuxcnc",
                                  tool_table=str(tmp_path / "tools.tbl"), parameters=str(tmp_path / "run.var"),
                                  start={a: 0.0 for a in machine.axis_names})
        except MachineDSLError as err:
            message = str(err)
            file, line, why = PROBE_DEPENDENT.get(program.name, (None, None, None))
            assert why is not None, message  # every other accepted program is compensated
            assert message.startswith(f"{program.parent / file}:{line}:") and why in message, message
            refused.append(f"{program.name}: {message.split(': ', 1)[1][:90]}")
            continue
        assert program.name not in PROBE_DEPENDENT
        assert max(len(line) for line in out.read_text().splitlines()) <= 255
        q = output_commands(out, tmp_path)
        # the output's straight moves, sampled, through the erroneous machine (the first goes from where the
        # machine is, uncorrected, to the corrected start)
        # (at most SEGMENTS of them, evenly spread: the reference takes a millisecond per pose)
        q = q[1:]
        rows = np.unique(np.linspace(0, len(q) - 2, min(SEGMENTS, len(q) - 1)).round().astype(int))
        s = np.array([0.0, 0.5]) if rotary is None else np.array([0.0, 0.25, 0.5, 0.75])
        samples = (q[rows, None, :] + s[None, :, None] * (q[rows + 1] - q[rows])[:, None, :]).reshape(-1, 6)
        samples = np.vstack([samples, q[-1:]])
        path, _ = input_path(python, program, tmp_path)
        if rotary is None:
            assert np.abs(samples[:, 3:]).max() == 0 and np.abs(path[:, 3:]).max() == 0
            actual = np.array([ref.pose(M3_REFERENCE, dict(zip("XYZ", p[:3])), errors)[:3, 3] for p in samples])
            nominal = base + path[:, :3] @ columns
        else:
            assert np.abs(path[:, 3:]).max() > 1.0  # the program turns a rotary axis
            actual = tool_points(reference, samples, truth)
            nominal = tool_points(reference, path)
        tree = cKDTree(nominal)
        d = distance_um(actual, nominal, tree)
        assert d.max() <= 0.5, (program.name, float(d.max()))
        # the same check fails on the program as it was: uncompensated, its path misses by more than 1 um
        plain = path[np.unique(np.linspace(0, len(path) - 1, min(400, len(path))).round().astype(int))]
        missed = (np.array([ref.pose(M3_REFERENCE, dict(zip("XYZ", p[:3])), errors)[:3, 3] for p in plain])
                  if rotary is None else tool_points(reference, plain, truth))
        assert distance_um(missed, nominal, tree).max() > 1.0, program.name
        worst = max(worst, float(d.max()))
        compensated.append(f"{program.name} {d.max():.2f}")
    with capsys.disabled():
        print(f"\nLinuxCNC examples: {len(accepted)} mill programs accepted by LinuxCNC's interpreter, "
              f"{len(compensated)} compensated within 0.5 um (worst {worst:.3f} um; per program, um: "
              f"{', '.join(compensated)}), {len(refused)} refused as their moves depend on where a probe trips: "
              + "; ".join(refused))
    compensated = [c.split()[0] for c in compensated]
    assert sorted(n for n in accepted if n not in compensated) == sorted(PROBE_DEPENDENT)
    assert {"b-index.ngc", "daisy.ngc", "systems.ngc", "mmount.ngc", "gridprobe.ngc"} <= set(compensated)
    assert kinds == {"NURBS_FEED", "RIGID_TAP", "STRAIGHT_PROBE"} and len(compensated) >= 22


CAM = Path(__file__).parent / "data" / "cam"
#: the CAM programs' tools: lengths (mm) as a tool setter measures them
CAM_TOOLS = "T1 P1 Z35.5 D6 ;\nT2 P2 Z42.1 D5 ;\nT3 P3 Z28.25 D6.35 ;\n"
#: the canonical calls of the words a program says besides its moves (each must come out as it went in)
WORD_CALLS = ("SET_FEED_RATE", "SET_SPINDLE_SPEED", "START_SPINDLE_CLOCKWISE", "START_SPINDLE_COUNTERCLOCKWISE",
              "STOP_SPINDLE_TURNING", "FLOOD_ON", "FLOOD_OFF", "MIST_ON", "MIST_OFF", "SELECT_TOOL", "CHANGE_TOOL",
              "DWELL", "COMMENT", "MESSAGE", "PROGRAM_END", "PROGRAM_STOP", "SET_MOTION_CONTROL_MODE")
WORD = re.compile(r"^\s*\d+ N\S*\s+(" + "|".join(WORD_CALLS) + r"|USE_LENGTH_UNITS)\((.*)\)\s*$")


def words_in_order(stdout: str) -> list[tuple[str, str]]:
    """The word calls of an rs274 run in order, lengths in mm (feeds, G64 tolerances), the interpreter's own
    comments left out."""
    out, per = [], 1.0
    for m in filter(None, map(WORD.match, stdout.splitlines())):
        name, args = m.group(1), m.group(2).strip()
        if name == "USE_LENGTH_UNITS":
            per = 25.4 if "INCHES" in args else 1.0
        elif name == "COMMENT" and args.startswith('"interpreter:'):
            continue
        elif name == "SET_FEED_RATE":
            out.append((name, f"{float(args) * per:.4f}"))
        elif name == "SET_MOTION_CONTROL_MODE":
            mode, _, tolerance = args.partition(",")
            out.append((name, f"{mode} {float(tolerance or 0) * per:.4f}"))
        else:
            out.append((name, args))
    return out


def test_cam_posted_programs_compensated_with_every_word_kept(tmp_path, capsys):
    """Programs as the Fusion 360 LinuxCNC post and FreeCAD's linuxcnc post write them (G17 G21 G90 G94 G40 G49,
    G64 P, T1 M6, G43 H1, S M3, G54, M8, G0/G1/G2/G3 with I J, a helical ramp, G81/G83 drilling, G28 G91 Z0, M5 M9,
    M30; one in inches): each compensated on vmc3 with LinuxCNC's interpreter in front, rs274 accepts the output, its
    word calls (feeds, spindle, coolant, tool changes, dwell, comments, G64, the end) come out in the input's order,
    and its path through the independent exact model lands within 0.5 um of the input's."""
    rs274 = require_tool("rs274")
    python = system_python()
    (tmp_path / "tools.tbl").write_text(CAM_TOOLS)
    (tmp_path / "run.var").write_text(PARAMETERS)
    vmc3 = load_machine(MACHINES / "vmc3.machine")
    values = {p.symbol: 0.0 for p in vmc3.parameters} | VALUES
    errors = m3_errors(VALUES)
    base = ref.pose(M3_REFERENCE, {"X": 0.0, "Y": 0.0, "Z": 0.0})[:3, 3]
    columns = np.array([ref.pose(M3_REFERENCE, dict(zip("XYZ", e)))[:3, 3] - base for e in np.eye(3)])
    programs = sorted(CAM.glob("*.ngc"))
    assert len(programs) == 3
    report = []
    for program in programs:
        out = tmp_path / f"{program.stem}.comp.ngc"
        summary = compensate_gcode_file(vmc3, program, out, values, tol_um=0.5, force=True, interpreter="linuxcnc",
                                        tool_table=str(tmp_path / "tools.tbl"), parameters=str(tmp_path / "run.var"),
                                        start={a: 0.0 for a in vmc3.axis_names})
        # the output's header (its first five lines: %, three comments, the modes) alone, then the input, then the
        # output: the output's word calls are the header's, then the input's in order (its "(line N)" aside)
        (tmp_path / "header.ngc").write_text("\n".join(out.read_text().splitlines()[:5] + ["%", ""]))
        runs = []
        for text in (tmp_path / "header.ngc", program, out):
            (tmp_path / "words.var").write_text(PARAMETERS)
            run = subprocess.run([rs274, "-t", str(tmp_path / "tools.tbl"), "-v", str(tmp_path / "words.var"), "-g",
                                  str(text)], capture_output=True, text=True, cwd=tmp_path, timeout=300,
                                 env={**os.environ, "HOME": str(tmp_path)})
            assert run.returncode == 0, run.stderr[-500:]
            runs.append([w for w in words_in_order(run.stdout) if not re.fullmatch(r'"line \d+"', w[1])])
        header, runs = [w for w in runs[0] if w[0] != "PROGRAM_END"], runs[1:]
        assert len(header) == 4 and runs[1][:4] == header, runs[1][:6]
        assert runs[1][4:] == runs[0], program.name
        called = {w[0] for w in runs[0]}
        assert {"CHANGE_TOOL", "START_SPINDLE_CLOCKWISE", "PROGRAM_END"} <= called and called & {"FLOOD_ON", "MIST_ON"}
        q = output_commands(out, tmp_path)[1:]
        text = out.read_text()
        assert " G2 " in text or " G3 " in text  # arcs stay arcs
        rows = np.arange(len(q) - 1)
        s = np.array([0.0, 0.5])
        samples = np.vstack([(q[rows, None, :] + s[None, :, None] * (q[rows + 1] - q[rows])[:, None, :]
                              ).reshape(-1, 6), q[-1:]])
        actual = np.array([ref.pose(M3_REFERENCE, dict(zip("XYZ", p[:3])), errors)[:3, 3] for p in samples])
        path, _ = input_path(python, program, tmp_path)
        nominal = base + path[:, :3] @ columns
        tree = cKDTree(nominal)
        d = distance_um(actual, nominal, tree)
        assert d.max() <= 0.5, (program.name, float(d.max()))
        plain = path[np.unique(np.linspace(0, len(path) - 1, min(400, len(path))).round().astype(int))]
        missed = np.array([ref.pose(M3_REFERENCE, dict(zip("XYZ", p[:3])), errors)[:3, 3] for p in plain])
        assert distance_um(missed, nominal, tree).max() > 1.0, program.name
        report.append(f"{program.name}: {summary.splitlines()[0]}, worst {d.max():.2f} um, "
                      f"{len(runs[0])} word calls in order")
    with capsys.disabled():
        print("\nCAM programs: " + "; ".join(report))


def test_a_programs_own_words_before_its_end_are_kept(tmp_path):
    """M2 makes its own G94, F0 and M5 (not written again); the program's own G95, M9, G94 and M5 before it are
    (the M5 right after a G10 L2's new offset, as M2's own calls come after the offset M2 sets).
    G93's inverse time comes out as the feed per minute LinuxCNC's interpreter gives the move (F0.5 over 10 mm:
    F5 in G94), G95 as G95."""
    rs274 = require_tool("rs274")
    program = tmp_path / "end.ngc"
    program.write_text("G21 G90 G0 X10 Y10 Z-5\nM3 S1000\nM8\nG93\nG1 Y20 F0.5\nG94\nG1 X20 F300\nG54\nG95\nM9\n"
                       "G94\nG10 L2 P1 Z0\nM5\nM2\n")
    vmc3 = load_machine(MACHINES / "vmc3.machine")
    out = tmp_path / "end.comp.ngc"
    compensate_gcode_file(vmc3, program, out, {p.symbol: 0.0 for p in vmc3.parameters} | VALUES, tol_um=0.5,
                          force=True, interpreter="linuxcnc", start={a: 0.0 for a in vmc3.axis_names})
    runs = []
    for text in (program, out):
        (tmp_path / "end.var").write_text("")
        (tmp_path / "none.tbl").write_text("")
        run = subprocess.run([rs274, "-t", str(tmp_path / "none.tbl"), "-v", str(tmp_path / "end.var"), "-g",
                              str(text)], capture_output=True, text=True, cwd=tmp_path, timeout=300,
                             env={**os.environ, "HOME": str(tmp_path)})
        assert run.returncode == 0, run.stderr[-300:]
        # (F0 aside: G93 is written as the G94 it is to the interpreter, and G94 says F0 of its own)
        runs.append([w for w in words_in_order(run.stdout) if w[0] != "COMMENT" and w != ("SET_FEED_RATE", "0.0000")])
    text = out.read_text()
    assert re.search(r"\nG94\nF5\nG1 [^\n]*\(line 5\)\nG94\nF300\nG1 ", text), text
    written = text.split("F300\nG1 X")[1].splitlines()[1:]
    assert written == ["G95", "M9", "G94", "M5", "M2", "%"], written
    assert runs[1] == runs[0]  # the input's calls in order
