"""The compiled wheel-soil kernel (docs/model.md W1-W17): the stresses around the rim of a
rigid wheel and their Gauss-Legendre integrals, the forces of :mod:`terramj.terramechanics`.

Geometry. The contact angle theta is measured from the vertical under the axle, positive
toward the front. A wheel of radius R and width b sunk by h touches the soil from the exit
angle theta_r to the entry angle ``theta_e = acos(1 - h/R)``; the normal stress peaks at
``theta_m = (a0 + a1*S)*theta_e`` (W8).

Kinematics. The compiled kernel ``_contact`` takes the rim speed u = R omega and the axle's
wheel-frame velocity (V_x, V_y), scaled by any common factor; ``wheel_forces`` takes E6's
slip S and E5's slip angle alpha and maps them onto it (``kinematic_ratios``): driving
u = 1, V_x = 1 - S; braking u = 1 + S, V_x = 1; V_y = V_x tan(alpha). A locked wheel
(u = 0) mobilizes the full shear strength along its sliding direction.

Classic model (every preset but ``cmu_sand``)
  * W7  sigma = K_s (cos theta - cos theta_e)^n in front of theta_m, the Wong-Reece mapped
        profile behind it, K_s = (kc/b + kphi) R^n
  * W3  j_x = R (theta_e - theta) - (V_x/omega)(sin theta_e - sin theta),
        j_y = (V_y/omega)(theta_e - theta)   (E4 in both E6 branches)
  * W10 tau = (c + sigma tan phi)(1 - exp(-j/K)) along (j_x, j_y), j = |(j_x, j_y)|

Extended terms, each switched on by a ``Soil`` field away from its neutral value
  * W2b ``phi_rim``: a smooth rim's interface friction angle in the shear strength
  * W8b ``a1_brake``: braking moves theta_m forward, (a0 + a1_brake |S|) theta_e
  * W9  ``n1``, ``n2``: slip-sinkage exponent n = n0 + n1 s_drive + n2 s_push
  * W11 ``K_lat``: separate longitudinal and lateral shear, each with its own modulus
  * W12 ``unit_weight``: the side-wall bulldozing force, and the compaction resistance
        resolved along the travel
  * W15 ``rft_scale``: the leading side face, the soil wedge it pushes resisting the
        travel, in place of W12 (:mod:`terramj.physics.side_face`)
  * W16 ``inclination``: the bearing reduction of the rim's stress leaned by its shear
        (Meyerhof's inclination factor on the mobilized friction, its exponent by the
        lean's direction on the footprint's shape after Vesic: W16b)

Forces on the wheel, wheel frame (x forward, y to the wheel's left, z up), W13
  * fx = R b int (tau_x cos theta - sigma sin theta) dtheta   (drawbar pull, E11)
  * fy = -R b int tau_y dtheta (E10) - side wall: opposes the lateral velocity
  * fz = R b int (sigma cos theta + tau_x sin theta) dtheta   (vertical load carried)
  * torque = R^2 b int tau_x dtheta: the soil's reaction torque about the axle that the
    motor must overcome, positive when driving (N m)
  * W14: the lateral force's moments about the axle, which place it ahead of the axle.

The integrals use Gauss-Legendre quadrature on each of the two regions (the stress has a
kink at theta_m), compiled with numba: the soil forces are evaluated every physics step.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from terramj.physics.side_face import face_forces

__all__ = [
    "FASTMATH",
    "MAX_POINTS",
    "gauss_legendre",
    "elastic_depth",
    "slip_terms",
    "kinematic_ratios",
    "forces_into",
    "forces_into_parallel",
]

#: LLVM fast-math flags of the kernels: no reassociation and no contraction, the flags whose
#: effect depends on how the code was inlined, so that a freshly compiled kernel and one
#: loaded from numba's cache give the same bits (a first run equals every later run).
FASTMATH = {"nnan", "ninf", "nsz", "arcp", "contract"}
#: Most Gauss-Legendre points per region a call may ask for (beyond it nothing converges
#: further, and the nodes' accuracy, not the integrand, limits the result).
MAX_POINTS = 256

_GAUSS_CACHE: dict[int, tuple[np.ndarray, np.ndarray]] = {}


def gauss_legendre(points: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights on [-1, 1] (cached)."""
    if points not in _GAUSS_CACHE:
        try:
            whole = int(points) == points
        except (TypeError, ValueError, OverflowError):
            whole = False
        if not whole or not 2 <= points <= MAX_POINTS:
            raise ValueError(f"points must be an integer in [2, {MAX_POINTS}], got {points!r}")
        x, w = np.polynomial.legendre.leggauss(int(points))
        _GAUSS_CACHE[points] = (np.ascontiguousarray(x), np.ascontiguousarray(w))
    return _GAUSS_CACHE[points]


@numba.njit(cache=True, nogil=True, fastmath=FASTMATH, inline="always")
def _node(region, k, te, tm, tr, cos_e, x, w):
    """Quadrature node k of a stress region (0: front, theta_m..theta_e; 1: rear,
    theta_r..theta_m; 2: W17's swept rear, -theta_e..theta_r): (theta, weight, cos theta,
    sin theta, the base of W7's power, in region 2 the rim's depth below the surface / R).

    Each region is mapped from t in [0, 1] with theta quadratic in t, clustered at the edge
    where the stress vanishes like (theta_e - theta)^n (theta_e in front, theta_r in the
    rear, -theta_e in the swept rear): the integrand in t is smooth even for n << 1.
    """
    if region == 0:
        edge, span = te, tm - te
    elif region == 1:
        edge, span = tr, tm - tr
    else:
        edge, span = -te, tr + te
    t = 0.5 * (x[k] + 1.0)
    tt = t * t
    th = edge + span * tt
    cth = math.cos(th)
    if region == 1:
        base = math.cos(te - (te - tm) / (tm - tr) * span * tt) - cos_e
    else:
        base = cth - cos_e
    return th, abs(span) * t * w[k], cth, math.sin(th), base


@numba.njit(cache=True, nogil=True)
def elastic_depth(k, n, reload_modulus, precompaction):
    """G4's elastic depth (m) of soil precompacted to ``precompaction`` (m), with Bekker's
    k = kc/b + kphi and exponent n: k z_p^n / k_u, k_u = A_u z_p; 0 on virgin soil."""
    if precompaction <= 0.0:
        return 0.0
    return k * precompaction**n / (reload_modulus * precompaction)


@numba.njit(cache=True, nogil=True, fastmath=FASTMATH, inline="always")
def _sigma(base, ks, n, zr, der, kur):
    """Normal stress at a rim point whose depth below the surface is R base (W7 with G4):
    ks base^n on virgin soil (zr = der = 0); on soil precompacted to R zr, k_u R base up to
    the elastic depth R der, then ks (zr + base - der)^n."""
    if base <= 0.0:
        return 0.0
    if base > der:
        return ks * (zr + base - der) ** n
    return kur * base


@numba.njit(cache=True, nogil=True, fastmath=FASTMATH, inline="always")
def _bearing(mob, tan_rim, phi, q):
    """W16's bearing factor of an inclined contact stress (Meyerhof's inclination factor,
    i = (1 - delta/phi)^q): the rim's shear leans the stress on the soil by
    delta = atan(mob tan(phi_rim)) from the rim's normal, mob = tau / tau_max (the
    frictional part: cohesion left out of the lean), and the soil under it yields at
    i of the pressure that a normal stress reaches at that depth."""
    return max(1.0 - math.atan(mob * tan_rim) / phi, 0.0) ** q


@numba.njit(cache=True, nogil=True, inline="always")
def _vesic_exponents(q, foot, b):
    """W16b: W16's exponent for a lean along the footprint's length L (``foot``, m) and
    across its breadth b, (q m_L/2, q m_B/2), with Vesic's m_L = (2 + L/b)/(1 + L/b) and
    m_B = (2 + b/L)/(1 + b/L) over a strip's 2."""
    lb = foot / b if foot > 0.0 else 1.0
    return 0.5 * q * (2.0 + lb) / (1.0 + lb), 0.5 * q * (2.0 + 1.0 / lb) / (1.0 + 1.0 / lb)


@numba.njit(cache=True, nogil=True, fastmath=FASTMATH, inline="always")
def _swept_share(cth, sth, cos_e, lam, R, b, vx, vy):
    """W17 at a rim point behind theta_r (cos, sin of theta): the share of the width in
    contact and the mean stress there over virgin soil's at that depth, (f, g). A soil
    column that crossed the leading side face a distance s from it entered x = s V_x/|V_y|
    ahead of this point; it was compressed no deeper than d/(1 - lambda) (d: the rim's
    depth here, so still within its rebound) if it entered behind the point theta* where
    the rim is that deep: s < s* = R |sin theta* - sin theta| |V_y|/V_x. The stress falls
    from virgin soil's at s = 0 to nothing at s*, linearly: f = min(1, s*/b), and the mean
    stress over the part in contact is 1 - f b/(2 s*) of virgin soil's."""
    cos_star = min(cos_e + (cth - cos_e) / (1.0 - lam), 1.0)
    reach = R * abs(-math.sqrt(1.0 - cos_star * cos_star) - sth) * abs(vy)  # s* V_x
    if reach <= 0.0:
        return 0.0, 0.5
    if reach >= b * vx:
        return 1.0, 1.0 - 0.5 * b * vx / reach
    return reach / (b * vx), 0.5


@numba.njit(cache=True, nogil=True, fastmath=FASTMATH, inline="always")
def _shear_integrals(separate, common, tail):
    """The stress integrals of W13 and W14 over the two regions, three with W17's swept
    rear (``swept``, at a slip angle; ``separate``: W11 shear, else W10, a compile-time
    flag, so that each variant is a loop without the branch). ``common``: (theta_e,
    theta_m, theta_r, cos theta_e, sin theta_e, K_s, n, G4's z_p/R, d_e/R and k_u R, c,
    tan phi_rim, u, V_x, V_y, R, 1/(u K)); ``tail``: (1/(u K_lat), phi, q, W17 on,
    lambda, b, nodes, weights)."""
    te, tm, tr, cos_e, sin_e, ks, n, zr, der, kur, c, tan_rim, u, vx, vy, R, inv_uk = common
    inv_ukl, phi, q_incl, swept, lam, b, x, w = tail
    ix = 0.0
    ixn = 0.0
    iy = 0.0
    iz = 0.0
    it = 0.0
    imx = 0.0
    imz = 0.0
    npts = x.shape[0]
    regions = 3 if swept and vy != 0.0 and tr > -te else 2
    q_long = q_lat = q_incl
    if q_incl > 0.0:  # W16b: Vesic's exponent by the lean's direction on the footprint
        half = 0.5 * math.pi
        foot = R * (math.sin(min(te, half)) + math.sin(min(-tr, half)))
        q_long, q_lat = _vesic_exponents(q_incl, foot, b)
    for region in range(regions):
        if region < 2 and (tm - te if region == 0 else tm - tr) == 0.0:
            continue
        for k in range(npts):
            th, wt, cth, sth, base = _node(region, k, te, tm, tr, cos_e, x, w)
            sigma = _sigma(base, ks, n, zr, der, kur)
            if region == 2:  # W17: the width in contact, and its mean stress
                share, mean = _swept_share(cth, sth, cos_e, lam, R, b, vx, vy)
                wt *= share
                sigma *= mean
            # shear displacements times u (W3): j = (u (te - th) - vx (sin te - sin th), ...)
            jxs = R * (u * (te - th) - vx * (sin_e - sth))
            jys = R * vy * (te - th)
            if separate:
                # W11: separate longitudinal and lateral shear, each its own modulus
                mx = 0.0
                my = 0.0
                if jxs != 0.0:
                    mx = 1.0 - math.exp(-abs(jxs) * inv_uk) if u > 0.0 else 1.0
                if jys != 0.0:
                    my = 1.0 - math.exp(-abs(jys) * inv_ukl) if u > 0.0 else 1.0
                if q_incl > 0.0 and mx + my > 0.0:  # W16 on the mobilized fraction
                    c2 = mx * mx / (mx * mx + my * my)  # the shear's cos^2 to the heading
                    qq = q_long * c2 + q_lat * (1.0 - c2)
                    sigma *= _bearing(min(math.sqrt(mx * mx + my * my), 1.0), tan_rim, phi, qq)
                tmax = c + sigma * tan_rim
                tx = math.copysign(tmax * mx, jxs) if jxs != 0.0 else 0.0
                ty = math.copysign(tmax * my, jys) if jys != 0.0 else 0.0
            else:
                # W10: one shear along the total displacement (E2-E4)
                js = math.sqrt(jxs * jxs + jys * jys) if jys != 0.0 else abs(jxs)
                if js > 0.0:
                    mob = 1.0 - math.exp(-js * inv_uk) if u > 0.0 else 1.0
                    if q_incl > 0.0:  # W16, its exponent by the shear's direction
                        c2 = jxs * jxs / (js * js)
                        sigma *= _bearing(mob, tan_rim, phi, q_long * c2 + q_lat * (1.0 - c2))
                    tau = (c + sigma * tan_rim) * mob / js
                    tx = tau * jxs
                    ty = tau * jys
                else:
                    tx = 0.0
                    ty = 0.0
            ws = wt * sigma
            wx = wt * tx
            wy = wt * ty
            ix += wx * cth - ws * sth
            ixn -= ws * sth
            iz += ws * cth + wx * sth
            iy += wy
            it += wx
            imx += wy * sth
            imz -= wy * cth
    return ix, ixn, iy, iz, it, imx, imz


@numba.njit(cache=True, nogil=True, inline="always")
def _with_face(face, fx, fy, fz, torque, fx_normal, my_lat, mz_lat):
    """``_contact``'s seven outputs of the rim with W15's face (its six) added: the face's
    forces, torque and lateral moments; the compaction resistance is the rim's alone."""
    sx, sy, sz, st, smx, smz = face
    return fx + sx, fy + sy, fz + sz, torque + st, fx_normal, my_lat + smx, mz_lat + smz


@numba.njit(cache=True, nogil=True, fastmath=FASTMATH, error_model="numpy")
def _contact(h, u, vx, vy, p, R, b, x, w):
    """Soil forces on one wheel from its kinematics (docs/model.md, W1-W17). u = R omega
    (rim speed), vx, vy = the axle's longitudinal and lateral velocity in the wheel frame,
    all three scaled by one common positive factor (only their ratios matter; u >= 0 and
    vx >= 0: the caller mirrors a wheel rolling backward). p = soil row (``PARAM_FIELDS``
    order). Returns (fx, fy, fz, torque, fx_normal, my_lat, mz_lat): fx_normal = -R b int
    sigma sin(theta), the part of fx due to the normal stress (compaction / bulldozing
    resistance; fx - fx_normal is the shear thrust); my_lat and mz_lat = the moments of the
    lateral force about the axle centre, int x dfy and int z dfy (N m), with x = R sin(theta)
    forward and z = -R cos(theta) up: fy acts at (my_lat/fy, mz_lat/fy) from the axle in the
    wheel's (forward, up) plane."""
    if h <= 0.0:
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    kc, kphi, n0, c, phi, K, a0, a1, lam = p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8]
    n1, n2, k_lat, a1b, gamma, phi_rim = p[9], p[10], p[11], p[12], p[13], p[14]
    a_u, zp, zeta, q_incl, swept = p[15], p[16], p[17], p[18], p[19]
    # slip (W5): E6 on the longitudinal velocity, for the peak-stress angle (W8)
    slip = (u - vx) / max(u, vx) if max(u, vx) > 0.0 else 0.0
    # slip-sinkage (W9): the rim's slip velocity relative to the soil, (u - vx, -vy), over
    # the larger of the rim and travel speeds; its driving part excavates soil behind the
    # wheel (n1), its skidding and sideways part pushes the wheel into the soil it
    # bulldozes (n2). With vy = 0 this is n0 + n1 S (driving), n0 + n2 |S| (braking).
    n = n0
    if n1 != 0.0 or n2 != 0.0:
        top = max(u, math.sqrt(vx * vx + vy * vy))
        if top > 0.0:
            push = max(vx - u, 0.0)
            n += (n1 * max(u - vx, 0.0) + n2 * math.sqrt(push * push + vy * vy)) / top
    ks = (kc / b + kphi) * R**n
    # G4: soil precompacted to z_p reloads elastically, k_u = A_u z_p, up to the pressure it
    # carried, k z_p^n (an elastic depth de = k z_p^n / k_u), then plastically; in units of R
    zr = zp / R
    der = 0.0
    kur = 0.0
    if zp > 0.0:
        der = elastic_depth(kc / b + kphi, n, a_u, zp) / R
        kur = a_u * zp * R
    tanphi = math.tan(phi)
    # W2b: a smooth rim slides on the soil at the interface friction angle (0: phi)
    tan_rim = math.tan(phi_rim) if phi_rim > 0.0 else tanphi
    cos_e = 1.0 - h / R
    te = math.acos(max(cos_e, -1.0))
    sin_e = math.sin(te)
    tr = -math.acos(1.0 - lam * h / R) if lam > 0.0 else 0.0
    if slip < 0.0 and a1b >= 0.0:  # a1_brake None is -1 in the row
        tm = (a0 - a1b * slip) * te  # W8b: braking moves the peak forward
    else:
        tm = (a0 + a1 * slip) * te  # W8 (Wong-Reece)
    tm = min(max(tm, tr), te)
    inv_uk = 1.0 / (u * K) if u > 0.0 else 0.0
    common = (te, tm, tr, cos_e, sin_e, ks, n, zr, der, kur, c, tan_rim, u, vx, vy, R, inv_uk)
    inv_ukl = 1.0 / (u * k_lat) if u > 0.0 and k_lat > 0.0 else 0.0
    tail = (inv_ukl, phi, q_incl, swept > 0.0, lam, b, x, w)
    if k_lat > 0.0:  # W11 (a compiled variant of its own)
        integrals = _shear_integrals(True, common, tail)
    else:
        integrals = _shear_integrals(False, common, tail)
    ix, ixn, iy, iz, it, imx, imz = integrals
    npts = x.shape[0]
    rb_ = R * b
    fy = -rb_ * iy
    my_lat = -rb_ * R * imx
    mz_lat = -rb_ * R * imz
    if zeta > 0.0:  # W15's face, in place of W12's side wall and turned compaction
        face = face_forces(h, vx, vy, R, gamma * zeta)
        return _with_face(face, rb_ * ix, fy, rb_ * iz, R * rb_ * it, rb_ * ixn, my_lat, mz_lat)
    if gamma > 0.0 and vy != 0.0:
        # W12: the side wall, scaled by sin^2(beta) as the calibration set's authors do, and
        # the compaction resistance (-fx_normal, the fore-aft asymmetry of sigma) opposing
        # the travel at the angle beta to the heading: cos(beta) of it along the heading,
        # sin(beta) along the axle
        speed = math.sqrt(vx * vx + vy * vy)
        xc = 0.25 * math.pi - 0.5 * phi
        cot_xc = 1.0 / math.tan(xc)
        d1 = cot_xc + math.tan(xc + phi)
        d2 = cot_xc + cot_xc * cot_xc * tanphi
        # (a pass of its own, so that the classic model's loop carries none of this)
        iw = 0.0
        iwx = 0.0
        iwz = 0.0
        inx = 0.0
        inz = 0.0
        for region in range(2):
            if (tm - te if region == 0 else tm - tr) == 0.0:
                continue
            for k in range(npts):
                th, wt, cth, sth, base = _node(region, k, te, tm, tr, cos_e, x, w)
                if zr == 0.0:  # virgin soil: W7 as it always was
                    ws = wt * ks * base**n if base > 0.0 else 0.0
                else:
                    ws = wt * _sigma(base, ks, n, zr, der, kur)
                inx -= ws * sth * sth
                inz += ws * sth * cth
                if cth > cos_e:
                    hh = R * (cth - cos_e)  # depth of the rim below the surface
                    rb = wt * d1 * (c * hh + 0.5 * d2 * gamma * hh * hh) * (R - hh * cth)
                    iw += rb
                    iwx += rb * R * sth
                    iwz -= rb * (R * cth - 0.5 * hh)
        side = -math.copysign(vy * vy / (speed * speed), vy)
        fy += side * iw + rb_ * ixn * vy / speed
        my_lat += side * iwx + rb_ * R * inx * vy / speed
        mz_lat += side * iwz + rb_ * R * inz * vy / speed
        ix += ixn * (vx / speed - 1.0)
        ixn *= vx / speed
    return rb_ * ix, fy, rb_ * iz, R * rb_ * it, rb_ * ixn, my_lat, mz_lat


@numba.njit(cache=True, nogil=True, inline="always")
def slip_terms(rim, v_long):
    """E6's slip (W5) as the ratio of two terms: the slip velocity R omega - V_x and the
    reference speed max(|R omega|, |V_x|) (m/s; rim speed R omega and forward speed V_x of
    the axle). For a wheel rolling forward, slip = (R omega - V_x) / max(|R omega|, |V_x|)
    is S = 1 - V_x / (R omega) when driving and R omega / V_x - 1 when braking; rolling
    backward, both terms are mirrored (times the travel direction -1). The one slip law:
    the coupling's shear state relaxes toward their ratio (C3), the sensor-side estimate
    takes it with the reference speed floored (``terramj.vehicle.sensing.wheel_kinematics``).
    Scalars (inside the coupling kernel) or arrays (all wheels at once)."""
    return rim - v_long, np.maximum(np.abs(rim), np.abs(v_long))


@numba.njit(cache=True, nogil=True, inline="always")
def kinematic_ratios(slip, tan_alpha):
    """(u, vx, vy) of ``_contact`` for a slip (E6, in [-1, 1)) and tan(slip angle) (E5).

    Driving (S >= 0): R omega = 1, V_x = 1 - S; braking (S < 0): R omega = 1 + S, V_x = 1;
    V_y = V_x tan(alpha).
    """
    if slip >= 0.0:
        return 1.0, 1.0 - slip, (1.0 - slip) * tan_alpha
    return 1.0 + slip, 1.0, tan_alpha


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _one_wheel(h, slip, tan_alpha, p, R, b, x, w):
    """``_contact``'s seven outputs for one wheel at a slip and a slip angle's tangent."""
    u, vx, vy = kinematic_ratios(slip, tan_alpha)
    return _contact(h, u, vx, vy, p, R, b, x, w)


def _forces_into(out, sinkage, slip, slip_angle, soil_rows, R, b, x, w):
    """Fill ``out[i] = (fx, fy, fz, torque)`` for 1-D arrays of wheels (no validation).

    Each of sinkage, slip, slip_angle and soil_rows (rows of ``Soil.params()``) holds either
    one entry per wheel or a single entry shared by all. This is the allocation-free entry
    point of the per-step coupling.
    """
    m = out.shape[0]
    for i in numba.prange(m):
        h = sinkage[i] if sinkage.shape[0] > 1 else sinkage[0]
        s = slip[i] if slip.shape[0] > 1 else slip[0]
        a = slip_angle[i] if slip_angle.shape[0] > 1 else slip_angle[0]
        row = soil_rows[i] if soil_rows.shape[0] > 1 else soil_rows[0]
        fx, fy, fz, tq, _, _, _ = _one_wheel(h, s, math.tan(a), row, R, b, x, w)
        out[i, 0] = fx
        out[i, 1] = fy
        out[i, 2] = fz
        out[i, 3] = tq


#: Serial kernel (the per-step coupling, small calls).
forces_into = numba.njit(cache=True, nogil=True, error_model="numpy")(_forces_into)
#: Multi-threaded kernel for large batches (compiled on first use, not cached on disk).
forces_into_parallel = numba.njit(parallel=True, error_model="numpy")(_forces_into)
