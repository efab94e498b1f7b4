"""The wheel's leading side face: the soil wedge it pushes, resisting the travel
(docs/model.md W15).

A wheel moving with a lateral velocity V_y pushes the soil beside it with the side face
that leads (the one whose outward normal points along V_y; the trailing face leaves the
soil it passed). The face's immersed part, a circular segment of the disc of radius R below
the undisturbed surface, is pressed against that soil with a stress proportional to the
depth d, as granular resistive force theory (RFT) gives it for a vertical plate moving into
the medium at the travel's attack angle:

  horizontal stress  gamma zeta alpha_x(pi/2, 0) f23(|V_y|/|V|) d,  against (V_x, V_y)/|V|,
  vertical stress    gamma zeta alpha_z(pi/2, 0) f23(|V_y|/|V|) d,  upward,

alpha_x and alpha_z Li, Zhang and Goldman's (2013) generic coefficients at a vertical plate
(beta = pi/2) moving horizontally (gamma = 0), f23 the scaling with the velocity's part
normal to the plate of the 3-D decomposition of Treers, Cao and Stuart (2021) (0 at 0, 1 at
1), gamma the soil's unit weight and zeta (``Soil.rft_scale``, dimensionless) the medium's
scale over the generic coefficients. Two choices make it the face of a wheel rather than
of a plate: the stress follows the wheel's translation only (a disc turning about its axle
displaces no soil: the 90-degree trials' lateral force has a part the spin leaves alone,
docs/validation.md), and the horizontal stress resists the travel, not the face's normal:
the wedge of soil the face pushes moves with the wheel, and the resistance of the soil
around it opposes that motion. The term vanishes with zeta = 0 and with V_y = 0 (no face
leads).

Closed form: with psi in [0, theta_e] (theta_e = acos(1 - h/R), the rim's entry angle),
z = -R cos(psi) the height over the axle, the chord 2 R sin(psi) and d = R (cos psi -
cos theta_e), the face's integrals are
M0 = int d dA = 2 R^3 [sin^3(theta_e)/3 - cos(theta_e) (theta_e/2 - sin(2 theta_e)/4)] and
M1 = int z d dA = -2 R^4 [theta_e/8 - sin(4 theta_e)/32 - cos(theta_e) sin^3(theta_e)/3].
"""

from __future__ import annotations

import math

import numba

__all__ = ["ALPHA", "face_forces", "f_normal", "segment_moments"]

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
# At beta = pi/2 (a vertical plate) moving horizontally (gamma = 0): alpha_z(pi/2, 0) = Z0 and
# alpha_x(pi/2, 0) = X1
_Z0 = ALPHA["A00"] - ALPHA["A10"]
_X1 = -ALPHA["C11"] + ALPHA["C01"]
# Treers et al.'s fit of the scaling with the velocity's part normal to the plate
_N = (1.99392673405210, 1.61146827229181, 0.973746396532650, 5.81083560370960)


@numba.njit(cache=True, nogil=True, inline="always")
def f_normal(v):
    """Treers et al.'s f23: the scaling with the part |v23| normal to the plate's edge."""
    return _N[0] * (math.atanh(_N[1] * v - _N[2]) + math.atanh(_N[2])) / _N[3]


@numba.njit(cache=True, nogil=True, inline="always")
def segment_moments(h, R):
    """(M0, M1) = (int d dA, int z d dA) over the face's immersed segment (m^3, m^4): d the
    depth under the undisturbed surface, z the height over the axle (module docstring)."""
    cos_e = max(1.0 - h / R, -1.0)
    te = math.acos(cos_e)
    s3 = math.sin(te) ** 3 / 3.0
    m0 = 2.0 * R**3 * (s3 - cos_e * (0.5 * te - 0.25 * math.sin(2.0 * te)))
    m1 = -2.0 * R**4 * (te / 8.0 - math.sin(4.0 * te) / 32.0 - cos_e * s3)
    return max(m0, 0.0), min(m1, 0.0)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def face_forces(h, vx, vy, R, scale):
    """Soil forces on the leading side face (W15), wheel frame, N and N m.

    h sinkage (m), (vx, vy) the axle's velocity in the wheel frame (any common scale),
    scale = unit weight x zeta (N/m^3). Returns (fx, fy, fz, torque, m_x, m_z): torque about
    the axle resisting the spin (the rim kernel's sign: positive when it opposes a driving
    wheel), m_x = int x dfy and m_z = int z dfy (W14's moments; m_x = 0: the segment is
    symmetric fore and aft).
    """
    if h <= 0.0 or vy == 0.0 or scale == 0.0:
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    m0, m1 = segment_moments(h, R)
    speed = math.sqrt(vx * vx + vy * vy)
    press = scale * f_normal(abs(vy) / speed)
    ax = -press * _X1 * vx / speed  # horizontal stress over d, along the heading
    ay = -press * _X1 * vy / speed  # and along the axle
    return ax * m0, ay * m0, press * _Z0 * m0, -ax * m1, 0.0, ay * m1
