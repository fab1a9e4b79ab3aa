"""The kernel decorator: numba without reference counting, and the rule that comes with it."""

import numpy as np
import pytest
from numba.core.errors import TypingError

from asvsim.jit import kernel


def test_kernel_computes_like_python_and_refuses_to_allocate():
    def axpy(a, x, y, out):
        for i in range(x.shape[0]):
            out[i] = a * x[i] + y[i]

    def allocating(n):
        return np.empty(n).sum()

    x, y, out = np.arange(5.0), np.ones(5), np.empty(5)
    kernel(axpy)(2.0, x[::-1], y, out)  # a view argument, bound without counting
    np.testing.assert_array_equal(out, 2.0 * x[::-1] + 1.0)
    with pytest.raises(TypingError, match="empty"):  # numba refuses: no runtime to allocate with
        kernel(allocating)(3)


def test_the_simulation_kernels_are_compiled_without_nrt():
    from asvsim.envs import survey_kernel, tracking_kernel
    from asvsim.mission import kernel as mission_kernel
    from asvsim.vessel import integrator

    hot = (integrator.rk4_step, survey_kernel.step_row, tracking_kernel.step_row, mission_kernel.vessel_steps)
    for f in hot:
        assert f.targetoptions["_nrt"] is False, f.py_func.__qualname__
