"""Elementwise helpers that work in both worlds the formula modules run in.

The physics and estimation formulas are plain numpy on arrays, and numba compiles the same
functions for scalars into the on-board kernel, whose loop over vehicles must stay free of
calls and branches so that LLVM vectorises it. Each helper here is numpy in Python and has a
scalar, branch-free, call-free implementation in compiled code (numba overloads):

- :func:`where` — ``np.where`` (on scalars numba's gives 0-d arrays; here a select);
- :func:`clip` — ``np.clip`` (numba's scalar np.minimum/np.maximum branch on NaN);
- :func:`sqrt` — ``np.sqrt`` (numba's scalar np.sqrt calls libm, which LLVM cannot
  vectorise; here the llvm.sqrt intrinsic);
- :func:`exp_neg` — exp(−s) for s ≥ 0: numba has no vector exp without Intel SVML, so the
  compiled version is exp(−s/64)^64 with a degree-13 Taylor polynomial, relative error
  below 1e-14 for s ≤ 20 (and still below 1e-9 at s = 60).
"""

import numpy as np
from llvmlite import ir
from numba.core import types
from numba.extending import intrinsic, overload


def where(condition, if_true, if_false):
    """Elementwise `if_true` where `condition`, else `if_false` (np.where)."""
    return np.where(condition, if_true, if_false)


def clip(x, low, high):
    """`x` limited to [low, high] (np.clip)."""
    return np.clip(x, low, high)


def sqrt(x):
    """√x for x ≥ 0 (np.sqrt)."""
    return np.sqrt(x)


def exp_neg(s):
    """exp(−s) for s ≥ 0."""
    return np.exp(-s)


@overload(where)
def _where_scalar(condition, if_true, if_false):
    def select(condition, if_true, if_false):
        return if_true if condition else if_false

    return select


@overload(clip)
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


@overload(sqrt)
def _sqrt_scalar(x):
    def root(x):
        return _llvm_sqrt(float(x))

    return root


@overload(exp_neg)
def _exp_neg_scalar(s):
    def polynomial(s):
        y = -s * (1.0 / 64.0)  # |y| ≤ 0.31 for s ≤ 20: Taylor to y^13 is exact to 1e-17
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

    return polynomial
