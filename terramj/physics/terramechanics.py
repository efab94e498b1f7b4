"""Rigid wheel on deformable soil: Bekker pressure-sinkage, Wong-Reece stresses, and the
extended terms a real wheel asks for (docs/model.md W1-W14): the wheel, its forces at a
sinkage, slip and slip angle (:func:`wheel_forces`), the sinkage that carries a load
(:func:`static_sinkage`, :func:`contact_at_load`) and the drawbar pull at a load.

The stresses and their integrals are the compiled kernel of :mod:`terramj.physics.stresses`
(its docstring states the model term by term); this module checks the inputs, maps E6's slip
and E5's slip angle onto the kernel's kinematics and batches many wheels over threads when
that measures faster."""

from __future__ import annotations

import dataclasses
import math
import time

import numba
import numpy as np
from scipy import optimize

from terramj.physics.soil import Soil
from terramj.physics.stresses import (  # forces_into and gauss_legendre: also entry points
    _one_wheel,
    forces_into,
    forces_into_parallel,
    gauss_legendre,
)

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
