"""State estimation: the navigation EKF (filterpy) fusing GNSS, attitude and a thrust model."""

from asvsim.navigation.ekf import INTEGRATORS, NavigationEKF, finite_difference_jacobian
from asvsim.navigation.params import NavigationParams, build_ekf

__all__ = [
    "INTEGRATORS",
    "NavigationEKF",
    "NavigationParams",
    "build_ekf",
    "finite_difference_jacobian",
]
