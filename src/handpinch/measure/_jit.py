"""How the measure's kernels are compiled.

``cache=True``: numba compiles a kernel on its first call and keeps the machine code beside the
module, so later processes load it instead of compiling. ``error_model="numpy"``: a division by
zero gives inf or nan, as it does in the numpy code the kernels follow. ``nogil``: a kernel
releases the GIL, so threads could run kernels side by side.
"""

from __future__ import annotations

from numba import njit

jit = njit(cache=True, error_model="numpy", nogil=True)
#: For a small test run once per pair of a hot loop: numba inlines it into each caller, where a
#: call would cost more than the test.
inline = njit(cache=True, error_model="numpy", nogil=True, inline="always")


@jit
def maximum(a, b):
    """``np.maximum`` of two floats: nan if either is."""
    return a if (a >= b or a != a) else b


@jit
def minimum(a, b):
    """``np.minimum`` of two floats: nan if either is."""
    return a if (a <= b or a != a) else b


def load_runtime() -> None:
    """Load numba's runtime into this process: half a second, once. Worker processes forked
    after it inherit it and then load each cached kernel in tens of milliseconds."""
    maximum(0.0, 0.0)
