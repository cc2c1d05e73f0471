"""Fanuc/Haas programs as CAM posts write them (Fusion 360, Mastercam, HSM: %, O number, the safety line, G28 G91
Z0., T M6, G54, G43 Z H, arcs with R and I J, M98 P L subprograms, G68), compensated by the own Fanuc/Haas reader.

Each is checked by an INDEPENDENT expansion written here (``expand``: a small interpretation of the dialect in
plain numpy — subprograms, work offsets, tool lengths, G68, G53, G28 — sharing no code with the package) pushed
through an independent exact model of the erroneous machine (tests/reference.py): the compensated program, read
by this expansion as the controller reads it, lands within 0.5 µm of the input's path, and the uncompensated
program does not. Every refusal is located (FILE:LINE:COL)."""

from __future__ import annotations

import re

import numpy as np
import pytest
import reference as ref
from conftest import MACHINES
from identify_helpers import M3_REFERENCE, m3_errors
from scipy.spatial import cKDTree

from machinedsl.compensate.gcode import compensate_gcode_file
from machinedsl.errors import MachineDSLError
from machinedsl.language import load_machine

VALUES = {"EXX_a1": 6.0, "EXX_a2": -4.0, "EXX_a3": 2.5, "EYX_a1": 3.0, "EYX_a2": -2.0, "EYY_a1": -5.0,
          "EYY_a2": 3.5, "EYY_a3": 1.5, "EZY_a1": 2.0, "EZY_a2": -3.0, "EZZ_a1": 4.0, "EZZ_a2": 2.0, "EZZ_a3": -1.0,
          "EAX_c1": 0.02, "EA0Z_v": 25.0, "EB0Z_v": -20.0, "EC0X_v": 30.0}
# the controller's tables, as the shop has them (machine coordinates of each work origin, mm)
WORK = {"G54": (-150.0, -80.0, -380.0), "G55": (120.0, 60.0, -395.0), "G54.1 P2": (-60.0, 110.0, -372.5),
        "EXT": (0.5, -0.25, 0.0)}
OFFSETS = ("# work offsets of the shop's machine\nregister,X_mm,Y_mm,Z_mm\n"
           + "".join(f"{k},{x},{y},{z}\n" for k, (x, y, z) in WORK.items()) + "G28,0,0,0\nM6,,,0\nG73,,,0.2\nG83,,,0.5\n")
PECK_D = {73: 0.2, 83: 0.5}  # the retract d of G73 and G83 (Fanuc parameters 5114, 5115), mm
LENGTHS = {1: 100.0 - 0.02, 2: 120.5, 3: 87.25 + 0.013}
TOOLS = "H,length_mm,wear_mm\n1,100.,-0.02\n2,120.5,0\n3,87.25,0.013\n"
START = {"X": 0.0, "Y": 0.0, "Z": 0.0}

FUSION_FANUC = """%
O01001 (BRACKET)
(Using high feed G1 F5000. instead of G0.)
(T1 D=10. CR=0. - ZMIN=-5. - FLAT END MILL)
(T2 D=6. CR=0. TAPER=118DEG - ZMIN=-8. - DRILL)
N10 G90 G94 G17 G49 G40 G80
N15 G21
N20 G28 G91 Z0.
N25 G90

(2D CONTOUR1)
N30 T1 M6
N35 S8000 M3
N40 G54
N45 M8
N50 G0 X-12. Y-12.
N55 G43 Z15. H1
N60 G0 Z5.
N65 G1 Z-5. F400.
N70 G1 X70. F1200.
N75 G3 X82. Y0. R12.
N80 G1 Y38.
N85 G2 X62. Y58. I-20. J0.
N90 G1 X-2.
N95 G3 X-12. Y48. I0. J-10.
N100 G1 Y-12.
N105 G0 Z15.
N110 M5
N115 M9
N120 G28 G91 Z0.
N125 G90

(2D POCKET2)
N130 T2 M6
N135 S6000 M3
N140 G55
N145 M8
N150 G0 X20. Y20.
N155 G43 Z15. H2
N160 G0 Z3.
N165 G1 Z-2. F300.
N170 G2 X20. Y20. I10. J0. F900.
N175 G1 X35. Y35.
N180 G2 X15. Y35. R10.
N185 G3 X5. Y25. R-10.
N190 G0 Z15.
N195 M5 M9
N200 G28 G91 Z0.
N205 G90
N210 M30
%
"""

HAAS = """%
O02001 (FLANGE - HAAS VF2)
(T3 D=8. CR=0.5 - ZMIN=-3. - BULL NOSE END MILL)
G90 G94 G17 G49 G40 G80
G21
G28 G91 Z0.
G90
T3 M6
S9500 M3
G154 P2
G0 X40. Y0.
G43 Z20. H3
M8
G0 Z2.
G1 Z-3. F250.
G3 X-40. Y0. R40. F1500.
G3 X40. Y0. R40.
G1 X45.
G2 X0. Y45. I-45. J0.
G2 X-45. Y0. R45.
/M1
G0 Z20.
M9
G53 G0 Z-5.
G53 G0 X0. Y0.
M5
M30
%
"""

MASTERCAM_SUB = """%
O03001 (FRAME PROFILE)
(MATERIAL - ALUMINUM MM)
( T1 | 10. FLAT ENDMILL | H1 )
N100 G21
N102 G0 G17 G40 G49 G80 G90
N104 T1 M6
N106 G0 G90 G54 X-10. Y-10. S7000 M3
N108 G43 H1 Z25. M8
N110 G0 Z2.
N112 G1 Z0. F300.
N114 M98 P3002 L3
N116 G0 G90 Z25.
N118 M5
N120 G91 G28 Z0. M9
N122 G90
N124 M30
O3002 (PROFILE ONE STEP)
N200 G91 G1 Z-1.5 F300.
N202 G90 G1 X50. F1000.
N204 G2 X60. Y0. I0. J10.
N206 G1 Y30.
N208 G3 X50. Y40. R10.
N210 G1 X0.
N212 G1 X-10. Y30.
N214 G1 Y-10.
N216 M99
%
"""

ROTATED = """%
O04001 (ROTATED BOSS)
G90 G94 G17 G49 G40 G80
G21
G28 G91 Z0.
G90
T2 M6
S6000 M3
G54.1 P2
G0 X0. Y0.
G43 Z10. H2
G68 X10. Y5. R30.
G0 X-5. Y-5.
G1 Z-4. F200.
G1 X30. F800.
G3 X40. Y5. R10.
G1 Y25.
G2 X30. Y35. I-10. J0.
G91 G1 X-35.
G90 G1 Y-5.
G0 Z10.
G69
G0 X0. Y0.
G28 G91 Z0.
M5
M30
%
"""

DRILL = """%
O05001 (DRILL PLATE)
(T3 D=6.8 - ZMIN=-8. - DRILL)
N10 G90 G94 G17 G49 G40 G80
N15 G21
N20 G28 G91 Z0.
N25 G90
N30 T3 M6
N35 S3000 M3
N40 G55
N45 M8
N50 G0 X10. Y10.
N55 G43 Z15. H3
N60 G0 Z5.
N65 G98 G81 X10. Y10. Z-8. R2. F150.
N70 X30.
N75 Y30.
N80 G99 G82 X10. Y30. Z-4. R1. P500 F100.
N85 X20. Y20.
N90 G80
N95 G0 Z15.
N100 M5 M9
N105 G28 G91 Z0.
N110 M30
%
"""

HAAS_INCH = """%
O02002 (INCH PLATE)
G90 G94 G17 G49 G40 G80
G20
G28 G91 Z0.
G90
T1 M6
S5000 M3
G54
G0 X0.5 Y0.5
G43 Z0.6 H1
G1 Z-0.1 F20.
G1 X2.5 F40.
G3 X3. Y1. R0.5
G2 X2. Y2. I-1. J0.
G1 X0.5
G0 Z0.6
M98 P22003
G53 G0 Z-0.2
M30
O2003 (SPOT)
G0 X1. Y1.
G1 Z-0.05 F10.
G0 Z0.6
M99
%
"""

PECK = """%
O06001 (DEEP HOLES)
(T3 D=6.8 - ZMIN=-12. - DRILL)
N10 G90 G94 G17 G49 G40 G80
N15 G21
N20 G28 G91 Z0.
N25 G90
N30 T3 M6
N35 S2500 M3
N40 G54
N45 M8
N50 G0 X15. Y5.
N55 G43 Z20. H3
N60 G0 Z5.
N65 G98 G83 X15. Y5. Z-12. R2. Q3.5 F120.
N70 X35.
N75 G80
N80 G99 G73 X50. Y25. Z-7. R1. Q2. F150.
N85 Y40.
N90 G80
N95 G0 Z20.
N100 M5 M9
N105 G28 G91 Z0.
N110 M30
%
"""

# --- the independent expansion ---------------------------------------------------------------------------------

WORD = re.compile(r"([A-Z])\s*([-+]?\d*\.?\d*)")


def words_of(line: str) -> list[tuple[str, float, str]]:
    text = re.sub(r"\([^)]*\)", "", line).strip().lstrip("/").upper()
    return [(m.group(1), float(m.group(2)), m.group(2)) for m in WORD.finditer(text)]


def expand(program: str, work: dict, lengths: dict, start=(0.0, 0.0, 0.0)):
    """The program as a Fanuc/Haas controller runs it: a list of segments in machine coordinates (mm) —
    ("L", a, b, line) and ("A", a, b, centre, ccw, line) — the end of each source move (machine, mm), and the
    indices of the segments that start where the controller put the machine uncompensated (the start, G28, M6)."""
    lines = [s for s in program.splitlines()]
    programs: dict[int, int] = {}  # O number -> index of its first line
    for i, s in enumerate(lines):
        m = re.match(r"\s*O(\d+)", s)
        if m:
            programs[int(m.group(1))] = i
    pos = np.array(start, float)  # machine
    st = {"inc": False, "motion": None, "work": np.zeros(3), "tool": 0.0, "rot": None, "cycle": None, "back": 98,
          "scale": 1.0}
    segments, ends, fresh = [], [], [0]

    def to_machine(p):
        q = np.array(p, float)
        if st["rot"] is not None:
            cx, cy, a = st["rot"]
            d = q[:2] - (cx, cy)
            q[:2] = (cx + np.cos(a) * d[0] - np.sin(a) * d[1], cy + np.sin(a) * d[0] + np.cos(a) * d[1])
        return q + st["work"] + (0.0, 0.0, st["tool"])

    def to_program(m):
        q = np.array(m, float) - st["work"] - (0.0, 0.0, st["tool"])
        if st["rot"] is not None:
            cx, cy, a = st["rot"]
            d = q[:2] - (cx, cy)
            q[:2] = (cx + np.cos(a) * d[0] + np.sin(a) * d[1], cy - np.sin(a) * d[0] + np.cos(a) * d[1])
        return q

    def run(i: int, depth: int):
        nonlocal pos
        while i < len(lines):
            w = words_of(lines[i])
            number = i + 1
            i += 1
            g = [v for k, v, _ in w if k == "G"]
            m = [v for k, v, _ in w if k == "M"]
            if 20 in g or 21 in g:
                st["scale"] = 25.4 if 20 in g else 1.0
            by = {k: v * (st["scale"] if k in "XYZIJKR" else 1.0) for k, v, _ in w if k not in "GM"}
            if 98 in m:
                p_word = next(text for k, _, text in w if k == "P")
                times, number = ((int(by.get("L", 1)), int(p_word)) if int(p_word) in programs
                                 else (int(p_word[:-4]), int(p_word[-4:])))
                for _ in range(times):
                    run(programs[number] + 1, depth + 1)
                continue
            if 99 in m or 30 in m:
                return
            if 91 in g:
                st["inc"] = True
            if 90 in g:
                st["inc"] = False
            for code, name in ((54, "G54"), (55, "G55")):
                if code in g:
                    st["work"] = np.array(work[name]) + work["EXT"]
            if 154 in g or 54.1 in g:
                st["work"] = np.array(work[f"G54.1 P{int(by['P'])}"]) + work["EXT"]
            if 43 in g:
                st["tool"] = lengths[int(by["H"])]
            if 49 in g:
                st["tool"] = 0.0
            if 68 in g:
                st["rot"] = (by["X"], by["Y"], np.radians(by["R"] / st["scale"]))
                continue
            if 69 in g:
                st["rot"] = None
                continue
            if 28 in g:  # G28 G91 <axis>0.: to the reference position (machine 0) of the named axes
                pos = pos.copy()
                for k, a in enumerate("XYZ"):
                    if a in by:
                        pos[k] = 0.0
                fresh.append(len(segments))
                continue
            if 6 in m:
                pos = pos.copy()
                pos[2] = 0.0
                fresh.append(len(segments))
                continue
            for code in (0, 1, 2, 3):
                if code in g:
                    st["motion"] = code
                    st["cycle"] = None
            if 98 in g or 99 in g:
                st["back"] = 98 if 98 in g else 99
            if 80 in g:
                st["cycle"] = None
            for code in (73, 81, 82, 83):  # Fanuc's drilling cycles: Z bottom, R level, initial level = Z at the start
                if code in g:
                    st["cycle"] = (code, by["Z"], by["R"], to_program(pos)[2], by.get("Q", 0.0))
            if st["cycle"] is not None and ("X" in by or "Y" in by):
                code, bottom, r_level, initial, q = st["cycle"]
                p = to_program(pos)
                hole = [by.get("X", p[0]), by.get("Y", p[1])]
                levels = [p[2], r_level]
                if code in (81, 82):
                    levels.append(bottom)
                else:  # pecks of Q; G83 back to R after each, G73 back by d; then down to d above the last depth
                    reached = r_level
                    while reached > bottom + 1e-9:
                        if reached < r_level:
                            levels += [r_level, reached + PECK_D[code]] if code == 83 else [reached + PECK_D[code]]
                        reached = max(reached - q, bottom)
                        levels.append(reached)
                levels.append(initial if st["back"] == 98 else r_level)
                for level in levels:
                    end = to_machine([*hole, level])
                    segments.append(("L", pos, end, number))
                    ends.append(end)
                    pos = end
                continue
            axes = {a: by[a] for a in "XYZ" if a in by}
            if not axes and not ("I" in by or "J" in by):
                continue
            if 53 in g:
                end = pos.copy()
                for k, a in enumerate("XYZ"):
                    if a in axes:
                        end[k] = axes[a]
                segments.append(("L", pos, end, number))
                ends.append(end)
                pos = end
                continue
            p0 = to_program(pos)
            p1 = p0.copy()
            for k, a in enumerate("XYZ"):
                if a in axes:
                    p1[k] = p0[k] + axes[a] if st["inc"] else axes[a]
            end = to_machine(p1)
            if st["motion"] in (2, 3):
                ccw = st["motion"] == 3
                if "R" in by:
                    r = by["R"]
                    chord = p1[:2] - p0[:2]
                    half = np.linalg.norm(chord) / 2
                    h = np.sqrt(max(r * r - half * half, 0.0))
                    normal = np.array([-chord[1], chord[0]]) / (2 * half)
                    side = 1.0 if ccw == (r > 0) else -1.0
                    c = (p0[:2] + p1[:2]) / 2 + side * h * normal
                else:
                    c = p0[:2] + (by.get("I", 0.0), by.get("J", 0.0))
                centre = to_machine(np.array([c[0], c[1], p0[2]]))[:2]
                segments.append(("A", pos, end, centre, ccw, number))
            else:
                segments.append(("L", pos, end, number))
            ends.append(end)
            pos = end

    run(0, 0)
    return segments, np.array(ends), sorted(set(fresh))


def sample(segments, step: float = 0.25) -> np.ndarray:
    """Points along the segments (machine, mm): lines every ``step`` mm, arcs every ``step`` mm of arc."""
    points = [segments[0][1]]
    for s in segments:
        a, b = s[1], s[2]
        if s[0] == "L":
            n = max(1, int(np.ceil(np.linalg.norm(b - a) / step)))
            points += list(a + np.outer(np.arange(1, n + 1) / n, b - a))
            continue
        c, ccw = s[3], s[4]
        t0, t1 = np.arctan2(a[1] - c[1], a[0] - c[0]), np.arctan2(b[1] - c[1], b[0] - c[0])
        sweep = ((t1 - t0) if ccw else (t0 - t1)) % (2 * np.pi)
        sweep = 2 * np.pi if sweep < 1e-9 else sweep
        r = np.hypot(a[0] - c[0], a[1] - c[1])
        n = max(2, int(np.ceil(sweep * r / step)))
        u = np.arange(1, n + 1) / n
        th = t0 + (1 if ccw else -1) * sweep * u
        p = np.outer(1 - u, a) + np.outer(u, b)
        p[:, 0], p[:, 1] = c[0] + r * np.cos(th), c[1] + r * np.sin(th)
        points += list(p)
    return np.array(points)


def distance_um(points: np.ndarray, path: np.ndarray) -> np.ndarray:
    """Distance (µm) of each point to the polyline ``path``."""
    tree = cKDTree(path)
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


ERRORS = m3_errors(VALUES)
_BASE = ref.pose(M3_REFERENCE, {"X": 0.0, "Y": 0.0, "Z": 0.0})[:3, 3]
_COLUMNS = np.array([ref.pose(M3_REFERENCE, dict(zip("XYZ", e)))[:3, 3] - _BASE for e in np.eye(3)])


def nominal(q: np.ndarray) -> np.ndarray:
    return _BASE + q @ _COLUMNS  # vmc3's nominal tool position is affine in the axis commands


def actual(q: np.ndarray) -> np.ndarray:
    return np.array([ref.pose(M3_REFERENCE, dict(zip("XYZ", p)), ERRORS)[:3, 3] for p in q])


@pytest.fixture(scope="module")
def vmc3():
    machine = load_machine(MACHINES / "vmc3.machine")
    return machine, {p.symbol: 0.0 for p in machine.parameters} | VALUES


def tables(tmp_path):
    (tmp_path / "offsets.csv").write_text(OFFSETS)
    (tmp_path / "tools.csv").write_text(TOOLS)
    return str(tmp_path / "offsets.csv"), str(tmp_path / "tools.csv")


def compensate(machine, values, tmp_path, text: str, name: str, dialect: str = "auto", **options) -> str:
    offsets, tools = tables(tmp_path)
    src, out = tmp_path / f"{name}.nc", tmp_path / f"{name}.comp.nc"
    src.write_text(text)
    options = {"parameters": offsets, "tool_table": tools, "start": START} | options
    compensate_gcode_file(machine, src, out, values, tol_um=0.5, force=True, dialect=dialect, **options)
    return out.read_text()


def check_lands(text: str, out: str) -> tuple[float, float]:
    """(worst distance of the compensated program's actual path to the input's nominal path, the uncompensated
    program's worst), µm; also every move end of the input is reached."""
    segments_in, ends_in, _ = expand(text, WORK, LENGTHS)
    segments_out, _, fresh = expand(out, WORK, LENGTHS)
    path = nominal(sample(segments_in, 0.02))
    # (the first move after the start, a G28 or an M6 goes from where the controller put the machine, uncorrected,
    # to the corrected command there: a take-up of a few um, not part of the path)
    moved = actual(sample([s for k, s in enumerate(segments_out) if k not in fresh], 0.5))
    worst = float(distance_um(moved, path).max())
    reached = distance_um(nominal(ends_in), moved)
    assert reached.max() <= 0.5, float(reached.max())
    plain = float(distance_um(actual(sample(segments_in, 2.0)), path).max())
    return worst, plain


# --- the programs ------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("name,text,dialect", [("fusion_fanuc", FUSION_FANUC, "auto"), ("haas", HAAS, "haas"),
                                               ("mastercam_sub", MASTERCAM_SUB, "fanuc"),
                                               ("rotated", ROTATED, "auto"), ("drill", DRILL, "fanuc"),
                                               ("fanuc_inch", HAAS_INCH, "fanuc"), ("peck", PECK, "fanuc")])
def test_cam_program_lands_within_half_a_micrometre(name, text, dialect, vmc3, tmp_path, capsys):
    machine, values = vmc3
    out = compensate(machine, values, tmp_path, text, name, dialect)
    worst, plain = check_lands(text, out)
    with capsys.disabled():
        print(f"\n{name}: compensated worst {worst:.3f} um, uncompensated {plain:.2f} um, "
              f"{len(text.splitlines())} -> {len(out.splitlines())} lines")
    assert worst <= 0.5 and plain > 5.0, (worst, plain)
    lines = out.splitlines()
    # a program the same controller runs: its tape marks, its number first, its end kept
    number = next(s for s in text.splitlines() if s.startswith("O"))
    assert lines[0] == "%" and lines[1] == number and lines[-1] == "%" and "M30" in lines[-2]
    assert lines[2].startswith("(COMPENSATED FOR MACHINE VMC3")
    # the comments it adds are in the characters a Fanuc reads in comments (ISO 840: no lower case, no comma)
    theirs = set(re.findall(r"\([^)]*\)", text))
    ours = [c for c in re.findall(r"\([^)]*\)", out) if c not in theirs]
    assert ours and all(re.fullmatch(r"\([A-Z0-9 .\-+=/*:]*\)", c) for c in ours), ours
    # every non-motion word of the lines the controller runs is kept, in order
    kept = [w for s in text.splitlines() for w in re.findall(r"\b(?:[STHN]\d+\.?|M\d+|G(?:4[39]|5[4-9]|154)\b)",
                                                              re.sub(r"\([^)]*\)", "", s))
            if not w.startswith(("M98", "M99"))]
    body = re.sub(r"\([^)]*\)", "", out)
    written = re.findall(r"\b(?:[STHN]\d+\.?|M\d+|G(?:4[39]|5[4-9]|154)\b)", body)
    if "M98" not in text:
        assert written == kept


def test_the_expansion_reads_the_controller_s_tables():
    """The test's own expansion against hand arithmetic: G43 Z15. H1 in G54 is machine Z 15 + (-380) + 99.98."""
    segments, ends, _ = expand(FUSION_FANUC, WORK, LENGTHS)
    assert np.allclose(ends[0], [-12.0 - 150.0 + 0.5, -12.0 - 80.0 - 0.25, 0.0])
    assert np.allclose(ends[1], [-161.5, -92.25, 15.0 - 380.0 + 99.98])
    _, ends, _ = expand(ROTATED, WORK, LENGTHS)
    a = np.radians(30.0)
    x, y = 10.0 + np.cos(a) * -15.0 - np.sin(a) * -10.0, 5.0 + np.sin(a) * -15.0 + np.cos(a) * -10.0
    assert np.allclose(ends[2][:2], [x - 60.0 + 0.5, y + 110.0 - 0.25])


def test_output_keeps_offsets_for_the_controller_and_expands_what_the_program_says(vmc3, tmp_path):
    machine, values = vmc3
    out = compensate(machine, values, tmp_path, MASTERCAM_SUB, "sub", "auto")
    assert "G54" in out and "(G54 = X-150.0 Y-80.0 Z-380.0 + EXT X0.5 Y-0.25 Z0.0 FROM OFFSETS.CSV)" in out
    assert re.search(r"N108 G43 H1 G0 X\S+ Y\S+ Z\S+ M8 \(G43 H1 = 100\. \+ -0\.02 MM FROM TOOLS\.CSV\)", out), out
    assert out.count("(O3002 PASS ") == 3 and "(M98 P3002 L3 EXPANDED BELOW: O3002 3 PASSES)" in out
    assert "O3002 (PROFILE" not in out and "M98" not in re.sub(r"\([^)]*\)", "", out)
    rotated = compensate(machine, values, tmp_path, ROTATED, "rot", "auto")
    assert "(G68 X10. Y5. R30. WRITTEN INTO THE COORDINATES)" in rotated
    assert "G68" not in re.sub(r"\([^)]*\)", "", rotated) and "G69" not in re.sub(r"\([^)]*\)", "", rotated)


def test_zero_errors_round_trip(tmp_path):
    machine = load_machine(MACHINES / "vmc3.machine")
    zero = {p.symbol: 0.0 for p in machine.parameters}
    for name, text in (("fusion", FUSION_FANUC), ("rotated", ROTATED), ("sub", MASTERCAM_SUB)):
        out = compensate(machine, zero, tmp_path, text, name)
        _, ends_in, _ = expand(text, WORK, LENGTHS)
        _, ends_out, _ = expand(out, WORK, LENGTHS)
        reached = distance_um(ends_in, sample(expand(out, WORK, LENGTHS)[0], 0.05))
        assert reached.max() < 0.01 and len(ends_out) >= len(ends_in), name


def test_dialect_auto_detection_and_choice(vmc3, tmp_path):
    machine, values = vmc3
    # no program number, no M98: LinuxCNC's dialect (its own reader here), which refuses G54 by name
    plain = "G21 G90\nG54\nG0 X0 Y0 Z-100\n"
    with pytest.raises(MachineDSLError, match="G54 work offset is not applied by compensate's own reader"):
        compensate(machine, values, tmp_path, plain, "plain", "auto", interpreter="own", parameters=None,
                   tool_table=None)
    # the same program said to be Fanuc: read by the Fanuc reader (and refused: no decimal point)
    with pytest.raises(MachineDSLError) as info:
        compensate(machine, values, tmp_path, "G21 G90 G49\nG54\nG0 X0 Y0 Z-100\nM30\n", "f", "fanuc")
    assert str(info.value).endswith("Z-100 has no decimal point: Fanuc and Haas read it in least input increments "
                                    "or whole units by a parameter; write Z-100. (or the value meant)")
    assert ":3:10:" in str(info.value)
    with pytest.raises(MachineDSLError, match="LinuxCNC's interpreter reads LinuxCNC's dialect"):
        compensate(machine, values, tmp_path, FUSION_FANUC, "x", "auto", interpreter="linuxcnc")


HEAD = "%\nO1 (T)\nG90 G94 G17 G49 G40 G80\nG21\nG28 G91 Z0.\nG90\nT1 M6\nG54\nG0 X0. Y0.\nG43 Z10. H1\n"


@pytest.mark.parametrize("body,column,what", [
    ("#100=5.", 1, "'#100=5.': macro B variables and expressions (#, [ ]) are not expanded"),
    ("G1 X#100 F100.", 4, "macro B variables"),
    ("WHILE[#1LT3]DO1", 1, "macro B control flow (WHILE) is not expanded"),
    ("IF[#1GT0]GOTO10", 1, "macro B control flow (IF) is not expanded"),
    ("GOTO20", 1, "macro B control flow (GOTO"),
    ("G65 P9010 A1.", 1, "G65 macro call is not expanded"),
    ("G81 X1. Y1. Z-3. R2. F100.", 1, "G81 before the program says G98 or G99"),
    ("G98 G81 X1. Y1. Z-3. F100.", 5, "G81 without R"),
    ("G98 G82 X1. Y1. Z-3. R2. F100.", 5, "G82 without P"),
    ("G98 G81 X1. Y1. Z-3. R2. K3 F100.", 26, "K3 in G81: repeats and shifts are not expanded"),
    ("G91 G98 G81 X1. Y1. Z-3. R2. F100.", 9, "G81 in G91"),
    ("G98 G83 X1. Y1. Z-3. R2. F100.", 5, "G83 without Q"),
    ("G98 G83 X1. Y1. Z-3. R2. Q1 F100.", 26, "Q1: the peck depth Q is a positive length with a decimal point"),
    ("G98 G73 X1. Y1. Z-3. R2. Q0.0001 F100.", 26, "more than 10000 pecks per hole"),
    ("G84 X1. Y1. Z-3. R2. F100.", 1, "G84 canned cycle is not expanded"),
    ("G41 D1 G1 X5. F100.", 1, "G41 cutter compensation"),
    ("G92 X0. Y0.", 1, "G92 coordinate system setting"),
    ("G52 X1.", 1, "G52 local coordinate system"),
    ("G51 X0. Y0. P2000", 1, "G51 scaling"),
    ("G16", 1, "G16 polar coordinates"),
    ("G43 Z5. H7", 9, "H7: tools.csv has no row H 7"),
    ("G43 H1", 1, "G43 H1 without Z on the line"),
    ("G56", 1, "G56: offsets.csv has no row G56"),
    ("G154 P3", 1, "G154 is not a G-code compensate's Fanuc reader follows"),
    ("M98 P9999", 5, "M98 P9999: program O9999 is not in this file"),
    ("M99", 1, "M99 in the main program"),
    ("G1 X5 F100.", 4, "X5 has no decimal point"),
    ("/G1 X5. F100.", 1, "block delete ('/') on a line with G1"),
    ("G28", 1, "G28 without axis words: a Fanuc moves no axis, a Haas every axis"),
    ("G18 G68 X0. Y0. R10.", 5, "G68 outside G17"),
    ("G68 X0. Y0. Z0. R10.", 13, "G68 with Z: a three-dimensional coordinate rotation"),
    ("G68 X0. Y0.", 1, "G68 without R"),
    ("G1 X1. ,R2. F100.", 8, "corner rounding or chamfer"),
    ("G53 G91 G0 Z0.", 12, "G53 in G91"),
    ("G1 X900. F100.", 4, "X target 750.5 mm (machine coordinates) is outside the axis range -400 .. 400"),
    ("M97 P100", 1, "M97 (Haas local subprogram call"),
])
def test_refusals_are_located(body, column, what, vmc3, tmp_path):
    machine, values = vmc3
    text = HEAD + body + "\nM30\n%\n"
    with pytest.raises(MachineDSLError) as info:
        compensate(machine, values, tmp_path, text, "r", "fanuc")
    message = str(info.value)
    assert message.startswith(f"{tmp_path / 'r.nc'}:11:{column}: "), message
    assert what in message, message


@pytest.mark.parametrize("text,line,what", [
    ("%\nO1\nG21 G90 G49\nG0 X0. Y0. Z100.\nM30\n%\n", 4, "a move before the program sets its work system"),
    ("%\nO1\nG21 G54\nG49\nG0 X0. Y0. Z100.\nM30\n%\n", 5, "distance mode (G90/G91)"),
    ("%\nO1\nG21 G90 G54\nG0 X0. Y0. Z100.\nM30\n%\n", 4, "tool length (G43 H/G49)"),
    ("%\nO1\nG21 G90 G54 G49\nG0 X0. Y0. Z100.\nG1 X1.\n%\n", 5, "the main program has no end"),
    ("%\nO1\nG21 G90 G54 G49\nM98 P2\nM30\nO2\nG0 X1. Y1. Z100.\n%\n", 7, "program O2 has no M99"),
    ("%\nO1\nG21 G90 G54 G49\nM30\nG0 X1.\n%\n", 5, "a line after the end of a program"),
    ("%\nO1\nG21 G90 G54 G49 G17\nG0 X0. Y0. Z100.\nG98 G81 X1. Y1. Z90. R95. F100.\nZ80.\nM30\n%\n", 6,
     "Z80. in a canned cycle without a hole"),
    ("%\nO1\nG21 G90 G54 G49\nG0 X0. Y0. Z100.\nM98 P2\nM30\nO2\nM98 P2\nM99\n%\n", 8, "recursive"),
])
def test_program_structure_refusals_are_located(text, line, what, vmc3, tmp_path):
    machine, values = vmc3
    with pytest.raises(MachineDSLError) as info:
        compensate(machine, values, tmp_path, text, "s", "fanuc")
    message = str(info.value)
    assert re.match(rf"{re.escape(str(tmp_path / 's.nc'))}:{line}:\d+: ", message), message
    assert what in message, message


def test_positions_after_g28_and_m6_need_the_tables(vmc3, tmp_path):
    machine, values = vmc3
    (tmp_path / "bare.csv").write_text("register,X_mm,Y_mm,Z_mm\nG54,-150.,-80.,-380.\n")
    with pytest.raises(MachineDSLError) as info:
        compensate(machine, values, tmp_path, FUSION_FANUC, "bare", "fanuc", parameters=str(tmp_path / "bare.csv"))
    message = str(info.value)  # after G28 with no reference position, Z is not known at the first move
    assert re.match(r".*bare\.nc:16:\d+: position of Z unknown here", message), message
    # Haas: G28 is machine zero; a tool change still needs its M6 row
    haas = HAAS.replace("G154 P2", "G54")
    with pytest.raises(MachineDSLError, match=r"haas\.nc:11:4: position of Z unknown here"):
        compensate(machine, values, tmp_path, haas, "haas", "haas", parameters=str(tmp_path / "bare.csv"), start={})
    (tmp_path / "m6.csv").write_text("register,X_mm,Y_mm,Z_mm\nG54,-150.,-80.,-380.\nM6,,,0\n")
    out = compensate(machine, values, tmp_path, haas, "haas", "haas", parameters=str(tmp_path / "m6.csv"), start={})
    assert "G53 G0" in out  # with the tool-change row (and G28 at machine zero, Haas's) it is compensated
    # the same program said to be Fanuc's: G28's reference position is the controller's parameter, not known
    with pytest.raises(MachineDSLError, match=r"haas\.nc:11:4: position of Z unknown here"):
        compensate(machine, values, tmp_path, haas.replace("T3 M6", "T3"), "haas", "fanuc",
                   parameters=str(tmp_path / "bare.csv"), start={})


def test_command_line(vmc3, tmp_path, capsys):
    import json

    from machinedsl.cli import main

    machine, values = vmc3
    offsets, tools = tables(tmp_path)
    (tmp_path / "v.json").write_text(json.dumps(values))
    (tmp_path / "O1001.nc").write_text(FUSION_FANUC)
    base = ["compensate", str(MACHINES / "vmc3.machine"), "--gcode", str(tmp_path / "O1001.nc"), "-o",
            str(tmp_path / "out.nc"), "--values", str(tmp_path / "v.json"), "--start", "X=0,Y=0,Z=0", "--force"]
    assert main([*base, "--parameters", offsets, "--tool-table", tools]) == 0
    assert (tmp_path / "out.nc").read_text().splitlines()[:2] == ["%", "O01001 (BRACKET)"]
    capsys.readouterr()
    assert main([*base, "--parameters", offsets]) == 2  # no tool-length file: refused at the first G43 H
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"{tmp_path / 'O1001.nc'}:17:" in err[0] and "--tool-table tools.csv" in err[0], err
    assert main([*base, "--dialect", "linuxcnc", "--interpreter", "own"]) == 2  # LinuxCNC's plain reader: G54 refused
    assert "O1001.nc:14:5: G54 work offset is not applied by compensate's own reader" in capsys.readouterr().err


_FUZZ_WORDS = ["G0", "G1", "G2", "G3", "G90", "G91", "G17", "G18", "G20", "G21", "G28", "G43", "G49", "G53", "G54",
               "G54.1 P2", "G55", "G68", "G69", "G80", "G81", "G82", "G98", "G99", "G41", "G65", "M98 P2", "M99", "M30",
               "M6", "T1", "H1", "H9", "P500", "R2.", "R-5.", "F100.", "(c)", "#1=2", "[1]", "/", "%", "O1", "O2",
               "N5", "IF", ",R1.", "X10", "Q1.", "K2"]


def test_random_programs_never_crash(vmc3, tmp_path):
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st

    machine, values = vmc3
    offsets, tools = tables(tmp_path)
    number = st.floats(-60, 60, allow_nan=False).map(lambda v: f"{v:.3f}")
    word = st.one_of(st.sampled_from(_FUZZ_WORDS),
                     st.builds(lambda letter, v: letter + v, st.sampled_from(list("XYZIJKR")), number))
    program = st.lists(st.lists(word, max_size=6).map(" ".join), max_size=10).map("\n".join)

    @settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                     HealthCheck.function_scoped_fixture])
    @given(program)
    def run(body):
        src = tmp_path / "f.nc"
        src.write_text(f"%\nO1\nG21 G90 G17 G49 G54\nG0 X0. Y0. Z100.\n{body}\nM30\n%\n")
        try:
            compensate_gcode_file(machine, src, tmp_path / "f.out", values, tol_um=2.0, force=True,
                                  dialect="fanuc", parameters=offsets, tool_table=tools, start=START)
        except MachineDSLError as err:
            assert re.match(rf"{re.escape(str(src))}:\d+:\d+: ", str(err)), str(err)

    run()


def test_inch_program_and_fanuc_s_repeat_form(vmc3, tmp_path):
    """G20: words in inches, the tables in mm; M98 P22003 is O2003 twice (Fanuc's form), refused under Haas."""
    machine, values = vmc3
    out = compensate(machine, values, tmp_path, HAAS_INCH, "inch", "fanuc")
    assert out.count("(O2003 PASS ") == 2 and re.search(r"G53 G0 X\S+ Y\S+ Z-0\.\d{7} \(LINE 19\)\nM30", out), out
    _, ends, _ = expand(HAAS_INCH, WORK, LENGTHS)
    assert np.allclose(ends[1], [0.5 * 25.4 - 149.5, 0.5 * 25.4 - 80.25, 0.6 * 25.4 - 380.0 + 99.98])
    with pytest.raises(MachineDSLError, match=r"inch\.nc:18:5: M98 P22003: program O22003 is not in this file"):
        compensate(machine, values, tmp_path, HAAS_INCH, "inch", "haas")


def test_tables_read_their_units_and_refuse_located(tmp_path):
    from machinedsl.compensate.gcode.fanuc_tables import read_offsets, read_tool_lengths
    from machinedsl.compensate.gcode.units import ProgramUnits

    units = ProgramUnits.of(load_machine(MACHINES / "vmc3.machine"))  # axes Y, X, Z (the chain's order)
    offsets = read_offsets("register,X_in,Y_mm,Z_in\nG154 P7,1.,2.,-10.\nG28,,,0\n", "o.csv", units)
    y, x, z = (units.axes.index(a) for a in "YXZ")
    row = offsets.get("G54.1 P7")
    assert (row[x], row[y], row[z]) == (25.4, 2.0, -254.0)
    assert np.isnan(offsets.get("G28")[x]) and offsets.get("G28")[z] == 0.0
    tools = read_tool_lengths("H,length_in,wear_in\n4,4.,0.001\n", "t.csv", units)
    assert tools.lengths[4] == pytest.approx(4.001 * 25.4)
    for text, what in (("register,X_mm,Y_mm\n", "o.csv:1: no column for axis Z"),
                       ("register,X,Y_mm,Z_mm\n", "o.csv:1: column 'X': write the unit, X_mm or _in"),
                       ("register,X_mm,Y_mm,Z_mm\nG60,1,2,3\n", "o.csv:2: register 'G60'"),
                       ("register,X_mm,Y_mm,Z_mm\nG54,1,,3\n", "o.csv:2: G54 has no Y_mm"),
                       ("register,X_mm,Y_mm,Z_mm\nG54,1,2,nan\n", "o.csv:2: Z_mm 'nan' is not a finite number")):
        with pytest.raises(MachineDSLError, match=re.escape(what)):
            read_offsets(text, "o.csv", units)
    for text, what in (("T,length_mm\n", "t.csv:1: the header is H,length_mm[,wear_mm]"),
                       ("H,length_mm\n1,5\n1,6\n", "t.csv:3: H1 is given twice"),
                       ("H,length_mm\nx,5\n", "t.csv:2: H 'x' is not a whole number")):
        with pytest.raises(MachineDSLError, match=re.escape(what)):
            read_tool_lengths(text, "t.csv", units)


def test_pecking_cycles_need_their_retract(vmc3, tmp_path):
    """G83's d is the controller's parameter: without the offset file's G83 row the program is refused there."""
    machine, values = vmc3
    (tmp_path / "nod.csv").write_text(OFFSETS.replace("G83,,,0.5\n", ""))
    with pytest.raises(MachineDSLError, match=r"peck\.nc:15:9: G83: its retract distance d is the controller's "
                                              r"\(Fanuc parameter 5115, Haas setting 22\)"):
        compensate(*vmc3, tmp_path, PECK, "peck", "fanuc", parameters=str(tmp_path / "nod.csv"))
    out = compensate(machine, values, tmp_path, PECK, "peck", "fanuc")
    # hole 1: R 2, pecks to -1.5, -5, -8.5, -12 (each after R and 0.5 above the last): 4 feeds down, 4 rapids up
    first = [line for line in out.splitlines() if line.endswith("(LINE 15)")]
    assert sum(line.startswith("G1 ") for line in first) == 4 and len(first) == 2 + 4 + 3 * 2 + 1, first
