"""The angle wrap: one formula (asvsim.frames.wrap), a numba kernel and its numpy form agree."""

import math

import numpy as np

from asvsim.frames import wrap, wrap_angle
from asvsim.guidance import laws


def test_kernel_and_numpy_wrap_agree_on_random_angles_and_the_pi_boundaries():
    rng = np.random.default_rng(7)
    pi = math.pi
    edges = [pi, -pi, 3 * pi, -3 * pi, 2 * pi, 0.0, -0.0]
    edges += [np.nextafter(e, d) for e in (pi, -pi, 3 * pi) for d in (-np.inf, np.inf)]
    a = np.concatenate([rng.uniform(-50.0, 50.0, 20000), rng.normal(0.0, 3.0, 2000), edges])
    vec = wrap_angle(a)
    one = np.array([wrap(float(v)) for v in a])
    np.testing.assert_allclose(one, vec, rtol=0.0, atol=4e-15)
    assert np.all((vec >= -pi - 4.5e-16) & (vec < pi))
    inside = (a >= -pi) & (a < np.nextafter(pi, 0.0))  # the ulp below pi rounds over (see wrap)
    np.testing.assert_array_equal(vec[inside], a[inside])  # already wrapped: unchanged
    assert wrap_angle(pi) == -pi and wrap(pi) == -pi and wrap_angle(-pi) == -pi
    assert laws.wrap is wrap  # guidance and control use the same kernel
