"""aff_common.compiled: CPython's hypot in compiled code, bit for bit."""

import math
import sys

import numpy as np
import pytest

from aff_common import compiled


def _bits(values):
    return np.asarray(values, dtype=float).view(np.int64)


def _samples(count, seed):
    """Pairs over the whole range: similar and distant magnitudes, subnormals, signs."""
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(5, count))
    y = rng.normal(size=(5, count))
    x[1] *= 10.0 ** rng.uniform(-300, 300, count)
    y[1] *= 10.0 ** rng.uniform(-300, 300, count)
    x[2] *= 10.0 ** rng.uniform(-20, 20, count)
    y[2] *= 10.0 ** rng.uniform(-20, 20, count)
    x[3] *= 1e-310                                   # the subnormal branch
    y[3] *= 10.0 ** rng.uniform(-323, -300, count)
    y[4] = x[4] * (1.0 + rng.normal(size=count) * 1e-9)   # nearly equal
    return x.ravel().tolist(), y.ravel().tolist()


_SPECIAL = [0.0, -0.0, math.inf, -math.inf, math.nan, 5e-324, 2.2250738585072014e-308,
            1.7976931348623157e308, 1.0, -3.0, 4.0, 1e-160, 1e160]


def test_the_python_form_of_cpythons_algorithm_is_math_hypot():
    if sys.version_info[:2] not in ((3, 10), (3, 11)):
        pytest.skip('CPython 3.12 changed its hypot algorithm')
    x, y = _samples(4000, 1)
    x += [a for a in _SPECIAL for _ in _SPECIAL]
    y += [b for _ in _SPECIAL for b in _SPECIAL]
    ours = [compiled._cpython_hypot.py_func(a, b) for a, b in zip(x, y)]
    assert (_bits(ours) == _bits([math.hypot(a, b) for a, b in zip(x, y)])).all()


def test_compiled_hypot_is_math_hypot_where_libms_is_not():
    if not compiled.HYPOT_EXACT:
        pytest.skip('compiled hypot is not math.hypot here (no numba, or not CPython 3.10-3.11)')

    @compiled.numba.njit
    def many(a, b, out):
        for i in range(a.size):
            out[i] = compiled.hypot(a[i], b[i])

    x, y = _samples(40000, 2)
    x += [a for a in _SPECIAL for _ in _SPECIAL]
    y += [b for _ in _SPECIAL for b in _SPECIAL]
    expected = _bits([math.hypot(a, b) for a, b in zip(x, y)])
    out = np.empty(len(x))
    many(np.array(x), np.array(y), out)
    assert (_bits(out) == expected).all()
    # libm's hypot (what compiled math.hypot and numpy call) differs in the last bit on some
    # of these, which is why compiled code needs CPython's algorithm.
    with np.errstate(over='ignore'):   # the largest pairs overflow in libm
        assert (_bits(np.hypot(x, y)) != expected).sum() > 100
