"""Mobility table: what each soil means for a wheel at its static load.

For one wheel carrying a constant vertical load W (a soil-bin test), at each slip the
sinkage is re-solved so that fz = W, then the drawbar pull fx (E11) and the axle torque are
read. ``drawbar_pull / W > 0`` means the wheel can pull (the rover can drive away);
negative at every slip means it cannot even propel itself.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np

from terramj.physics.soil import PRESETS, Soil
from terramj.physics.terramechanics import (
    Wheel,
    contact_at_load,
    drawbar_pull,
    static_sinkage,
    wheel_forces,
)
from terramj.vehicle.balance import (
    DRIVE_SLIPS,
    FIRST_GUESS,
    QuasiStaticRover,
    acceleration,
    continued,
    hold,
    max_push,
    max_slope,
    towed_slip,
)
from terramj.vehicle.rover import ROVER, RoverParams

__all__ = [
    "MOBILITY_SLIPS",
    "MobilityRow",
    "mobility_row",
    "mobility_table",
    "format_table",
    "towed_slip",
    "rover_net_pull",
    "Envelope",
    "envelope",
    "useful_slip",
    "PushBalance",
    "push_balance",
]

MOBILITY_SLIPS = (0.0, 0.1, 0.2, 0.4, 0.6)
TORQUE_SLIP = 0.2


@dataclasses.dataclass(frozen=True)
class MobilityRow:
    soil: str
    load: float  # N
    static_sinkage: float | None  # m; None when the load exceeds the bearing capacity
    pull_ratio: tuple  # drawbar pull / load at MOBILITY_SLIPS (None if sunk)
    torque: float | None  # N m at TORQUE_SLIP

    @property
    def mobile(self) -> bool:
        """True when the drawbar pull is positive at some tabulated slip."""
        return self.static_sinkage is not None and max(self.pull_ratio) > 0.0


def mobility_row(name: str, soil: Soil, wheel: Wheel, load: float) -> MobilityRow:
    try:
        h0 = static_sinkage(soil, wheel, load)
        ratios = []
        for slip in MOBILITY_SLIPS:
            h = static_sinkage(soil, wheel, load, slip)
            ratios.append(wheel_forces(soil, wheel, h, slip).fx / load)
        h = static_sinkage(soil, wheel, load, TORQUE_SLIP)
        torque = wheel_forces(soil, wheel, h, TORQUE_SLIP).torque
    except ValueError:  # sinks to the axle
        return MobilityRow(name, load, None, (None,) * len(MOBILITY_SLIPS), None)
    return MobilityRow(name, load, h0, tuple(ratios), torque)


def mobility_table(wheel: Wheel, load: float, soils: dict | None = None) -> list[MobilityRow]:
    soils = PRESETS if soils is None else soils
    return [mobility_row(name, soil, wheel, load) for name, soil in soils.items()]


def format_table(rows: list[MobilityRow], wheel: Wheel) -> str:
    head = (
        f"wheel R = {wheel.radius} m, b = {wheel.width} m, load = {rows[0].load:.1f} N\n"
        f"{'soil':<14} {'sinkage mm':>10}  "
        + "  ".join(f"DP/W@{s:<3}" for s in MOBILITY_SLIPS)
        + f"  {'T@0.2 Nm':>8}  mobile"
    )
    lines = [head, "-" * len(head.splitlines()[1])]
    for r in rows:
        if r.static_sinkage is None:
            lines.append(
                f"{r.soil:<14} {'axle':>10}  "
                + "  ".join(f"{'-':>8}" for _ in r.pull_ratio)
                + f"  {'-':>8}  no"
            )
            continue
        lines.append(
            f"{r.soil:<14} {1e3 * r.static_sinkage:10.2f}  "
            + "  ".join(f"{p:8.3f}" for p in r.pull_ratio)
            + f"  {r.torque:8.2f}  {'yes' if r.mobile else 'NO'}"
        )
    return "\n".join(lines)


def rover_net_pull(soil: Soil, rover: RoverParams = ROVER) -> float:
    """Best net drawbar pull (N) of the rover as built, from the wheel model alone.

    Two driven rear wheels at their static load, at the best slip of 0..0.95, plus two towed
    front wheels at their free-rolling slip. Negative: the rover cannot drive away.
    """
    front, rear = rover.static_wheel_load
    wheel = rover.wheel
    rear_best = max(drawbar_pull(soil, wheel, rear, s) for s in np.linspace(0.0, 0.95, 20))
    return 2.0 * rear_best + 2.0 * drawbar_pull(soil, wheel, front, towed_slip(soil, wheel, front))


# --- the traction envelope (docs/model.md, M1-M4) -------------------------------------------
#: The useful peak: the smallest slip at which the drawbar pull reaches this fraction of its
#: best over DRIVE_SLIPS (beyond it a wheel digs in for a few per cent more pull).
USEFUL_FRACTION = 0.95
#: Largest body sideslip (deg) with which the rover still counts as holding its heading.
MAX_SIDESLIP_DEG = 15.0


@dataclasses.dataclass(frozen=True)
class Envelope:
    """What the rover as built can do on one soil, at one speed (SI units).

    accel_mps2: steady forward acceleration from the driven wheels at their best slip (motor
    and traction limits, load transfer); brake_mps2: deceleration braking the driven wheels
    (a positive number); max_push_N: the largest push of the given direction and point the
    rover resists while holding its speed and heading; lateral_accel_mps2: the largest
    steady lateral acceleration (a push at the C.G. by the inertial force of a turn);
    max_slope_deg: the steepest slope it climbs straight up at ``speed``; peak_slip: the
    useful peak slip of a rear wheel at its static load (USEFUL_FRACTION of the best pull).
    """

    soil: str
    speed: float
    accel_mps2: float
    brake_mps2: float
    max_push_N: float
    lateral_accel_mps2: float
    max_slope_deg: float
    peak_slip: float
    push_direction_deg: float
    push_point: tuple


def useful_slip(soil: Soil, wheel: Wheel, load: float) -> float:
    """The useful peak slip: the smallest slip of DRIVE_SLIPS whose drawbar pull at ``load``
    reaches USEFUL_FRACTION of the best (interpolated)."""
    pull = np.array([contact_at_load(soil, wheel, load, s).fx for s in DRIVE_SLIPS])
    best = pull.max()
    target = best - (1.0 - USEFUL_FRACTION) * abs(best)
    k = int(np.argmax(pull >= target))
    if k == 0:
        return float(DRIVE_SLIPS[0])
    s0, s1, p0, p1 = DRIVE_SLIPS[k - 1], DRIVE_SLIPS[k], pull[k - 1], pull[k]
    return float(s0 + (target - p0) / (p1 - p0) * (s1 - s0))


def _prepare(soil, speed, rover, push_point, max_sideslip_deg):
    """(QuasiStaticRover, push point) from the public arguments, checked (ValueError naming
    them)."""
    from terramj.physics import soil as soil_lib

    soil = soil_lib.get(soil)
    if not (math.isfinite(speed) and speed >= 0.0):
        raise ValueError(f"speed must be finite and >= 0 m/s, got {speed!r}")
    point = tuple(float(v) for v in (rover.chassis_com if push_point is None else push_point))
    if len(point) != 3 or not all(math.isfinite(v) for v in point):
        raise ValueError(f"push_point must be (forward, left, up) in m, got {push_point!r}")
    if not (math.isfinite(max_sideslip_deg) and 0.0 < max_sideslip_deg < 60.0):
        raise ValueError(f"max_sideslip_deg must be in (0, 60), got {max_sideslip_deg!r}")
    return QuasiStaticRover(soil, rover, speed, math.radians(max_sideslip_deg)), point


@dataclasses.dataclass(frozen=True)
class PushBalance:
    """How the rover holds a push (M3): the rear wheels' slips, the body sideslip (deg,
    the velocity's angle to the heading), the rear axle's share of the roll transfer and
    sin(roll) (left side down positive)."""

    slip_left: float
    slip_right: float
    sideslip_deg: float
    rear_roll_share: float
    sin_roll: float


def push_balance(
    soil,
    push: float,
    speed: float = 1.0,
    rover: RoverParams = ROVER,
    push_direction_deg: float = 90.0,
    push_point=None,
    max_sideslip_deg: float = MAX_SIDESLIP_DEG,
) -> PushBalance | None:
    """M3's balance against a push of ``push`` N (arguments as :func:`envelope`), followed
    from a 1 N push in steps; None beyond the envelope's limit."""
    if not (math.isfinite(push) and push >= 1.0):
        raise ValueError(f"push must be finite and >= 1 N, got {push!r}")
    r, point = _prepare(soil, speed, rover, push_point, max_sideslip_deg)
    direction = math.radians(push_direction_deg)
    first = hold(r, 1.0, direction, point, FIRST_GUESS)
    held = (
        first
        if first is None or push == 1.0
        else continued(r, push, direction, point, first[0], 1.0)
    )
    if held is None:
        return None
    (sl, sr, beta, q), tilt = held
    return PushBalance(float(sl), float(sr), math.degrees(beta), float(q), float(tilt))


def envelope(
    soil,
    speed: float = 1.0,
    rover: RoverParams = ROVER,
    push_direction_deg: float = 90.0,
    push_point=None,
    max_sideslip_deg: float = MAX_SIDESLIP_DEG,
) -> Envelope:
    """The traction envelope of ``rover`` on ``soil`` at ``speed`` (m/s) (M1-M4).

    push_direction_deg: of the push in the body frame (90 = toward the left); push_point:
    (forward, left, up) in the chassis frame (origin on the axles' plane, below the C.G.), m;
    the C.G. itself is (0, 0, ``rover.cg_above_axle``), where the lateral acceleration's
    inertial force acts; default the chassis body's centre of mass
    (where ``xfrc_applied`` acts on it). Holding the heading allows a body sideslip (the
    angle between the velocity and the heading: the rover crabs) of at most
    ``max_sideslip_deg``; beyond it a path follower has to turn into the push. The lateral
    push is resisted either way; its magnitude is the same toward the right by symmetry.

    Computed once per process for each set of arguments (about 1.5 s; the Envelope is
    frozen): a sweep of runs, and the conditions of the benchmark, share it."""
    if push_point is not None:
        try:
            push_point = tuple(push_point)  # hashable (the cache's key); checked by _prepare
        except TypeError:
            raise ValueError(
                f"push_point must be (forward, left, up) in m, got {push_point!r}"
            ) from None
    return _envelope(soil, speed, rover, push_direction_deg, push_point, max_sideslip_deg)


@functools.lru_cache(maxsize=64)
def _envelope(soil, speed, rover, push_direction_deg, push_point, max_sideslip_deg):
    r, point = _prepare(soil, speed, rover, push_point, max_sideslip_deg)
    soil = r.soil
    direction = math.radians(push_direction_deg)
    return Envelope(
        soil=soil.name,
        speed=float(speed),
        accel_mps2=acceleration(r, 1.0),
        brake_mps2=acceleration(r, -1.0),
        max_push_N=max_push(r, direction, point),
        lateral_accel_mps2=max_push(r, math.pi / 2, (0.0, 0.0, rover.cg_above_axle)) / rover.mass,
        max_slope_deg=max_slope(r),
        peak_slip=useful_slip(soil, r.wheel, r.rear),
        push_direction_deg=float(push_direction_deg),
        push_point=point,
    )
