"""Conditions and expressions of test sequences: a small language over signal names.

``parse_expr(text, pos)`` checks the text against an allow-list and gives an immutable
:class:`Expr`; ``Expr.bind(resolve, choices, period_ns)`` turns it once into an
:class:`Evaluator` whose ``step(t_ns)`` the loop thread calls every cycle.

The language (Python's expression syntax, read with :mod:`ast` and never executed)::

    VCU_Status.VCU_DriveMode == "Electric"          a choice name compared to a signal
    abs(ECU_A.Speed - ECU_B.Speed) < 5 and ECU_C.$valid == 1
    der(node:powertrain.jerk_mps3) > 0 or not filt(M.S, 0.05) >= 2.5

- numbers; strings only as a signal's choice name on one side of ``==`` / ``!=`` (the number the
  ``choices`` table gives for it);
- signals ``Message.Signal``, statuses ``Message.$valid`` / ``$timeout`` / ``$e2e``, node ports
  ``node:name.port``; only ASCII outside strings; no name starting with ``__``;
- ``< <= > >= == !=`` (chained as in Python), ``and or not``, ``+ - * /``, unary ``-`` and ``+``,
  parentheses; calls only to ``abs(x)``, ``min(a, b, ...)``, ``max(a, b, ...)``, ``der(x)`` and
  ``filt(x, tau_s)``. Anything else is a :class:`SequenceError` at the offending token.

Values: comparisons, ``and``, ``or`` and ``not`` give 1.0 / 0.0; a value is true when it is neither
0 nor NaN (:meth:`Evaluator.holds`); ``x / 0`` is ±inf (NaN for 0 / 0) as in IEEE 754.
``der(x)`` [unit/s] is the backward difference over the last step (0 on the first);
``filt(x, tau_s)`` is a first-order low-pass, exact for the step: alpha = 1 - exp(-dt/tau),
starting at the first value. Both keep state, updated every ``step`` whether or not ``and`` /
``or`` look at them; ``dt`` is the time since the previous ``step`` (one loop period when called
every cycle).

Speed: ``bind`` compiles the tree into nested closures (constants folded, a comparison with a
constant specialised), so ``step`` walks no AST. One ``step`` of
``abs(A.x - B.y) < 5 and C.$valid == 1`` over getters like :meth:`rig.view.RigView.ref` takes
about 0.45 µs, ``der(A.x) > 1 and C.$valid == 1`` about 0.5 µs (timeit, best of 5 × 200 000
steps, Python 3.11 on the shared 2-core development machine); ``parse_expr`` + ``bind`` about
0.1 ms.
"""

from __future__ import annotations

import ast
import math
import operator
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from functools import reduce

from rig.sequence.errors import SequenceError, SourcePos

__all__ = ["FUNCTIONS", "MAX_DEPTH", "MAX_LENGTH", "STATUSES", "Evaluator", "Expr", "parse_expr"]

Getter = Callable[[], float]
Resolve = Callable[[str], Getter]
Choices = Callable[[str], Mapping[str, float] | None]

FUNCTIONS = ("abs", "min", "max", "der", "filt")
STATUSES = ("$valid", "$timeout", "$e2e")
MAX_LENGTH = 2000  # characters of one expression
MAX_DEPTH = 100  # nesting levels of one expression

# "$" and the ":" of "node:" become this letter before Python reads the text: the same length, so
# columns stay, and nobody can type it (only ASCII outside strings).
_MARK = "ǂ"
_NODE = "node" + _MARK
_SCAN = re.compile(
    r"""(?P<string>'(?:[^'\\\n]|\\.)*'|"(?:[^"\\\n]|\\.)*")"""
    r"|(?P<node>\bnode:(?=[A-Za-z_]))|\$(?P<status>\w*)|(?P<bad>[^\t\n\x20-\x7e])"
)
_CONTROL = re.compile(r"[\x00-\x08\x0b-\x1f\x7f]")
_ALLOWED = "+ - * /, comparisons, and, or, not"
_SIGNAL_FORMS = "Message.Signal, Message.$valid or node:name.port"


@dataclass(frozen=True)
class _Takes:
    """How many arguments a function takes."""

    least: int
    most: int | None
    text: str


_TAKES = {
    "abs": _Takes(1, 1, "1 argument"), "der": _Takes(1, 1, "1 argument"),
    "filt": _Takes(2, 2, "2 arguments (x, tau_s)"),
    "min": _Takes(2, None, "at least 2 arguments"), "max": _Takes(2, None, "at least 2 arguments"),
}
_WHAT: dict[type[ast.AST], str] = {
    ast.Subscript: "subscripts", ast.Slice: "slices", ast.Lambda: "lambdas",
    ast.ListComp: "comprehensions", ast.SetComp: "comprehensions", ast.DictComp: "comprehensions",
    ast.GeneratorExp: "comprehensions", ast.NamedExpr: "assignments (:=)",
    ast.JoinedStr: "f-strings", ast.IfExp: "conditional expressions (if/else)",
    ast.List: "lists", ast.Tuple: "tuples", ast.Dict: "dicts", ast.Set: "sets",
    ast.Starred: "starred arguments", ast.Await: "await", ast.Yield: "yield",
    ast.YieldFrom: "yield",
}


def _shown(text: str) -> str:
    """``text`` as the user wrote it (the placeholder letter back to ``node:`` and ``$``)."""
    return text.replace(_NODE, "node:").replace(_MARK, "$")


def _brief(text: str) -> str:
    """``text`` shortened to 60 characters for a message."""
    return text if len(text) <= 60 else text[:57] + "..."


@dataclass(frozen=True)
class _Source:
    """Maps positions in the expression's text to positions in its file."""

    pos: SourcePos  # of the first character
    lines: tuple[str, ...]  # as Python reads them (with the placeholder letter)

    def at(self, lineno: int, col: int) -> SourcePos:
        """Line ``lineno`` (1-based) of the expression, ``col`` characters in (0-based)."""
        if lineno <= 1:
            return self.pos.shifted(col)
        if not self.pos.line:
            return SourcePos(self.pos.file)
        return SourcePos(self.pos.file, self.pos.line + lineno - 1, col + 1)

    def _chars(self, lineno: int, col_bytes: int) -> int:
        return len(self.lines[lineno - 1].encode()[:col_bytes].decode())

    def start(self, node: ast.expr | ast.keyword) -> SourcePos:
        return self.at(node.lineno, self._chars(node.lineno, node.col_offset))

    def attr(self, node: ast.Attribute) -> SourcePos:
        """Where the attribute name of ``node`` (after its dot) starts."""
        line = node.end_lineno or node.lineno
        return self.at(line, self._chars(line, node.end_col_offset or 0) - len(node.attr))

    def after(self, node: ast.expr) -> SourcePos:
        """The first token after ``node`` and its closing parentheses (an operator)."""
        lineno = node.end_lineno or node.lineno
        col = self._chars(lineno, node.end_col_offset or 0)
        while lineno <= len(self.lines):
            line = self.lines[lineno - 1]
            while col < len(line) and line[col] in " \t)":
                col += 1
            if col < len(line):
                return self.at(lineno, col)
            lineno, col = lineno + 1, 0
        return self.start(node)

    def text(self, node: ast.expr) -> str:
        """``node`` as written (shortened to 60 characters)."""
        text = ast.get_source_segment("\n".join(self.lines), node) or ast.unparse(node)
        return _brief(_shown(text))

    def error(self, node: ast.expr | ast.keyword, text: str) -> SequenceError:
        return SequenceError(self.start(node), text)


def _number_literal(node: ast.expr) -> float | None:
    """The value of a number literal (inf when too large for a float); None if not one."""
    if not isinstance(node, ast.Constant):
        return None
    value = node.value
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    try:
        return float(value)
    except OverflowError:
        return math.inf


def _is_ref(node: ast.expr) -> bool:
    return isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)


def _ref_name(node: ast.Attribute) -> str:
    """The signal name of a checked reference, as written: "M.S", "M.$valid", "node:n.port"."""
    assert isinstance(node.value, ast.Name)
    return _shown(f"{node.value.id}.{node.attr}")


class _Checker:
    """Walks a parsed tree: raises at anything outside the language, collects the names."""

    def __init__(self, src: _Source) -> None:
        self.src = src
        self.names: set[str] = set()

    def number(self, node: ast.expr, depth: int) -> None:
        """Check ``node`` as an operand of arithmetic, a call or a condition (no string)."""
        if self.check(node, depth):
            raise self.src.error(node, f'{self.src.text(node)} is a string: a string is only a '
                                       'choice name compared to a signal with == or !=')

    def check(self, node: ast.expr, depth: int) -> bool:
        """Check ``node``; True if it is a string (a choice name, only right in a comparison)."""
        if depth > MAX_DEPTH:
            raise self.src.error(node, f"expression nested more than {MAX_DEPTH} levels deep")
        match node:
            case ast.Constant(value=str()):
                return True
            case ast.Constant():
                self._literal(node)
            case ast.Attribute() | ast.Name():
                self.names.add(self._ref(node))
            case ast.UnaryOp(op=ast.USub() | ast.UAdd() | ast.Not()):
                self.number(node.operand, depth + 1)
            case ast.BinOp(op=ast.Add() | ast.Sub() | ast.Mult() | ast.Div()):
                self.number(node.left, depth + 1)
                self.number(node.right, depth + 1)
            case ast.UnaryOp():
                raise self.src.error(node, f"operator not allowed in {self.src.text(node)!r} "
                                           f"(allowed: {_ALLOWED})")
            case ast.BinOp():
                raise SequenceError(self.src.after(node.left), "operator not allowed in "
                                                               f"{self.src.text(node)!r} "
                                                               f"(allowed: {_ALLOWED})")
            case ast.BoolOp():
                for operand in node.values:
                    self.number(operand, depth + 1)
            case ast.Compare():
                self._compare(node, depth)
            case ast.Call():
                self._call(node, depth)
            case _:
                what = _WHAT.get(type(node), f"{type(node).__name__} expressions")
                raise self.src.error(node, f"{what} are not allowed in an expression (only "
                                           f"numbers, signals, {_ALLOWED}, {', '.join(FUNCTIONS)})")
        return False

    def _literal(self, node: ast.Constant) -> None:
        number = _number_literal(node)
        if number is None:
            raise self.src.error(node, f"{self.src.text(node)} is not a number or a string")
        if not math.isfinite(number):
            raise self.src.error(node, f"number {self.src.text(node)} is out of range")

    def _identifier(self, name: str, at: SourcePos) -> None:
        if name.startswith("__"):
            raise SequenceError(at, 'names starting with "__" are not allowed, '
                                    f'got "{_shown(name)}"')

    def _ref(self, node: ast.Attribute | ast.Name) -> str:
        if isinstance(node, ast.Name):
            self._identifier(node.id, self.src.start(node))
            if node.id.startswith(_NODE):
                raise self.src.error(node, f'"{_shown(node.id)}" needs a port: node:name.port')
            if node.id in FUNCTIONS:
                raise self.src.error(node, f'function "{node.id}" must be called: {node.id}(...)')
            raise self.src.error(node, f'"{node.id}" is not a signal: write {_SIGNAL_FORMS}')
        chain = [node]  # the attributes, outermost first
        while isinstance(chain[-1].value, ast.Attribute):
            chain.append(chain[-1].value)
        for part in chain:
            self._identifier(part.attr, self.src.attr(part))
        base = chain[-1].value
        if not isinstance(base, ast.Name):
            raise SequenceError(self.src.attr(chain[-1]), f'attribute ".{_shown(chain[-1].attr)}" '
                                                          f'of {self.src.text(base)!r} is not '
                                                          f'allowed: a signal is {_SIGNAL_FORMS}')
        self._identifier(base.id, self.src.start(base))
        if len(chain) > 1:
            raise SequenceError(self.src.attr(chain[-2]), f'"{self.src.text(node)}" has too many '
                                                          f'parts: a signal is {_SIGNAL_FORMS}')
        if _NODE in node.attr:
            raise SequenceError(self.src.attr(node), f'"{self.src.text(node)}": node:name.port '
                                                     "starts with node:")
        if node.attr.startswith(_MARK) and base.id.startswith(_NODE):
            raise SequenceError(self.src.attr(node), f'"{_ref_name(node)}": a node port has no '
                                                     f'status ({", ".join(STATUSES)} are of '
                                                     "messages)")
        return _ref_name(node)

    def _compare(self, node: ast.Compare, depth: int) -> None:
        operands = [node.left, *node.comparators]
        strings = [self.check(o, depth + 1) for o in operands]
        for i, op in enumerate(node.ops):
            left, right = operands[i], operands[i + 1]
            if type(op) not in _COMPARE:
                raise SequenceError(self.src.after(left), f"comparison operator not allowed in "
                                                          f"{self.src.text(node)!r} (allowed: "
                                                          "< <= > >= == !=)")
            if not (strings[i] or strings[i + 1]):
                continue
            if strings[i] and strings[i + 1]:
                raise self.src.error(left, "two strings compared: a choice name is compared to "
                                           "a signal")
            text, signal = (left, right) if strings[i] else (right, left)
            if not isinstance(op, ast.Eq | ast.NotEq):
                raise SequenceError(self.src.after(left), f"choice name {self.src.text(text)} "
                                                          "compared with an order: only == and != "
                                                          "compare choices")
            status = isinstance(signal, ast.Attribute) and signal.attr.startswith(_MARK)
            if not _is_ref(signal) or status:
                raise self.src.error(text, f"choice name {self.src.text(text)} compared to "
                                           f"{self.src.text(signal)!r}: a choice name is "
                                           "compared to a signal Message.Signal")

    def _call(self, node: ast.Call, depth: int) -> None:
        func = node.func
        allowed = f"allowed: {', '.join(FUNCTIONS)}"
        if not isinstance(func, ast.Name):
            raise self.src.error(func, f"only functions can be called ({allowed}), "
                                       f"not {self.src.text(func)!r}")
        self._identifier(func.id, self.src.start(func))
        name = func.id
        if name not in FUNCTIONS:
            raise self.src.error(func, f'unknown function "{_shown(name)}" ({allowed})')
        if node.keywords:
            raise self.src.error(node.keywords[0], f"{name}() takes no keyword arguments")
        for arg in node.args:
            if isinstance(arg, ast.Starred):
                raise self.src.error(arg, f"{name}() takes no *arguments")
        takes = _TAKES[name]
        n = len(node.args)
        if n < takes.least or (takes.most is not None and n > takes.most):
            raise self.src.error(node, f"{name}() takes {takes.text}, got {n}")
        if name == "filt":
            tau = node.args[1]
            tau_s = _number_literal(tau)
            if tau_s is None or not 0 < tau_s < math.inf:
                raise self.src.error(tau, "filt() time constant must be a positive number of "
                                          f"seconds, got {self.src.text(tau)!r}")
            self.number(node.args[0], depth + 1)
            return
        for arg in node.args:
            self.number(arg, depth + 1)


@dataclass(frozen=True)
class _Code:
    """A compiled part: ``fn()`` its value; ``const`` it when fixed; ``boolean``: only 1.0 / 0.0."""

    fn: Getter
    const: float | None = None
    boolean: bool = False


def _const(value: float) -> _Code:
    return _Code(lambda: value, value)


def _divide(n: float, d: float) -> float:
    """``n / d`` with IEEE 754 division by zero (±inf, NaN for 0 / 0)."""
    if d:
        return n / d
    if n != n or not n:
        return math.nan
    return math.copysign(math.inf, n) * math.copysign(1.0, d)


_ARITHMETIC: dict[type[ast.operator], Callable[[float, float], float]] = {
    ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul, ast.Div: _divide,
}
_ARITHMETIC_BY_CONST: dict[type[ast.operator], Callable[[Getter, float], Getter]] = {
    ast.Add: lambda f, c: lambda: f() + c,
    ast.Sub: lambda f, c: lambda: f() - c,
    ast.Mult: lambda f, c: lambda: f() * c,
    ast.Div: lambda f, c: (lambda: f() / c) if c else (lambda: _divide(f(), c)),
}
_ARITHMETIC_BY_FN: dict[type[ast.operator], Callable[[Getter, Getter], Getter]] = {
    ast.Add: lambda f, g: lambda: f() + g(),
    ast.Sub: lambda f, g: lambda: f() - g(),
    ast.Mult: lambda f, g: lambda: f() * g(),
    ast.Div: lambda f, g: lambda: _divide(f(), g()),
}
_COMPARE: dict[type[ast.cmpop], Callable[[float, float], bool]] = {
    ast.Lt: operator.lt, ast.LtE: operator.le, ast.Gt: operator.gt, ast.GtE: operator.ge,
    ast.Eq: operator.eq, ast.NotEq: operator.ne,
}
_REFLECTED: dict[type[ast.cmpop], type[ast.cmpop]] = {
    ast.Lt: ast.Gt, ast.LtE: ast.GtE, ast.Gt: ast.Lt, ast.GtE: ast.LtE, ast.Eq: ast.Eq,
    ast.NotEq: ast.NotEq,
}
_COMPARE_BY_CONST: dict[type[ast.cmpop], Callable[[Getter, float], Getter]] = {
    ast.Lt: lambda f, c: lambda: 1.0 if f() < c else 0.0,
    ast.LtE: lambda f, c: lambda: 1.0 if f() <= c else 0.0,
    ast.Gt: lambda f, c: lambda: 1.0 if f() > c else 0.0,
    ast.GtE: lambda f, c: lambda: 1.0 if f() >= c else 0.0,
    ast.Eq: lambda f, c: lambda: 1.0 if f() == c else 0.0,
    ast.NotEq: lambda f, c: lambda: 1.0 if f() != c else 0.0,
}
_COMPARE_BY_FN: dict[type[ast.cmpop], Callable[[Getter, Getter], Getter]] = {
    ast.Lt: lambda f, g: lambda: 1.0 if f() < g() else 0.0,
    ast.LtE: lambda f, g: lambda: 1.0 if f() <= g() else 0.0,
    ast.Gt: lambda f, g: lambda: 1.0 if f() > g() else 0.0,
    ast.GtE: lambda f, g: lambda: 1.0 if f() >= g() else 0.0,
    ast.Eq: lambda f, g: lambda: 1.0 if f() == g() else 0.0,
    ast.NotEq: lambda f, g: lambda: 1.0 if f() != g() else 0.0,
}


def _arithmetic(op: type[ast.operator], a: _Code, b: _Code) -> _Code:
    if a.const is not None and b.const is not None:
        return _const(_ARITHMETIC[op](a.const, b.const))
    if b.const is not None:
        return _Code(_ARITHMETIC_BY_CONST[op](a.fn, b.const))
    return _Code(_ARITHMETIC_BY_FN[op](a.fn, b.fn))


def _comparison(op: type[ast.cmpop], a: _Code, b: _Code) -> _Code:
    if a.const is not None and b.const is not None:
        return _const(1.0 if _COMPARE[op](a.const, b.const) else 0.0)
    if a.const is not None:
        op, a, b = _REFLECTED[op], b, a
    if b.const is not None:
        return _Code(_COMPARE_BY_CONST[op](a.fn, b.const), boolean=True)
    return _Code(_COMPARE_BY_FN[op](a.fn, b.fn), boolean=True)


def _truth(code: _Code) -> Getter:
    """A function that is 1.0 when ``code`` is true (neither 0 nor NaN), else 0.0."""
    if code.boolean:
        return code.fn
    f = code.fn

    def truth() -> float:
        v = f()
        return 1.0 if v == v and v != 0 else 0.0

    return truth


def _holds(value: float) -> bool:
    return value == value and value != 0


def _and(a: _Code, b: _Code) -> _Code:
    if a.const is not None and b.const is not None:
        return _const(1.0 if _holds(a.const) and _holds(b.const) else 0.0)
    f, g = _truth(a), _truth(b)
    return _Code(lambda: 1.0 if f() and g() else 0.0, boolean=True)


def _or(a: _Code, b: _Code) -> _Code:
    if a.const is not None and b.const is not None:
        return _const(1.0 if _holds(a.const) or _holds(b.const) else 0.0)
    f, g = _truth(a), _truth(b)
    return _Code(lambda: 1.0 if f() or g() else 0.0, boolean=True)


def _not(a: _Code) -> _Code:
    if a.const is not None:
        return _const(0.0 if _holds(a.const) else 1.0)
    f = _truth(a)
    return _Code(lambda: 0.0 if f() else 1.0, boolean=True)


def _negative(a: _Code) -> _Code:
    if a.const is not None:
        return _const(-a.const)
    f = a.fn
    return _Code(lambda: -f())


def _apply(name: str, args: list[_Code]) -> _Code:
    """abs, min or max of compiled arguments."""
    if name == "abs":
        (a,) = args
        if a.const is not None:
            return _const(abs(a.const))
        f = a.fn
        return _Code(lambda: abs(f()))
    pick = min if name == "min" else max

    def pair(a: _Code, b: _Code) -> _Code:
        if a.const is not None and b.const is not None:
            return _const(pick(a.const, b.const))
        f, g = a.fn, b.fn
        return _Code(lambda: pick(f(), g()))

    return reduce(pair, args)


class _Der:
    """State of ``der(x)``: the backward difference over the last step [unit/s]."""

    __slots__ = ("arg", "last", "value")

    def __init__(self, arg: Getter) -> None:
        self.arg = arg
        self.last = 0.0
        self.value = 0.0

    def update(self, dt_ns: int) -> None:
        """One step, ``dt_ns`` after the previous one (0: the first step)."""
        x = self.arg()
        self.value = (x - self.last) * 1e9 / dt_ns if dt_ns else 0.0
        self.last = x

    def reset(self) -> None:
        self.last = 0.0
        self.value = 0.0


class _Filt:
    """State of ``filt(x, tau_s)``: first-order low-pass, exact discretisation, starts at x."""

    __slots__ = ("alpha", "arg", "period_ns", "tau_s", "value")

    def __init__(self, arg: Getter, tau_s: float, period_ns: int) -> None:
        self.arg = arg
        self.tau_s = tau_s
        self.period_ns = period_ns
        self.alpha = -math.expm1(-period_ns * 1e-9 / tau_s)  # 1 - exp(-dt/tau), to the last bit
        self.value = 0.0

    def update(self, dt_ns: int) -> None:
        """One step, ``dt_ns`` after the previous one (0: the first step)."""
        x = self.arg()
        if not dt_ns:
            self.value = x
            return
        alpha = self.alpha if dt_ns == self.period_ns else -math.expm1(-dt_ns * 1e-9 / self.tau_s)
        self.value += alpha * (x - self.value)

    def reset(self) -> None:
        self.value = 0.0


class _Compiler:
    """Turns a checked tree into closures, resolving each signal once."""

    def __init__(self, src: _Source, resolve: Resolve, choices: Choices, period_ns: int) -> None:
        self.src = src
        self.resolve = resolve
        self.choices = choices
        self.period_ns = period_ns
        self.getters: dict[str, Getter] = {}
        self.states: list[_Der | _Filt] = []  # inner ones first: the order they update in

    def code(self, node: ast.expr) -> _Code:
        match node:
            case ast.Constant():
                value = _number_literal(node)
                assert value is not None
                return _const(value)
            case ast.Attribute():
                return _Code(self._getter(node))
            case ast.UnaryOp(op=ast.USub()):
                return _negative(self.code(node.operand))
            case ast.UnaryOp(op=ast.UAdd()):
                return self.code(node.operand)
            case ast.UnaryOp(op=ast.Not()):
                return _not(self.code(node.operand))
            case ast.BinOp():
                return _arithmetic(type(node.op), self.code(node.left), self.code(node.right))
            case ast.BoolOp(op=ast.And()):
                return reduce(_and, [self.code(v) for v in node.values])
            case ast.BoolOp(op=ast.Or()):
                return reduce(_or, [self.code(v) for v in node.values])
            case ast.Compare():
                return self._compare(node)
            case ast.Call(func=ast.Name(id=name)):
                return self._call(name, node.args)
        raise AssertionError(f"unchecked node {ast.dump(node)}")  # parse_expr let it through

    def _getter(self, node: ast.Attribute) -> Getter:
        name = _ref_name(node)
        getter = self.getters.get(name)
        if getter is None:
            try:
                getter = self.getters[name] = self.resolve(name)
            except KeyError as e:
                detail = str(e.args[0]) if e.args else ""
                why = f": {detail}" if detail and detail != name else ""
                raise self.src.error(node, f'unknown signal "{name}"{why}') from None
        return getter

    def _choice(self, text: ast.Constant, signal: ast.Attribute) -> _Code:
        name, choice = _ref_name(signal), str(text.value)
        table = self.choices(name)
        if table is None:
            raise self.src.error(text, f'signal "{name}" has no value table, so it cannot be '
                                       f'compared to "{choice}"')
        if choice not in table:
            raise self.src.error(text, f'signal "{name}" has no choice "{choice}" '
                                       f'(choices: {", ".join(table)})')
        return _const(float(table[choice]))

    def _compare(self, node: ast.Compare) -> _Code:
        """A chain ``a < b < c`` as ``a < b and b < c``, each operand compiled once."""
        operands = [node.left, *node.comparators]
        codes = [None if isinstance(o, ast.Constant) and isinstance(o.value, str) else self.code(o)
                 for o in operands]  # unknown signals first, then choice names

        def operand(i: int, other: int) -> _Code:
            code, node, signal = codes[i], operands[i], operands[other]
            if code is not None:
                return code
            assert isinstance(node, ast.Constant) and isinstance(signal, ast.Attribute)
            return self._choice(node, signal)

        return reduce(_and, [_comparison(type(op), operand(i, i + 1), operand(i + 1, i))
                             for i, op in enumerate(node.ops)])

    def _call(self, name: str, args: list[ast.expr]) -> _Code:
        if name == "der":
            state: _Der | _Filt = _Der(self.code(args[0]).fn)
        elif name == "filt":
            tau_s = _number_literal(args[1])
            assert tau_s is not None
            state = _Filt(self.code(args[0]).fn, tau_s, self.period_ns)
        else:
            return _apply(name, [self.code(a) for a in args])
        self.states.append(state)
        return _Code(lambda: state.value)


class Evaluator:
    """An expression bound to a running rig (made by :meth:`Expr.bind`).

    Call :meth:`step` once every loop cycle, in time order: ``der`` and ``filt`` keep state
    across calls. A second call at the same ``t_ns`` gives the same value and changes no state.
    """

    __slots__ = ("_last_t_ns", "_resets", "_root", "_updates", "expr")

    def __init__(self, expr: Expr, root: Getter, states: list[_Der | _Filt]) -> None:
        self.expr = expr
        self._root = root
        self._updates = tuple(s.update for s in states)
        self._resets = tuple(s.reset for s in states)
        self._last_t_ns: int | None = None

    def step(self, t_ns: int) -> float:
        """The value at schedule time ``t_ns`` [ns] (booleans 1.0 / 0.0)."""
        if self._updates:
            last = self._last_t_ns
            if last is None or t_ns > last:
                dt_ns = 0 if last is None else t_ns - last
                for update in self._updates:
                    update(dt_ns)
                self._last_t_ns = t_ns
            elif t_ns < last:
                raise ValueError(f"{self.expr.pos}: evaluator stepped back in time from "
                                 f"t_ns {last} to {t_ns}; call reset() first")
        return self._root()

    def holds(self, t_ns: int) -> bool:
        """:meth:`step`, read as a condition: true when neither 0 nor NaN."""
        return _holds(self.step(t_ns))

    def reset(self) -> None:
        """Forget ``der`` / ``filt`` state: the next step is a first step again."""
        self._last_t_ns = None
        for reset in self._resets:
            reset()


@dataclass(frozen=True)
class Expr:
    """A checked expression: ``text`` as written at ``pos``, the signal ``names`` it reads."""

    text: str
    pos: SourcePos
    names: frozenset[str]
    _tree: ast.Expression = field(repr=False, compare=False)
    _source: _Source = field(repr=False, compare=False)

    def bind(self, resolve: Resolve, choices: Choices, period_ns: int) -> Evaluator:
        """Compile for a run: ``resolve(name)`` gives a value getter (KeyError: unknown signal),
        ``choices(name)`` a signal's value table (choice name -> value) or None; ``period_ns`` is
        the loop period [ns]."""
        if period_ns <= 0:
            raise ValueError(f"{self.pos}: loop period must be > 0 ns, got {period_ns}")
        compiler = _Compiler(self._source, resolve, choices, period_ns)
        root = compiler.code(self._tree.body)
        return Evaluator(self, root.fn, compiler.states)


def _prepare(text: str, src: _Source) -> str:
    """``text`` with ``$`` of statuses and ``:`` of ``node:`` as the placeholder letter."""
    out: list[str] = []
    last = 0
    lines = src.lines
    starts = [0]
    for line in lines[:-1]:
        starts.append(starts[-1] + len(line) + 1)

    def at(i: int) -> SourcePos:
        lineno = max(n for n, s in enumerate(starts, 1) if s <= i)
        return src.at(lineno, i - starts[lineno - 1])

    bad = _CONTROL.search(text)
    if bad:
        raise SequenceError(at(bad.start()), f"control character {bad.group()!r} in expression")
    for m in _SCAN.finditer(text):
        if m["string"] is not None:
            continue
        if m["bad"] is not None:
            raise SequenceError(at(m.start()), f"character {m['bad']!r} not allowed outside "
                                               "strings (names are ASCII)")
        if m["node"] is not None:
            i = m.end() - 1
        else:
            i = m.start()
            status = "$" + m["status"]
            if status not in STATUSES:
                raise SequenceError(at(i), f'unknown status "{status}" '
                                           f'(known: {", ".join(STATUSES)})')
            if not i or text[i - 1] != ".":
                raise SequenceError(at(i), f'status "{status}" needs its message: Message.{status}')
        out += (text[last:i], _MARK)
        last = i + 1
    out.append(text[last:])
    return "".join(out)


def parse_expr(text: str, pos: SourcePos) -> Expr:
    """Check ``text`` (written at ``pos`` in a sequence file) against the language."""
    lines = text.replace("\r\n", "\n").replace("\r", "\n")
    body = lines.lstrip(" \t")
    start = pos.shifted(len(lines) - len(body))
    if len(text) > MAX_LENGTH:
        raise SequenceError(pos, f"expression longer than {MAX_LENGTH} characters ({len(text)})")
    if not body.strip():
        raise SequenceError(pos, "empty expression")
    prepared = _prepare(body, _Source(start, tuple(body.split("\n"))))
    src = _Source(start, tuple(prepared.split("\n")))
    try:
        tree = ast.parse(prepared, mode="eval")
    except SyntaxError as e:
        at = src.at(e.lineno or 1, max((e.offset or 1) - 1, 0))
        what = f"bad expression {_brief(text.strip())!r}: {_shown(e.msg)}"
        raise SequenceError(at, what) from None
    except (MemoryError, RecursionError):
        raise SequenceError(pos, f"expression nested more than {MAX_DEPTH} levels deep") from None
    checker = _Checker(src)
    if checker.check(tree.body, 0):
        raise src.error(tree.body, "a string alone is not a condition: a choice name is compared "
                                   "to a signal with == or !=")
    return Expr(text, pos, frozenset(checker.names), tree, src)
