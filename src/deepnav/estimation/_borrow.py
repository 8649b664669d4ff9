"""Borrowed arrays for the compiled engine loop (private).

Numba counts references to every array it binds to a variable: each array argument of a
compiled function (inlined or not) and each view costs an ``NRT_incref`` and an
``NRT_decref``, atomic operations on the array's memory record. Numba's pruning pass
does not remove them once LLVM has reshaped the function (numba 0.68: it runs after the
optimisation pipeline), so a loop cut into steps pays two atomic operations per array
argument of every step call, about 500 per measurement epoch of the paper flight, and
they were a quarter of the filter's time (perf; issue 23).

:func:`borrowed` returns the same arrays without a memory record (``meminfo`` NULL):
numba's reference counting skips them after a null test, views of them are borrowed too,
and the arithmetic is untouched (the outputs stay bit-identical). Valid only while the
arrays' owners keep them alive: the engine loop borrows its own arguments, which its
caller holds for the whole call; nothing borrowed is stored or returned.
"""
from __future__ import annotations

from numba.core import cgutils, types
from numba.extending import intrinsic


def _borrow_value(context, builder, ty, val):
    """The value ``val`` of type ``ty`` with every array in it borrowed (meminfo NULL); any
    other reference-counted member gains the reference the returned value owns."""
    if isinstance(ty, types.Array):
        ary = cgutils.create_struct_proxy(ty)(context, builder, value=val)
        ary.meminfo = cgutils.get_null_value(ary.meminfo.type)
        return ary._getvalue()
    if isinstance(ty, types.BaseTuple):
        out = val
        for i, mty in enumerate(ty.types):
            member = builder.extract_value(val, i)
            out = builder.insert_value(out, _borrow_value(context, builder, mty, member), i)
        return out
    context.nrt.incref(builder, ty, val)
    return val


@intrinsic
def borrowed(typingctx, x):
    """``x`` (an array, or a tuple / named tuple holding arrays, nested) with every array
    borrowed: same data, shape and strides, no reference counting (module doc)."""
    def codegen(context, builder, signature, args):
        return _borrow_value(context, builder, signature.args[0], args[0])
    return x(x), codegen
