"""An independent n-joint oracle: SymPy's chained form, SciPy's root finder and integrator.

Shares no code with the C model (nor with its generator, chain_form.py): the chained
coordinates are SymPy's repeated Lie derivatives of theta_n along the u1 field, and a plan's
v2(t) is its polynomial. The plant theta' = (u1, u2, k_i cos theta_i u1) is integrated by SciPy's
DOP853 with u1 = b1 and u2 = (v2(t) - a u1) / e, a = L_f1 z2 and e = dz2/dtheta1 taken at the
integrated state itself: then dz2/dt = v2(t) and dz_{c+1}/dt = z_c u1 hold along it, the very
linear chain the plan's z(t) solves from the same start, so the oracle's plant follows the plan
with no inverse of the chained form at all. The FMU drives its plant through its own inverse
(Eq. 10 generalised) of the plan's z(t): where that or the transform were wrong, the two part.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import cache

import numpy as np
from numpy.polynomial import polynomial
from scipy.integrate import solve_ivp


@cache
def chained_functions(n: int):
    """(z2..z_{n+1}, a, e) of (k_1..k_{n-1}, theta1..thetan), lambdified from SymPy: disc i's
    ratio k_i turns joint i + 1."""
    import sympy as sp

    theta = sp.symbols(f"theta1:{n + 1}", real=True)
    k = sp.symbols(f"k1:{n}", positive=True)

    def lie(f):
        return sum(sp.diff(f, theta[i + 1]) * k[i] * sp.cos(theta[i]) for i in range(n - 1))

    zs = [theta[-1]]
    for _ in range(n - 1):
        zs.insert(0, sp.expand(lie(zs[0])))
    a, e = lie(zs[0]), sp.diff(zs[0], theta[0])
    return sp.lambdify([k, theta], [zs, a, e], "numpy")


def ratios(k: float | Sequence[float], n: int) -> list[float]:
    """Each disc's ratio: one k for every disc, or the n - 1 given."""
    return [float(k)] * (n - 1) if isinstance(k, int | float) else [float(r) for r in k]


def chained(k: float | Sequence[float], theta) -> np.ndarray:
    return np.array(chained_functions(len(theta))(ratios(k, len(theta)), list(theta))[0], dtype=float)


def plan_v2(b, t: float) -> float:
    """v2(t) = b2 + b3 t + ... of a plan's coefficients b."""
    return float(polynomial.polyval(t, np.array(b[1:], dtype=float)))


def integrate_plant(k: float | Sequence[float], b, theta_start, T: float, times) -> np.ndarray:
    """phi, theta1..thetan of the plant under the plan's commands at `times` (phi starts at 0);
    k: one ratio for every disc, or one per disc."""
    n = len(theta_start)
    functions = chained_functions(n)
    ks = ratios(k, n)
    k_array = np.array(ks)

    def derivative(t, x):
        if t > T:
            return [0.0] * (n + 1)
        _, a, e = functions(ks, list(x[1:]))
        u1 = b[0]
        u2 = (plan_v2(b, t) - a * u1) / e
        return [u1, u2, *(k_array * np.cos(x[1:n]) * u1)]

    solution = solve_ivp(
        derivative, (0.0, T), [0.0, *theta_start], method="DOP853", rtol=1e-12, atol=1e-13, t_eval=times, max_step=0.05
    )
    return solution.y.T


def integrate_held_speeds(k: float | Sequence[float], theta_start, speeds, step: float) -> np.ndarray:
    """phi, theta1..thetan at 0, step, 2 step, ... of the plant under motor speeds (u1, u2) each
    held over one step (phi starts at 0), as an importer drives input mode external."""
    n = len(theta_start)
    ks = np.array(ratios(k, n))
    state = [0.0, *theta_start]
    out = [list(state)]
    for u1, u2 in speeds:
        solution = solve_ivp(
            lambda _t, x, u1=u1, u2=u2: [u1, u2, *(ks * np.cos(x[1:n]) * u1)],
            (0.0, step),
            state,
            method="DOP853",
            rtol=1e-12,
            atol=1e-14,
        )
        state = list(solution.y[:, -1])
        out.append(state)
    return np.array(out)
