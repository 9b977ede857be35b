"""sin and cos together, as elementwise polynomials that XLA vectorises.

On CPU, XLA calls scalar libm for float64 sin and cos (about 27 ns a pair per element);
the engine's distance evaluation needs both for every UAV, so they dominate it. Here
x is reduced to r = x - n pi/2 in [-pi/4, pi/4] (Cody-Waite: pi/2 in three 33-bit
parts, so n * part is exact for |n| < 2^20) and sin r, cos r come from the fdlibm
kernel polynomials (degree 13 and 14, truncation error < 2^-58); the quadrant n mod 4
swaps and signs them.

Error bound (float64, tested against NumPy's libm): |sincos(x) - (sin x, cos x)| <=
2.3e-16 + 2^-53 |x| for |x| <= 2^50 (beyond, n itself is not exact). Below |x| = 2^20
pi/2 (1.6e6 rad) the products n * part are exact and the bound is 2.3e-16 (about 1 ulp
of 1); beyond, n * pi/2's first part rounds by up to half an ulp of x, the size of the
rounding x itself carries (XLA on CPU contracts x - n * part into a fused multiply-add,
which keeps even that exact: 2.3e-16 measured up to |x| = 1e12). In the engine x = omega
t / 2 and the chord is (2 V / omega) sin x, so the reduction adds at most 2^-52 V t
metres to a displacement V t: below 1e-7 m for 40 m/s over 10^7 s, far below the 1 cm
tolerance.

float32 (and other dtypes) use ``jnp.sin`` / ``jnp.cos``, which XLA already vectorises.
"""

from __future__ import annotations

import jax.numpy as jnp

__all__ = ["sincos"]

_TWO_OVER_PI = 6.36619772367581382433e-01
_PIO2 = (1.57079632673412561417e+00,    # pi/2 in three 33-bit parts (fdlibm)
         6.07710050630396597660e-11,
         2.02226624871116645580e-21)
_SIN = (-1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04,
        2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10)
_COS = (4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05,
        -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11)


def _horner(z, coefs):
    acc = coefs[-1]
    for c in coefs[-2::-1]:
        acc = c + z * acc
    return acc


def sincos(x):
    """(sin x, cos x), elementwise; x in radians, any shape.

    float64: the polynomial form of the module docstring (one reduction shared by both);
    other dtypes: ``jnp.sin(x), jnp.cos(x)``. NaN and inf give NaN, as libm does.
    Differentiable (the reduction's n is piecewise constant).
    """
    x = jnp.asarray(x)
    if x.dtype != jnp.float64:
        return jnp.sin(x), jnp.cos(x)
    n = jnp.round(x * _TWO_OVER_PI)
    r = ((x - n * _PIO2[0]) - n * _PIO2[1]) - n * _PIO2[2]
    z = r * r
    s = r + r * z * _horner(z, _SIN)
    c = (1.0 - 0.5 * z) + z * z * _horner(z, _COS)
    q = n - 4.0 * jnp.floor(0.25 * n)          # n mod 4, exact for |n| < 2^53
    odd = (q == 1.0) | (q == 3.0)
    sin_x, cos_x = jnp.where(odd, c, s), jnp.where(odd, s, c)
    return jnp.where(q >= 2.0, -sin_x, sin_x), jnp.where((q == 1.0) | (q == 2.0), -cos_x, cos_x)
