"""An independent re-implementation of the plan's motor commands, for checking the FMU.

Written from the paper and docs/model.md in NumPy, sharing no code with the C model: Eq. 8 for
z(t), Eq. 10 for the joint angles, and the corrected input transform for u2.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp


def chained(k: float, theta) -> np.ndarray:
    """Eq. 4: (z2, z3, z4, z5) of joint angles th1..th4."""
    t1, t2, t3, t4 = theta
    return np.array(
        [
            k**3 * (np.cos(t1) * np.sin(t2) * np.sin(t3) - np.cos(t2) ** 2 * np.cos(t3)),
            -(k**2) * np.cos(t2) * np.sin(t3),
            k * np.cos(t3),
            t4,
        ]
    )


def z_of_t(b, z_start, t):
    """Eq. 8 evaluated at time t (not only at T): (z2, z3, z4, z5)."""
    b1, b2, b3, b4 = b
    z2, z3, z4, z5 = z_start
    return np.array(
        [
            z2 + b2 * t + b3 * t**2 / 2 + b4 * t**3 / 3,
            z3 + b1 * (z2 * t + b2 * t**2 / 2 + b3 * t**3 / 6 + b4 * t**4 / 12),
            z4 + b1 * z3 * t + b1**2 * (z2 * t**2 / 2 + b2 * t**3 / 6 + b3 * t**4 / 24 + b4 * t**5 / 60),
            z5
            + b1 * z4 * t
            + b1**2 * z3 * t**2 / 2
            + b1**3 * (z2 * t**3 / 6 + b2 * t**4 / 24 + b3 * t**5 / 120 + b4 * t**6 / 360),
        ]
    )


def inverse(k: float, z) -> np.ndarray:
    """Eq. 10 on the branch (0, pi)."""
    z2, z3, z4, z5 = z
    t3 = np.arccos(z4 / k)
    t2 = np.arccos(-z3 / (k**2 * np.sin(t3)))
    t1 = np.arccos((z2 / k**3 + np.cos(t3) * np.cos(t2) ** 2) / (np.sin(t2) * np.sin(t3)))
    return np.array([t1, t2, t3, z5])


def u2_corrected(k, theta, u1, v2):
    c1, c2, c3 = np.cos(theta[:3])
    s1, s2, s3 = np.sin(theta[:3])
    return (k**4 * c2 * (c1**2 * s3 + 3 * c1 * s2 * c3 + c2**2 * s3) * u1 - v2) / (k**3 * s1 * s2 * s3)


def u2_as_printed(k, theta, u1, v2):
    """The paper's printed Eq. 5: 3 c1 s2 s3 + s3 c2^2 + s3 c2^2 in place of the correct bracket."""
    c1, c2, _ = np.cos(theta[:3])
    s1, s2, s3 = np.sin(theta[:3])
    return (k**4 * c2 * (3 * c1 * s2 * s3 + s3 * c2**2 + s3 * c2**2) * u1 - v2) / (k**3 * s1 * s2 * s3)


def commands(k, b, theta_start, t, transform=u2_corrected):
    """Motor speeds (u1, u2) the plan commands at time t, from the planned joint angles."""
    theta_plan = inverse(k, z_of_t(b, chained(k, theta_start), t))
    v2 = b[1] + b[2] * t + b[3] * t**2
    return b[0], transform(k, theta_plan, b[0], v2)


def integrate_plant(k, b, theta_start, T, times, transform=u2_corrected, phi_start=0.0, rtol=1e-13):
    """Eq. 2 under the commanded speeds, by SciPy's DOP853 at tight tolerances."""

    def derivative(t, q):
        u1, u2 = commands(k, b, theta_start, t, transform)
        return [u1, u2, k * np.cos(q[1]) * u1, k * np.cos(q[2]) * u1, k * np.cos(q[3]) * u1]

    q0 = [phi_start, *theta_start]
    solution = solve_ivp(derivative, (0.0, T), q0, method="DOP853", rtol=rtol, atol=rtol * 1e-2, t_eval=times)
    return solution.y.T  # rows: time; columns: phi, th1..th4
