"""Wheel-soil model: closed forms, an independent adaptive quadrature, published figures."""

import math

import numpy as np
import pytest
from scipy import integrate, special

from terramj.physics.soil import PRESETS
from terramj.physics.terramechanics import Wheel, drawbar_pull, static_sinkage, wheel_forces

SAND = PRESETS["seed_sand"]
WHEEL = Wheel(0.25, 0.15)
LOAD = 147.0


def reference_forces(soil, wheel, h, slip, alpha=0.0):
    """E8-E11 as printed (docs/model.md W1-W13) with scipy's adaptive quadrature (independent
    code)."""
    R, b = wheel.radius, wheel.width
    te = math.acos(1 - h / R)
    tr = -math.acos(1 - soil.rebound * h / R) if soil.rebound else 0.0
    tm = min(max((soil.a0 + soil.a1 * slip) * te, tr), te)
    ks = (soil.kc / b + soil.kphi) * R**soil.n
    q = (1 - slip) if slip >= 0 else (math.inf if slip == -1 else 1 / (1 + slip))

    def sigma(t):
        if t >= tm:
            base = math.cos(t) - math.cos(te)
        else:
            base = math.cos(te - (t - tr) / (tm - tr) * (te - tm)) - math.cos(te)
        return ks * max(base, 0.0) ** soil.n

    def tau(t):
        if math.isinf(q):  # locked wheel: full shear, backward
            jx, jy = -(math.sin(te) - math.sin(t)), (te - t) * math.tan(alpha)
            mob = 1.0
        else:
            jx = R * ((te - t) - q * (math.sin(te) - math.sin(t)))
            jy = R * q * (te - t) * math.tan(alpha)
            mob = 1 - math.exp(-math.hypot(jx, jy) / soil.K)
        j = math.hypot(jx, jy)
        if j == 0:
            return 0.0, 0.0
        t_ = (soil.c + sigma(t) * math.tan(soil.phi)) * mob
        return t_ * jx / j, t_ * jy / j

    def quad(f):
        return integrate.quad(f, tr, te, points=[tm], limit=200, epsabs=0, epsrel=1e-10)[0]

    fx = R * b * quad(lambda t: tau(t)[0] * math.cos(t) - sigma(t) * math.sin(t))
    fz = R * b * quad(lambda t: sigma(t) * math.cos(t) + tau(t)[0] * math.sin(t))
    fy = -R * b * quad(lambda t: tau(t)[1])
    torque = R * R * b * quad(lambda t: tau(t)[0])
    return fx, fy, fz, torque


CASES = [
    (name, h, s, a)
    for name in ("seed_sand", "seed_table1", "sandy_loam", "heavy_clay", "snow", "lunar_nominal")
    for h, s, a in (
        (0.02, 0.2, 0.0),
        (0.05, 0.6, 0.2),
        (0.01, -0.3, -0.1),
        (0.03, 0.0, 0.0),
        (0.02, -1.0, 0.0),
        (0.08, 0.9, 0.3),
    )
]


@pytest.mark.parametrize("name,h,slip,alpha", CASES)
def test_matches_independent_adaptive_quadrature(name, h, slip, alpha):
    soil = PRESETS[name]
    got = wheel_forces(soil, WHEEL, h, slip, alpha)
    ref = reference_forces(soil, WHEEL, h, slip, alpha)
    scale = abs(ref[2])  # forces compared on the scale of the load they carry
    for value, expected, unit in zip(
        (got.fx, got.fy, got.fz, got.torque), ref, (scale, scale, scale, scale * WHEEL.radius)
    ):
        assert abs(value - expected) <= 2e-3 * unit


def test_rebound_exit_angle_matches_reference():
    soil = SAND.replace(rebound=0.3)
    got = wheel_forces(soil, WHEEL, 0.03, 0.3)
    ref = reference_forces(soil, WHEEL, 0.03, 0.3)
    assert got.fz == pytest.approx(ref[2], rel=2e-3)
    assert got.fz > wheel_forces(SAND, WHEEL, 0.03, 0.3).fz  # rear contact carries load


@pytest.mark.parametrize("name", list(PRESETS))
def test_quadrature_convergence(name):
    soil = PRESETS[name]
    h = np.array([0.002, 0.01, 0.03, 0.06, 0.1])[:, None, None]
    s = np.array([-0.5, -0.1, 0.0, 0.1, 0.3, 0.6, 0.9])[None, :, None]
    a = np.array([0.0, 0.25])[None, None, :]
    base = wheel_forces(soil, WHEEL, h, s, a)
    fine = wheel_forces(soil, WHEEL, h, s, a, points=16)
    for key in ("fx", "fz", "torque"):
        coarse, ref = getattr(base, key), getattr(fine, key)
        if soil.model == "wong_reece":
            assert np.all(np.abs(coarse - ref) <= 1e-3 * np.abs(ref) + 1e-9), key
        else:
            # the extended model's braking shear changes sign inside the contact (a kink):
            # converged to 1e-4 of the load, 0.5 % of a force that crosses zero there. With
            # W16 the normal stress follows the shear's mobilization, so the kink is in sigma
            # too: 8 points are within 0.7 % of the load (measured worst: h 0.06 m, S -0.1,
            # fz 10582 N against 10514 at 16 points and 10520 at 32), 1 % allowed
            load_share = 1e-2 if soil.inclination > 0.0 else 1e-4
            tol = load_share * np.abs(fine.fz) + 5e-3 * np.abs(ref)
            assert np.all(np.abs(coarse - ref) <= tol), key


@pytest.mark.parametrize("n", [0.7, 1.1, 2.1])
def test_static_sinkage_matches_front_contact_closed_form(n):
    soil = SAND.replace(n=n, a0=0.0, a1=0.0)
    R, b = WHEEL.radius, WHEEL.width
    k = soil.kc / b + soil.kphi
    z = 0.02  # h/R = 0.08
    load = b * k * math.sqrt(2 * R) / 2 * z ** (n + 0.5) * special.beta(n + 1, 0.5)
    assert static_sinkage(soil, WHEEL, load) == pytest.approx(z, rel=0.03)


def test_static_sinkage_carries_the_load_and_rejects_overload():
    h = static_sinkage(SAND, WHEEL, [50.0, LOAD, 500.0])
    assert np.all(np.diff(h) > 0)
    np.testing.assert_allclose(wheel_forces(SAND, WHEEL, h, 0.0).fz, [50.0, LOAD, 500.0], rtol=1e-9)
    with pytest.raises(ValueError, match="bearing capacity"):
        static_sinkage(PRESETS["snow"], WHEEL, 5000.0)
    with pytest.raises(ValueError, match="load"):
        static_sinkage(SAND, WHEEL, -1.0)


def test_drawbar_pull_seed_sand_against_independent_figures():
    slips = np.array([0.0, 0.1, 0.2, 0.3, 0.4, 0.6, 0.8])
    ratio = np.array([drawbar_pull(SAND, WHEEL, LOAD, s) for s in slips]) / LOAD
    assert ratio[0] < 0
    assert np.all(np.diff(ratio) > 0)
    assert ratio[1] < 0 < ratio[3]  # zero crossing between 0.1 and 0.3
    # independent figures: -0.14 at 0, about 0 at 0.2, +0.09 at 0.4, +0.13 at 0.6
    np.testing.assert_allclose(ratio[[0, 2, 4, 5]], [-0.14, 0.0, 0.09, 0.13], atol=0.015)


@pytest.mark.parametrize("width,best_ratio", [(0.1, 0.0), (0.15, 0.0), (0.2, 0.001)])
def test_table1_soil_immobilizes_the_rover(width, best_ratio):
    """The reference's Table 1 verbatim (n = 2.1): ~0.1 m sinkage, no drawbar pull at any slip.

    At b = 0.2 m the best pull is +0.03 % of the load near S = 0.25: nil, not negative.
    """
    soil, wheel, load = PRESETS["seed_table1"], Wheel(0.25, width), 60 * 9.81 / 4
    assert 0.08 < static_sinkage(soil, wheel, load) < 0.14
    pull = [drawbar_pull(soil, wheel, load, s) for s in np.linspace(0.0, 0.95, 20)]
    assert max(pull) / load < best_ratio


def test_lateral_force_is_odd_and_grows_with_slip_angle():
    alpha = np.linspace(0.0, 1.2, 13)
    fy_pos = wheel_forces(SAND, WHEEL, 0.02, 0.2, alpha).fy
    fy_neg = wheel_forces(SAND, WHEEL, 0.02, 0.2, -alpha).fy
    np.testing.assert_allclose(fy_neg, -fy_pos, rtol=1e-12, atol=1e-12)
    assert fy_pos[0] == 0.0
    assert np.all(np.diff(fy_pos) < 0)  # opposes the lateral velocity, more with angle


def test_power_balance_driving_wheel():
    """Motor power torque*omega covers the pull power fx*v, v = R omega (1 - S)."""
    for h in (0.01, 0.03, 0.08):
        for soil in PRESETS.values():
            slip = np.linspace(0.0, 0.95, 20)
            f = wheel_forces(soil, WHEEL, h, slip)
            assert np.all(f.torque >= f.fx * WHEEL.radius * (1 - slip) - 1e-9)


def test_braking_reverses_torque_and_locked_wheel_slides():
    torque = wheel_forces(SAND, WHEEL, 0.02, np.array([0.0, -0.3, -1.0])).torque
    assert torque[0] > 0 > torque[1] > torque[2]
    locked = wheel_forces(SAND, WHEEL, 0.02, -1.0)
    assert locked.fx < wheel_forces(SAND, WHEEL, 0.02, -0.3).fx < 0


def test_out_of_contact_is_exactly_zero():
    f = wheel_forces(SAND, WHEEL, np.array([0.0, -0.1]), 0.5, 0.3)
    for key in ("fx", "fy", "fz", "torque"):
        assert np.all(getattr(f, key) == 0.0)


def test_broadcasting_equals_scalar_loop():
    h = np.array([0.0, 0.01, 0.04])[:, None]
    s = np.array([-0.4, 0.0, 0.3, 0.7])
    a = 0.15
    f = wheel_forces(SAND, WHEEL, h, s, a)
    assert f.fx.shape == (3, 4)
    for i in range(3):
        for j in range(4):
            one = wheel_forces(SAND, WHEEL, float(h[i, 0]), float(s[j]), a)
            assert isinstance(one.fx, float)
            for key in ("fx", "fy", "fz", "torque"):
                assert getattr(f, key)[i, j] == getattr(one, key)
    general = wheel_forces(
        SAND, WHEEL, np.full((2, 1), 0.02), np.array([0.1, 0.2]), np.array([[0.0], [0.1]])
    )
    assert general.fz.shape == (2, 2)
    assert general.fz[1, 0] == wheel_forces(SAND, WHEEL, 0.02, 0.1, 0.1).fz


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (dict(sinkage=0.25), "sinkage"),
        (dict(sinkage=0.3), "sinkage"),
        (dict(sinkage=math.nan), "sinkage"),
        (dict(slip=1.0), "slip"),
        (dict(slip=-1.01), "slip"),
        (dict(slip=math.inf), "slip"),
        (dict(slip_angle=math.pi / 2), "slip_angle"),
        (dict(slip_angle=math.nan), "slip_angle"),
        (dict(sinkage="deep"), "sinkage"),
    ],
)
def test_bad_wheel_inputs(kwargs, match):
    args = dict(sinkage=0.02, slip=0.1, slip_angle=0.0) | kwargs
    with pytest.raises(ValueError, match=match):
        wheel_forces(SAND, WHEEL, **args)


@pytest.mark.parametrize(
    "field,value",
    [
        ("radius", 0.0),
        ("radius", -1.0),
        ("width", 0.0),
        ("width", math.nan),
        ("radius", math.inf),
        ("width", None),
    ],
)
def test_bad_wheel_fields(field, value):
    with pytest.raises(ValueError, match=rf"Wheel\.{field}"):
        Wheel(**(dict(radius=0.25, width=0.15) | {field: value}))
