"""A C function called by its address from numba-compiled code (numba is optional: only the
compiled hot paths import this module).

:func:`call_c` emits a direct call of ``void (*fn)(void *, ...)`` on integer addresses, so a
kernel that calls a C library (DAQP's ``daqp_quadprog``, LAPACK's ``dpbsv`` from SciPy's
``cython_lapack``) gets the function's address as an argument at run time and stays cacheable
by numba (a ctypes function object as a global would make it uncacheable). numba's cache of a
kernel follows the kernel's own file, not this one: after a change here, touch the kernels'
files (whole_body_controller/compiled.py, constraint_smoother/solvers/compiled_box_qp.py)."""

from __future__ import annotations

from llvmlite import ir
from numba.core import types
from numba.extending import intrinsic


@intrinsic
def call_c(typingctx, fn, ptrs):
    """``fn(*ptrs)``: ``fn`` the address of a C function returning void, ``ptrs`` a tuple of the
    addresses of its arguments (all integers; Fortran routines take every argument by address)."""
    if not isinstance(fn, types.Integer) or not isinstance(ptrs, types.BaseTuple) \
            or not all(isinstance(t, types.Integer) for t in ptrs.types):
        return None
    n = len(ptrs.types)

    def codegen(context, builder, signature, args):
        ptr = ir.IntType(8).as_pointer()
        target = builder.inttoptr(args[0], ir.FunctionType(ir.VoidType(), [ptr] * n).as_pointer())
        builder.call(target, [builder.inttoptr(builder.extract_value(args[1], i), ptr)
                              for i in range(n)])
        return context.get_dummy_value()

    return types.void(fn, ptrs), codegen
