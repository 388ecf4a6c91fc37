# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Symbolic derivation of the coefficients C_0..C_6 of the paper's eq. 68 (sympy).

The paper's coefficients sit behind a dead link; this script rebuilds them from eqs. 56-67:
the lines L_12 (A_12 B_12) and L_3 (A_3 B_3) of eqs. 59-60, their intersection I (eq. 64), the
moment balance about I of eq. 56 with m_12 = r_p delta_t (eq. 57) and the weights of the platform
(at C) and of the payload (at H), and the half-angle substitution of eqs. 66-67.

Run ``python scripts/derive_icr_polynomial.py`` to print C_0..C_6 in terms of the crane's symbols.
The tests import :func:`coefficient_function` and compare it with the numeric runtime
(cdpc_ros.model.inclination.icr_polynomial).
"""

import sympy as sp

SYMBOLS = sp.symbols(
    'a12x a12y a3x a3y b12x b12y b3x b3y px py cx cy hx hy m ml g r_p dt', real=True)


def derive():
    """Return (t, [C_0..C_6]) with t = tan(theta/2), each C_k a sympy expression."""
    (a12x, a12y, a3x, a3y, b12x, b12y, b3x, b3y, px, py, cx, cy, hx, hy, m, ml, g, r_p,
     dt) = SYMBOLS
    t = sp.symbols('t', real=True)
    cs = (1 - t**2) / (1 + t**2)   # eq. 66
    sn = 2 * t / (1 + t**2)

    def world(bx, by):              # p + R(theta) b, eq. 62
        return px + cs * bx - sn * by, py + sn * bx + cs * by

    def line(ax, ay, bx, by):       # eq. 59/60: lambda x + mu y + nu = 0
        return by - ay, ax - bx, ay * bx - ax * by

    B12 = world(b12x, b12y)
    B3 = world(b3x, b3y)
    l1, m1, n1 = line(a12x, a12y, *B12)
    l2, m2, n2 = line(a3x, a3y, *B3)
    ix = (m1 * n2 - m2 * n1) / (l1 * m2 - l2 * m1)   # eq. 64
    Cx = world(cx, cy)[0]
    Hx = world(hx, hy)[0]
    # eq. 56: m_12 + m_w = 0, m_w = (c - i)^T E^T m g + (h - i)^T E^T m_l g with g = [0, -g]
    eq56 = r_p * dt - g * (m * (Cx - ix) + ml * (Hx - ix))
    num = sp.together(eq56 * (l1 * m2 - l2 * m1) * (1 + t**2)**3)
    poly = sp.Poly(sp.expand(sp.cancel(num)), t)
    coeffs = [poly.coeff_monomial(t**k) for k in range(7)]
    return t, coeffs


def coefficient_function():
    """Return a numeric function of the SYMBOLS' values giving [C_0..C_6] (lambdified)."""
    _, coeffs = derive()
    return sp.lambdify(SYMBOLS, coeffs, 'math')


def main():
    """Print C_0..C_6."""
    _, coeffs = derive()
    for k, c in enumerate(coeffs):
        print(f'C_{k} = {c}\n')


if __name__ == '__main__':
    main()
