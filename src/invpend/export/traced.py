"""A controller's law traced to C99: the law's own Python code, run once on symbols, writes its C.

The laws of :mod:`invpend.controllers` are written over an array namespace (``xp = namespace(state)``), so that the
same code runs in numpy step by step and in JAX batched over plants. Run here on :class:`Scalar` and :class:`Vector`
values, whose namespace is :data:`C`, every operation they do becomes one line of float32 C, in order: the law is not
written a second time, and the C computes what Python does, in float32 (``tests/export/test_controllers_c.py``
checks them step by step). A law that branches in Python on its state (an ``if`` on a value) cannot be traced and
says so.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

__all__ = ["C", "Scalar", "Trace", "Vector", "c_float", "trace"]


def c_float(v: float) -> str:
    """A float32 literal of ``v`` (9 significant digits print every float32 exactly)."""
    if math.isnan(v):
        return "NAN"
    if math.isinf(v):
        return "INFINITY" if v > 0 else "(-INFINITY)"
    text = f"{float(np.float32(v)):.9g}"
    return ("(" + text if text.startswith("-") else text) + ("" if any(c in text for c in ".en") else ".0") + "f" + (
        ")" if text.startswith("-") else "")


class Trace:
    """The C lines a traced law writes, in order: one temporary each."""

    def __init__(self) -> None:
        self.lines: list[str] = []
        self._count = 0

    def emit(self, kind: str, expression: str) -> Scalar:
        name = f"t{self._count}"
        self._count += 1
        self.lines.append(f"{'int' if kind == 'b' else 'float'} {name} = {expression};")
        return Scalar(self, name, kind)


def _code(value: Any) -> str:
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value[()]
    if isinstance(value, Scalar):
        return value.code
    if isinstance(value, (bool, np.bool_)):
        return "1" if value else "0"
    if isinstance(value, (int, float, np.integer, np.floating)):
        return c_float(float(value))
    raise TypeError(f"cannot trace a {type(value).__name__} into C")


def _kind(value: Any) -> str:
    return value.kind if isinstance(value, Scalar) else ("b" if isinstance(value, (bool, np.bool_)) else "f")


class Scalar:
    """One value of a traced law: a C expression (a temporary's name, or an input's)."""

    __array_ufunc__ = None  # numpy defers to our operators: np.float64(2) * s is s.__rmul__
    __slots__ = ("code", "kind", "trace")

    def __init__(self, trace: Trace, code: str, kind: str = "f"):
        self.trace, self.code, self.kind = trace, code, kind

    def __invpend_namespace__(self) -> Any:
        return C

    # arithmetic, each a line of C
    def _op(self, other: Any, op: str, swap: bool = False, kind: str = "f") -> Scalar | Vector:
        if isinstance(other, np.ndarray) and other.ndim == 0:
            other = other[()]
        if isinstance(other, (Vector, np.ndarray)):
            return NotImplemented
        a, b = (_code(other), self.code) if swap else (self.code, _code(other))
        return self.trace.emit(kind, f"{a} {op} {b}")

    def __add__(self, o): return self._op(o, "+")
    def __radd__(self, o): return self._op(o, "+", True)
    def __sub__(self, o): return self._op(o, "-")
    def __rsub__(self, o): return self._op(o, "-", True)
    def __mul__(self, o): return self._op(o, "*")
    def __rmul__(self, o): return self._op(o, "*", True)
    def __truediv__(self, o): return self._op(o, "/")
    def __rtruediv__(self, o): return self._op(o, "/", True)
    def __lt__(self, o): return self._op(o, "<", kind="b")
    def __le__(self, o): return self._op(o, "<=", kind="b")
    def __gt__(self, o): return self._op(o, ">", kind="b")
    def __ge__(self, o): return self._op(o, ">=", kind="b")
    def __and__(self, o): return self._op(o, "&&", kind="b")
    def __rand__(self, o): return self._op(o, "&&", True, kind="b")
    def __or__(self, o): return self._op(o, "||", kind="b")
    def __ror__(self, o): return self._op(o, "||", True, kind="b")

    def __invert__(self) -> Scalar:
        return self.trace.emit("b", f"!{self.code}")

    def __neg__(self) -> Scalar:
        return self.trace.emit("f", f"-{self.code}")

    def __pow__(self, power: Any) -> Scalar:
        if power == 2:
            return self.trace.emit("f", f"{self.code} * {self.code}")
        return self.trace.emit("f", f"powf({self.code}, {_code(power)})")

    def __abs__(self) -> Scalar:
        return C.abs(self)

    def __bool__(self) -> bool:
        raise TypeError("this law branches in Python on its state, which cannot be traced into C")

    def __float__(self) -> float:
        raise TypeError("this law turns a traced value into a Python float, which cannot be traced into C")

    # what numpy-style code asks of a value
    dtype = np.float64
    shape: tuple = ()

    def astype(self, dtype: Any) -> Scalar:
        return self


class _At:
    def __init__(self, vector: Vector):
        self.vector = vector

    def __getitem__(self, index: int) -> Any:
        vector = self.vector

        class _Set:
            def set(self, value: Any) -> Vector:
                items = list(vector.items)
                items[index] = value
                return Vector(vector.trace, items)

        return _Set()


class Vector:
    """A fixed-length vector of traced values (the state, a law's memory)."""

    __array_ufunc__ = None

    def __init__(self, trace: Trace, items: Sequence[Any]):
        self.trace, self.items = trace, list(items)

    def __invpend_namespace__(self) -> Any:
        return C

    def __len__(self) -> int:
        return len(self.items)

    def __getitem__(self, index: int) -> Any:
        return self.items[index]

    @property
    def at(self) -> _At:
        return _At(self)

    @property
    def shape(self) -> tuple:
        return (len(self.items),)

    def _map(self, other: Any, f: Callable[[Any, Any], Any]) -> Vector:
        others = other.items if isinstance(other, Vector) else (
            list(other) if isinstance(other, (np.ndarray, list, tuple)) else [other] * len(self.items))
        return Vector(self.trace, [f(a, b) for a, b in zip(self.items, others, strict=True)])

    def __add__(self, o): return self._map(o, lambda a, b: a + b)
    def __radd__(self, o): return self._map(o, lambda a, b: b + a)
    def __sub__(self, o): return self._map(o, lambda a, b: a - b)
    def __rsub__(self, o): return self._map(o, lambda a, b: b - a)
    def __mul__(self, o): return self._map(o, lambda a, b: a * b)
    def __rmul__(self, o): return self._map(o, lambda a, b: b * a)

    def __matmul__(self, other: Any) -> Any:
        if isinstance(other, Vector):
            return C.dot(self, other)
        matrix = np.asarray(other, dtype=np.float64)
        return Vector(self.trace, [C.dot(self, matrix[:, j]) for j in range(matrix.shape[1])])

    def __rmatmul__(self, other: Any) -> Any:
        matrix = np.asarray(other, dtype=np.float64)
        if matrix.ndim == 1:
            return C.dot(matrix, self)
        return Vector(self.trace, [C.dot(row, self) for row in matrix])


def _trace_of(*values: Any) -> Trace:
    for v in values:
        if isinstance(v, (Scalar, Vector)):
            return v.trace
    raise TypeError("nothing traced here")


class _C:
    """The array namespace of traced values: numpy's functions that the laws call, each writing C."""

    pi = math.pi
    float32 = np.float32
    float64 = np.float64

    @staticmethod
    def _call(name: str, *args: Any, kind: str = "f") -> Any:
        if not any(isinstance(a, Scalar) for a in args):
            return getattr(np, {"fabsf": "abs", "sinf": "sin", "cosf": "cos", "tanhf": "tanh", "sqrtf": "sqrt",
                                "fminf": "minimum", "fmaxf": "maximum"}[name])(*args)
        trace = _trace_of(*args)
        return trace.emit(kind, f"{name}({', '.join(_code(a) for a in args)})")

    def sin(self, v): return self._call("sinf", v)
    def cos(self, v): return self._call("cosf", v)
    def tanh(self, v): return self._call("tanhf", v)
    def sqrt(self, v): return self._call("sqrtf", v)
    def abs(self, v): return self._call("fabsf", v)
    def minimum(self, a, b): return self._call("fminf", a, b)
    def maximum(self, a, b): return self._call("fmaxf", a, b)

    def sign(self, v: Any) -> Any:
        if not isinstance(v, Scalar):
            return np.sign(v)
        return v.trace.emit("f", f"(float)(({v.code} > 0.0f) - ({v.code} < 0.0f))")

    def mod(self, a: Any, b: Any) -> Any:
        """numpy's mod: the result takes the divisor's sign (a - b floor(a / b))."""
        if not isinstance(a, Scalar):
            return np.mod(a, b)
        return a.trace.emit("f", f"{a.code} - {_code(b)} * floorf({a.code} / {_code(b)})")

    def clip(self, v: Any, low: Any, high: Any) -> Any:
        if not isinstance(v, Scalar):
            return np.clip(v, low, high)
        return v.trace.emit("f", f"fminf(fmaxf({v.code}, {_code(low)}), {_code(high)})")

    def where(self, condition: Any, a: Any, b: Any) -> Any:
        if not isinstance(condition, Scalar):
            return a if bool(condition) else b
        kind = "b" if _kind(a) == _kind(b) == "b" else "f"
        return condition.trace.emit(kind, f"{condition.code} ? {_code(a)} : {_code(b)}")

    def dot(self, a: Any, b: Any) -> Any:
        total: Any = 0.0
        for u, v in zip(list(a), list(b), strict=True):
            if isinstance(u, (int, float, np.number)) and float(u) == 0.0:
                continue
            if isinstance(v, (int, float, np.number)) and float(v) == 0.0:
                continue
            total = u * v if isinstance(total, float) and total == 0.0 else total + u * v
        return total

    def stack(self, items: Sequence[Any], axis: int = 0) -> Vector:
        return Vector(_trace_of(*items), items)

    def asarray(self, v: Any, dtype: Any = None) -> Any:
        return v

    def ones_like(self, v: Any) -> float:
        return 1.0

    def zeros_like(self, v: Any) -> float:
        return 0.0


C = _C()
"""The namespace :func:`invpend._jax.namespace` gives traced values."""


def _leaves(memory: Any) -> list:
    if isinstance(memory, tuple):
        return [leaf for item in memory for leaf in _leaves(item)]
    array = np.asarray(memory)
    return [array.reshape(-1)[i] for i in range(array.size)] if array.ndim else [array[()]]


def _rebuild(memory: Any, leaves: list) -> Any:
    """``memory``'s shape with traced ``leaves`` (consumed from the front)."""
    if isinstance(memory, tuple):
        return tuple(_rebuild(item, leaves) for item in memory)
    array = np.asarray(memory)
    if array.ndim:
        return Vector(leaves[0].trace, [leaves.pop(0) for _ in range(array.size)])
    return leaves.pop(0)


def _memory_kind(value: Any) -> str:
    value = np.asarray(value)
    return "b" if value.dtype == np.bool_ else ("i" if np.issubdtype(value.dtype, np.integer) else "f")


def trace(step: Callable[[Any, Any], tuple[Any, Any]], memory: Any) -> tuple[list[str], list[tuple[str, str, Any]],
                                                                                 list[str], str]:
    """The C of ``step(memory, state) -> (memory, output)``: (its lines, the memory's fields as (name, C type,
    initial value), the lines that store the new memory, the output's expression). The state's inputs are ``s0`` to
    ``s3``; the memory's fields are ``c->m0``, ``c->m1``, ...; an integer field counts in C as it does in numpy."""
    t = Trace()
    state = Vector(t, [Scalar(t, f"s{i}") for i in range(4)])
    initial = _leaves(memory)
    kinds = [_memory_kind(v) for v in initial]
    fields = [(f"m{i}", {"b": "int", "i": "int32_t", "f": "float"}[k], v) for i, (k, v) in enumerate(zip(kinds, initial,
                                                                                                       strict=True))]
    symbols = [Scalar(t, f"({'(float)' if k == 'i' else ''}c->m{i})", "b" if k == "b" else "f")
               for i, k in enumerate(kinds)]
    new_memory, output = step(_rebuild(memory, list(symbols)), state)
    stores = []
    for (name, ctype, _), value in zip(fields, _leaves_traced(new_memory), strict=True):
        cast = "(int32_t)" if ctype == "int32_t" else ""
        stores.append(f"c->{name} = {cast}{_code(value)};")
    return _needed(t.lines, [*stores, _code(output)]), fields, stores, _code(output)


def _needed(lines: list[str], uses: list[str]) -> list[str]:
    """The lines whose temporaries the ``uses`` need, in order (a value the law computed and dropped is not
    computed in C: a compiler warns of an unused variable)."""
    import re

    wanted = set(re.findall(r"\bt\d+\b", " ".join(uses)))
    kept = []
    for line in reversed(lines):
        name = line.split(" ", 2)[1]
        if name in wanted:
            kept.append(line)
            wanted.update(re.findall(r"\bt\d+\b", line.split("=", 1)[1]))
    return kept[::-1]


def _leaves_traced(memory: Any) -> list:
    if isinstance(memory, tuple):
        return [leaf for item in memory for leaf in _leaves_traced(item)]
    if isinstance(memory, Vector):
        return list(memory.items)
    if isinstance(memory, np.ndarray):
        return list(memory.reshape(-1))
    return [memory]
