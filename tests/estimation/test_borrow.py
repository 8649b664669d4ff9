"""estimation/_borrow.borrowed: the engine loop's arrays without reference counting (issue
23): same data and layout, writes land in the owner's memory, tuples (nested, named) keep
their other members, and the owner's reference count is untouched."""
from collections import namedtuple

import numpy as np
from numba import njit
from numba.core.unsafe.refcount import get_refcount

from deepnav.estimation._borrow import borrowed

Pair = namedtuple("Pair", ("a", "k", "m"))


@njit
def _write_through(a, b):
    a2, b2 = borrowed((a, b))
    v = a2[1:3]                      # a view of a borrowed array
    for i in range(2):
        v[i] += b2[i, 1]
    return a2.shape[0] + b2.shape[1]


@njit
def _named(t):
    u = borrowed((t, 2.5))
    p, s = u
    p.a[0] = p.k + s
    return p.m.sum(), p.m.shape[0], p.m.strides[0]


@njit
def _owner_count(borrow):
    a = np.zeros(3)
    r0 = get_refcount(a)
    v = borrowed(a)[1:] if borrow else a[1:]
    r1 = get_refcount(a)
    v[0] = 1.0
    return r0, r1, v[0] + a[1]


def test_borrowed_arrays_write_through_with_shape():
    a = np.zeros(4)
    b = np.arange(6.0).reshape(3, 2)
    assert _write_through(a, b) == 6
    assert np.array_equal(a, [0.0, 1.0, 3.0, 0.0])


def test_borrowed_named_tuple_keeps_its_scalars_and_strides():
    m = np.arange(10.0)[::2]         # non-contiguous member
    t = Pair(np.zeros(2), 3, m)
    assert _named(t) == (20.0, 5, 16)
    assert t.a[0] == 5.5


def test_borrowed_views_leave_the_owner_count_alone():
    assert _owner_count(True) == (1, 1, 2.0)
    assert _owner_count(False) == (1, 2, 2.0)    # a plain view holds a reference
