"""The array table: one argument for many arrays, views of exactly those arrays."""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit

from schonflies_env.robot.array_table import ArrayTable, b1_1d, f8_2d, f8_3d, i8_1d


@njit(cache=False)
def _bump(T):
    a, b, c = f8_2d(T, 0), i8_1d(T, 1), f8_3d(T, 2)
    d = b1_1d(T, 3)
    a[1, 2] += 1.0
    b[-1] += 7
    c[1, 0, 1] = a.shape[0] * 10 + a.shape[1]
    d[0] = not d[0]
    return a.sum() + b.sum() + c.size + d.size


def test_views_write_the_arrays_themselves() -> None:
    a, b = np.zeros((2, 3)), np.arange(4, dtype=np.int64)
    c, d = np.zeros((2, 2, 2)), np.zeros(5, dtype=np.bool_)
    t = ArrayTable((a, b, c, d), ((np.float64, 2), (np.int64, 1), (np.float64, 3), (np.bool_, 1)))
    assert _bump(t.table) == 1.0 + (0 + 1 + 2 + 10) + 8 + 5
    assert a[1, 2] == 1.0 and b[-1] == 10 and c[1, 0, 1] == 23.0 and d[0]
    assert t.arrays[0] is a  # the table holds its arrays (they outlive it)


@pytest.mark.parametrize("bad, layout", [
    (np.zeros((3, 4))[:, ::2], (np.float64, 2)),  # not C-contiguous
    (np.zeros((2, 2)), (np.int64, 2)),  # not the dtype the kernel reads
    (np.zeros((2, 2)), (np.float64, 1)),  # not the rank the kernel reads
    (np.zeros((1, 1, 1, 1)), (np.float64, 4)),  # four dimensions
    ([0.0, 1.0], (np.float64, 1)),  # not an ndarray
])
def test_the_table_refuses_what_a_view_could_misread(bad, layout) -> None:
    with pytest.raises(TypeError, match="C-contiguous"):
        ArrayTable((bad,), (layout,))
    with pytest.raises(ValueError, match="layout"):
        ArrayTable((np.zeros(2),), ())


def test_unowned_views_refuse_a_strided_array() -> None:
    from schonflies_env.robot.array_table import unowned

    @njit(cache=False)
    def first(A):
        return unowned(A)[0, 0]

    a = np.arange(12.0).reshape(3, 4)
    assert first(a) == 0.0
    with pytest.raises(ValueError, match="C-contiguous"):
        first(a[:, ::2])
