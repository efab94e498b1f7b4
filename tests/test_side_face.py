"""The leading side face in resistive force theory (docs/model.md W15): a closed form, an
independent adaptive quadrature, convergence, and its place in the wheel's forces."""

import math

import numpy as np
import pytest
from scipy import integrate

from terramj.physics import side_face, stresses
from terramj.physics import terramechanics as tm
from terramj.physics.soil import PRESETS, Soil
from terramj.singlewheel import trials as sw

R, B = 0.058, 0.05
GAMMA = 1330.0 * 9.80665
RIM = Soil(kc=0.0, kphi=8e6, n=1.46, c=1000.0, phi=math.radians(29.0), K=0.021)
FACE = RIM.replace(unit_weight=GAMMA, rft_scale=25.0)
A = side_face.ALPHA


def face(h, u, vx, vy, scale=GAMMA * 25.0, points=tm.DEFAULT_POINTS):
    return np.array(side_face.face_forces(h, u, vx, vy, R, scale, *tm.gauss_legendre(points)))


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
    # Treers et al.'s scalings run from 0 to 1
    assert side_face.f_tangential(0.0) == pytest.approx(0.0, abs=1e-12)
    assert side_face.f_normal(0.0) == pytest.approx(0.0, abs=1e-12)
    assert side_face.f_tangential(1.0) == pytest.approx(1.0, abs=2e-3)
    assert side_face.f_normal(1.0) == pytest.approx(1.0, abs=2e-3)


def test_locked_wheel_pushed_sideways_against_the_closed_form():
    """A locked wheel moving along its axle: every face element moves straight into the
    soil (gamma = 0, |v23| = 1), so fy = -gamma zeta alpha_x(pi/2, 0) f23(1) int d dA with
    int d dA = A_s (c_s - a) for the segment below the chord at a = R - h from the centre
    (area A_s, centroid c_s = 2 (R^2 - a^2)^(3/2) / (3 A_s))."""
    scale = GAMMA * 25.0
    az, ax = alpha_generic(math.pi / 2, 0.0)
    for h in (0.01, 0.03, 0.058, 0.08):
        a = R - h
        area = R * R * math.acos(a / R) - a * math.sqrt(R * R - a * a)
        centroid = 2 * (R * R - a * a) ** 1.5 / (3 * area)
        moment = area * (centroid - a)
        got = face(h, 0.0, 0.0, 1.0, scale=scale)
        f23 = side_face.f_normal(1.0)
        assert got[1] == pytest.approx(-scale * ax * f23 * moment, rel=1e-5)
        assert got[2] == pytest.approx(scale * az * f23 * moment, rel=1e-5)
        assert got[0] == pytest.approx(0.0, abs=1e-12)
        # mirrored motion, mirrored lateral force
        assert face(h, 0.0, 0.0, -1.0, scale=scale)[1] == pytest.approx(-got[1], rel=1e-12)


def reference_face(h, u, vx, vy, scale):
    """W15 written out in Treers et al.'s decomposition (normal, intrusion angle by atan2,
    the generic series) and integrated by scipy's adaptive quadrature over the segment."""
    omega = u / R
    zs = h - R  # the surface's height over the axle
    normal = np.array([0.0, math.copysign(1.0, vy), 0.0])
    e1 = np.cross(normal, [0.0, 0.0, 1.0])

    def stress(z, x):
        v = np.array([vx + omega * z, vy, -omega * x])
        v = v / np.linalg.norm(v)
        v1 = v @ e1
        v23 = v - v1 * e1
        gamma = -math.atan2(v23[2], v23 @ normal)
        az, ax = alpha_generic(math.pi / 2, gamma)
        ay = alpha_generic(0.0, 0.0)[1]
        f1 = side_face.f_tangential(abs(v1))
        f23 = side_face.f_normal(np.linalg.norm(v23))
        d = zs - z
        return scale * d * (-f1 * ay * np.sign(v1) * e1 - f23 * ax * normal + [0, 0, f23 * az])

    def component(k, arm=None):
        def g(x, z):
            s = stress(z, x)
            if arm is None:
                return s[k]
            return x * s[2] - z * s[0]

        top = min(zs, R)
        return integrate.dblquad(
            g,
            -R,
            top,
            lambda z: -math.sqrt(max(R * R - z * z, 0.0)),
            lambda z: math.sqrt(max(R * R - z * z, 0.0)),
            epsabs=1e-7,
            epsrel=1e-7,
        )[0]

    return component(0), component(1), component(2), component(None, arm=True)


@pytest.mark.parametrize(
    "h,u,vx,vy",
    [(0.02, 1.0, 0.5, 0.4), (0.035, 0.3, 1.0, 0.6), (0.07, 1.0, 0.0, 0.1), (0.05, 0.0, 0.8, -0.6)],
)
def test_face_matches_independent_adaptive_quadrature(h, u, vx, vy):
    scale = GAMMA * 25.0
    got = face(h, u, vx, vy, scale=scale, points=32)
    want = reference_face(h, u, vx, vy, scale)
    size = max(abs(v) for v in want[:3])
    for k in range(3):
        assert got[k] == pytest.approx(want[k], abs=2e-3 * size)
    assert got[3] == pytest.approx(want[3], abs=2e-3 * size * R)


def test_face_grid_converged_on_the_calibration_trials():
    """The default points against 64 in each direction, on every trial of the calibration set
    at its measured sinkage and kinematics with cmu_sand's face: within 1 % of the trial's
    load (the data's repeat-to-repeat noise is about 4 %)."""
    soil = PRESETS["cmu_sand"]
    scale = soil.unit_weight * soil.rft_scale
    trials = sw.load_trials()
    u, vx, vy = sw.wheel_velocities(trials)
    h = trials.measured["sinkage_mm"] * 1e-3
    for i in range(len(trials)):
        coarse = face(h[i], u[i], vx[i], vy[i], scale=scale)
        fine = face(h[i], u[i], vx[i], vy[i], scale=scale, points=64)
        assert np.abs(coarse - fine)[:3].max() <= 0.01 * trials.normal_load_N[i]


def test_face_grid_converged_on_the_rovers_wheel():
    """A face sunk less than R/4 (the shallow rule's 4 points each way, in place of the
    default 8) against 64 points on the rover's wheel (R = 0.25 m, b = 0.15 m) with
    cmu_sand's face: sinkages 5-60 mm, slips 0-0.5, slip angles 0.6-57 deg; within 0.5 % of
    the wheel's load (the face turns about the rolling wheel's contact point, and at small
    slip angles its own lateral force converges slowly: 0.19 % of the load at worst)."""
    soil = PRESETS["cmu_sand"]
    scale = soil.unit_weight * soil.rft_scale
    R, b = 0.25, 0.15
    x, w = tm.gauss_legendre(tm.DEFAULT_POINTS)
    for h in (0.005, 0.01, 0.02, 0.04, 0.06):
        for slip in (0.0, 0.05, 0.2, 0.5):
            for alpha in (0.01, 0.05, 0.1, 0.3, 1.0):
                u, vx = 1.0, 1.0 - slip
                vy = vx * math.tan(alpha)
                load = stresses._contact(h, u, vx, vy, soil.params()[0], R, b, x, w)[2]
                coarse = np.array(side_face.face_forces(h, u, vx, vy, R, scale, x, w))
                fine = side_face.face_forces(h, u, vx, vy, R, scale, *tm.gauss_legendre(64))
                assert np.abs(coarse - np.array(fine))[:3].max() <= 0.005 * load


def test_the_face_adds_to_the_rim_and_replaces_the_side_wall():
    """With W15 the wheel's forces are the rim's (W12 off) plus the face's, linear in zeta."""
    x, w = tm.gauss_legendre(tm.DEFAULT_POINTS)
    for h, u, vx, vy in ((0.03, 1.0, 0.6, 0.5), (0.06, 1.0, 0.0, 1.0)):
        total = np.array(stresses._contact(h, u, vx, vy, FACE.params()[0], R, B, x, w))
        faint = FACE.replace(rft_scale=1e-9).params()[0]
        without = np.array(stresses._contact(h, u, vx, vy, faint, R, B, x, w))
        part = face(h, u, vx, vy)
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
