"""Numba primitives shared by the packing kernels: random numbers, the exclusion voxels and
a hint to the caches (:func:`prefetch`).

The neighbour grid of placed spheres and the searches over it are
:mod:`cempack.simulation.packing._locality`; the voxels are the exclusion bounds of the
paper's placement (:class:`Voxels`, :mod:`cempack.simulation.packing._rsa_kernels`).

Random numbers: splitmix64, either on an explicit state (:func:`rand01`) or counter-based
(:func:`counter_u01`), so that a seed fixes every candidate stream.
"""

from __future__ import annotations

from collections import namedtuple

import numba as nb
import numpy as np
from llvmlite import ir
from numba.core import cgutils, types
from numba.extending import intrinsic

#: Exclusion voxels: bound ``t`` per voxel (a sphere of radius r > t[v] centred anywhere in
#: voxel v overlaps a placed sphere), voxels per axis ``nv`` (0: none), voxel size ``vs``,
#: extent of the candidate set inside a voxel ``ext`` (``vs``, or ``vs - h`` on a lattice h)
#: and the largest radius ``r_cap`` the bounds are kept exact for (a larger sphere is still
#: rejected where ``t[v] < r``, but some voxels it cannot use keep a larger bound; default
#: inf), and the number of ``tasks`` the updates are shared among (the placement's threads;
#: default 1; any number gives the same bounds).
Voxels = namedtuple("Voxels", ["t", "nv", "vs", "ext", "r_cap", "tasks"], defaults=(np.inf, 1))


@nb.njit(error_model="numpy", cache=True, inline="always")
def _next_u64(state):
    state[0] += np.uint64(0x9E3779B97F4A7C15)
    z = state[0]
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@nb.njit(error_model="numpy", cache=True, inline="always")
def rand01(state):
    """Uniform double in [0, 1) from the splitmix64 state."""
    return float(_next_u64(state) >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@nb.njit(error_model="numpy", cache=True, inline="always")
def randint(state, n):
    """Uniform integer in [0, n)."""
    k = int(rand01(state) * n)
    return k if k < n else n - 1


@nb.njit(error_model="numpy", cache=True, inline="always")
def counter_u01(key, t):
    """Counter-based uniform in [0, 1): the t-th output of splitmix64 keyed by ``key``.

    Candidate n uses outputs 3n, 3n + 1, 3n + 2, so any candidate can be drawn without the
    ones before it: the stream is the same whatever the number of threads.
    """
    z = key + np.uint64(t + 1) * np.uint64(0x9E3779B97F4A7C15)
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    z = z ^ (z >> np.uint64(31))
    return float(z >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@intrinsic
def prefetch(typingctx, arr, idx):
    """Ask the processor to bring ``arr[idx]`` into the caches (``llvm.prefetch``, for a
    read, high locality): a hint that changes no value, so that a load a few iterations
    later does not wait on memory. ``arr`` is 1-D; ``idx``, of any integer type, must lie in
    the array."""
    if not (isinstance(arr, types.Array) and arr.ndim == 1 and isinstance(idx, types.Integer)):
        return None  # numba then says which argument types it cannot take
    sig = types.void(arr, idx)

    def codegen(context, builder, signature, args):
        aryty = signature.args[0]
        ary = context.make_array(aryty)(context, builder, args[0])
        at = context.cast(builder, args[1], signature.args[1], types.intp)  # any integer
        ptr = cgutils.get_item_pointer(
            context, builder, aryty, ary, [at], wraparound=False, boundscheck=False
        )
        i8p, i32 = ir.IntType(8).as_pointer(), ir.IntType(32)
        fnty = ir.FunctionType(ir.VoidType(), [i8p, i32, i32, i32])
        # llvmlite names it by its pointer type (llvm.prefetch.p0i8); an LLVM with opaque
        # pointers renames it llvm.prefetch.p0 (the instruction is there: prefetcht0)
        fn = builder.module.declare_intrinsic("llvm.prefetch", [i8p], fnty)
        builder.call(fn, [builder.bitcast(ptr, i8p), i32(0), i32(3), i32(1)])
        return context.get_dummy_value()

    return sig, codegen
