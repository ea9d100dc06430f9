"""Turn SymPy expressions into callables for the numeric back ends.

SymPy is the one source of truth for every formula (STYLE.md, pattern 6). This module is the
only bridge from it to the three back ends that evaluate formulas:

* ``numpy``  -- fast vectorised floating point, for sampling and plots;
* ``casadi`` -- symbolic graphs for integrators and NLPs (SX in, SX out);
* ``arb``    -- python-flint ball arithmetic, for rigorous enclosures;
* ``intervals`` -- outward-rounded float intervals
  (:class:`rnpid_verify.verify.interval.Interval`), rigorous like ``arb`` and vectorised
  over many boxes at once.

The generated code is printed from SymPy trees that the project built itself (user text
reaches SymPy only through :mod:`rnpid_verify.expressions`, never through ``sympify``), so
``lambdify``'s use of ``exec`` sees no user text. Rational constants are printed as calls to
``_R(p, q)`` so that each back end builds them exactly (``arb`` as a ball that contains p/q,
never as the rounded double of a Python division).

A formula is compiled once: the function is kept for the process, a forked child hands its
source to the parent (:func:`recorded`, :func:`adopt`), and the source is kept on disk for
later runs (:mod:`rnpid_verify.user_cache`), named by the SHA-256 of the formula, this
module's code and SymPy's version. Source read back runs in the back end's namespace
alone, as lambdify runs it.
"""

from __future__ import annotations

import builtins
import collections
import contextlib
import functools
import inspect
import math
import pickle
from collections.abc import Callable, Iterator, Mapping, Sequence

import casadi as ca
import numpy as np
import sympy as sp
from flint import arb
from sympy.printing.pycode import PythonCodePrinter

from ..user_cache import CachedText, code_version
from ..verify import interval as iv

__all__ = ["to_numpy", "to_casadi", "to_arb", "to_intervals", "casadi_function",
           "INTERVAL_FUNCTIONS"]


class _ExactConstantPrinter(PythonCodePrinter):
    """Python printer that prints numbers and functions as calls into a back-end namespace."""

    _kf = {}  # no module prefixes: names resolve in the namespace given to lambdify

    def _print_Rational(self, expr):
        return f"_R({expr.p}, {expr.q})"

    def _print_Integer(self, expr):
        return f"_R({expr.p}, 1)"

    def _print_Float(self, expr):
        return f"_F({str(expr)!r})"

    def _print_Pi(self, expr):
        return "_PI"

    def _print_Pow(self, expr, rational=False):
        base, exp = expr.as_base_exp()
        if exp == sp.S.Half:
            return f"sqrt({self._print(base)})"
        if exp.is_Rational and exp.q == 2:  # x^(k/2) = (√x)^k: no exp and log needed
            return f"_IPOW(sqrt({self._print(base)}), {int(exp.p)})"
        if exp.is_Integer:
            return f"_IPOW({self._print(base)}, {int(exp)})"
        return f"_POW({self._print(base)}, {self._print(exp)})"

    def _print_Function(self, expr):
        name = type(expr).__name__
        return f"{name}({', '.join(self._print(a) for a in expr.args)})"

    _print_sin = _print_cos = _print_tan = _print_exp = _print_log = _print_Function
    _print_tanh = _print_atan = _print_atan2 = _print_sinh = _print_cosh = _print_Function

    def _print_Abs(self, expr):
        return f"Abs({self._print(expr.args[0])})"


def _ipow_generic(x, k: int):
    if k >= 0:
        return x**k
    return 1 / x ** (-k)


_NUMPY_NS = {
    "_R": lambda p, q: p / q,
    "_F": float,
    "_PI": np.pi,
    "_IPOW": _ipow_generic,
    "_POW": np.power,
    "sqrt": np.sqrt,
    "sin": np.sin,
    "cos": np.cos,
    "tan": np.tan,
    "exp": np.exp,
    "log": np.log,
    "tanh": np.tanh,
    "sinh": np.sinh,
    "cosh": np.cosh,
    "atan": np.arctan,
    "atan2": np.arctan2,
    "Abs": np.abs,
}

_CASADI_NS = {
    "_R": lambda p, q: p / q,
    "_F": float,
    "_PI": np.pi,
    "_IPOW": _ipow_generic,
    "_POW": lambda x, y: x**y,
    "sqrt": ca.sqrt,
    "sin": ca.sin,
    "cos": ca.cos,
    "tan": ca.tan,
    "exp": ca.exp,
    "log": ca.log,
    "tanh": ca.tanh,
    "sinh": ca.sinh,
    "cosh": ca.cosh,
    "atan": ca.atan,
    "atan2": ca.atan2,
    "Abs": ca.fabs,
}


def _arb_ipow(x, k: int):
    """x**k on a ball. On a ball that straddles 0, python-flint's power is NaN (midpoint 0)
    or has a negative lower end for even k; enclose it from |x| instead."""
    if k < 0:
        return 1 / _arb_ipow(x, -k)
    if k == 0:
        return arb(1)
    if x > 0 or x < 0:
        return x**k
    m = x.abs_upper() ** k
    return arb.union(arb(0), m) if k % 2 == 0 else arb.union(-m, m)


_ARB_NS = {
    "_R": lambda p, q: arb(p) / q,
    "_F": lambda s: arb(s),  # decimal string: a ball that contains the decimal value
    "_PI": arb.pi(),
    "_IPOW": _arb_ipow,
    "_POW": lambda x, y: x**y,
    "sqrt": lambda x: x.sqrt(),
    "sin": lambda x: x.sin(),
    "cos": lambda x: x.cos(),
    "tan": lambda x: x.tan(),
    "exp": lambda x: x.exp(),
    "log": lambda x: x.log(),
    "tanh": lambda x: x.tanh(),
    "sinh": lambda x: x.sinh(),
    "cosh": lambda x: x.cosh(),
    "atan": lambda x: x.atan(),
    "atan2": lambda y, x: arb.atan2(y, x),
    "Abs": abs,
}


def _interval_pow(x, y):
    """x**y for a non-integer exponent, as exp(y log x) (log is NaN where x holds no
    positive number, so is the power)."""
    return iv.exp(iv.log(x) * y)


_INTERVAL_NS = {
    "_R": iv.Interval.rational,
    "_F": iv.Interval.decimal,
    "_PI": iv.Interval.pi(),
    "_IPOW": iv.ipow,
    "_POW": _interval_pow,
    "sqrt": iv.sqrt,
    "sin": iv.sin,
    "cos": iv.cos,
    "tan": iv.tan,
    "exp": iv.exp,
    "log": iv.log,
    "tanh": iv.tanh,
    "sinh": iv.sinh,
    "cosh": iv.cosh,
    "atan": iv.atan,
    "Abs": abs,
}
_BACKENDS = {"numpy": _NUMPY_NS, "casadi": _CASADI_NS, "arb": _ARB_NS,
             "intervals": _INTERVAL_NS}
# The SymPy functions that :func:`to_intervals` can enclose.
INTERVAL_FUNCTIONS = (sp.sin, sp.cos, sp.tan, sp.exp, sp.log, sp.tanh, sp.sinh, sp.cosh,
                      sp.atan, sp.Abs)


def _flat(exprs) -> tuple[list[sp.Expr], tuple[int, ...] | None]:
    """Flatten a scalar, a sequence or a Matrix into a list plus the shape to restore."""
    if isinstance(exprs, sp.MatrixBase):
        return list(exprs), exprs.shape
    if isinstance(exprs, (list, tuple)):
        return [sp.sympify(e) for e in exprs], (len(exprs),)
    return [sp.sympify(exprs)], None


def _lambdify(symbols: Sequence[sp.Symbol], exprs: list[sp.Expr], backend: str) -> Callable:
    """The compiled function of ``exprs`` in ``backend`` (a key of :data:`_BACKENDS`); the
    same request again (a constant of the same matrix under another shaping, a design
    variant that left a matrix as it was) is answered from a bounded cache of this
    process, and a formula compiled by an earlier run from the cache on disk
    (:func:`_stored`)."""
    key = (backend, tuple(symbols), tuple(exprs))
    fn = _CACHE.get(key)
    if fn is not None:
        _CACHE.move_to_end(key)
        return fn
    store = _stored(key)
    source = store.load() if store else None
    if source is not None:
        fn = _from_source(backend, source)
    else:
        # order "none": terms in SymPy's stored order, not sorted for display (2-3x faster
        # to print; any order of the sum is as exact in arb and as rigorous in intervals)
        printer = _ExactConstantPrinter({"fully_qualified_modules": False, "inline": True,
                                         "order": "none"})
        # docstring_limit 0: no str() of the whole expression for a docstring nobody reads
        fn = sp.lambdify(list(symbols), list(exprs), modules=[_BACKENDS[backend]],
                         printer=printer, cse=_cse, docstring_limit=0)
        if not printer.module_imports:
            # the source, as lambdify documents it (inspect.getsource), runs in the back
            # end's namespace alone: what another process needs to rebuild the function
            source = inspect.getsource(fn)
            if store:
                store.save(source)
    if source is not None:
        for recording in _RECORDINGS:
            recording.append((key, source))
    _remember(key, fn)
    return fn


def _stored(key: tuple) -> CachedText | None:
    """The cache entry on disk (:mod:`rnpid_verify.user_cache`, ``formulas/``) of a formula's
    source, named by what determines it: the back end, the symbols and expressions
    (pickled: SymPy's canonical argument order makes that the same bytes in every
    process), this module's code (the printer) and SymPy's version (lambdify and cse)."""
    try:
        blob = pickle.dumps(key, protocol=5)
    except Exception:  # noqa: BLE001 - a formula that does not pickle is not kept
        return None
    return CachedText.of("formulas", key[0], code_version(__file__), blob)


# The compiled functions of this process, least recently used first, and the recordings
# open in it (:func:`recorded`).
_CACHE: collections.OrderedDict = collections.OrderedDict()
_CACHE_SIZE = 512
_RECORDINGS: list[list] = []


def _remember(key: tuple, fn: Callable) -> None:
    _CACHE[key] = fn
    if len(_CACHE) > _CACHE_SIZE:
        _CACHE.popitem(last=False)


@contextlib.contextmanager
def recorded() -> Iterator[list[tuple]]:
    """The functions this process compiles while the block runs, as ``(key, source)``
    pairs (they pickle): :func:`adopt` makes them compiled functions of another process.
    A forked child hands its parent what it compiled this way, so that the parent's later
    work, and the children it forks later, do not compile the same formulas again."""
    recording: list[tuple] = []
    _RECORDINGS.append(recording)
    try:
        yield recording
    finally:
        _RECORDINGS.remove(recording)


def adopt(entries: Sequence[tuple]) -> None:
    """Add functions recorded by :func:`recorded` (in a process with the same back ends) to
    this process's cache, each under the key it was compiled for: a later request for the
    same formulas (equal SymPy expressions, same symbols and back end) gets it."""
    for key, source in entries:
        if key not in _CACHE:
            _remember(key, _from_source(key[0], source))


def _from_source(backend: str, source: str) -> Callable:
    """The function of lambdify-generated ``source`` in ``backend``'s namespace, as lambdify
    builds it (the source was printed by this module from the project's own SymPy trees)."""
    namespace = dict(_BACKENDS[backend])
    namespace.update({"builtins": builtins, "range": range})
    local: dict = {}
    exec(compile(source, "<lambdifygenerated-adopted>", "exec"), namespace, local)  # noqa: S102
    return local["_lambdifygenerated"]


def _cse(exprs):
    """Common subexpressions, unsorted (sorting them only orders the generated lines)."""
    return sp.cse(exprs, order="none")


Parameters = Mapping[sp.Symbol, float]


def _split(parameters: Parameters | None) -> tuple[tuple[sp.Symbol, ...], tuple[float, ...]]:
    """The symbols of ``parameters`` and their values: finite floats, each standing for its
    exact (binary) value in every back end."""
    if not parameters:
        return (), ()
    symbols = tuple(parameters)
    values = tuple(float(parameters[z]) for z in symbols)
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"parameters must be finite numbers, got {dict(parameters)}")
    return symbols, values


def to_numpy(symbols: Sequence[sp.Symbol], exprs, dtype=float, *,
             parameters: Parameters | None = None) -> Callable[..., np.ndarray]:
    """Vectorised float evaluation; arguments broadcast as in NumPy.

    Returns an array of shape ``shape + broadcast(args).shape`` (a matrix expression gives
    a leading matrix shape). With ``dtype=complex`` the arithmetic is complex, so that
    ``sqrt(-1)`` is ``1j`` rather than NaN (to say why a formula is not real).

    ``parameters``: further symbols of ``exprs`` with fixed values, appended to every call
    (in every ``to_*`` function). The code is compiled for the symbols, so other values of
    the same parameters reuse it (a sweep over a gain compiles its formula once).
    """
    flat, shape = _flat(exprs)
    names, values = _split(parameters)
    fn = _lambdify(tuple(symbols) + names, flat, "numpy")
    fixed = [np.asarray(v, dtype=dtype) for v in values]

    def evaluate(*args):
        args = [np.asarray(a, dtype=dtype) for a in args]
        bshape = np.broadcast_shapes(*(a.shape for a in args)) if args else ()
        vals = [np.broadcast_to(np.asarray(v, dtype=dtype), bshape) for v in fn(*args, *fixed)]
        out = np.stack(vals) if vals else np.zeros((0,) + bshape, dtype=dtype)
        return out.reshape((shape or ()) + bshape)

    return evaluate


def to_casadi(symbols: Sequence[sp.Symbol], exprs, args: Sequence, *,
              parameters: Parameters | None = None) -> ca.SX | ca.MX:
    """Build the CasADi expression of ``exprs`` with ``symbols`` replaced by ``args``."""
    flat, shape = _flat(exprs)
    names, values = _split(parameters)
    fn = _lambdify(tuple(symbols) + names, flat, "casadi")
    vals = fn(*args, *(ca.SX(v) for v in values))
    vals = [v if isinstance(v, (ca.SX, ca.MX)) else ca.SX(float(v)) for v in vals]
    if shape is None:
        return vals[0]
    rows, cols = (shape[0], 1) if len(shape) == 1 else shape
    return ca.reshape(ca.vertcat(*vals), cols, rows).T


def casadi_function(name: str, inputs: Sequence[Sequence[sp.Symbol]], exprs,
                    input_names: Sequence[str] | None = None,
                    output_name: str = "out", *,
                    parameters: Parameters | None = None) -> ca.Function:
    """A ``casadi.Function`` of vector inputs (one per symbol group) returning ``exprs``."""
    groups = [ca.SX.sym(f"in{k}", len(g)) for k, g in enumerate(inputs)]
    symbols = [s for g in inputs for s in g]
    args = [groups[k][i] for k, g in enumerate(inputs) for i in range(len(g))]
    out = to_casadi(symbols, exprs, args, parameters=parameters)
    names = list(input_names) if input_names else [f"in{k}" for k in range(len(inputs))]
    return ca.Function(name, groups, [out], names, [output_name])


def to_arb(symbols: Sequence[sp.Symbol], exprs, *,
           parameters: Parameters | None = None) -> Callable[..., list]:
    """Ball-arithmetic evaluation: arguments are ``flint.arb`` balls, the result is a flat
    list of balls in row-major order, each containing the exact value for every point of
    the argument balls."""
    flat, _ = _flat(exprs)
    names, values = _split(parameters)
    fn = _lambdify(tuple(symbols) + names, flat, "arb")
    fixed = [arb(v) for v in values]   # exact: a double is a ball of radius 0

    def evaluate(*args):
        return [v if isinstance(v, arb) else arb(v) for v in fn(*args, *fixed)]

    return evaluate


def _check_interval_supported(exprs: list[sp.Expr], proved: bool = False) -> None:
    """Refuse, naming it, any part of a formula that :data:`_INTERVAL_NS` cannot enclose (with
    ``proved``, also any function whose enclosure is not proved:
    :data:`~rnpid_verify.verify.interval.PROVED_FUNCTIONS`)."""
    error = _interval_support_error(tuple(exprs), proved)
    if error:
        raise ValueError(error)


@functools.lru_cache(maxsize=512)
def _interval_support_error(exprs: tuple, proved: bool) -> str | None:
    # cached with the compiled functions: a search asks for the same formulas again and
    # the traversal of every node of a Hessian costs more than the lookup of its code
    allowed = tuple(f for f in INTERVAL_FUNCTIONS
                    if not proved or f.__name__ in iv.PROVED_FUNCTIONS)
    for e in exprs:
        for node in sp.preorder_traversal(e):
            if (proved and isinstance(node, sp.Pow)
                    and not (node.exp.is_Rational and node.exp.q in (1, 2))):
                return (f"to_intervals: the power {node} goes through exp and log, whose "
                        "enclosures are not proved")
            if isinstance(node, (sp.Symbol, sp.Rational, sp.Float, sp.Add, sp.Mul, sp.Pow,
                                 allowed)) or node is sp.pi:
                continue
            kind = "a proved" if proved else "an"
            return (f"to_intervals: {type(node).__name__} ({node}) has no {kind} interval "
                    f"enclosure; supported are + - * /, powers, sqrt, pi and "
                    f"{', '.join(f.__name__ for f in allowed)}")
    return None


def to_intervals(symbols: Sequence[sp.Symbol], exprs, *, proved: bool = False,
                 parameters: Parameters | None = None) -> Callable[..., list]:
    """Interval evaluation, vectorised: arguments are
    :class:`~rnpid_verify.verify.interval.Interval` arrays (one per symbol, broadcasting as
    NumPy does, e.g. shape (N,) for N boxes), the result is a flat list (row-major) of
    ``Interval`` arrays of the broadcast shape, each containing the exact value of its
    expression for every point of the argument intervals (NaN end points: unknown).

    With ``proved=True`` only functions whose enclosures are proved from IEEE arithmetic
    (not from libm's documented accuracy; see :mod:`rnpid_verify.verify.interval`) are
    accepted: what a certificate may rest on.

    Raises
    ------
    ValueError
        If an expression uses a function without an interval enclosure (e.g. ``atan2``,
        ``Min``, ``Piecewise``), or without a proved one when ``proved``, or the
        constant ``E``.
    """
    flat, _ = _flat(exprs)
    _check_interval_supported(flat, proved)
    names, values = _split(parameters)
    fn = _lambdify(tuple(symbols) + names, flat, "intervals")
    fixed = [iv.Interval(v) for v in values]   # point intervals: exact

    def evaluate(*args):
        args = [a if isinstance(a, iv.Interval) else iv.Interval(a) for a in args] + fixed
        shape = np.broadcast_shapes(*(np.shape(x) for a in args for x in (a.lo, a.hi))) \
            if args else ()
        out = []
        for v in fn(*args):
            if not isinstance(v, iv.Interval):  # a bare number from the printer
                v = iv.Interval.rational(v) if isinstance(v, int) else iv.Interval(v)
            out.append(iv.Interval(np.broadcast_to(v.lo, shape), np.broadcast_to(v.hi, shape)))
        return out

    return evaluate
