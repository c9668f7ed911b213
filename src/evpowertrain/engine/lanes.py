"""Lane arrays: small fixed-size arrays on the stack, for kernels that work on a block of designs
side by side (block_kernel.py).

LLVM vectorises a loop over a block's designs only if it can prove that the loop's stores do
not overlap its loads. Arrays from `np.empty` come from the heap through a call it cannot see
into, so it cannot prove that of them; an array on the stack (an `alloca` that does not escape
the function) is a memory object of its own, which it can. `lanes()` and `int_lanes()` give
such arrays, `LANES` long (`axle_lanes()`, `int_axle_lanes()`: a lane per axle, twice that),
as numba arrays with no owner (no reference counting); `stack_array` makes such an intrinsic
for another type or length. They live
until the function that calls them returns: never return one or keep it past that.
"""

from __future__ import annotations

from numba import types
from numba.core import cgutils
from numba.extending import intrinsic
from numba.np.arrayobj import make_array, populate_array

#: Designs in a block: the length of a lane array.
LANES = 32


def stack_array(dtype, length, name):
    """An intrinsic `name` returning a C-contiguous array of `length` items of `dtype` on the
    stack."""
    array_type = types.Array(dtype, 1, "C")

    def typer(typingctx):
        def codegen(context, builder, signature, args):
            item = context.get_data_type(dtype)  # (a bool is a byte in an array)
            data = cgutils.alloca_once(builder, item, size=length)
            array = make_array(array_type)(context, builder)
            intp = context.get_value_type(types.intp)
            itemsize = context.get_abi_sizeof(item)
            populate_array(
                array,
                data=data,
                shape=cgutils.pack_array(builder, [intp(length)]),
                strides=cgutils.pack_array(builder, [intp(itemsize)]),
                itemsize=intp(itemsize),
                meminfo=None,
            )
            return array._getvalue()

        return array_type(), codegen

    typer.__name__ = typer.__qualname__ = name
    return intrinsic(typer)


#: A float64 lane array on the caller's stack (uninitialised).
lanes = stack_array(types.float64, LANES, "lanes")
#: An int64 lane array on the caller's stack (uninitialised).
int_lanes = stack_array(types.int64, LANES, "int_lanes")
#: A bool lane array on the caller's stack (uninitialised).
bool_lanes = stack_array(types.boolean, LANES, "bool_lanes")
#: A uint32 lane array on the caller's stack (uninitialised), for table indices made in a loop
#: of their own (block_kernel.py says why).
uint32_lanes = stack_array(types.uint32, LANES, "uint32_lanes")
#: A float64 array of a lane per axle: front [0, LANES), rear [LANES, 2 LANES).
axle_lanes = stack_array(types.float64, 2 * LANES, "axle_lanes")
#: An int64 array of a lane per axle.
int_axle_lanes = stack_array(types.int64, 2 * LANES, "int_axle_lanes")
#: A bool array of a lane per axle.
bool_axle_lanes = stack_array(types.boolean, 2 * LANES, "bool_axle_lanes")
#: A uint32 array of a lane per axle, for table indices made in a loop of their own.
uint32_axle_lanes = stack_array(types.uint32, 2 * LANES, "uint32_axle_lanes")
