"""Forward-mode differentiation of numpy code: an array of values with n tangents.

`Dual(value, tangent)` holds value (S) and tangent (n, *S): the derivatives of the value with
respect to n seed inputs. It takes part in numpy's ufunc and array-function protocols, so the
closed-form claim math (`profile`, `lanes`, `procedure`) is written once, for plain arrays, and
differentiates itself when handed a `Dual`: `np.cos(d)`, `d * a`, `np.where(m, d, e)`,
`np.clip(d, 0, None)` all return `Dual`s; comparisons and `np.floor` return plain arrays (they
are piecewise constant). The smooth safety force (`smooth.smooth_grads`) seeds the four state
components of each actor, so the audit needs no autograd engine (and no torch in memory).

Conventions at kinks are torch autograd's (the engine the audit's forces used before): `clip`
passes the tangent where lo <= x <= hi (inclusive, so a car at exactly v = 0 keeps d/dv),
`minimum` / `maximum` split the tangent evenly on ties (so two standing cars with equal stop
times share d end / dx, as a central difference does), `sqrt` has tangent 0 at 0.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.lib.mixins import NDArrayOperatorsMixin

# ufuncs whose output is piecewise constant: the result is a plain array
_PLAIN = {
    np.less, np.less_equal, np.greater, np.greater_equal, np.equal, np.not_equal, np.floor,
    np.ceil, np.floor_divide, np.sign, np.isfinite, np.isnan, np.logical_and, np.logical_or,
    np.logical_not, np.rint, np.trunc,
}  # fmt: skip


class Dual(NDArrayOperatorsMixin):
    """value (S) float64 and tangent (n, *S) float64 (module docstring); the arithmetic and
    comparison operators come from numpy's mixin, through `__array_ufunc__`."""

    __slots__ = ("value", "tangent")
    __array_priority__ = 100.0

    def __init__(self, value: Any, tangent: Any) -> None:
        self.value = np.asarray(value, dtype=np.float64)
        self.tangent = np.asarray(tangent, dtype=np.float64)

    # shape and indexing -------------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, ...]:
        return self.value.shape

    @property
    def ndim(self) -> int:
        return self.value.ndim

    @property
    def n_seeds(self) -> int:
        return int(self.tangent.shape[0])

    def __getitem__(self, idx: Any) -> Dual:
        key = idx if isinstance(idx, tuple) else (idx,)
        return Dual(self.value[idx], self.tangent[(slice(None), *key)])

    def __repr__(self) -> str:
        return f"Dual(value={self.value!r}, n_seeds={self.n_seeds})"

    # numpy protocols ------------------------------------------------------------------------
    def __array_ufunc__(self, ufunc: np.ufunc, method: str, *inputs: Any, **kw: Any) -> Any:
        if method != "__call__" or kw:
            return NotImplemented
        vals = [primal(x) for x in inputs]
        out = ufunc(*vals)
        if ufunc in _PLAIN:
            return out
        rule = _RULES.get(ufunc)
        if rule is None:
            raise TypeError(f"Dual: no derivative rule for np.{ufunc.__name__}")
        n = next(x.n_seeds for x in inputs if isinstance(x, Dual))
        ts = [_tangent(x, np.ndim(out), n) for x in inputs]
        return Dual(out, np.broadcast_to(rule(out, vals, ts), (n, *np.shape(out))))

    def __array_function__(self, func: Callable[..., Any], types: Any, args: Any, kw: Any
                           ) -> Any:
        impl = _FUNCTIONS.get(func)
        if impl is None:
            raise TypeError(f"Dual: np.{func.__name__} is not supported")
        return impl(*args, **kw)


def primal(x: Any) -> Any:
    """The value of a `Dual`; anything else unchanged."""
    return x.value if isinstance(x, Dual) else x


def seed(values: np.ndarray) -> Dual:
    """values (M, n) as a `Dual` differentiated with respect to its own n columns: tangent
    (n, M, n) with tangent[j, :, j] = 1."""
    values = np.asarray(values, dtype=np.float64)
    m, n = values.shape
    t = np.zeros((n, m, n))
    t[np.arange(n), :, np.arange(n)] = 1.0
    return Dual(values, t)


def tangent_of(x: Any, n: int) -> np.ndarray:
    """(n, *S) tangent of x (zeros for a plain array or scalar)."""
    return _tangent(x, np.ndim(primal(x)), n)


def _tangent(x: Any, ndim: int, n: int) -> Any:
    """x's tangent shaped (n, 1..., *S) to broadcast against a result of `ndim` dims; 0 for a
    constant."""
    if not isinstance(x, Dual):
        return 0.0
    t = x.tangent
    pad = ndim - x.ndim
    return t.reshape(n, *((1,) * pad), *x.shape) if pad > 0 else t


def _plus(a: Any, b: Any) -> Any:
    """a + b where either may be the constant 0.0 (no array work for a constant)."""
    if isinstance(a, float):
        return b
    return a if isinstance(b, float) else a + b


def _times(t: Any, v: Any) -> Any:
    """t * v, 0.0 for a constant tangent t."""
    return t if isinstance(t, float) else t * v


def _div(out: Any, v: list[Any], t: list[Any]) -> Any:
    if isinstance(t[1], float):
        return t[0] / v[1]
    return (t[0] - out * t[1]) / v[1]


def _sqrt(out: Any, v: list[Any], t: list[Any]) -> Any:
    safe = np.where(out > 0, out, 1.0)
    return np.where(out > 0, 0.5 / safe, 0.0) * t[0]


def _pick(first: Callable[[Any, Any], Any]) -> Callable[[Any, list[Any], list[Any]], Any]:
    """Tangent of minimum (first = np.less) or maximum (np.greater): the chosen argument's,
    the mean of both on a tie."""

    def rule(out: Any, v: list[Any], t: list[Any]) -> Any:
        tie = v[0] == v[1]
        return np.where(first(v[0], v[1]), t[0], np.where(tie, 0.5 * (t[0] + t[1]), t[1]))

    return rule


def _power(out: Any, v: list[Any], t: list[Any]) -> Any:
    if isinstance(t[1], np.ndarray):
        raise TypeError("Dual: np.power with a differentiated exponent")
    return v[1] * np.power(v[0], v[1] - 1) * t[0]


_RULES: dict[np.ufunc, Callable[[Any, list[Any], list[Any]], Any]] = {
    np.add: lambda out, v, t: _plus(t[0], t[1]),
    np.subtract: lambda out, v, t: _plus(t[0], _times(t[1], -1.0)),
    np.negative: lambda out, v, t: -t[0],
    np.positive: lambda out, v, t: t[0],
    np.multiply: lambda out, v, t: _plus(_times(t[0], v[1]), _times(t[1], v[0])),
    np.true_divide: _div,
    np.remainder: lambda out, v, t: _plus(t[0], _times(t[1], -np.floor_divide(v[0], v[1]))),
    np.sqrt: _sqrt,
    np.square: lambda out, v, t: 2.0 * v[0] * t[0],
    np.power: _power,
    np.exp: lambda out, v, t: out * t[0],
    np.cos: lambda out, v, t: -np.sin(v[0]) * t[0],
    np.sin: lambda out, v, t: np.cos(v[0]) * t[0],
    np.tan: lambda out, v, t: (1.0 + out * out) * t[0],
    np.arctan: lambda out, v, t: t[0] / (1.0 + v[0] * v[0]),
    np.absolute: lambda out, v, t: np.sign(v[0]) * t[0],
    np.minimum: _pick(np.less),
    np.maximum: _pick(np.greater),
}


def _where(cond: Any, a: Any, b: Any) -> Dual:
    out = np.where(cond, primal(a), primal(b))
    n = next(x.n_seeds for x in (a, b) if isinstance(x, Dual))
    t = np.where(cond, _tangent(a, out.ndim, n), _tangent(b, out.ndim, n))
    return Dual(out, np.broadcast_to(t, (n, *out.shape)))


def _clip(x: Dual, lo: Any, hi: Any, **kw: Any) -> Dual:
    if kw:
        raise TypeError("Dual: np.clip with keyword arguments")
    inside = np.ones(x.shape, dtype=bool)
    if lo is not None:
        inside &= x.value >= lo
    if hi is not None:
        inside &= x.value <= hi
    return Dual(np.clip(x.value, lo, hi), np.where(inside, x.tangent, 0.0))


def _stack(arrays: Any, axis: int = 0) -> Dual:
    arrays = list(arrays)
    out = np.stack([primal(a) for a in arrays], axis)
    n = next(x.n_seeds for x in arrays if isinstance(x, Dual))
    ax = axis % out.ndim
    ts = [np.broadcast_to(_tangent(a, out.ndim - 1, n), (n, *np.shape(primal(a))))
          for a in arrays]
    return Dual(out, np.stack(ts, ax + 1))


_FUNCTIONS: dict[Callable[..., Any], Callable[..., Any]] = {
    np.where: _where,
    np.clip: _clip,
    np.stack: _stack,
}
