# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Static workspace and required building height (section 4, eqs. 37-55).

Closed forms. With equal tensions in both loop strands the loop acts as one cable C_12 from A_12 to
B_12, theta = 0 (eqs. 37-40). In the paper's coordinates x is the platform's middle relative to the
frame's middle and y its top edge; the frame spans l_b between A_12 and A_3 at height h_b and the
platform spans l_p between B_12 and B_3. Eq. 45 gives the heights where C_12 reaches 2 t_max (y_12)
or C_3 reaches t_max (y_3); the static workspace lies below both. Their validity domains are eqs.
48-51, their minima solve eq. 52, and h_c = h_b - min(y_12, y_3) (eqs. 54-55), h_b = h_c + h_l bar
(eq. 53).

Full model. :func:`workspace_grid` solves the full equilibrium (eq. 10, with delta_t of eq. 8)
at every point of a grid, vectorised: Newton on the consistency function from the ICR-free start
theta = 0, then feasibility (t_min <= t_i <= t_max) and stability (total stiffness positive
definite).
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np
from numpy.typing import ArrayLike

from .params import check_finite, GRAVITY
from .consistency import _consistency, _Kernel, _tensions
from .stiffness import positive_definite, total_stiffness
from .params import CraneParams


@dataclass(frozen=True)
class TwoCableFrame:
    """The two-cable model's dimensions read off a crane (m).

    Attributes
    ----------
    l_b, l_p : float
        Frame width |A_12 A_3|_x and platform width b_3x - b_12x.
    h_b : float
        Height of the exit points.
    x0 : float
        Base-frame x of the frame's middle.
    p_offset_x, p_offset_y : float
        Platform middle-top relative to P, in the platform frame: P = (x + x0 - p_offset_x,
        y - p_offset_y) for the paper's (x, y).
    """

    l_b: float
    l_p: float
    h_b: float
    x0: float
    p_offset_x: float
    p_offset_y: float


def two_cable_frame(crane: CraneParams) -> TwoCableFrame:
    """Dimensions of the two-cable model; requires exit points at one height, B_i on one line.

    Raises
    ------
    ValueError
        If the crane does not have the paper's layout (the closed forms would not apply).
    """
    a12 = 0.5 * (crane.a[0] + crane.a[1])
    b12 = 0.5 * (crane.b[0] + crane.b[1])
    if abs(a12[1] - crane.a[2, 1]) > 1e-9 or abs(b12[1] - crane.b[2, 1]) > 1e-9:
        raise ValueError('the closed forms of eq. 45 need A_12, A_3 at one height and B_12, B_3 '
                         'on one horizontal line of the platform')
    l_b = float(crane.a[2, 0] - a12[0])
    l_p = float(crane.b[2, 0] - b12[0])
    if not 0 < l_p < l_b:
        raise ValueError(f'the closed forms need 0 < l_p < l_b, got l_p = {l_p}, l_b = {l_b}')
    return TwoCableFrame(l_b, l_p, float(a12[1]), float(0.5 * (a12[0] + crane.a[2, 0])),
                         float(0.5 * (b12[0] + crane.b[2, 0])), float(b12[1]))


def _check_mass(total_mass):
    m = check_finite('total mass', total_mass)
    if not m > 0:
        raise ValueError(f'total mass must be > 0 kg, got {m}')
    return m


def zeta(t_max: float, l_b: float, l_p: float, m: float,
         x: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """zeta_12 and zeta_3 of eqs. 46-47 (NaN outside the validity domains), 1/N/m."""
    mg = m * GRAVITY
    x = np.asarray(x, float)
    with np.errstate(invalid='ignore', divide='ignore'):
        s12 = 16 * t_max**2 * (l_b - l_p)**2 - mg**2 * (l_b - l_p - 2 * x)**2
        s3 = 4 * t_max**2 * (l_b - l_p)**2 - mg**2 * (l_b - l_p + 2 * x)**2
        z12 = np.where(s12 > 0, 1.0 / np.sqrt(np.where(s12 > 0, s12, 1.0)), np.nan)
        z3 = np.where(s3 > 0, 1.0 / np.sqrt(np.where(s3 > 0, s3, 1.0)), np.nan)
    return z12, z3


def upper_boundaries(t_max: float, l_b: float, l_p: float, h_b: float, m: float,
                     x: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """y_12(x) and y_3(x) of eq. 45 (m), NaN outside eqs. 48-51's domains.

    Parameters
    ----------
    t_max : float
        Largest tension (N); C_12 carries 2 t_max.
    l_b, l_p, h_b : float
        Frame width, platform width, exit point height (m).
    m : float
        Platform plus payload mass (kg).
    x : array_like
        Platform middle relative to the frame middle (m).
    """
    z12, z3 = zeta(t_max, l_b, l_p, m, x)
    x = np.asarray(x, float)
    core = l_b * l_p - 0.5 * l_p**2 + 2 * x**2 - 0.5 * l_b**2
    mg = m * GRAVITY
    return z12 * mg * core + h_b, z3 * mg * core + h_b


def validity_domains(t_max: float, l_b: float, l_p: float,
                     m: float) -> tuple[tuple[float, float], tuple[float, float]]:
    """Domains of eq. 45: ((x_lb12, x_ub12), (x_lb3, x_ub3)) from eqs. 48-51 (m)."""
    mg = m * GRAVITY
    d12 = ((l_b - l_p) * (mg - 4 * t_max) / (2 * mg), (l_b - l_p) * (mg + 4 * t_max) / (2 * mg))
    d3 = ((l_p - l_b) * (mg + 2 * t_max) / (2 * mg), (l_p - l_b) * (mg - 2 * t_max) / (2 * mg))
    return d12, d3


def boundary_minima(t_max: float, l_b: float, l_p: float, h_b: float,
                    m: float) -> tuple[tuple[float, float], tuple[float, float]]:
    """Minima m_i = (x_i, y_i) of y_12 and y_3 over |x| <= (l_b - l_p)/2 (eq. 52).

    dy_i/dx = 0 is a cubic in x (derived in docs/model.md); its real roots inside the domain and
    the domain ends are compared.

    Returns
    -------
    ((x_12, y_12), (x_3, y_3))
        y is -inf where the validity domain ends inside the frame (the platform cannot reach the
        frame's whole width with this mass).
    """
    d = 0.5 * (l_b - l_p)
    mg = m * GRAVITY
    out = []
    for tcap, sgn in ((4 * t_max, 1.0), (2 * t_max, -1.0)):
        # H(x) = mg (d^2 - x^2) / sqrt(T^2 d^2 - mg^2 (d - s x)^2),
        # T = tcap, s = +1 (C_12) or -1 (C_3)
        # dH/dx = 0  <=>  -2 x (T^2 d^2 - mg^2 (d - s x)^2) - s mg^2 (d^2 - x^2)(d - s x) = 0
        poly = np.polynomial.Polynomial
        xs = poly([0.0, 1.0])
        w = poly([d, -sgn])
        expr = -2 * xs * (tcap**2 * d**2 - mg**2 * w * w) - sgn * mg**2 * (d**2 - xs * xs) * w
        cands = [r.real for r in expr.roots() if abs(r.imag) < 1e-12 and -d <= r.real <= d]
        # the domain must contain [-d, d], else H is unbounded inside the frame
        if tcap**2 * d**2 - mg**2 * (2 * d)**2 <= 0:
            out.append((math.nan, -math.inf))
            continue
        cands += [-d, d]
        y12, y3 = upper_boundaries(t_max, l_b, l_p, h_b, m, np.array(cands))
        ys = y12 if sgn > 0 else y3
        j = int(np.nanargmin(ys))
        out.append((float(cands[j]), float(ys[j])))
    return tuple(out)


@dataclass(frozen=True)
class RequiredHeight:
    """h_c (eq. 54) and h_b (eq. 53) with the minima of the upper boundaries, m."""

    ceiling_distance: float
    building_height: float
    minimum_12: tuple
    minimum_3: tuple


def required_height(crane: CraneParams, total_mass: float,
                    max_payload_height: float) -> RequiredHeight:
    """Compute the required distance from the ceiling h_c and building height h_b (eqs. 52-55).

    Parameters
    ----------
    crane : CraneParams
        Supplies t_max, l_b, l_p (the exit height cancels out of h_c).
    total_mass : float
        Platform plus payload (kg), > 0.
    max_payload_height : float
        h_l bar of eq. 53 (m), >= 0.

    Raises
    ------
    ValueError
        If the mass is too heavy for the whole frame width (h_c unbounded).
    """
    m = _check_mass(total_mass)
    hl = check_finite('max payload height', max_payload_height)
    if hl < 0:
        raise ValueError(f'max payload height must be >= 0 m, got {hl}')
    f = two_cable_frame(crane)
    m12, m3 = boundary_minima(crane.t_max, f.l_b, f.l_p, f.h_b, m)
    y_bar = min(m12[1], m3[1])  # eq. 55
    if not math.isfinite(y_bar):
        raise ValueError(f'a total mass of {m} kg needs more than t_max = {crane.t_max} N near '
                         'the frame ends: the static workspace does not span the frame')
    h_c = f.h_b - y_bar  # eq. 54
    return RequiredHeight(h_c, h_c + hl, m12, m3)


def boundary_curves(crane: CraneParams, total_mass: float,
                    samples: int = 201) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eq. 45 sampled over the frame: platform point x (base frame), y_12 and y_3 of P (m)."""
    m = _check_mass(total_mass)
    f = two_cable_frame(crane)
    d = 0.5 * (f.l_b - f.l_p)
    x = np.linspace(-d, d, samples)
    y12, y3 = upper_boundaries(crane.t_max, f.l_b, f.l_p, f.h_b, m, x)
    return x + f.x0 - f.p_offset_x, y12 - f.p_offset_y, y3 - f.p_offset_y


def workspace_grid(crane: CraneParams, payload_mass: float, x: ArrayLike, y: ArrayLike,
                   iterations: int = 30) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Compute the static workspace of the full model on a grid (eq. 37, eqs. 10-13), vectorised.

    Parameters
    ----------
    crane : CraneParams
    payload_mass : float
        Payload mass (kg), hoisted by the loop (delta_t of eq. 8).
    x, y : ndarray, shape (nx,), (ny,)
        Grid axes of the platform reference point (m).

    Returns
    -------
    feasible : ndarray of bool, shape (ny, nx)
        Stable equilibrium with every tension in [t_min, t_max].
    theta : ndarray, shape (ny, nx)
        Inclination found (NaN where Newton did not converge or the point is outside the frame).
    tensions : ndarray, shape (ny, nx, 3)
    """
    k = _Kernel(crane, payload_mass, True)
    px, py = np.meshgrid(np.asarray(x, float), np.asarray(y, float))
    th = np.zeros(px.shape)
    fx, fy, ft = px.ravel(), py.ravel(), th.ravel()  # views: Newton updates th in place
    act = np.arange(ft.size)
    h = 1e-7
    for _ in range(iterations):
        ax, ay, at = fx[act], fy[act], ft[act]
        g = _consistency(k, ax, ay, at, np)
        dg = (_consistency(k, ax, ay, at + h, np) - _consistency(k, ax, ay, at - h, np)) / (2 * h)
        with np.errstate(divide='ignore', invalid='ignore'):
            step = np.nan_to_num(np.clip(-g / dg, -0.2, 0.2))
        ft[act] = np.clip(at + step, -1.5, 1.5)
        act = act[np.abs(step) > 1e-13]
        if act.size == 0:
            break
    with np.errstate(divide='ignore', invalid='ignore'):   # degenerate points become NaN
        ok = np.abs(_consistency(k, px, py, th, np)) < 1e-8
        t = np.stack(_tensions(k, px, py, th, np), -1)
    # inside the frame, by the rule of geometry.check_pose: every anchor at theta = 0 between the
    # exit points in x and below its exit point
    lo, hi = crane.frame_x
    for (ax, ay), (bx, by) in zip(crane.a, crane.b):
        ok &= (py + by < ay - 1e-6) & (px + bx >= lo - 1e-9) & (px + bx <= hi + 1e-9)
    ok &= np.all(np.isfinite(t), axis=-1)
    stable = np.zeros_like(ok)
    kt = total_stiffness(crane, np.stack([px[ok], py[ok]], -1), th[ok], t[ok], payload_mass)
    stable[ok] = positive_definite(kt)
    feasible = ok & stable & np.all((t >= crane.t_min) & (t <= crane.t_max), axis=-1)
    return feasible, np.where(ok, th, np.nan), t


#: Platform positions per axis of the grid on which check_max_payload looks for a pose.
PAYLOAD_GRID = 41


def check_max_payload(crane: CraneParams) -> None:
    """Raise ValueError unless payload.max_mass can be held somewhere (eq. 37).

    The static workspace of the full model (:func:`cdpc_ros.model.workspace.workspace_grid`)
    with the rated payload, on a :data:`PAYLOAD_GRID` square grid of platform positions across
    the frame and from the floor to the exit points, must hold one position with a stable
    equilibrium and every tension in [t_min, t_max].
    """
    lo, hi = crane.frame_x
    x = np.linspace(lo, hi, PAYLOAD_GRID)
    y = np.linspace(0.0, float(crane.a[:, 1].min()), PAYLOAD_GRID + 1)[1:]
    feasible, _, _ = workspace_grid(crane, crane.max_payload, x, y)
    if not feasible.any():
        raise ValueError(
            f"crane parameter 'payload.max_mass' ({crane.max_payload:g} kg) cannot be held "
            f'anywhere with tensions in [t_min, t_max] = [{crane.t_min:g}, {crane.t_max:g}] N '
            f'(the static workspace on a {PAYLOAD_GRID} x {PAYLOAD_GRID} grid of the frame is '
            'empty)')
