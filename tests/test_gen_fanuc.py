"""The fanuc target, parsed by a small Custom Macro B grammar and evaluated, against the python target.

The grammar and evaluator are written here from the Fanuc manual's rules, independently of the printer:
blocks ``#n=expr`` and ``IF [a OP b] THEN #n=expr``, expressions with + - * / and SIN COS (degrees) SQRT ABS
EXP LN, brackets ``[...]`` only, numbers with a decimal point and no exponent; argument specification I maps
the G65 letters to local variables.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from test_gen_common import machine, python_module, random_inputs, render, scaled_values

ARGUMENT_SPEC_I = {"A": 1, "B": 2, "C": 3, "I": 4, "J": 5, "K": 6, "D": 7, "E": 8, "F": 9, "H": 11, "M": 13,
                   "Q": 17, "R": 18, "S": 19, "T": 20, "U": 21, "V": 22, "W": 23, "X": 24, "Y": 25, "Z": 26}
TOKEN = re.compile(r"\s*(?:(?P<num>\d+\.\d*|\.\d+)|(?P<var>#\d+)|(?P<fn>SIN|COS|SQRT|ABS|EXP|LN)|(?P<op>LT|LE|GT|GE|EQ|NE)"
                   r"|(?P<sym>[-+*/\[\]]))")
FUNCTIONS = {"SIN": lambda d: math.sin(math.radians(d)), "COS": lambda d: math.cos(math.radians(d)),
             "SQRT": math.sqrt, "ABS": abs, "EXP": math.exp, "LN": math.log}
COMPARE = {"LT": lambda a, b: a < b, "LE": lambda a, b: a <= b, "GT": lambda a, b: a > b, "GE": lambda a, b: a >= b,
           "EQ": lambda a, b: a == b, "NE": lambda a, b: a != b}
MAX_LINE, MAX_DEPTH, MAX_DIGITS = 120, 5, 8


def tokens(text: str) -> list[tuple[str, str]]:
    out, pos = [], 0
    text = text.rstrip()
    while pos < len(text):
        m = TOKEN.match(text, pos)
        assert m and m.end() > pos, f"bad Macro B at {text[pos:]!r}"
        kind = m.lastgroup
        out.append((kind, m.group(kind)))
        pos = m.end()
    return out


class Expr:
    """Recursive descent over tokens: expr = term {(+|-) term}; term = factor {(*|/) factor};
    factor = [-] (number | #n | [expr] | FN[expr])."""

    def __init__(self, toks, variables):
        self.t, self.i, self.v = toks, 0, variables

    def peek(self):
        return self.t[self.i] if self.i < len(self.t) else (None, None)

    def take(self, value=None):
        tok = self.peek()
        assert value is None or tok[1] == value, f"expected {value}, got {tok}"
        self.i += 1
        return tok

    def expr(self):
        value = self.term()
        while self.peek()[1] in ("+", "-"):
            op = self.take()[1]
            value = value + self.term() if op == "+" else value - self.term()
        return value

    def term(self):
        value = self.factor()
        while self.peek()[1] in ("*", "/"):
            op = self.take()[1]
            value = value * self.factor() if op == "*" else value / self.factor()
        return value

    def factor(self):
        kind, text = self.take()
        if text == "-":
            return -self.factor()
        if kind == "num":
            digits = text.replace(".", "").lstrip("0")
            assert len(digits.rstrip("0")) <= MAX_DIGITS, f"constant {text} has more than {MAX_DIGITS} digits"
            return float(text)
        if kind == "var":
            n = int(text[1:])
            assert n in self.v, f"{text} read before it was set"
            return self.v[n]
        if text == "[":
            value = self.expr()
            self.take("]")
            return value
        if kind == "fn":
            self.take("[")
            value = FUNCTIONS[text](self.expr())
            self.take("]")
            return value
        raise AssertionError(f"unexpected {text}")


def _depth(line: str) -> int:
    depth = best = 0
    for c in line:
        depth += (c == "[") - (c == "]")
        best = max(best, depth)
    return best


def _assign(line: str, variables: dict[int, float]) -> None:
    target, expr = line.split("=", 1)
    n = int(target.strip()[1:])
    assert 1 <= n <= 33 or 100 <= n <= 199 or 500 <= n <= 999, f"variable #{n} out of range"
    parser = Expr(tokens(expr), variables)
    value = parser.expr()
    assert parser.i == len(parser.t), f"trailing text in {line!r}"
    variables[n] = value


def run_macro(program: str, arguments: dict[str, float], retained: dict[int, float] | None = None) -> dict[int, float]:
    """Evaluate the program after a G65 call with ``arguments`` (letter -> value); returns the variables."""
    lines = [line for line in program.splitlines() if line.strip()]
    assert lines[0] == "%" and lines[-1] == "%" and lines[-2] == "M99"
    assert re.fullmatch(r"O\d{4} \(.*\)", lines[1])
    variables = {ARGUMENT_SPEC_I[k]: v for k, v in arguments.items()}
    variables.update(retained or {})
    for line in lines[2:-2]:
        assert len(line) <= MAX_LINE, f"line of {len(line)} characters"
        if line.startswith("("):
            assert line.endswith(")") and "(" not in line[1:-1] and ")" not in line[1:-1]
            continue
        assert _depth(line) <= MAX_DEPTH, f"brackets nested {_depth(line)} deep: {line}"
        m = re.fullmatch(r"IF \[(.+?) (LT|LE|GT|GE|EQ|NE) (.+?)\] THEN (#\d+=.+)", line)
        if m:
            a, b = Expr(tokens(m.group(1)), variables).expr(), Expr(tokens(m.group(3)), variables).expr()
            if COMPARE[m.group(2)](a, b):
                _assign(m.group(4), variables)
            continue
        assert re.fullmatch(r"#\d+=.+", line), f"not a Macro B block: {line}"
        _assign(line, variables)
    return variables


def _letters(program: str) -> dict[str, str]:
    return {name: letter for letter, name in re.findall(r"\(ARG (\w) = (\w+)\)", program)}


@pytest.mark.parametrize("name", ["vmc3", "ca_head5", "trt_gear5", "kr5"])
def test_macro_b_evaluates_like_the_python_target(name):
    m = machine(name)
    rng = np.random.default_rng(9)
    values = scaled_values(m, rng)
    inputs = random_inputs(m, rng, 20)
    files = render(m, "fanuc", values=values, program=9123)
    program = files[f"O9123_{name}.nc"]
    letters = _letters(program)
    assert sorted(letters) == sorted(n.upper() for n in m.inputs)
    py = python_module(m, values=values)
    error = py.error(**inputs)
    command = py.compensate(**inputs)
    scale = np.abs(error).max()
    for i in range(20):
        args = {letters[n.upper()]: float(inputs[n][i]) for n in m.inputs}
        v = run_macro(program, args)
        got = np.array([v[100 + k] for k in range(6)])
        # constants carry 8 significant digits: agreement to ~1e-7 of the error's size
        assert np.abs(got - error[i]).max() < 1e-6 * scale
        for k, a in enumerate(m.axis_names):
            assert abs(v[106 + k] - command[a][i]) * 1000 < 1e-4  # um
    print(f"{name}: {len(program.splitlines())} lines, deepest nesting "
          f"{max(_depth(x) for x in program.splitlines() if not x.startswith('('))}")


def test_runtime_params_from_retained_variables():
    m = machine("vmc3")
    rng = np.random.default_rng(10)
    values = scaled_values(m, rng)
    inputs = random_inputs(m, rng, 3)
    program = render(m, "fanuc", runtime_params=True)["O9100_vmc3.nc"]
    retained = {500 + k: values[p.symbol] for k, p in enumerate(m.parameters)}
    letters = _letters(program)
    error = python_module(m, values=values).error(**inputs)
    for i in range(3):
        v = run_macro(program, {letters[n.upper()]: float(inputs[n][i]) for n in m.inputs}, retained)
        assert np.abs(np.array([v[100 + k] for k in range(6)]) - error[i]).max() < 1e-6 * np.abs(error).max()


def test_the_checker_rejects_what_a_control_would():
    with pytest.raises(AssertionError):
        run_macro("%\nO9100 (X)\n#1=[[[[[[1.0]]]]]]\nM99\n%", {})
    with pytest.raises(AssertionError):
        run_macro("%\nO9100 (X)\n#40=1.0\nM99\n%", {})
    with pytest.raises(AssertionError):
        run_macro("%\nO9100 (X)\n#1=1.23456789\nM99\n%", {})
    assert run_macro("%\nO9100 (X)\n#100=SIN[30.0] * [2.0 + #24]\nM99\n%", {"X": 1.0})[100] == pytest.approx(1.5)
