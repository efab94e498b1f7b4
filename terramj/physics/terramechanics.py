"""Rigid wheel on deformable soil: Bekker pressure-sinkage, Wong-Reece stresses, and the
extended terms a real wheel asks for (docs/model.md W1-W14).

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

import dataclasses
import math
import time

import numba
import numpy as np
from scipy import optimize

from terramj.physics.soil import Soil

__all__ = [
    "Wheel",
    "WheelForces",
    "WheelContact",
    "wheel_forces",
    "static_sinkage",
    "drawbar_pull",
    "contact_at_load",
    "DEFAULT_POINTS",
]

#: Gauss-Legendre points per stress region (front and rear). ``tests`` show that doubling
#: them changes fx, fz and torque by well under 0.1 %.
DEFAULT_POINTS = 8
#: LLVM fast-math flags of the kernels: no reassociation and no contraction, the flags whose
#: effect depends on how the code was inlined, so that a freshly compiled kernel and one
#: loaded from numba's cache give the same bits (a first run equals every later run).
FASTMATH = {"nnan", "ninf", "nsz", "arcp", "contract"}
#: Most Gauss-Legendre points per region a call may ask for (beyond it nothing converges
#: further, and the nodes' accuracy, not the integrand, limits the result).
MAX_POINTS = 256
#: Deepest sinkage (x R) the load balance of :mod:`terramj.singlewheel.trials` searches: a wheel
#: ploughing sideways sinks past its axle (the entry angle then exceeds 90 degrees).
MAX_SINKAGE_RATIO = 1.5


@dataclasses.dataclass(frozen=True)
class Wheel:
    """A rigid cylindrical wheel: radius (m) and contact width (m)."""

    radius: float
    width: float

    def __post_init__(self):
        for field in ("radius", "width"):
            value = getattr(self, field)
            try:
                value = float(value)
            except (TypeError, ValueError):
                raise ValueError(f"Wheel.{field} must be a real number, got {value!r}") from None
            if not math.isfinite(value) or value <= 0.0:
                raise ValueError(f"Wheel.{field} must be finite and > 0 m, got {value!r}")
            object.__setattr__(self, field, value)


@dataclasses.dataclass(frozen=True)
class WheelForces:
    """Soil forces on a wheel in its own frame: fx, fy, fz (N) and the axle torque (N m)."""

    fx: np.ndarray
    fy: np.ndarray
    fz: np.ndarray
    torque: np.ndarray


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
    theta_r..theta_m): (theta, weight, cos theta, sin theta, the base of W7's power).

    Each region is mapped from t in [0, 1] with theta quadratic in t, clustered at the edge
    where the stress vanishes like (theta_e - theta)^n (theta_e in front, theta_r in the
    rear): the integrand in t is smooth even for n << 1.
    """
    if region == 0:
        edge, span = te, tm - te
    else:
        edge, span = tr, tm - tr
    t = 0.5 * (x[k] + 1.0)
    tt = t * t
    th = edge + span * tt
    cth = math.cos(th)
    if region == 0:
        base = cth - cos_e
    else:
        base = math.cos(te - (te - tm) / (tm - tr) * span * tt) - cos_e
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
def _shear_integrals(
    separate,
    te,
    tm,
    tr,
    cos_e,
    sin_e,
    ks,
    n,
    zr,
    der,
    kur,
    c,
    tan_rim,
    u,
    vx,
    vy,
    R,
    inv_uk,
    inv_ukl,
    x,
    w,
):
    """The stress integrals of W13 and W14 over the two regions (``separate``: W11 shear,
    else W10); a compile-time flag, so that each variant is a loop without the branch."""
    ix = 0.0
    ixn = 0.0
    iy = 0.0
    iz = 0.0
    it = 0.0
    imx = 0.0
    imz = 0.0
    npts = x.shape[0]
    for region in range(2):
        if (tm - te if region == 0 else tm - tr) == 0.0:
            continue
        for k in range(npts):
            th, wt, cth, sth, base = _node(region, k, te, tm, tr, cos_e, x, w)
            sigma = _sigma(base, ks, n, zr, der, kur)
            tmax = c + sigma * tan_rim
            # shear displacements times u (W3): j = (u (te - th) - vx (sin te - sin th), ...)
            jxs = R * (u * (te - th) - vx * (sin_e - sth))
            jys = R * vy * (te - th)
            if separate:
                # W11: separate longitudinal and lateral shear, each its own modulus
                if jxs != 0.0:
                    mx = 1.0 - math.exp(-abs(jxs) * inv_uk) if u > 0.0 else 1.0
                    tx = math.copysign(tmax * mx, jxs)
                else:
                    tx = 0.0
                if jys != 0.0:
                    my = 1.0 - math.exp(-abs(jys) * inv_ukl) if u > 0.0 else 1.0
                    ty = math.copysign(tmax * my, jys)
                else:
                    ty = 0.0
            else:
                # W10: one shear along the total displacement (E2-E4)
                js = math.sqrt(jxs * jxs + jys * jys) if jys != 0.0 else abs(jxs)
                if js > 0.0:
                    mob = 1.0 - math.exp(-js * inv_uk) if u > 0.0 else 1.0
                    tau = tmax * mob / js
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


@numba.njit(cache=True, nogil=True, fastmath=FASTMATH, error_model="numpy")
def _contact(h, u, vx, vy, p, R, b, x, w):
    """Soil forces on one wheel from its kinematics (docs/model.md, W1-W12).

    u = R omega (rim speed), vx, vy = the axle's longitudinal and lateral velocity in the
    wheel frame, all three scaled by one common positive factor (only their ratios matter;
    u >= 0 and vx >= 0: the caller mirrors a wheel rolling backward). p = soil row
    (``soil.PARAM_FIELDS`` order). Returns (fx, fy, fz, torque, fx_normal, my_lat, mz_lat):
    fx_normal = -R b int sigma sin(theta), the part of fx due to the normal stress
    (compaction / bulldozing resistance; fx - fx_normal is the shear thrust); my_lat and
    mz_lat = the moments of the lateral force about the axle centre, int x dfy and int z dfy
    (N m), with x = R sin(theta) forward and z = -R cos(theta) up: fy acts at
    (my_lat/fy, mz_lat/fy) from the axle in the wheel's (forward, up) plane.
    """
    if h <= 0.0:
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    kc, kphi, n0, c, phi, K, a0, a1, lam = p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8]
    n1, n2, k_lat, a1b, gamma, phi_rim = p[9], p[10], p[11], p[12], p[13], p[14]
    a_u, zp = p[15], p[16]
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
    if k_lat > 0.0:
        ix, ixn, iy, iz, it, imx, imz = _shear_integrals(
            True,
            te,
            tm,
            tr,
            cos_e,
            sin_e,
            ks,
            n,
            zr,
            der,
            kur,
            c,
            tan_rim,
            u,
            vx,
            vy,
            R,
            inv_uk,
            1.0 / (u * k_lat) if u > 0.0 else 0.0,
            x,
            w,
        )
    else:
        ix, ixn, iy, iz, it, imx, imz = _shear_integrals(
            False,
            te,
            tm,
            tr,
            cos_e,
            sin_e,
            ks,
            n,
            zr,
            der,
            kur,
            c,
            tan_rim,
            u,
            vx,
            vy,
            R,
            inv_uk,
            0.0,
            x,
            w,
        )
    npts = x.shape[0]
    rb_ = R * b
    fy = -rb_ * iy
    my_lat = -rb_ * R * imx
    mz_lat = -rb_ * R * imz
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
#: Batch size from which ``wheel_forces`` considers the multi-threaded kernel.
PARALLEL_MIN_WHEELS = 2048
#: How long (s) a measured choice between the serial and the threaded kernel holds.
RECHECK_SECONDS = 5.0
#: The last choice: {"parallel": bool or None, "time": monotonic seconds}.
_CHOICE = {"parallel": None, "time": -math.inf}


def _batch(out, sinkage, slip, slip_angle, rows, R, b, x, w) -> None:
    """Fill ``out`` with the serial or the threaded kernel, whichever is faster now.

    Threads pay off only when the cores are free: on a shared machine the threaded kernel
    was measured four times slower than one thread. So a large batch is split, its first
    half computed serially and its second half threaded, and the faster rate decides the
    next batches for RECHECK_SECONDS; no work is done twice, and no batch runs much slower
    than serial.
    """
    n = out.shape[0]
    if n < PARALLEL_MIN_WHEELS or numba.get_num_threads() < 2:
        forces_into(out, sinkage, slip, slip_angle, rows, R, b, x, w)
        return
    now = time.monotonic()
    if _CHOICE["parallel"] is not None and now - _CHOICE["time"] < RECHECK_SECONDS:
        kernel = forces_into_parallel if _CHOICE["parallel"] else forces_into
        kernel(out, sinkage, slip, slip_angle, rows, R, b, x, w)
        return
    half = n // 2
    if not getattr(forces_into_parallel, "signatures", True):
        # compile the threaded kernel first, so that the measurement is of running it
        forces_into_parallel(out[:1], sinkage[:1], slip[:1], slip_angle[:1], rows[:1], R, b, x, w)

    def part(a, lo, hi):
        return a[lo:hi] if a.shape[0] > 1 else a

    rates = []
    for kernel, lo, hi in ((forces_into, 0, half), (forces_into_parallel, half, n)):
        tic = time.perf_counter()
        kernel(
            out[lo:hi],
            part(sinkage, lo, hi),
            part(slip, lo, hi),
            part(slip_angle, lo, hi),
            part(rows, lo, hi),
            R,
            b,
            x,
            w,
        )
        rates.append((hi - lo) / max(time.perf_counter() - tic, 1e-12))
    _CHOICE["parallel"] = rates[1] > rates[0]
    _CHOICE["time"] = now


@numba.njit(cache=True, nogil=True)
def _input_error(sinkage, slip, slip_angle, R):
    """0 if the inputs are valid, else the index of the message in ``_INPUT_ERRORS``."""
    for v in sinkage:
        if not math.isfinite(v):
            return 1
        if v >= R:
            return 2
    for v in slip:
        if not math.isfinite(v):
            return 3
        if v < -1.0 or v >= 1.0:
            return 4
    for v in slip_angle:
        if not math.isfinite(v):
            return 5
        if abs(v) >= 0.5 * math.pi:
            return 6
    return 0


_INPUT_ERRORS = (
    "",
    "sinkage must be finite",
    "sinkage must be < the wheel radius (axle buried)",
    "slip must be finite",
    "slip must be in [-1, 1)",
    "slip_angle must be finite",
    "slip_angle must be in (-pi/2, pi/2) rad",
)


def _as_float_array(name, value):
    try:
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number or array, got {value!r}") from None


def wheel_forces(
    soil: Soil, wheel: Wheel, sinkage, slip, slip_angle=0.0, *, points: int = DEFAULT_POINTS
) -> WheelForces:
    """Soil forces on a rigid wheel (E8-E11), broadcasting over sinkage, slip and slip angle.

    sinkage: m, below the undisturbed surface; <= 0 is out of contact (all forces exactly 0);
    must be < wheel.radius. slip: E6, in [-1, 1) (negative = braking/towed). slip_angle:
    E5, rad, in (-pi/2, pi/2). Returns :class:`WheelForces` (N, N, N, N m) of the broadcast
    shape (floats for scalar inputs).
    """
    if not isinstance(soil, Soil):
        raise ValueError(f"soil must be a terramj.soil.Soil, got {type(soil).__name__}")
    if not isinstance(wheel, Wheel):
        raise ValueError(
            f"wheel must be a terramj.terramechanics.Wheel, got {type(wheel).__name__}"
        )
    inputs = [
        _as_float_array("sinkage", sinkage),
        _as_float_array("slip", slip),
        _as_float_array("slip_angle", slip_angle),
    ]
    shape = max((v.shape for v in inputs), key=len)
    if all(v.size == 1 or v.shape == shape for v in inputs):
        flat = [v.ravel() for v in inputs]  # the kernel shares single entries
    else:
        inputs = np.broadcast_arrays(*inputs)
        shape = inputs[0].shape
        flat = [v.ravel() for v in inputs]
    if any(v.size == 0 for v in flat):
        empty = np.zeros(shape)
        return WheelForces(empty, empty.copy(), empty.copy(), empty.copy())
    code = _input_error(flat[0], flat[1], flat[2], wheel.radius)
    if code:
        raise ValueError(_INPUT_ERRORS[code])
    out = np.empty((max(v.size for v in flat), 4))
    x, w = gauss_legendre(points)
    _batch(out, flat[0], flat[1], flat[2], soil.params(), wheel.radius, wheel.width, x, w)
    if shape == ():
        return WheelForces(float(out[0, 0]), float(out[0, 1]), float(out[0, 2]), float(out[0, 3]))
    return WheelForces(*(out[:, k].reshape(shape) for k in range(4)))


def static_sinkage(soil: Soil, wheel: Wheel, load, slip=0.0, *, points: int = DEFAULT_POINTS):
    """Sinkage (m) at which the soil carries ``load`` (N): fz(h, slip) == load.

    Solved with Brent's method on (0, R). ``ValueError`` if the load is not positive or
    exceeds what the soil can carry before the axle is buried. Broadcasts over load and slip.
    """
    load_arr = _as_float_array("load", load)
    slip_arr = _as_float_array("slip", slip)
    if not np.all(np.isfinite(load_arr)):
        raise ValueError("load must be finite")
    if np.any(load_arr <= 0.0):
        raise ValueError("load must be > 0 N")
    if not np.all(np.isfinite(slip_arr)) or np.any((slip_arr < -1.0) | (slip_arr >= 1.0)):
        raise ValueError("slip must be finite and in [-1, 1)")
    shape = np.broadcast_shapes(load_arr.shape, slip_arr.shape)
    loads = np.broadcast_to(load_arr, shape).ravel()
    slips = np.broadcast_to(slip_arr, shape).ravel()
    x, w = gauss_legendre(points)
    result = np.array(
        [_sinkage_at(soil, wheel, W, S, 0.0, x, w, 1e-12) for W, S in zip(loads, slips)]
    ).reshape(shape)
    return float(result) if shape == () else result


def _sinkage_at(soil, wheel, load, slip, tan_alpha, x, w, tol):
    """Sinkage (m) at which fz(h, slip, alpha) == ``load`` (N): Brent's method on (0, R)
    to ``tol``; ``ValueError`` when the soil cannot carry the load above the axle."""
    row, R, b = soil.params()[0], wheel.radius, wheel.width

    def residual(h):
        return _one_wheel(h, slip, tan_alpha, row, R, b, x, w)[2] - load

    h_max = R * (1.0 - 1e-9)
    if residual(h_max) < 0.0:
        raise ValueError(
            f"load {load:.1f} N exceeds the bearing capacity of soil "
            f"{soil.name or soil!r} for this wheel (sinks to the axle)"
        )
    return optimize.brentq(residual, 0.0, h_max, xtol=tol, rtol=tol)


def drawbar_pull(soil: Soil, wheel: Wheel, load, slip, *, points: int = DEFAULT_POINTS):
    """Drawbar pull fx (N) of a wheel carrying ``load`` (N) at ``slip``, at its slip sinkage.

    The sinkage is re-solved at each slip (``static_sinkage(soil, wheel, load, slip)``), as in
    a soil-bin test with a constant vertical load.
    """
    h = static_sinkage(soil, wheel, load, slip, points=points)
    return wheel_forces(soil, wheel, h, slip, points=points).fx


@dataclasses.dataclass(frozen=True)
class WheelContact:
    """One wheel carrying a load: its sinkage (m), forces (N, wheel frame), axle torque (N m)
    and ``yaw_moment`` (N m), the moment of fy about the vertical through the axle (W14:
    fy acts yaw_moment / fy ahead of the axle)."""

    sinkage: float
    fx: float
    fy: float
    fz: float
    torque: float
    yaw_moment: float


def contact_at_load(
    soil: Soil,
    wheel: Wheel,
    load: float,
    slip: float,
    slip_angle: float = 0.0,
    *,
    points: int = DEFAULT_POINTS,
) -> WheelContact:
    """The wheel at ``slip`` and ``slip_angle`` (rad) sunk until fz == ``load`` (N).

    The scalar, fast form of :func:`static_sinkage` followed by :func:`wheel_forces`, that
    also takes the slip angle (with W9's slip-sinkage the sinkage depends on it) and gives
    the lateral force's moment. ``ValueError`` when the soil cannot carry the load above the
    axle, or for a non-positive load.
    """
    load, slip, slip_angle = float(load), float(slip), float(slip_angle)
    if not (math.isfinite(load) and load > 0.0):
        raise ValueError(f"load must be finite and > 0 N, got {load!r}")
    if not (math.isfinite(slip) and -1.0 <= slip < 1.0):
        raise ValueError(f"slip must be in [-1, 1), got {slip!r}")
    if not (math.isfinite(slip_angle) and abs(slip_angle) < 0.5 * math.pi):
        raise ValueError(f"slip_angle must be in (-pi/2, pi/2), got {slip_angle!r}")
    x, w = gauss_legendre(points)
    tan_a = math.tan(slip_angle)
    h = _sinkage_at(soil, wheel, load, slip, tan_a, x, w, 1e-10)
    fx, fy, fz, torque, _, my_lat, _ = _one_wheel(
        h, slip, tan_a, soil.params()[0], wheel.radius, wheel.width, x, w
    )
    return WheelContact(h, fx, fy, fz, torque, my_lat)
