"""The wheel's leading side face in granular resistive force theory (docs/model.md W15).

A wheel moving with a lateral velocity V_y pushes the soil beside it with the side face
that leads (the one whose outward normal points along V_y; the trailing face leaves the
soil it passed). Each element of the face's immersed part, a circular segment of the disc
of radius R below the undisturbed surface, resists along its own velocity
v = (V_x + omega z, V_y, -omega x) (wheel frame, axle at the origin, x forward, z up: the
face turns with the wheel) with a stress proportional to its depth d, as resistive force
theory (RFT) gives it for dry granular media:

  stress = gamma zeta d [ -f1(|v1|) alpha_1 sign(v_x) e1 - f23(|v23|) alpha_x(gamma_v) e2
                          + f23(|v23|) alpha_z(gamma_v) z ],

where e2 is the face's outward normal (horizontal), e1 = e2 x z (along the heading), v1 and
v23 the unit velocity's parts along e1 and in the (e2, z) plane, gamma_v = -atan2(v23_z,
v23.e2) the intrusion angle of that part (positive moving down), alpha_x and alpha_z Li,
Zhang and Goldman's (2013) generic coefficients at the attack angle of a vertical plate
(beta = pi/2), alpha_1 = alpha_x(0, 0) the in-plane resistance, and f1, f23 the scaling of
the 3-D decomposition of Treers, Cao and Stuart (2021) (both 0 at 0 and 1 at 1). gamma is
the soil's unit weight and zeta (``Soil.rft_scale``, dimensionless) the medium's scale
over the generic coefficients. The term vanishes with zeta = 0 and with V_y = 0 (no face
leads): it is then absent from every force.

Quadrature: the segment below the surface line at the axle's height h - R is mapped as
z = -R cos(psi), psi in [0, theta_e] (theta_e = acos(1 - h/R), the rim's entry angle, so
that the depth is R (cos psi - cos theta_e) as on the rim) and x = R sin(psi) t, t in
[-1, 1], with Gauss-Legendre points in psi and t: the caller's, ``SHALLOW_POINTS`` on a
face sunk less than R/4 (for a caller's rule of up to twice as many), at least
``FINE_POINTS`` where the face turns fast about a point deep in the soil; the area element
is R^2 sin^2(psi).
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["ALPHA", "face_forces", "f_tangential", "f_normal"]

#: Li, Zhang and Goldman's (2013) generic RFT coefficients (the Fourier fit of alpha_z with
#: A, B and of alpha_x with C, D; B_m1_1 and C_m1_1 are m = -1), normalized so that
#: alpha_z(0, pi/2), a horizontal plate pushed straight down, is 1.
ALPHA = {
    "A00": 0.206,
    "A10": 0.169,
    "B11": 0.212,
    "B01": 0.358,
    "B_m1_1": 0.055,
    "C11": -0.124,
    "C01": 0.253,
    "C_m1_1": 0.007,
    "D10": 0.088,
}
# At beta = pi/2 (a vertical plate): alpha_z = Z0 + Z1 sin(g), alpha_x = X1 cos(g) + X2 sin(g)
_Z0 = ALPHA["A00"] - ALPHA["A10"]
_Z1 = -ALPHA["B11"] + ALPHA["B01"] - ALPHA["B_m1_1"]
_X1 = -ALPHA["C11"] + ALPHA["C01"]
_X2 = -ALPHA["C_m1_1"]
#: alpha_x(0, 0): a plate sliding in its own plane (Treers et al.'s simplest form).
ALPHA_1 = ALPHA["C11"] + ALPHA["C01"]
# Treers et al.'s fits of the scaling with the velocity's tangential and normal parts
_T = (0.440850096954369, 3.62263982880971, 1.60910808139526, 0.832324700111401)
_N = (1.99392673405210, 1.61146827229181, 0.973746396532650, 5.81083560370960)
#: Gauss-Legendre points in each direction where the face turns about a point deep in the
#: soil (the point where its in-plane velocity vanishes, (0, -V_x/omega), at least R/4 below
#: the surface) faster than it slides (V_y < u/4): the direction of travel turns within
#: V_y/omega of that point (a wheel buried past its axle, spinning while pushed sideways).
FINE_POINTS = 16
_XF, _WF = np.polynomial.legendre.leggauss(FINE_POINTS)
#: Points in each direction on a face sunk less than R/4 (a thin segment, smooth in both
#: directions: the rover's wheels, whose sinkage is a tenth of their radius), in place of a
#: caller's rule of at most twice as many (the kernels' default 8); a finer rule, asked for
#: accuracy, is kept.
SHALLOW_POINTS = 4
_XS, _WS = np.polynomial.legendre.leggauss(SHALLOW_POINTS)


@numba.njit(cache=True, nogil=True, inline="always")
def f_tangential(v):
    """Treers et al.'s f1: the scaling with the in-plane part |v1| of a unit velocity."""
    return _T[0] * (math.tanh(_T[1] * v - _T[2]) + math.tanh(_T[2])) / _T[3]


@numba.njit(cache=True, nogil=True, inline="always")
def f_normal(v):
    """Treers et al.'s f23: the scaling with the part |v23| normal to the plate's edge."""
    return _N[0] * (math.atanh(_N[1] * v - _N[2]) + math.atanh(_N[2])) / _N[3]


@numba.njit(cache=True, nogil=True, error_model="numpy")
def face_forces(h, u, vx, vy, R, scale, x, w):
    """Soil forces on the leading side face (W15), wheel frame, N and N m.

    h sinkage (m), u = R omega and (vx, vy) the axle's velocity in the wheel frame (one
    common scale, as the rim kernel takes them), scale = unit weight x zeta (N/m^3),
    (x, w) Gauss-Legendre nodes and weights on [-1, 1], used in both directions. Returns
    (fx, fy, fz, torque, m_x, m_z): torque about the axle resisting the spin (the rim
    kernel's sign: positive when it opposes a driving wheel), m_x = int x dfy and
    m_z = int z dfy (W14's moments).
    """
    if h <= 0.0 or vy == 0.0 or scale == 0.0:
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    cos_e = max(1.0 - h / R, -1.0)
    te = math.acos(cos_e)
    omega = u / R
    side = 1.0 if vy > 0.0 else -1.0
    if h < 0.25 * R and SHALLOW_POINTS < x.shape[0] <= 2 * SHALLOW_POINTS:
        x, w = _XS, _WS
    elif u > 4.0 * abs(vy) and h - R + vx / omega > 0.25 * R and x.shape[0] < FINE_POINTS:
        x, w = _XF, _WF
    fx = 0.0
    fy = 0.0
    fz = 0.0
    tq = 0.0
    mx = 0.0
    mz = 0.0
    npts = x.shape[0]
    for i in range(npts):
        psi = 0.5 * te * (x[i] + 1.0)
        cp = math.cos(psi)
        sp = math.sin(psi)
        z = -R * cp
        half = R * sp
        depth = R * (cp - cos_e)
        row = scale * depth * 0.5 * te * w[i] * R * sp * half
        ex = vx + omega * z  # the in-plane velocity along the heading, the same on the row
        # the nodes in t come in pairs +-t (the middle one alone when npts is odd): the
        # pair shares the speed, its parts and their scalings, the vertical velocity flips
        for j in range((npts + 1) // 2):
            xe = -half * x[j]  # x[j] < 0 for j < npts // 2: xe > 0
            ez = omega * xe  # the vertical velocity at -xe (at +xe it is -ez)
            speed = math.sqrt(ex * ex + vy * vy + ez * ez)
            vn = math.sqrt(vy * vy + ez * ez)
            fn = f_normal(vn / speed)
            ft = f_tangential(abs(ex) / speed) * ALPHA_1 if ex != 0.0 else 0.0
            sin_g = ez / vn  # at +xe; -sin_g at -xe
            cos_g = abs(vy) / vn
            s = row * w[j]
            pair = 1.0 if 2 * j + 1 == npts else 2.0
            dfx = -s * ft * math.copysign(1.0, ex)
            lat = -s * fn * side
            fx += pair * dfx
            fy += pair * lat * _X1 * cos_g
            fz += pair * s * fn * _Z0
            if pair == 2.0:
                # the parts odd in x: their forces cancel, their moments add
                tq += 2.0 * xe * s * fn * _Z1 * sin_g
                mx += 2.0 * xe * lat * _X2 * sin_g
            tq -= pair * z * dfx
            mz += pair * z * lat * _X1 * cos_g
    return fx, fy, fz, tq, mx, mz
