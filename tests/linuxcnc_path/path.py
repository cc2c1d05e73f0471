"""The machine path of a program as LinuxCNC's interpreter reads it (its Python module ``gcode``): test code, run
by the system Python (``python3 path.py PROGRAM PARAMETERS TOOLTABLE INITCODE``), sharing nothing with machinedsl.

Prints one line per move in machine coordinates (mm, degrees), offsets applied as LinuxCNC's preview applies them
(rs274.interpret.Translated) plus the tool length offset: ``L x y z a b c`` for a straight move (a probe to its
target; a rigid tap to its bottom, then back), ``A x y z cx cy cz plane turns a b c`` for an arc (centre in its
plane, ``plane`` 1 XY, 2 YZ, 3 XZ), and ``E result message`` last. Splines and NURBS come from the module as the
straight moves LinuxCNC makes of them."""

import ctypes
import sys

import gcode
from rs274.interpret import Translated


class Tool(ctypes.Structure):
    _fields_ = [("toolno", ctypes.c_int), ("pocketno", ctypes.c_int), ("offset", ctypes.c_double * 9),
                ("diameter", ctypes.c_double), ("angles", ctypes.c_double * 2), ("orientation", ctypes.c_int),
                ("rest", ctypes.c_char * 256)]


LIB = ctypes.CDLL("libtooldata.so.0", mode=ctypes.RTLD_GLOBAL)


class Canon(Translated):
    parameter_file = sys.argv[2]

    def __init__(self):
        self.tool = [0.0] * 9
        self.plane = 1
        self.moves = 0

    def __getattr__(self, name):
        if name.startswith("__"):
            raise AttributeError(name)
        return lambda *args: None

    def _mm(self, p):
        x, y, z, a, b, c = self.rotate_and_translate(*p)[:6]
        return [25.4 * (x + self.tool[0]), 25.4 * (y + self.tool[1]), 25.4 * (z + self.tool[2]), a + self.tool[3],
                b + self.tool[4], c + self.tool[5]]

    def straight_traverse(self, *p):
        self.last = list(p)
        self.moves += 1
        if self.moves > 1:  # the first is INITCODE's
            print("L", *self._mm(p))

    straight_feed = straight_traverse
    straight_probe = straight_traverse

    def rigid_tap(self, x, y, z):
        start = list(self.last)
        print("L", *self._mm([x, y, z, *start[3:]]))
        print("L", *self._mm(start))

    def arc_feed(self, first, second, c1, c2, turns, third, a, b, c, u, v, w):
        axes = {1: (0, 1, 2), 2: (1, 2, 0), 3: (2, 0, 1)}[self.plane]
        end, centre = [0.0] * 9, list(self.last)
        end[3:9] = [a, b, c, u, v, w]
        end[axes[0]], end[axes[1]], end[axes[2]] = first, second, third
        centre[axes[0]], centre[axes[1]] = c1, c2
        self.last = end
        print("A", *self._mm(end)[:3], *self._mm(centre)[:3], self.plane, turns, *self._mm(end)[3:])

    def set_plane(self, plane):
        self.plane = plane

    def tool_offset(self, *p):
        self.tool = list(p)

    def get_tool(self, index):
        t = Tool()
        if LIB._Z12tooldata_getP16CANON_TOOL_TABLEi(ctypes.byref(t), index) != 0:
            return (-1, *[0.0] * 12, 0)
        return (t.toolno, *t.offset, t.diameter, *t.angles, t.orientation)

    def get_external_length_units(self):
        return 1.0

    def get_external_angular_units(self):
        return 1.0

    def get_axis_mask(self):
        return 511

    def get_block_delete(self):
        return 0


LIB._Z17tool_mmap_creatorPK13EMC_TOOL_STATi(ctypes.create_string_buffer(1 << 20), 0)
LIB._Z13tooldata_initb(False)
LIB._Z13tooldata_loadPKcPPc(sys.argv[3].encode(), None)
result, seq = gcode.parse(sys.argv[1], Canon(), "G21", sys.argv[4])
print("E", result if result > gcode.MIN_ERROR else 0, gcode.strerror(result) if result > gcode.MIN_ERROR else "")
