# ruff: noqa: E501 - the C sources below keep one statement per line
"""Benchmark: ns per call of the generated C error function of ca_head5 against a hand-written C that multiplies the
4×4 transforms with errors numerically (the way a controller would without machinedsl), and points/s of the python
target on 10⁶ points.

The hand-written version evaluates each of ca_head5's 37 error terms as a cubic in its axis position (Horner; the
shipped models are Legendre/poly cubics, first harmonics and constants: the same order of work), builds every
axis's small error transform Tr(δ)·Rot(ε) (first order, as a 4×4), multiplies the tool chain and the workpiece chain
P·L·motion·E with full 4×4 products, inverts the workpiece chain and subtracts the nominal pose (computed the same
way without errors), as a controller does it in a loop. Both are compiled with gcc -O2 in the same run.

Run: python benchmarks/gen_c_speed.py
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

from test_gen_common import machine, python_module, random_inputs, render, scaled_values, write  # noqa: E402

HAND = r"""
#include <math.h>
#include <string.h>
typedef double M4[4][4];
static void mul(M4 a, const M4 b) { M4 r; int i, j, k;
  for (i = 0; i < 4; i++) for (j = 0; j < 4; j++) { double s = 0; for (k = 0; k < 4; k++) s += a[i][k] * b[k][j]; r[i][j] = s; }
  memcpy(a, r, sizeof r); }
static void eye(M4 m) { memset(m, 0, sizeof(M4)); m[0][0] = m[1][1] = m[2][2] = m[3][3] = 1; }
static void trans(M4 m, double x, double y, double z) { eye(m); m[0][3] = x; m[1][3] = y; m[2][3] = z; }
static void rotx(M4 m, double a) { eye(m); m[1][1] = cos(a); m[1][2] = -sin(a); m[2][1] = sin(a); m[2][2] = cos(a); }
static void rotz(M4 m, double a) { eye(m); m[0][0] = cos(a); m[0][1] = -sin(a); m[1][0] = sin(a); m[1][1] = cos(a); }
static void small(M4 m, const double e[6], double sign) { /* first-order Tr(d)Rot(eps), sign -1 = inverse */
  eye(m); m[0][1] = -sign * e[5]; m[0][2] = sign * e[4]; m[1][0] = sign * e[5]; m[1][2] = -sign * e[3];
  m[2][0] = -sign * e[4]; m[2][1] = sign * e[3]; m[0][3] = sign * e[0]; m[1][3] = sign * e[1]; m[2][3] = sign * e[2]; }
static double horner(const double c[4], double q) { return c[0] + q * (c[1] + q * (c[2] + q * c[3])); }
static void inv(M4 out, M4 m) { int i, j; eye(out);
  for (i = 0; i < 3; i++) for (j = 0; j < 3; j++) out[i][j] = m[j][i];
  for (i = 0; i < 3; i++) out[i][3] = -(m[0][i] * m[0][3] + m[1][i] * m[1][3] + m[2][i] * m[2][3]); }
/* in: Y X Z C A L; coef[axis][6 components][4] and loc[axis][6]: error polynomials (um, urad) */
void hand_error(const double in[6], const double coef[5][6][4], const double loc[5][6], double out[6]) {
  const double d2r = 3.14159265358979323846 / 180.0, um = 1e-3, ur = 1e-6;
  double e[5][6], l[5][6]; int a, k; M4 tool, work, s, t, wi, nt, nw, nwi;
  double q[5]; q[0] = in[0]; q[1] = in[1]; q[2] = in[2]; q[3] = in[3] * d2r; q[4] = in[4] * d2r;
  for (a = 0; a < 5; a++) for (k = 0; k < 6; k++) {
    e[a][k] = horner(coef[a][k], a < 3 ? in[a] : in[a] * d2r) * (k < 3 ? um : ur);
    l[a][k] = loc[a][k] * (k < 3 ? um : ur); }
  /* workpiece chain: Y along -y, X along -x (inverse small transforms on the workpiece side) */
  eye(work); small(s, l[0], -1); mul(work, s); trans(t, 0, -q[0], 0); mul(work, t); small(s, e[0], -1); mul(work, s);
  small(s, l[1], -1); mul(work, s); trans(t, -q[1], 0, 0); mul(work, t); small(s, e[1], -1); mul(work, s);
  /* tool chain: Z at (0,0,600) along z, C about z, A at (0,0,-150) about x, tool at (0,0,-L) */
  trans(tool, 0, 0, 600); small(s, l[2], 1); mul(tool, s); trans(t, 0, 0, q[2]); mul(tool, t); small(s, e[2], 1); mul(tool, s);
  small(s, l[3], 1); mul(tool, s); small(s, e[3], 1); mul(tool, s); rotz(t, q[3]); mul(tool, t);
  trans(t, 0, 0, -150); mul(tool, t); small(s, l[4], 1); mul(tool, s); small(s, e[4], 1); mul(tool, s); rotx(t, q[4]); mul(tool, t);
  trans(t, 0, 0, -in[5]); mul(tool, t);
  inv(wi, work); mul(wi, tool);
  /* nominal */
  trans(nw, -q[1], -q[0], 0); trans(nt, 0, 0, 600 + q[2]); rotz(t, q[3]); mul(nt, t); trans(t, 0, 0, -150); mul(nt, t);
  rotx(t, q[4]); mul(nt, t); trans(t, 0, 0, -in[5]); mul(nt, t); inv(nwi, nw); mul(nwi, nt);
  for (k = 0; k < 3; k++) out[k] = (wi[k][3] - nwi[k][3]) * 1e3;
  /* orientation: R_act R_nom^T, small-angle vector */
  { double r[3][3]; int i, j; for (i = 0; i < 3; i++) for (j = 0; j < 3; j++)
      r[i][j] = wi[i][0] * nwi[j][0] + wi[i][1] * nwi[j][1] + wi[i][2] * nwi[j][2];
    out[3] = 0.5 * (r[2][1] - r[1][2]) * 1e6; out[4] = 0.5 * (r[0][2] - r[2][0]) * 1e6; out[5] = 0.5 * (r[1][0] - r[0][1]) * 1e6; }
}
"""

DRIVER = r"""
#include <math.h>
#include <stdio.h>
#include <time.h>
#include "ca_head5_error.h"
void hand_error(const double in[6], const double coef[5][6][4], const double loc[5][6], double out[6]);
static double now(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec + 1e-9 * t.tv_nsec; }
int main(void) {
  enum { N = 2000000 }; double in[6] = {10, 20, -100, 30, 40, 100}, out[6], sum = 0, coef[5][6][4], loc[5][6];
  int i, a, k, j; double t0, t1, t2;
  for (a = 0; a < 5; a++) for (k = 0; k < 6; k++) { loc[a][k] = 1.0 + a + k; for (j = 0; j < 4; j++) coef[a][k][j] = 1e-3 * (a + k + j + 1); }
  t0 = now();
  for (i = 0; i < N; i++) { in[0] = -300 + 600.0 * (i % 1000) / 1000; in[3] = (i % 360) - 180.0; ca_head5_error(in, out); sum += out[0] + out[5]; }
  t1 = now();
  for (i = 0; i < N; i++) { in[0] = -300 + 600.0 * (i % 1000) / 1000; in[3] = (i % 360) - 180.0; hand_error(in, (const double (*)[6][4])coef, (const double (*)[6])loc, out); sum += out[0] + out[5]; }
  t2 = now();
  { /* sanity: without errors the hand-written chain with errors equals its nominal chain */
    double zc[5][6][4] = {{{0}}}, zl[5][6] = {{0}}, z[6], worst = 0; hand_error(in, (const double (*)[6][4])zc, (const double (*)[6])zl, z);
    for (k = 0; k < 6; k++) worst = fabs(z[k]) > worst ? fabs(z[k]) : worst;
    printf("%.1f %.1f %g %g\n", 1e9 * (t1 - t0) / N, 1e9 * (t2 - t1) / N, sum, worst); }
  return 0;
}
"""


def time_c(m, values, order: int) -> tuple[float, float, float]:
    with tempfile.TemporaryDirectory() as tmp:
        folder = write(render(m, "c", values=values, order=order), Path(tmp))
        (folder / "hand.c").write_text(HAND)
        (folder / "driver.c").write_text(DRIVER)
        exe = folder / "bench"
        subprocess.run(["gcc", "-std=c99", "-O2", "-D_POSIX_C_SOURCE=199309L", "-o", str(exe), str(folder / "driver.c"),
                        str(folder / "ca_head5_error.c"), str(folder / "hand.c"), "-lm"], check=True)
        generated, hand, _, zero = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split()
    return float(generated), float(hand), float(zero)


def main() -> None:
    m = machine("ca_head5")
    rng = np.random.default_rng(1)
    values = scaled_values(m, rng)
    for order, what in ((1, "first order (--order 1)"), (2, "second order (default)")):
        g, h, zero = time_c(m, values, order)
        print(f"ca_head5 error(), {what}: generated C {g:.1f} ns/call, hand-written 4x4 numeric C {h:.1f} ns/call, "
              f"speed-up {h / g:.1f}x (goal >= 10x); hand-written without errors: {zero:.1e} um")

    py = python_module(m, values=values)
    inputs = random_inputs(m, np.random.default_rng(2), 1_000_000)
    py.error(**{k: v[:1000] for k, v in inputs.items()})
    t = time.perf_counter()
    py.error(**inputs)
    dt = time.perf_counter() - t
    print(f"python target error() on 1e6 points: {dt:.2f} s, {1e6 / dt:.3g} points/s")


if __name__ == "__main__":
    main()
