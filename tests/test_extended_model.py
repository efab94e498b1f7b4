"""The extended wheel-soil terms (docs/model.md W8b-W17): limits, an independent quadrature."""

import math

import numpy as np
import pytest
from scipy import integrate, optimize

from terramj.physics import stresses
from terramj.physics import terramechanics as tm
from terramj.physics.soil import PRESETS, Soil

WHEEL = tm.Wheel(0.058, 0.05)
BASE = Soil(kc=0.0, kphi=8e6, n=1.46, c=1000.0, phi=math.radians(29.0), K=0.021)
GAMMA = 1330.0 * 9.80665
TERMS = {
    "n1": dict(n1=0.3),
    "n2": dict(n2=0.5),
    "K_lat": dict(K_lat=0.03),
    "a1_brake": dict(a1_brake=0.2),
    "unit_weight": dict(unit_weight=GAMMA),
    "phi_rim": dict(phi_rim=math.radians(15.0)),
    "rft_scale": dict(unit_weight=GAMMA, rft_scale=20.0),
}


def contact(soil, h, u, vx, vy, points=tm.DEFAULT_POINTS):
    x, w = tm.gauss_legendre(points)
    return np.array(
        stresses._contact(h, u, vx, vy, soil.params()[0], WHEEL.radius, WHEEL.width, x, w)
    )


def test_presets_keep_the_classic_model():
    for name, soil in PRESETS.items():
        if name != "cmu_sand":
            assert soil.model == "wong_reece", name
    assert PRESETS["cmu_sand"].model == "extended"


@pytest.mark.parametrize("term", TERMS)
def test_each_term_vanishes_in_its_limit(term):
    soil = BASE.replace(**TERMS[term])
    assert soil.model == "extended"
    h = 0.02
    # the limit in which the term must vanish: zero slip and zero slip angle for the
    # slip-sinkage exponents, zero slip angle for the lateral shear and the side wall,
    # driving for the braking rule
    limit = {
        "n1": (1.0, 1.0, 0.0),
        "n2": (1.0, 1.0, 0.0),
        "K_lat": (1.0, 0.7, 0.0),
        "a1_brake": (1.0, 0.6, 0.0),
        "unit_weight": (1.0, 0.7, 0.0),
        "phi_rim": (1.0, 0.7, 0.3),
        "rft_scale": (1.0, 0.7, 0.0),
    }[term]
    # the rim friction's limit is the soil's own friction angle
    at_limit = soil.replace(phi_rim=BASE.phi) if term == "phi_rim" else soil
    np.testing.assert_allclose(
        contact(at_limit, h, *limit), contact(BASE, h, *limit), rtol=1e-12, atol=1e-12
    )
    # away from the limit the term acts
    away = {
        "n1": (1.0, 0.6, 0.0),
        "n2": (0.5, 1.0, 0.0),
        "K_lat": (1.0, 0.7, 0.5),
        "a1_brake": (0.6, 1.0, 0.0),
        "unit_weight": (1.0, 0.7, 0.5),
        "phi_rim": (1.0, 0.7, 0.3),
        "rft_scale": (1.0, 0.7, 0.5),
    }[term]
    assert np.max(np.abs(contact(soil, h, *away) - contact(BASE, h, *away))) > 1e-3
    # and the neutral value of the field is the classic model everywhere
    # (W15's neutral value leaves the unit weight it needs, and with it W12's side wall)
    neutral = soil.replace(**{term: (None if term in ("a1_brake", "phi_rim") else 0.0)})
    rest = BASE.replace(**{k: v for k, v in TERMS[term].items() if k != term})
    np.testing.assert_array_equal(contact(neutral, h, *away), contact(rest, h, *away))


def reference_forces(soil, h, u, vx, vy):
    """fx, fy, fz of the extended model by scipy's adaptive quadrature, written out from the
    equations of docs/model.md (W1-W12) independently of the compiled kernel."""
    R, b = WHEEL.radius, WHEEL.width
    top = max(u, math.hypot(vx, vy))
    n = soil.n + (soil.n1 * max(u - vx, 0) + soil.n2 * math.hypot(max(vx - u, 0), vy)) / top
    ks = (soil.kc / b + soil.kphi) * R**n
    te = math.acos(1 - h / R)
    tr = -math.acos(1 - soil.rebound * h / R) if soil.rebound > 0 else 0.0
    slip = (u - vx) / max(u, vx)
    a1 = soil.a1 if slip >= 0 or soil.a1_brake is None else -soil.a1_brake
    tm_ = min(max((soil.a0 + a1 * slip) * te, tr), te)

    def sigma(th):
        if th >= tm_:
            base = math.cos(th) - math.cos(te)
        else:
            base = math.cos(te - (th - tr) / (tm_ - tr) * (te - tm_)) - math.cos(te)
        return ks * max(base, 0.0) ** n

    tan_rim = math.tan(soil.phi_rim or soil.phi)

    def displacement(th):
        jx = R * ((te - th) - vx / u * (math.sin(te) - math.sin(th)))
        return jx, R * vy / u * (te - th)

    def mobilized(th):
        """W10's mobilized fraction (or W11's two), of the displacement at th."""
        jx, jy = displacement(th)
        if soil.K_lat > 0:
            return 1 - math.exp(-abs(jx) / soil.K), 1 - math.exp(-abs(jy) / soil.K_lat)
        return (1 - math.exp(-math.hypot(jx, jy) / soil.K),)

    def inclined(th, s):
        """A normal stress s at th with W16's inclination factor, its exponent by the
        shear's direction on the footprint's shape (W16b)."""
        if soil.inclination == 0:
            return s
        m = mobilized(th)
        lean = math.atan(min(math.hypot(*m), 1.0) * tan_rim)
        jx, jy = displacement(th)
        along = (m[0] ** 2 / (m[0] ** 2 + m[1] ** 2)) if len(m) == 2 else jx**2 / (jx**2 + jy**2)
        q = soil.inclination * vesic_shape(h, tr, along)
        return s * max(1 - lean / soil.phi, 0.0) ** q

    def stress(th):
        """W7's normal stress with W16's inclination factor."""
        return inclined(th, sigma(th))

    def shear(th):
        return sheared(th, stress(th))

    def sheared(th, s):
        """The shear stress (tau_x, tau_y) at th on a normal stress s (W10 or W11)."""
        tmax = soil.c + s * tan_rim
        jx, jy = displacement(th)
        m = mobilized(th)
        if soil.K_lat > 0:
            return math.copysign(tmax * m[0], jx), math.copysign(tmax * m[1], jy)
        j = math.hypot(jx, jy)
        if j == 0:
            return 0.0, 0.0
        return tmax * m[0] * jx / j, tmax * m[0] * jy / j

    swept = swept_forces(soil, h, u, vx, vy, te, tr, stress_at=inclined, shear_at=sheared)
    beta = math.atan2(vy, vx)
    proj = math.cos(beta) if soil.unit_weight > 0 and vy != 0 else 1.0
    q = dict(points=[tm_], limit=200, epsabs=1e-10)
    fx = (
        R
        * b
        * (
            integrate.quad(lambda t: shear(t)[0] * math.cos(t), tr, te, **q)[0]
            - proj * integrate.quad(lambda t: stress(t) * math.sin(t), tr, te, **q)[0]
        )
    )
    fy = -R * b * integrate.quad(lambda t: shear(t)[1], tr, te, **q)[0]
    if soil.unit_weight > 0 and vy != 0:
        fy -= (
            math.sin(beta)
            * R
            * b
            * integrate.quad(lambda t: sigma(t) * math.sin(t), tr, te, **q)[0]
        )
    fz = (
        R
        * b
        * integrate.quad(
            lambda t: stress(t) * math.cos(t) + shear(t)[0] * math.sin(t), tr, te, **q
        )[0]
    )
    if soil.unit_weight > 0 and vy != 0:
        xc = math.pi / 4 - soil.phi / 2
        d1 = 1 / math.tan(xc) + math.tan(xc + soil.phi)
        d2 = 1 / math.tan(xc) + math.tan(soil.phi) / math.tan(xc) ** 2

        def wall(th):
            hh = R * (math.cos(th) - math.cos(te))
            return (
                d1 * (soil.c * hh + 0.5 * d2 * soil.unit_weight * hh * hh) * (R - hh * math.cos(th))
            )

        fy -= math.copysign(math.sin(beta) ** 2, vy) * integrate.quad(wall, tr, te, **q)[0]
    return fx + swept[0], fy + swept[1], fz + swept[2]


def vesic_shape(h, tr, along):
    """W16b's m/2 (Vesic): m_L = (2 + L/b)/(1 + L/b) for a lean along the footprint's
    length L = R (sin theta_e + sin(-theta_r)) (each at most R), m_B = (2 + b/L)/(1 + b/L)
    across it, weighted by cos^2 and sin^2 of the lean's angle to the heading (``along``)."""
    R, b = WHEEL.radius, WHEEL.width
    te = math.acos(1 - h / R)
    ratio = R * (math.sin(min(te, math.pi / 2)) + math.sin(min(-tr, math.pi / 2))) / b
    m_l, m_b = (2 + ratio) / (1 + ratio), (2 + 1 / ratio) / (1 + 1 / ratio)
    return 0.5 * (m_l * along + m_b * (1 - along))


def swept_forces(soil, h, u, vx, vy, te, tr, stress_at, shear_at):
    """W17's swept rear (-theta_e..theta_r) by quadrature over the rim angle and across the
    width: the soil column a distance s from the leading side face entered the rim at
    sin(theta_in) = sin(theta) + s V_x / (R |V_y|); it is in contact while the rim here is
    deeper than (1 - lambda) of the depth where it entered (root-found), with a stress
    falling linearly from virgin soil's at s = 0 to nothing at that limit."""
    R, b = WHEEL.radius, WHEEL.width
    if not soil.swept_exit or vy == 0 or tr <= -te:
        return 0.0, 0.0, 0.0
    lam, cos_e = soil.rebound, math.cos(te)
    ks = (soil.kc / b + soil.kphi) * R**soil.n  # (W9 off in these soils' swept checks)

    def depth(th):
        return R * (math.cos(th) - cos_e)

    def reach(th):  # s* (m) from the leading face, where contact ends (inf at V_x = 0)
        if vx == 0:
            return math.inf

        def gap(s):
            entry = math.asin(max(min(math.sin(th) + s * vx / (R * abs(vy)), 1.0), -1.0))
            return (1 - lam) * depth(min(entry, 0.0)) - depth(th)

        top = R * abs(vy) / vx * (abs(math.sin(th)) + 1e-12)  # the entry at the bottom
        return optimize.brentq(gap, 0.0, top, xtol=1e-14) if gap(top) > 0 else top

    def across(th, part):
        """R b^-1 int over the width in contact of the integrand part(stress) (s: m)."""
        star = reach(th)
        virgin = ks * max(math.cos(th) - cos_e, 0.0) ** soil.n
        width = min(b, star)

        def local(s):
            return part(th, stress_at(th, virgin * (1 - s / star) if star < math.inf else virgin))

        return integrate.quad(local, 0.0, width, epsabs=1e-12)[0] / b

    def fx_part(th, s):
        return shear_at(th, s)[0] * math.cos(th) - s * math.sin(th)

    def fy_part(th, s):
        return -shear_at(th, s)[1]

    def fz_part(th, s):
        return s * math.cos(th) + shear_at(th, s)[0] * math.sin(th)

    q = dict(limit=200, epsabs=1e-10)
    return tuple(
        R * b * integrate.quad(lambda t, f=f: across(t, f), -te, tr, **q)[0]
        for f in (fx_part, fy_part, fz_part)
    )


FULL = BASE.replace(
    n1=0.3,
    n2=0.6,
    K_lat=0.03,
    a1_brake=0.2,
    unit_weight=GAMMA,
    rebound=0.2,
    phi_rim=math.radians(18.0),
)
#: W16 on (it refuses W12's side wall: no unit weight), with either shear law
LEANING = [
    BASE.replace(n1=0.3, n2=0.6, a1_brake=0.2, rebound=0.2, phi_rim=math.radians(18.0), **lean)
    for lean in (dict(inclination=2.0), dict(inclination=1.5, K_lat=0.03))
]
#: W17 on, with W16 and either shear law (the slip-sinkage exponents off: ``swept_forces``)
SWEPT = [
    BASE.replace(rebound=0.5, phi_rim=math.radians(18.0), swept_exit=1.0, **lean)
    for lean in (dict(inclination=2.0), dict(K_lat=0.03))
]


@pytest.mark.parametrize(
    "h,u,vx,vy",
    [
        (0.015, 1.0, 1.0, 0.0),
        (0.02, 1.0, 0.5, 0.3),
        (0.03, 0.3, 1.0, 0.5),
        (0.045, 1.0, 0.0, 1.0),
        (0.07, 1.0, 0.0, 0.1),
        (0.03, 0.5, 0.866, 0.5),
    ],
)
def test_kernel_matches_independent_adaptive_quadrature(h, u, vx, vy):
    for soil in (FULL, *LEANING, *SWEPT):
        fx, fy, fz = contact(soil, h, u, vx, vy, points=32)[:3]
        ref = reference_forces(soil, h, u, vx, vy)
        scale = abs(ref[2])
        for got, want in zip((fx, fy, fz), ref):
            assert got == pytest.approx(want, abs=2e-3 * scale)


@pytest.mark.parametrize(
    "h,u,vx,vy",
    [
        (0.015, 1.0, 1.0, 0.0),
        (0.02, 1.0, 0.5, 0.3),
        (0.03, 0.3, 1.0, 0.5),
        (0.045, 1.0, 0.0, 1.0),
        (0.07, 1.0, 0.0, 0.1),
        (0.05, 0.0, 1.0, 0.0),
    ],
)
def test_quadrature_converged_with_the_new_terms(h, u, vx, vy):
    for soil in (FULL, *LEANING, *SWEPT):
        coarse = contact(soil, h, u, vx, vy)
        fine = contact(soil, h, u, vx, vy, points=64)
        scale = abs(fine[2])
        np.testing.assert_allclose(coarse[:3], fine[:3], atol=5e-3 * scale)


def test_inclination_vanishes_in_its_limits_and_scales_a_sliding_rim_exactly():
    """W16: as its exponent goes to 0 the model is the one without it (its branch computes
    the same shear from the same stress); a frictionless rim leans no stress; a locked
    wheel mobilizes the whole strength (mob = 1 everywhere), so on a cohesionless soil
    every rim stress, and with them fx, fy, fz and the torque, is Meyerhof's factor
    (1 - phi_rim/phi)^q' of the upright one (closed form), q' = q m_L/2 for a wheel dragged
    along its heading and q m_B/2 along its axle (W16b: Vesic's m on the footprint's length
    L and breadth b; 2 for a strip loaded across its length)."""
    lean = BASE.replace(phi_rim=math.radians(18.0), inclination=2.0)
    upright = lean.replace(inclination=0.0)
    assert lean.model == "extended" and upright.model == "extended"  # phi_rim stays on
    for kin in [(1.0, 0.7, 0.3), (0.4, 1.0, 0.0), (1.0, 0.0, 1.0)]:
        np.testing.assert_allclose(
            contact(lean.replace(inclination=1e-9), 0.02, *kin),
            contact(upright, 0.02, *kin),
            rtol=1e-7,
            atol=1e-9,
        )
        assert np.max(np.abs(contact(lean, 0.02, *kin) - contact(upright, 0.02, *kin))) > 1e-2
        slick = lean.replace(phi_rim=1e-9)
        np.testing.assert_allclose(
            contact(slick, 0.02, *kin),
            contact(slick.replace(inclination=0.0), 0.02, *kin),
            rtol=1e-7,
            atol=1e-9,
        )
    dry = lean.replace(c=0.0)
    R = WHEEL.radius
    for h, vx, vy in [(0.02, 1.0, 0.0), (0.035, 1.0, 0.0), (0.02, 0.0, 1.0), (0.07, 0.0, 1.0)]:
        tr = -math.acos(1 - dry.rebound * h / R) if dry.rebound > 0 else 0.0
        along = 1.0 if vy == 0 else 0.0  # the lean along the heading, or across it
        factor = (1.0 - math.radians(18.0) / dry.phi) ** (2.0 * vesic_shape(h, tr, along))
        got = contact(dry, h, 0.0, vx, vy)[:4]
        np.testing.assert_allclose(
            got,
            factor * contact(dry.replace(inclination=0.0), h, 0.0, vx, vy)[:4],
            rtol=1e-12,
            atol=1e-12,
        )
    with pytest.raises(ValueError, match="inclination"):
        lean.replace(unit_weight=GAMMA)


def test_swept_exit_vanishes_in_its_limits_and_matches_a_closed_form():
    """W17: without a slip angle, with full rebound (theta_r = -theta_e) or with none (no
    column can be in contact behind theta_r) the swept rear adds nothing; with W12's side
    wall it is refused. A locked wheel sliding sideways (V_x = 0: every column behind
    theta_r entered at its own angle, so the whole width touches virgin soil) on n = 1 adds
    R b ks int (cos theta - cos theta_e) (cos theta, -sin theta) over -theta_e..theta_r to
    (fz, fx), and -R b int (c + sigma tan phi) to fy (the locked rim's shear lies along the
    sliding): closed forms."""
    soil = BASE.replace(n=1.0, rebound=0.5, swept_exit=1.0)
    off = soil.replace(swept_exit=0.0)
    for kin in [(1.0, 0.7, 0.0), (0.3, 1.0, 0.0)]:
        np.testing.assert_array_equal(contact(soil, 0.03, *kin), contact(off, 0.03, *kin))
    for lam in (0.0, 1.0):
        np.testing.assert_allclose(
            contact(soil.replace(rebound=lam), 0.03, 1.0, 0.7, 0.4),
            contact(off.replace(rebound=lam), 0.03, 1.0, 0.7, 0.4),
            rtol=1e-12,
            atol=1e-12,
        )
    with pytest.raises(ValueError, match="swept_exit"):
        soil.replace(unit_weight=GAMMA)
    R, b, h = WHEEL.radius, WHEEL.width, 0.03
    ks = (soil.kc / b + soil.kphi) * R
    te = math.acos(1 - h / R)
    tr = -math.acos(1 - soil.rebound * h / R)
    ce = math.cos(te)

    def span(f):
        return f(tr) - f(-te)

    dfz = R * b * ks * span(lambda t: t / 2 + math.sin(2 * t) / 4 - ce * math.sin(t))
    dfx = -R * b * ks * span(lambda t: -(math.cos(t) ** 2) / 2 + ce * math.cos(t))
    dfy = -R * b * span(lambda t: soil.c * t + ks * math.tan(soil.phi) * (math.sin(t) - ce * t))
    got = contact(soil, h, 0.0, 0.0, 1.0, points=32) - contact(off, h, 0.0, 0.0, 1.0, points=32)
    np.testing.assert_allclose(got[:4], [dfx, dfy, dfz, 0.0], rtol=1e-9, atol=1e-9)
    assert abs(dfz) > 0.05 and abs(dfy) > 0.05


def test_side_wall_force_is_odd_and_grows_with_slip_angle():
    soil = BASE.replace(unit_weight=GAMMA)
    walls = []
    for beta in (0.2, 0.6, 1.2):
        vx, vy = math.cos(beta), math.sin(beta)
        with_wall = contact(soil, 0.03, 1.0, vx, vy)[1]
        without = contact(BASE, 0.03, 1.0, vx, vy)[1]
        mirrored = contact(soil, 0.03, 1.0, vx, -vy)[1]
        assert mirrored == pytest.approx(-with_wall, rel=1e-12)
        walls.append(without - with_wall)  # the wall pushes against +vy
    assert 0 < walls[0] < walls[1] < walls[2]


def test_lateral_force_acts_at_its_centroid_ahead_of_the_axle():
    """W14: the kernel's moment of fy about the axle equals scipy's integral of the lateral
    shear's moment; for the rover's wheel on seed_sand the centroid is 30-50 mm ahead."""
    soil, wheel = PRESETS["seed_sand"], tm.Wheel(0.25, 0.15)
    x, w = tm.gauss_legendre(tm.DEFAULT_POINTS)
    for h, slip, alpha in ((0.02, 0.2, 0.1), (0.025, -0.05, 0.2), (0.015, 0.5, 0.05)):
        out = stresses._one_wheel(
            h, slip, math.tan(alpha), soil.params()[0], wheel.radius, wheel.width, x, w
        )
        fy, my = out[1], out[5]
        R, b = wheel.radius, wheel.width
        te = math.acos(1 - h / R)
        tmx = min(max((soil.a0 + soil.a1 * slip) * te, 0.0), te)
        ks = (soil.kc / b + soil.kphi) * R**soil.n
        q = (1 - slip) if slip >= 0 else 1 / (1 + slip)

        def tau_y(th):
            if th >= tmx:
                base = math.cos(th) - math.cos(te)
            else:
                base = math.cos(te - th / tmx * (te - tmx)) - math.cos(te)
            sigma = ks * max(base, 0.0) ** soil.n
            jx = R * ((te - th) - q * (math.sin(te) - math.sin(th)))
            jy = R * q * (te - th) * math.tan(alpha)
            j = math.hypot(jx, jy)
            return (soil.c + sigma * math.tan(soil.phi)) * (1 - math.exp(-j / soil.K)) * jy / j

        num = integrate.quad(lambda t: tau_y(t) * R * math.sin(t), 0, te, points=[tmx])[0]
        den = integrate.quad(tau_y, 0, te, points=[tmx])[0]
        assert my / fy == pytest.approx(num / den, rel=2e-3)
        assert 0.03 < my / fy < 0.05
