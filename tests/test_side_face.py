"""The leading side face (docs/model.md W15): the closed form of a locked wheel pushed along
its axle, an independent adaptive quadrature of the stress as written, and its place in
the wheel's forces."""

import math

import numpy as np
import pytest
from scipy import integrate

from terramj.physics import side_face, stresses
from terramj.physics import terramechanics as tm
from terramj.physics.soil import Soil

R, B = 0.058, 0.05
GAMMA = 1330.0 * 9.80665
RIM = Soil(kc=0.0, kphi=8e6, n=1.46, c=1000.0, phi=math.radians(29.0), K=0.021)
FACE = RIM.replace(unit_weight=GAMMA, rft_scale=25.0)
A = side_face.ALPHA


def face(h, vx, vy, scale=GAMMA * 25.0):
    return np.array(side_face.face_forces(h, vx, vy, R, scale))


def alpha_generic(beta, gamma):
    """Li, Zhang and Goldman's generic alpha_z, alpha_x as their Fourier series reads."""
    az = (
        A["A00"]
        + A["A10"] * math.cos(2 * beta)
        + A["B11"] * math.sin(2 * beta + gamma)
        + A["B01"] * math.sin(gamma)
        + A["B_m1_1"] * math.sin(-2 * beta + gamma)
    )
    ax = (
        A["C11"] * math.cos(2 * beta + gamma)
        + A["C01"] * math.cos(gamma)
        + A["C_m1_1"] * math.sin(-2 * beta + gamma)
        + A["D10"] * math.sin(2 * beta)
    )
    return az, ax


def test_generic_coefficients_and_scalings():
    # a horizontal plate pushed straight down: alpha_z = 1 (the normalization)
    assert alpha_generic(0.0, math.pi / 2)[0] == pytest.approx(1.0, abs=1e-12)
    # Treers et al.'s scaling runs from 0 to 1
    assert side_face.f_normal(0.0) == pytest.approx(0.0, abs=1e-12)
    assert side_face.f_normal(1.0) == pytest.approx(1.0, abs=2e-3)


def test_locked_wheel_pushed_sideways_against_the_closed_form():
    """A wheel moving along its axle: the face moves straight into the soil (f23(1)), so
    fy = -gamma zeta alpha_x(pi/2, 0) f23(1) int d dA with int d dA = A_s (c_s - a) for the
    segment below the chord at a = R - h from the centre (area A_s, centroid
    c_s = 2 (R^2 - a^2)^(3/2) / (3 A_s)), the segment's own geometry, not the ``psi``
    integral the module evaluates (the face takes no spin: it follows the translation)."""
    scale = GAMMA * 25.0
    az, ax = alpha_generic(math.pi / 2, 0.0)
    for h in (1e-4, 0.01, 0.03, 0.058, 0.08, 0.116):
        a = R - h
        area = R * R * math.acos(a / R) - a * math.sqrt(R * R - a * a)
        centroid = 2 * (R * R - a * a) ** 1.5 / (3 * area)
        moment = area * (centroid - a)
        got = face(h, 0.0, 1.0, scale=scale)
        f23 = side_face.f_normal(1.0)
        assert got[1] == pytest.approx(-scale * ax * f23 * moment, rel=1e-6)
        assert got[2] == pytest.approx(scale * az * f23 * moment, rel=1e-6)
        assert got[0] == pytest.approx(0.0, abs=1e-12)
        # mirrored motion, mirrored lateral force
        assert face(h, 0.0, -1.0, scale=scale)[1] == pytest.approx(-got[1], rel=1e-12)
    # buried whole (h = 2R): int d dA = pi R^2 R (the depth at the centre), int z d dA =
    # -pi R^4 / 4
    m0, m1 = side_face.segment_moments(2 * R, R)
    assert m0 == pytest.approx(math.pi * R**3, rel=1e-12)
    assert m1 == pytest.approx(-math.pi * R**4 / 4, rel=1e-12)


def reference_face(h, vx, vy, scale):
    """W15 written out (the generic series at a vertical plate moving horizontally, the
    stress against the travel) and integrated by scipy's adaptive quadrature over the
    segment: (fx, fy, fz, torque = int (x dfz - z dfx), int x dfy, int z dfy)."""
    zs = h - R  # the surface's height over the axle
    speed = math.hypot(vx, vy)
    az, ax = alpha_generic(math.pi / 2, 0.0)
    f23 = side_face.f_normal(abs(vy) / speed)

    def stress(z):
        d = zs - z
        return scale * d * f23 * np.array([-ax * vx / speed, -ax * vy / speed, az])

    def component(k):
        def g(x, z):
            s = stress(z)
            return [s[0], s[1], s[2], x * s[2] - z * s[0], x * s[1], z * s[1]][k]

        top = min(zs, R)
        return integrate.dblquad(
            g,
            -R,
            top,
            lambda z: -math.sqrt(max(R * R - z * z, 0.0)),
            lambda z: math.sqrt(max(R * R - z * z, 0.0)),
            epsabs=1e-9,
            epsrel=1e-9,
        )[0]

    return [component(k) for k in range(6)]


@pytest.mark.parametrize(
    "h,vx,vy",
    [(0.02, 0.5, 0.4), (0.035, 1.0, 0.6), (0.07, 0.0, 0.1), (0.05, 0.8, -0.6), (0.1, 0.3, 1.0)],
)
def test_face_matches_independent_adaptive_quadrature(h, vx, vy):
    scale = GAMMA * 25.0
    got = face(h, vx, vy, scale=scale)
    want = reference_face(h, vx, vy, scale)
    size = max(abs(v) for v in want[:3])
    for k in range(3):
        assert got[k] == pytest.approx(want[k], abs=1e-6 * size)
    for k in range(3, 6):
        assert got[k] == pytest.approx(want[k], abs=1e-6 * size * R)
    # the horizontal force resists the travel
    assert got[0] * vy == pytest.approx(got[1] * vx, abs=1e-9 * size)
    assert got[0] * vx + got[1] * vy < 0.0


def test_the_face_adds_to_the_rim_and_replaces_the_side_wall():
    """With W15 the wheel's forces are the rim's (W12 off) plus the face's, linear in zeta."""
    x, w = tm.gauss_legendre(tm.DEFAULT_POINTS)
    for h, u, vx, vy in ((0.03, 1.0, 0.6, 0.5), (0.06, 1.0, 0.0, 1.0)):
        total = np.array(stresses._contact(h, u, vx, vy, FACE.params()[0], R, B, x, w))
        faint = FACE.replace(rft_scale=1e-9).params()[0]
        without = np.array(stresses._contact(h, u, vx, vy, faint, R, B, x, w))
        part = face(h, vx, vy)
        np.testing.assert_allclose(
            total - without,
            [part[0], part[1], part[2], part[3], 0.0, part[4], part[5]],
            rtol=1e-6,
            atol=1e-9,
        )
        # the rest is the rim's, W12 off (neither its wall nor its turned compaction)
        rim = np.array(stresses._contact(h, u, vx, vy, RIM.params()[0], R, B, x, w))
        np.testing.assert_allclose(without, rim, rtol=1e-6, atol=1e-9)
        # the face resists the sideways travel
        assert part[1] < 0.0


def test_rft_scale_needs_a_unit_weight():
    with pytest.raises(ValueError, match="rft_scale"):
        RIM.replace(rft_scale=10.0)
    with pytest.raises(ValueError, match="rft_scale"):
        FACE.replace(rft_scale=-1.0)
