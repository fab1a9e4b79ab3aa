"""How the simulation kernels are compiled (numba).

Every per-step numeric kernel (vessel model, integrator, disturbances, control and guidance
laws, the environments' row functions, the map filter) is compiled with :func:`kernel`:
numba's ``njit`` with on-disk caching and *without* its reference-counting runtime (NRT).

Why: NRT counts references to every array a function binds, a row view ``x[i]`` included,
with an atomic increment and decrement (``lock inc`` / ``lock dec``). Those instructions
serialise the pipeline; in the SurveyPlanning step kernel they took about 60 % of the time
(``perf`` on ``benchmarks/bench_env.py``), and with several threads updating the counters of
the same arrays they also bounce cache lines between cores. The kernels allocate nothing, so
they do not need the runtime: compiled without it they bind arrays uncounted and give
bit-identical results, 1.7x faster for the RK4 step alone.

The rule that comes with it: a :func:`kernel` must not allocate (``np.empty`` and the like)
or return an array; numba refuses to compile one that does. Scratch space comes from the
caller, a driver compiled with plain ``njit`` (which allocates it once per call).

The kernels also allow the two LLVM fast-math flags of :data:`FAST_MATH_FLAGS`, and use
numpy's floating-point error model (a float division by zero gives inf or nan instead of
raising ZeroDivisionError): the check and its exception path sat in every inner loop with a
division (the map filter's Kalman gain), for inputs the callers have already validated.
"""

from __future__ import annotations

from numba import njit

#: LLVM fast-math flags the kernels may use: fused multiply-add (``contract``) and a division
#: by a loop-invariant divisor as a multiplication by its reciprocal (``arcp``). Both change
#: results by rounding only; neither assumes away NaN or infinity (a diverging run is still
#: detected) nor reorders sums (``reassoc``), so a batch still equals its single runs bit for bit.
FAST_MATH_FLAGS = {"contract", "arcp"}


def kernel(func=None, *, inline: str = "never"):
    """Compile an allocation-free numeric kernel: ``njit(cache=True)`` without NRT, with
    :data:`FAST_MATH_FLAGS` and numpy's error model (see the module doc).

    Parameters
    ----------
    func : callable, optional
        The function (when used as ``@kernel``).
    inline : {"never", "always"}
        numba's IR-level inlining (``"always"`` for the small helpers of a hot loop).

    Returns
    -------
    The numba dispatcher (or a decorator, when called with options only).
    """
    decorate = njit(cache=True, inline=inline, _nrt=False, fastmath=set(FAST_MATH_FLAGS), error_model="numpy")
    return decorate if func is None else decorate(func)
