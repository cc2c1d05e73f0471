"""The syntax tree of a machine file: frozen dataclasses with positions, made from lark's parse tree."""

from __future__ import annotations

from dataclasses import dataclass

from lark import Token, Transformer, v_args


@dataclass(frozen=True)
class Pos:
    line: int
    column: int
    end_column: int | None = None
    end_line: int | None = None  # the last line of a statement or block (None: same as ``line``)


#: the position of a node made from data by a structural edit (``machinedsl.language.edit``): in no file
NOWHERE = Pos(0, 0)


def _pos(item) -> Pos:
    if isinstance(item, Token):
        return Pos(item.line, item.column, item.end_column if item.end_line == item.line else None)
    meta = getattr(item, "meta", item)
    end_line = getattr(meta, "end_line", None)
    same_line = end_line == getattr(meta, "line", None)
    return Pos(meta.line, meta.column, meta.end_column if same_line else None, None if same_line else end_line)


# ---- expressions -------------------------------------------------------------------------------
@dataclass(frozen=True)
class Num:
    text: str
    pos: Pos


@dataclass(frozen=True)
class Ref:
    name: str
    pos: Pos


@dataclass(frozen=True)
class Neg:
    operand: Expr
    pos: Pos


@dataclass(frozen=True)
class BinOp:
    op: str
    left: Expr
    right: Expr
    pos: Pos


@dataclass(frozen=True)
class Call:
    func: str
    arg: Expr
    pos: Pos


Expr = Num | Ref | Neg | BinOp | Call


@dataclass(frozen=True)
class Vector:
    items: tuple[Expr, Expr, Expr]
    pos: Pos


# ---- statements --------------------------------------------------------------------------------
@dataclass(frozen=True)
class Name:
    text: str
    pos: Pos


@dataclass(frozen=True)
class NamedDirection:
    sign: str
    axis: Name
    pos: Pos


@dataclass(frozen=True)
class VectorDirection:
    vector: Vector
    pos: Pos


@dataclass(frozen=True)
class At:
    vector: Vector
    pos: Pos


@dataclass(frozen=True)
class Rotation:
    axis: Name
    angle: Expr
    pos: Pos


@dataclass(frozen=True)
class Turn:
    rotations: tuple[Rotation, ...]
    pos: Pos


@dataclass(frozen=True)
class Range:
    low: Expr
    high: Expr
    pos: Pos


Option = At | Turn | Range


@dataclass(frozen=True)
class UnitsStmt:
    items: tuple[tuple[Name, Name], ...]
    pos: Pos


@dataclass(frozen=True)
class ParamStmt:
    name: Name
    expr: Expr
    pos: Pos


@dataclass(frozen=True)
class BaseStmt:
    body: Name
    pos: Pos


@dataclass(frozen=True)
class AxisStmt:
    kind: Name  # linear | rotary
    axis: Name
    body: Name
    parent: Name
    motion: Name  # along | about
    direction: NamedDirection | VectorDirection
    options: tuple[Option, ...]
    pos: Pos


@dataclass(frozen=True)
class PlacedStmt:
    kind: Name  # fixed | workpiece | tool
    body: Name
    parent: Name
    options: tuple[Option, ...]
    pos: Pos


@dataclass(frozen=True)
class Arg:
    keyword: Name | None
    expr: Expr
    pos: Pos


@dataclass(frozen=True)
class ModelNode:
    """``name(args) [of=VAR] [values]``; ``of``: the variable written after the arguments (``poly(1) of=T_spindle``),
    None when it is not (an ``of=`` among ``args`` is the same thing written inside the parentheses)."""

    name: Name
    args: tuple[Arg, ...]
    values: tuple[Expr, ...] | None
    pos: Pos
    of: Name | None = None


@dataclass(frozen=True)
class ConstNode:
    expr: Expr
    pos: Pos


@dataclass(frozen=True)
class Tolerance:
    """``5 deg``, ``2 mm``: a size of error to expect (docs/language.md, "Tolerances")."""

    expr: Expr
    unit: Name
    pos: Pos


@dataclass(frozen=True)
class TermStmt:
    name: Name
    op: str  # "=" or "+="
    models: tuple[ModelNode | ConstNode, ...]
    pos: Pos
    within: tuple[Tolerance, ...] = ()


@dataclass(frozen=True)
class ErrorsBlock:
    axis: Name | None
    terms: tuple[TermStmt, ...]
    pos: Pos
    within: tuple[Tolerance, ...] = ()


@dataclass(frozen=True)
class SensorStmt:
    """``sensor T_spindle "spindle housing" unit degC [range 15 .. 60]`` (docs/thermal.md)."""

    name: Name
    label: str  # "" when none is given
    unit: Name
    options: tuple[Option, ...]
    pos: Pos


Statement = UnitsStmt | ParamStmt | BaseStmt | AxisStmt | PlacedStmt | ErrorsBlock | SensorStmt


@dataclass(frozen=True)
class MachineNode:
    name: Name
    title: str
    statements: tuple[Statement, ...]
    pos: Pos


def _name(token: Token) -> Name:
    return Name(str(token), _pos(token))


@v_args(meta=True)
class ToAst(Transformer):
    """lark tree -> AST. Rule names follow grammars/machine.lark."""

    def start(self, meta, children):
        return children[0]

    def machine(self, meta, children):
        name, title, *statements = children
        return MachineNode(_name(name), str(title)[1:-1] if title is not None else "", tuple(statements), _pos(meta))

    def units(self, meta, children):
        return UnitsStmt(tuple(children), _pos(meta))

    def unit(self, meta, children):
        return (_name(children[0]), _name(children[1]))

    def param(self, meta, children):
        return ParamStmt(_name(children[0]), children[1], _pos(meta))

    def base(self, meta, children):
        return BaseStmt(_name(children[0]), _pos(meta))

    def sensor(self, meta, children):
        name, label, unit, *options = children
        return SensorStmt(_name(name), str(label)[1:-1] if label is not None else "", _name(unit), tuple(options),
                          _pos(meta))

    def axis_joint(self, meta, children):
        kind, axis, body, parent, motion, direction, *options = children
        return AxisStmt(_name(kind), _name(axis), _name(body), _name(parent), _name(motion), direction,
                        tuple(options), _pos(meta))

    def placed(self, meta, children):
        kind, body, parent, *options = children
        return PlacedStmt(_name(kind), _name(body), _name(parent), tuple(options), _pos(meta))

    def at(self, meta, children):
        return At(children[0], _pos(meta))

    def turn(self, meta, children):
        return Turn(tuple(children), _pos(meta))

    def rotation(self, meta, children):
        return Rotation(_name(children[0]), children[1], _pos(meta))

    def range(self, meta, children):
        return Range(children[0], children[1], _pos(meta))

    def named_direction(self, meta, children):
        return NamedDirection(str(children[0]), _name(children[1]), _pos(meta))

    def vector_direction(self, meta, children):
        return VectorDirection(children[0], _pos(meta))

    def vector(self, meta, children):
        return Vector((children[0], children[1], children[2]), _pos(meta))

    def errors(self, meta, children):
        axis, *terms, within = children
        return ErrorsBlock(_name(axis) if axis is not None else None, tuple(terms), _pos(meta), within or ())

    def term(self, meta, children):
        name, op, models, within = children
        return TermStmt(_name(name), str(op), models, _pos(meta), within or ())

    def within(self, meta, children):
        return tuple(children)

    def tolerance(self, meta, children):
        expr, unit = children
        return Tolerance(expr, _name(unit), _pos(meta))

    def models(self, meta, children):
        return tuple(children)

    def model(self, meta, children):
        name, args, of, values = children
        return ModelNode(_name(name), tuple(args or ()), tuple(values) if values is not None else None, _pos(meta),
                         of)

    def of(self, meta, children):
        return _name(children[0])

    def constant(self, meta, children):
        return ConstNode(children[0], _pos(meta))

    def signed_number(self, meta, children):
        sign, number = children
        num = Num(str(number), _pos(number))
        return Neg(num, _pos(meta)) if sign is not None and str(sign) == "-" else num

    def arguments(self, meta, children):
        return list(children)

    def positional(self, meta, children):
        return Arg(None, children[0], _pos(meta))

    def keyword(self, meta, children):
        return Arg(_name(children[0]), children[1], _pos(meta))

    def values(self, meta, children):
        return list(children)

    # expressions
    def number(self, meta, children):
        return Num(str(children[0]), _pos(children[0]))

    def name(self, meta, children):
        return Ref(str(children[0]), _pos(children[0]))

    def call(self, meta, children):
        return Call(str(children[0]), children[1], _pos(meta))

    def neg(self, meta, children):
        return Neg(children[0], _pos(meta))

    def _binary(op):  # noqa: N805 - a small factory for the four operators
        def rule(self, meta, children):
            return BinOp(op, children[0], children[1], _pos(meta))

        return rule

    add = _binary("+")
    sub = _binary("-")
    mul = _binary("*")
    div = _binary("/")
    pow = _binary("^")
