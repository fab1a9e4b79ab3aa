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
"""

from __future__ import annotations

from numba import njit


def kernel(func=None, *, inline: str = "never"):
    """Compile an allocation-free numeric kernel: ``njit(cache=True)`` without NRT.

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
    decorate = njit(cache=True, inline=inline, _nrt=False)
    return decorate if func is None else decorate(func)
