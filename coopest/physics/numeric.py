"""Elementwise helpers that work in both worlds the formula modules run in.

The physics and estimation formulas are plain numpy on arrays, and numba compiles the same
functions for scalars into the on-board kernel, whose loops over the vehicles must stay free
of calls and branches for LLVM to vectorise them. Each helper is elementwise numpy in Python
and has a scalar, branch-free, call-free implementation in compiled code (a numba overload):

- :func:`where` — ``np.where`` (numba's gives 0-d arrays on scalars; here a select);
- :func:`clip` — ``np.clip`` (numba's scalar np.minimum/np.maximum branch on NaN);
- :func:`sqrt` — ``np.sqrt`` (numba's calls libm, which LLVM cannot vectorise; here the
  llvm.sqrt intrinsic);
- :func:`log`, :func:`exp_neg`, :func:`power` — numba has no vector log/exp without Intel
  SVML, and SVML is not available to today's numba at all: since numba 0.62 its LLVM carries
  no SVML patch (for numba 0.68 / llvmlite 0.50 `numba -s` reports "llvmlite Using SVML
  Patched LLVM: False", so installing Intel's `intel-cmplr-lib-rt` runtime cannot turn it
  on), so these are polynomials: ln x from the exponent and mantissa bits and an atanh
  series (error ~1e-16), exp(−s) = (exp(−s/64))^64 with a degree-13 Taylor polynomial
  (relative error below 2e-14 for 0 ≤ s ≤ 20, 1e-9 at s = 60, held at exp(−60) ≈ 1e-26
  beyond), x^a = exp(a·ln x) (so within [e^−60, e^60]; the tyre model needs far less).

:func:`c_exp`, :func:`c_exp2`, :func:`c_log`, :func:`c_pow` and :func:`c_sin` are the C
library's functions as compiled ufuncs, for numpy code whose results enter the tables (log,
exp_neg and power use them in Python too). numpy picks its vectorised exp, exp2, power, sin …
by CPU (on AVX-512 machines its own exp and Intel's SVML exp2, elsewhere the C library's), and
they differ in the last bit, so a run would write other tables on another machine (found when
the golden runs, written on an AVX-512 machine, failed on an AVX2 one). Compiled by numba, each
element is a call of the C library's function on every CPU.

:func:`jitable` marks a formula for the kernels; :func:`source_fingerprint` keys their cache.
"""

import hashlib
import inspect
import math

import numba
import numpy as np
from llvmlite import ir
from numba.core import types
from numba.extending import intrinsic, overload, register_jitable

import coopest


def jitable(function):
    """Mark a numpy-style formula as compiled into the kernels that call it: numba compiles
    it for their argument types and LLVM always inlines it (the vectoriser needs no calls)."""
    return register_jitable(forceinline=True)(function)


def source_fingerprint(*modules) -> str:
    """Hash of the modules' source, for the cache key of a numba kernel that compiles their
    functions in: numba keys a cached function on its own file only and would keep a stale
    kernel after an edit of a module it calls (the hash enters the key as a closure cell)."""
    digest = hashlib.sha256()
    for module in modules:
        try:
            digest.update(inspect.getsource(module).encode())
        except OSError:  # installed without sources: the version identifies them
            digest.update(f"{module.__name__} {coopest.__version__}".encode())
    return digest.hexdigest()


def where(condition, if_true, if_false):
    """Elementwise `if_true` where `condition`, else `if_false` (np.where)."""
    return np.where(condition, if_true, if_false)


def clip(x, low, high):
    """`x` limited to [low, high] (np.clip)."""
    return np.clip(x, low, high)


def sqrt(x):
    """√x for x ≥ 0 (np.sqrt)."""
    return np.sqrt(x)


def log(x):
    """ln x for x > 0."""
    return c_log(x)


def exp_neg(s):
    """exp(−s) for s ≥ 0 (the compiled one is held at exp(−60) for s > 60)."""
    return c_exp(-s)


def power(x, a):
    """x^a for x ≥ 0."""
    return c_pow(x, a)


def _c_library(function):
    """`function`, a scalar call of one of math's functions, as a ufunc compiled at its first
    call (compiling at import would add 0.2 s to every process's start)."""
    return numba.vectorize(cache=True)(function)


@_c_library
def c_exp(x):
    """e^x, the same bits on every CPU (module docstring)."""
    return math.exp(x)


@_c_library
def c_exp2(x):
    """2^x, the same bits on every CPU (module docstring)."""
    return math.exp2(x)


@_c_library
def c_log(x):
    """ln x, the same bits on every CPU (module docstring)."""
    return math.log(x)


@_c_library
def c_pow(x, a):
    """x^a, the same bits on every CPU (module docstring)."""
    return math.pow(x, a)


@_c_library
def c_sin(x):
    """sin x, the same bits on every CPU (module docstring)."""
    return math.sin(x)


_INLINE = {"forceinline": True}


@overload(where, jit_options=_INLINE)
def _where_scalar(condition, if_true, if_false):
    def select(condition, if_true, if_false):
        return if_true if condition else if_false

    return select


@overload(clip, jit_options=_INLINE)
def _clip_scalar(x, low, high):
    def limit(x, low, high):
        return min(max(x, low), high)

    return limit


@intrinsic
def _llvm_sqrt(typingctx, x):
    def codegen(context, builder, signature, args):
        root = builder.module.declare_intrinsic("llvm.sqrt", [ir.DoubleType()])
        return builder.call(root, args)

    return types.float64(types.float64), codegen


@overload(sqrt, jit_options=_INLINE)
def _sqrt_scalar(x):
    def root(x):
        return _llvm_sqrt(float(x))

    return root


@intrinsic
def _float_bits(typingctx, x):
    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))

    return types.int64(types.float64), codegen


@intrinsic
def _bits_float(typingctx, bits):
    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.DoubleType())

    return types.float64(types.int64), codegen


_MANTISSA = (1 << 52) - 1
_ONE_BITS = 1023 << 52  # the exponent field of 1.0
_LN2 = math.log(2.0)
_SQRT2 = math.sqrt(2.0)


@overload(log, jit_options=_INLINE)
def _log_scalar(x):
    def logarithm(x):
        # x = 2^e·m with m ∈ [√½, √2), ln m = 2·atanh(s), s = (m − 1)/(m + 1), |s| ≤ 0.172:
        # the series to s^21 is exact to 1e-17 (x normal; 0 gives −1023·ln 2)
        bits = _float_bits(float(x))
        big = (bits & _MANTISSA) > (_float_bits(_SQRT2) & _MANTISSA)
        e = (bits >> 52) - 1023 + (1 if big else 0)
        m = _bits_float((bits & _MANTISSA) | _ONE_BITS) * (0.5 if big else 1.0)
        s = (m - 1.0) / (m + 1.0)
        s2 = s * s
        p = 1.0 / 21.0
        p = p * s2 + 1.0 / 19.0
        p = p * s2 + 1.0 / 17.0
        p = p * s2 + 1.0 / 15.0
        p = p * s2 + 1.0 / 13.0
        p = p * s2 + 1.0 / 11.0
        p = p * s2 + 1.0 / 9.0
        p = p * s2 + 1.0 / 7.0
        p = p * s2 + 1.0 / 5.0
        p = p * s2 + 1.0 / 3.0
        p = p * s2 + 1.0
        return e * _LN2 + 2.0 * s * p

    return logarithm


@overload(exp_neg, jit_options=_INLINE)
def _exp_neg_scalar(s):
    def exponential(s):
        y = -min(s, 60.0) * (1.0 / 64.0)  # |y| ≤ 0.31 for s ≤ 20: Taylor to y^13 is exact to 1e-17
        p = 1.0 / 6227020800.0
        p = p * y + 1.0 / 479001600.0
        p = p * y + 1.0 / 39916800.0
        p = p * y + 1.0 / 3628800.0
        p = p * y + 1.0 / 362880.0
        p = p * y + 1.0 / 40320.0
        p = p * y + 1.0 / 5040.0
        p = p * y + 1.0 / 720.0
        p = p * y + 1.0 / 120.0
        p = p * y + 1.0 / 24.0
        p = p * y + 1.0 / 6.0
        p = p * y + 0.5
        p = p * y + 1.0
        p = p * y + 1.0
        for _ in range(6):
            p = p * p
        return p

    return exponential


@overload(power, jit_options=_INLINE)
def _power_scalar(x, a):
    def raise_to(x, a):
        y = a * log(x)
        return exp_neg(-y) if y <= 0.0 else 1.0 / exp_neg(y)

    return raise_to
