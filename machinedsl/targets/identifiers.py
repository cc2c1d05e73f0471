"""Names from a machine file that become identifiers in generated code, checked against the target language.

A machine file may call a param ``int``, an axis ``for`` or a machine ``print``; a plugin model may name a
parameter ``1st``. Each of those would break generated C or Python, or silently shadow something. For every
identifier the generated code takes from the machine (machine, axis, body, param, sensor, term and parameter names,
and the inputs ``dir_<AXIS>``, ``t``), ``check_identifiers`` reports what is wrong with it and a replacement
(the name *mangled*: ``int`` -> ``int_``), or None when it cannot be mangled and must be *rejected*.

Languages:

- ``c``: C99 keywords (and the later C11/C23 ones, which a C23 compiler rejects), names reserved to the
  implementation (``__x``, ``_X``: C99 7.1.3), names of the headers generated C includes (math.h, stdint.h,
  stddef.h, stdbool.h, stdlib.h, string.h, stdio.h) and, for external names, the 31 significant characters
  of C99 5.2.4.1. With ``strict=True`` also the "future library directions" of C99 7.26 (``E`` + digit or
  upper-case letter for errno.h — which ISO names like ``EXX_a1`` match — ``is``/``to``/``str``/``mem``/``wcs``
  + lower-case letter).
- ``python``: keywords, soft keywords and builtins (shadowing ``abs`` or ``max`` in a generated module is a
  silent bug).
- ``macrob`` (Fanuc Custom Macro B): names are not identifiers there; values live in numbered variables. An
  axis passed as a G65 argument must be a letter of argument specification I other than G, L, N, O, P
  (``MACRO_B_ARGUMENTS`` gives its local variable), and all values must fit the variable range the program
  uses (``MACRO_B_RANGES``); ``macro_b_variables`` numbers them.
"""

from __future__ import annotations

import builtins
import hashlib
import keyword
import re
from collections.abc import Iterable
from dataclasses import dataclass

from machinedsl.errors import MachineDSLError
from machinedsl.model import Machine

LANGUAGES = ("c", "python", "macrob")

C99_KEYWORDS = frozenset("""
    auto break case char const continue default do double else enum extern float for goto if inline int long
    register restrict return short signed sizeof static struct switch typedef union unsigned void volatile while
    _Bool _Complex _Imaginary
""".split())

#: keywords added by C11 and C23 (a newer compiler rejects them as names)
C_LATER_KEYWORDS = frozenset("""
    _Alignas _Alignof _Atomic _Generic _Noreturn _Static_assert _Thread_local _BitInt _Decimal32 _Decimal64
    _Decimal128 alignas alignof bool constexpr false nullptr static_assert thread_local true typeof typeof_unqual
""".split())

_MATH = """acos asin atan atan2 cos sin tan acosh asinh atanh cosh sinh tanh exp exp2 expm1 frexp ilogb ldexp log
    log10 log1p log2 logb modf scalbn scalbln cbrt fabs hypot pow sqrt erf erfc lgamma tgamma ceil floor nearbyint
    rint lrint llrint round lround llround trunc fmod remainder remquo copysign nan nextafter nexttoward fdim fmax
    fmin fma fpclassify isfinite isinf isnan isnormal signbit isgreater isgreaterequal isless islessequal
    islessgreater isunordered"""
#: names the headers of generated C declare (each math function also with the f and l suffix)
C_LIBRARY_NAMES = frozenset(
    [n + s for n in _MATH.split() for s in ("", "f", "l")]
    + """HUGE_VAL HUGE_VALF HUGE_VALL INFINITY NAN FP_INFINITE FP_NAN FP_NORMAL FP_SUBNORMAL FP_ZERO M_PI M_E
    math_errhandling MATH_ERRNO MATH_ERREXCEPT float_t double_t
    int8_t int16_t int32_t int64_t uint8_t uint16_t uint32_t uint64_t intptr_t uintptr_t intmax_t uintmax_t
    size_t ptrdiff_t wchar_t NULL offsetof max_align_t bool true false
    abs labs llabs div ldiv exit abort atexit malloc calloc realloc free atoi atof atol strtod strtol getenv
    system qsort bsearch rand srand memcpy memmove memset memcmp memchr strlen strcpy strncpy strcat strcmp
    strncmp strchr strstr printf fprintf sprintf snprintf puts putchar FILE EOF stdin stdout stderr
    errno assert main""".split())

#: C99 5.2.4.1: an implementation need only tell external identifiers apart by their first 31 characters
C_EXTERNAL_SIGNIFICANT = 31

PYTHON_RESERVED = frozenset(keyword.kwlist) | frozenset(getattr(keyword, "softkwlist", ()))
PYTHON_BUILTINS = frozenset(name for name in dir(builtins) if not name.startswith("_"))

#: G65 argument specification I: the letter -> the local variable it sets (G, L, N, O, P cannot be passed)
MACRO_B_ARGUMENTS = {"A": 1, "B": 2, "C": 3, "I": 4, "J": 5, "K": 6, "D": 7, "E": 8, "F": 9, "H": 11, "M": 13,
                     "Q": 17, "R": 18, "S": 19, "T": 20, "U": 21, "V": 22, "W": 23, "X": 24, "Y": 25, "Z": 26}
MACRO_B_NOT_ARGUMENTS = frozenset("GLNOP")
#: Macro B variable ranges (inclusive): local to a macro call, common (cleared at power-off), common retained
MACRO_B_RANGES = {"local": (1, 33), "common": (100, 199), "retained": (500, 999)}

_IDENTIFIER = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_C_FUTURE = re.compile(r"^(E[0-9A-Z]|(is|to|str|mem|wcs)[a-z])")


@dataclass(frozen=True)
class Identifier:
    """A name from the machine file that generated code uses, and what it names (for the messages)."""

    name: str
    role: str  # machine | axis | body | param | sensor | term | parameter | input
    external: bool = False  # visible to the linker in C (function names made from the machine name)


def machine_identifiers(machine: Machine) -> list[Identifier]:
    """Every name generated code takes from ``machine``, each once, in a fixed order."""
    found: list[Identifier] = [Identifier(machine.name, "machine", external=True)]
    found += [Identifier(a, "axis") for a in machine.axis_names]
    found += [Identifier(j.body, "body") for j in machine.joints]
    found += [Identifier(p.name, "param") for p in machine.params]
    found += [Identifier(s.name, "sensor") for s in machine.sensors]
    found += [Identifier(t.name, "term") for t in machine.terms]
    found += [Identifier(p.symbol, "parameter") for p in machine.parameters]
    found += [Identifier(i, "input") for i in machine.inputs]
    seen: set[str] = set()
    unique = []
    for ident in found:
        if ident.name not in seen:
            seen.add(ident.name)
            unique.append(ident)
    return unique


def problem(name: str, language: str, external: bool = False, strict: bool = False) -> str | None:
    """What is wrong with ``name`` as an identifier of ``language`` (c | python), or None."""
    if not _IDENTIFIER.match(name):
        return "is not an identifier (letters, digits and _, not starting with a digit)"
    if language == "c":
        if name in C99_KEYWORDS:
            return "is a C99 keyword"
        if name in C_LATER_KEYWORDS:
            return "is a C11/C23 keyword"
        if name.startswith("__") or re.match(r"^_[A-Z]", name):
            return "is reserved to the C implementation (starts with __ or _ and a capital, C99 7.1.3)"
        if name.startswith("_") and external:
            return "is reserved at file scope in C (starts with _, C99 7.1.3)"
        if name in C_LIBRARY_NAMES:
            return "is declared by a C standard header that generated code includes"
        if external and len(name) > C_EXTERNAL_SIGNIFICANT:
            return f"is longer than the {C_EXTERNAL_SIGNIFICANT} significant characters of a C99 external name"
        if strict and _C_FUTURE.match(name):
            return "is reserved for future C library names (C99 7.26)"
        return None
    if language == "python":
        if name in PYTHON_RESERVED:
            return "is a Python keyword"
        if name in PYTHON_BUILTINS:
            return "would shadow a Python builtin"
        if name.startswith("__") and name.endswith("__"):
            return "is a Python special (dunder) name"
        return None
    raise MachineDSLError(f"unknown target language '{language}' (known: {', '.join(LANGUAGES)})")


def mangle(name: str, language: str, taken: Iterable[str] = (), external: bool = False, strict: bool = False) -> str:
    """A name close to ``name`` that has no problem in ``language`` and is not in ``taken`` (deterministic)."""
    taken = set(taken)
    if problem(name, language, external, strict) is None and name not in taken:
        return name
    base = re.sub(r"[^A-Za-z0-9_]", "_", name) or "_"
    if base[0].isdigit():
        base = "n" + base
    if base.startswith("_"):
        base = "m" + base
    if external and language == "c" and len(base) > C_EXTERNAL_SIGNIFICANT:
        digest = hashlib.sha256(name.encode("utf-8")).hexdigest()[:8]
        base = base[: C_EXTERNAL_SIGNIFICANT - 9] + "_" + digest
    if problem(base, language, external, strict) is not None and problem(base + "_", language, external,
                                                                          strict) is not None:
        base = "m_" + base  # a reserved prefix (C99 7.26: EXX...) is not cured by a suffix
    for suffix in range(1000):
        candidate = base + ("" if suffix == 0 else "_" if suffix == 1 else f"_{suffix}")
        if external and language == "c" and len(candidate) > C_EXTERNAL_SIGNIFICANT:
            candidate = base[: C_EXTERNAL_SIGNIFICANT - len(str(suffix)) - 1] + f"_{suffix}"
        if problem(candidate, language, external, strict) is None and candidate not in taken:
            return candidate
    raise MachineDSLError(f"cannot find a usable {language} name for '{name}'")  # pragma: no cover


def check_identifiers(machine: Machine, language: str, reserved: Iterable[str] = (),
                      strict: bool = False) -> list[tuple[str, str, str | None]]:
    """``[(name, problem, replacement)]`` for every machine name unusable in ``language``'s generated code.

    ``replacement`` is the mangled name to use instead, or None when the name must be rejected (Macro B: an
    axis letter that cannot be passed, more values than variables). ``reserved`` adds names the generated
    code itself uses (its own functions and locals), which machine names must not collide with.
    """
    if language == "macrob":
        return _check_macro_b(machine)
    reserved = set(reserved)
    idents = machine_identifiers(machine)
    names = {i.name for i in idents}
    out: list[tuple[str, str, str | None]] = []
    taken = set(names) | reserved
    for ident in idents:
        what = problem(ident.name, language, ident.external, strict)
        if what is None and ident.name in reserved:
            what = "is a name the generated code uses itself"
        if what is None:
            continue
        replacement = mangle(ident.name, language, taken, ident.external, strict)
        taken.add(replacement)
        out.append((ident.name, f"{ident.role} '{ident.name}' {what}", replacement))
    return out


def safe_names(machine: Machine, language: str, reserved: Iterable[str] = (), strict: bool = False) -> dict[str, str]:
    """Every machine identifier -> the spelling generated code uses; MachineDSLError if one must be rejected."""
    problems = check_identifiers(machine, language, reserved, strict)
    rejected = [p for _, p, r in problems if r is None]
    if rejected:
        raise MachineDSLError(f"{machine.path}: {rejected[0]}" + (f" (and {len(rejected) - 1} more)"
                                                                   if len(rejected) > 1 else ""))
    mapping = {i.name: i.name for i in machine_identifiers(machine)}
    mapping.update({name: r for name, _, r in problems})
    return mapping


def describe(problems: list[tuple[str, str, str | None]]) -> list[str]:
    """One message line per problem: what is wrong and what generated code uses instead."""
    return [f"{p} — " + (f"generated code calls it {r}" if r is not None else "rename it in the machine file")
            for _, p, r in problems]


# ---- Macro B -----------------------------------------------------------------------------------------------
def _check_macro_b(machine: Machine, variables: str = "retained") -> list[tuple[str, str, str | None]]:
    out: list[tuple[str, str, str | None]] = []
    for axis in machine.axis_names:
        if len(axis) != 1 or not axis.isalpha() or axis.upper() != axis:
            out.append((axis, f"axis '{axis}' is not a single capital letter, so it cannot be a G65 argument", None))
        elif axis in MACRO_B_NOT_ARGUMENTS:
            out.append((axis, f"axis '{axis}' cannot be passed as a G65 argument (G, L, N, O and P cannot)", None))
    low, high = MACRO_B_RANGES[variables]
    count = len(machine.parameters) + len(machine.params)
    if count > high - low + 1:
        out.append((machine.name, f"machine '{machine.name}' needs {count} Macro B variables, more than the "
                    f"{high - low + 1} of #{low}-#{high}", None))
    return out


def macro_b_variables(names: Iterable[str], first: int = 500, variables: str = "retained") -> dict[str, int]:
    """Consecutive Macro B variable numbers for ``names`` from ``first``, all inside one range (else an error)."""
    names = list(names)
    low, high = MACRO_B_RANGES[variables]
    if not low <= first <= high:
        raise MachineDSLError(f"#{first} is outside the {variables} variables #{low}-#{high}")
    last = first + len(names) - 1
    if last > high:
        raise MachineDSLError(f"{len(names)} values from #{first} need up to #{last}, past the end of the "
                              f"{variables} variables #{low}-#{high}")
    return {name: first + k for k, name in enumerate(names)}
