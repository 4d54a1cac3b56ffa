"""softrigid.jit.njit: numba's decorator, compiling a kernel once for the plain types of its
arguments where numba would compile it again for each constant a compiled caller passes."""

import numba
import numpy as np

from softrigid.jit import njit


def _scaled(a, k, flag):
    return a[k] * (2.0 if flag else 1.0)


def _calls(kernel):
    def calls(a):
        return kernel(a, 0, True) + kernel(a, 1, False) + kernel(a, a.shape[0] - 1, a[0] > 0.0)

    return calls


def test_constants_from_a_compiled_caller_share_one_specialisation():
    kernel = njit(_scaled)
    caller = njit(_calls(kernel))
    a = np.arange(1.0, 4.0)
    assert caller(a) == _calls(_scaled)(a) == 2.0 + 2.0 + 6.0  # the uncompiled source, the same numbers
    assert len(kernel.signatures) == 1
    assert kernel.signatures[0] == (numba.float64[::1], numba.int64, numba.boolean)
    # numba's own decorator compiles one specialisation per constant (what njit removes)
    plain = numba.njit(_scaled)
    numba.njit(_calls(plain))(a)
    assert len(plain.signatures) == 3


def test_options_and_the_bare_decorator_are_numba_s():
    @njit
    def bare(x):
        return x + 1

    @njit(cache=False, nogil=True)
    def with_options(x):
        return x * 2

    assert bare(1) == 2 and with_options(2.5) == 5.0
    assert with_options.targetoptions["nogil"] is True
    assert bare.py_func(1) == 2  # the source runs uncompiled as the reference
