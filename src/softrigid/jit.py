"""numba's ``njit``, compiling one specialisation per kernel where numba would compile several.

Inside compiled code a constant argument is typed as its value (``Literal[int](0)``,
``Literal[bool](True)``), and numba compiles the called kernel again for each such value:
measured on a first ``softrigid demo`` (an empty numba cache), 47 of its 200 compilations
were such copies, among them the finger's whole statics evaluation (``_evaluate_into``,
17 s on two loaded cores) compiled once for ``tangent=True`` and once for ``False``.
:func:`njit` is numba's decorator whose kernels compile for the plain types of their
arguments (``int64``, ``bool``): a call with a constant then runs the one specialisation,
the constant converted as numba converts any argument. Everything else (the disk cache,
the options, the kernel run uncompiled through ``.py_func``) is numba's own.
"""

from __future__ import annotations

import numba
from numba.core import sigutils, types

__all__ = ["njit"]


def _plain(sig):
    args, ret = sigutils.normalize_signature(sig)
    plain = tuple(types.unliteral(a) for a in args)
    return plain if ret is None else ret(*plain)


def njit(*function, **options):
    """``numba.njit(**options)``, its specialisations keyed by unliteral argument types.

    Used as ``@njit``, ``@njit(cache=True, ...)`` or ``njit(cache=True)(function)``."""
    if function:
        return njit(**options)(*function)

    def decorate(py_func):
        dispatcher = numba.njit(**options)(py_func)
        exact = dispatcher.compile

        def compile(sig):  # numba calls it from Python calls and from compiled callers' typing
            return exact(_plain(sig))

        dispatcher.compile = compile
        return dispatcher

    return decorate
