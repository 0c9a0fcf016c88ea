"""Many arrays as one argument of a compiled call: a table of their addresses and extents.

numba unboxes every array argument of a call from Python (~55 ns each on the reference
machine), and a kernel that one environment calls once per control period takes 17 arrays
and needs 25 of scratch: handing them over, allocating the scratch and counting references
to it took most of the call (one single-environment step from Python: 6.1 µs before the
table, 2.3 µs with it, the same bits).  The caller instead builds, once, an int64 table (one
row per array: address, then its extents) and passes that; the kernel rebuilds each array as
a view (:func:`f8_2d` and its siblings, no copy, no allocation) with the same numba type as
the unboxed array, so the code it calls is the same compiled code.

:func:`unowned` gives the same kind of view of an array a kernel already holds (an argument),
for hot loops that take row views: those then cost no reference counting.

Safety: the views carry no reference to their memory, so the arrays must outlive the table.
The owner keeps the arrays themselves beside it (:class:`ArrayTable` holds them) and builds
a new table whenever it binds new arrays; :class:`ArrayTable` accepts only C-contiguous arrays
of the dtype and rank the kernel's view reads, so a view can never read past its array.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numba
import numpy as np
from numba import carray, njit, types
from numba.extending import intrinsic

_kw = {"cache": True, "nogil": True, "error_model": "numpy"}
TABLE_COLS = 4  # address, then up to three extents

# A table's layout entries, (dtype, ndim): one per view function below.
F8_1D, F8_2D, F8_3D = (np.float64, 1), (np.float64, 2), (np.float64, 3)
I8_1D, I8_2D, B1_1D = (np.int64, 1), (np.int64, 2), (np.bool_, 1)


@intrinsic
def _pointer(typingctx, address, dtype):  # noqa: ARG001 - numba's intrinsic signature
    """The int64 ``address`` as a typed data pointer (CPointer(dtype))."""
    ty = dtype.dtype
    sig = types.CPointer(ty)(address, dtype)

    def codegen(context, builder, signature, args):  # noqa: ARG001
        return builder.inttoptr(args[0], context.get_value_type(types.CPointer(ty)))

    return sig, codegen


# One view function per dtype and rank, each with its signature declared: compiled once
# (an undeclared one would be specialised again for every literal row index it is called
# with: seconds of compilation for a table of 42 rows).
@njit("float64[::1](int64[:, ::1], int64)", **_kw)
def f8_1d(T, i):
    """Row i of table T as a 1-d C float64 array."""
    return carray(_pointer(T[i, 0], np.float64), (T[i, 1],))


@njit("float64[:, ::1](int64[:, ::1], int64)", **_kw)
def f8_2d(T, i):
    """Row i of table T as a 2-d C float64 array."""
    return carray(_pointer(T[i, 0], np.float64), (T[i, 1], T[i, 2]))


@njit("float64[:, :, ::1](int64[:, ::1], int64)", **_kw)
def f8_3d(T, i):
    """Row i of table T as a 3-d C float64 array."""
    return carray(_pointer(T[i, 0], np.float64), (T[i, 1], T[i, 2], T[i, 3]))


@njit("int64[::1](int64[:, ::1], int64)", **_kw)
def i8_1d(T, i):
    """Row i of table T as a 1-d C int64 array."""
    return carray(_pointer(T[i, 0], np.int64), (T[i, 1],))


@njit("int64[:, ::1](int64[:, ::1], int64)", **_kw)
def i8_2d(T, i):
    """Row i of table T as a 2-d C int64 array."""
    return carray(_pointer(T[i, 0], np.int64), (T[i, 1], T[i, 2]))


@njit("boolean[::1](int64[:, ::1], int64)", **_kw)
def b1_1d(T, i):
    """Row i of table T as a 1-d C bool array."""
    return carray(_pointer(T[i, 0], np.bool_), (T[i, 1],))


@njit(**_kw)
def unowned(A):
    """A view of the C-contiguous array A that carries no reference count.

    Every row view ``A[n]`` of an ordinary array increments and decrements its reference
    count (two atomic operations); in a loop over 1024 rows of a cheap law that was a tenth
    of its time.  The caller holds A for as long as the view is used.
    """
    if not A.flags.c_contiguous:
        raise ValueError("unowned needs a C-contiguous array")
    return carray(_pointer(np.int64(A.ctypes.data), A.dtype), A.shape)


def entry_point(kernel: Any, *args: Any) -> Any:
    """The compiled entry point of ``kernel`` (a numba dispatcher) for exactly the types of
    ``args`` (numba's ``Dispatcher.compile``: loaded from the cache or compiled, not run).
    Calling it skips the dispatcher's type resolution, ~0.13 µs of a table kernel's call;
    the caller must pass arguments of those types (a table, and scalars it has checked)."""
    return kernel.compile(tuple(numba.typeof(a) for a in args))


class ArrayTable:
    """The table of ``arrays`` (in order), holding the arrays so that they outlive it.

    :param arrays: C-contiguous arrays of at most three dimensions.
    :param layout: (dtype, ndim) of each, as the kernel's view function reads it (checked:
        a view of another dtype or rank would misread the array).
    """

    def __init__(self, arrays: Sequence[np.ndarray],
                 layout: Sequence[tuple[np.dtype | type, int]]) -> None:
        if len(arrays) != len(layout):
            raise ValueError(f"{len(arrays)} arrays but a layout of {len(layout)}")
        table = np.zeros((len(arrays), TABLE_COLS), dtype=np.int64)
        for i, (a, (dt, ndim)) in enumerate(zip(arrays, layout, strict=True)):
            if type(a) is not np.ndarray or a.dtype != np.dtype(dt) or a.ndim != ndim \
                    or ndim > TABLE_COLS - 1 or not a.flags.c_contiguous:
                raise TypeError(f"array {i}: a C-contiguous {ndim}-d {np.dtype(dt)} array "
                                f"expected, got {getattr(a, 'dtype', type(a))} "
                                f"{getattr(a, 'shape', '')}")
            table[i, 0] = a.ctypes.data
            table[i, 1:1 + a.ndim] = a.shape
        self.arrays = tuple(arrays)  # keeps the memory the table points to alive
        self.table = table


__all__ = ["B1_1D", "F8_1D", "F8_2D", "F8_3D", "I8_1D", "I8_2D", "TABLE_COLS", "ArrayTable",
           "b1_1d", "entry_point", "f8_1d", "f8_2d", "f8_3d", "i8_1d", "i8_2d", "unowned"]
