"""Run a program through LinuxCNC's interpreter (its Python module ``gcode``) and print the canonical path.

Run by the system Python that has LinuxCNC's modules (not the package's): ``python3 canon_stream.py PROGRAM
PARAMETERS [TOOLTABLE [INITCODE]]`` (INITCODE: a line run first, in mm: the start position as ``G53 G0 ...``).
This script imports nothing of the package. One line per event on stdout, fields separated by tabs, floats as
``repr`` (full precision), lengths in inches (the module's internal unit), angles in degrees:

- ``N seq distance``: the calls that follow come from line ``seq`` (of the file being read); ``distance``: 900
  (G90) or 910 (G91) before it;
- ``T`` / ``F`` x y z a b c u v w: a traverse / a feed to that point (program coordinates);
- ``A`` first second c1 c2 rotation third a b c u v w: an arc in the current plane (``arc_feed``'s arguments);
- ``P plane`` (1 XY, 2 YZ, 3 XZ, 4.. UVW planes); ``O index x .. w``: work offset G5x; ``G x .. w``: G92 offset;
  ``L x .. w``: tool length offset; ``R degrees``: XY rotation; ``S x .. w``: a straight probe towards that
  point; ``K x y z``: a rigid tap to that point (and back);
- last, ``E result seq message``: the interpreter's result (``result`` ≤ gcode.MIN_ERROR: success).

The parameter file and the tool table are read in mm (a metric machine). Tool data: the module looks tools up
in LinuxCNC's tool memory, which exists only in a running LinuxCNC; the
script creates it (in ``$HOME``, a temporary folder of the caller's) and loads TOOLTABLE into it.
"""

import ctypes
import sys

_TOOL = "_Z12tooldata_getP16CANON_TOOL_TABLEi"


class CanonicalTool(ctypes.Structure):
    """LinuxCNC's CANON_TOOL_TABLE: tool and pocket numbers, offsets (9 doubles), diameter, angles, orientation."""

    _fields_ = [("toolno", ctypes.c_int), ("pocketno", ctypes.c_int), ("offset", ctypes.c_double * 9),
                ("diameter", ctypes.c_double), ("frontangle", ctypes.c_double), ("backangle", ctypes.c_double),
                ("orientation", ctypes.c_int), ("padding", ctypes.c_char * 256)]


def tool_memory(table):
    """LinuxCNC's tool memory, created and filled from the tool table file ``table`` (or left empty)."""
    lib = ctypes.CDLL("libtooldata.so.0", mode=ctypes.RTLD_GLOBAL)
    stat = ctypes.create_string_buffer(1 << 20)
    lib._Z17tool_mmap_creatorPK13EMC_TOOL_STATi(stat, 0)
    lib._Z13tooldata_initb(False)
    if table:
        if lib._Z13tooldata_loadPKcPPc(table.encode(), None) != 0:
            sys.stdout.write(f"E\t-1\t0\tthe tool table {table} cannot be read\n")
            sys.exit(0)
    return lib


class Canon:
    """The canon object the interpreter calls: each call printed as one event line."""

    def __init__(self, out, lib, parameters):
        self.out = out
        self.write = out.write
        self.lib = lib
        self.parameter_file = parameters
        self.seq = -1

    def _emit(self, *fields):
        self.out.write("\t".join(map(str, fields)) + "\n")

    def next_line(self, state):
        self.seq = seq = state.sequence_number
        self.write(f"N\t{seq}\t{state.distance_mode}\n")

    # the moves, one per line of the program mostly: written without a call more
    def straight_traverse(self, x, y, z, a, b, c, u, v, w):
        self.write(f"T\t{x!r}\t{y!r}\t{z!r}\t{a!r}\t{b!r}\t{c!r}\t{u!r}\t{v!r}\t{w!r}\n")

    def straight_feed(self, x, y, z, a, b, c, u, v, w):
        self.write(f"F\t{x!r}\t{y!r}\t{z!r}\t{a!r}\t{b!r}\t{c!r}\t{u!r}\t{v!r}\t{w!r}\n")

    def arc_feed(self, *p):
        self._emit("A", *map(repr, p))

    def set_plane(self, plane):
        self._emit("P", plane)

    def set_g5x_offset(self, index, *p):
        self._emit("O", index, *map(repr, p))

    def set_g92_offset(self, *p):
        self._emit("G", *map(repr, p))

    def tool_offset(self, *p):
        self._emit("L", *map(repr, p))

    def set_xy_rotation(self, theta):
        self._emit("R", repr(theta))

    def straight_probe(self, *p):
        self._emit("S", *map(repr, p))

    def rigid_tap(self, *p):
        self._emit("K", *map(repr, p))

    def get_tool(self, index):
        tool = CanonicalTool()
        if not getattr(self.lib, _TOOL)(ctypes.byref(tool), index) == 0:
            return (-1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0)
        return (tool.toolno, *tool.offset, tool.diameter, tool.frontangle, tool.backangle, tool.orientation)

    def get_external_length_units(self):
        return 1.0

    def get_external_angular_units(self):
        return 1.0

    def get_axis_mask(self):
        return 511

    def get_block_delete(self):
        return 0

    def check_abort(self):
        return False

    def __getattr__(self, name):  # every other call (feed rate, dwell, comments, ...): rs274 gives those
        if name.startswith("__"):
            raise AttributeError(name)
        return lambda *args: None


def main():
    program, parameters = sys.argv[1], sys.argv[2]
    lib = tool_memory(sys.argv[3] if len(sys.argv) > 3 else "")
    import gcode

    # written in blocks, whatever PYTHONUNBUFFERED says: a system call per event costs more than the event
    out = open(sys.stdout.fileno(), "w", buffering=1 << 16, closefd=False)
    canon = Canon(out, lib, parameters)
    try:
        result, seq = gcode.parse(program, canon, "G21", sys.argv[4] if len(sys.argv) > 4 else "")
        message = gcode.strerror(result) if result > gcode.MIN_ERROR else ""
    except Exception as err:  # the module's own failure (e.g. an unreadable parameter file)
        result, seq, message = -1, canon.seq, f"{type(err).__name__}: {err}"
    out.write(f"E\t{result if message else 0}\t{seq}\t{' '.join(message.split())}\n")
    out.flush()


if __name__ == "__main__":
    main()
