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
from scipy import optimize

from terramj.physics.soil import PRESETS, Soil
from terramj.physics.terramechanics import (
    Wheel,
    contact_at_load,
    drawbar_pull,
    static_sinkage,
    wheel_forces,
)
from terramj.vehicle.rover import GRAVITY, ROVER, RoverParams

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


def towed_slip(soil: Soil, wheel: Wheel, load: float) -> float:
    """Slip of a free-rolling (towed) wheel: the axle torque is zero there (negative slip)."""

    def torque(slip):
        return contact_at_load(soil, wheel, load, slip).torque

    return optimize.brentq(torque, -0.95, 0.5, xtol=1e-10)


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
#: Slips searched for the best driving / braking force of a driven wheel.
DRIVE_SLIPS = np.linspace(0.0, 0.9, 46)
BRAKE_SLIPS = np.linspace(-0.9, 0.0, 46)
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


#: Slip angle (rad) at which a caster's cornering stiffness and lateral lever are taken.
_CASTER_PROBE_ANGLE = 0.02


def _towed(soil, wheel, load) -> tuple[float, float, float, float]:
    """A free-rolling wheel at ``load``, at its :func:`towed_slip` (M1): fx (N), sinkage (m),
    cornering stiffness dfy/dalpha (N/rad, negative) and the lever (m) ahead of the axle at
    which its lateral force acts, both at a small slip angle (M3)."""
    slip = towed_slip(soil, wheel, load)
    c = contact_at_load(soil, wheel, load, slip)
    a = contact_at_load(soil, wheel, load, slip, _CASTER_PROBE_ANGLE)
    return c.fx, c.sinkage, a.fy / _CASTER_PROBE_ANGLE, a.yaw_moment / a.fy


def _spin_rate(speed, slip, R):
    """Wheel spin rate (rad/s, or its rate of change for an acceleration) at a travel
    ``speed`` and E6 slip: driving R omega = v / (1 - S), braking R omega = v (1 + S)."""
    return speed / (R * (1.0 - slip)) if slip >= 0 else speed * (1.0 + slip) / R


class _Rover:
    """The envelope's quasi-static rover: loads, towed front wheels, motor limits."""

    def __init__(self, soil, rover, speed, max_sideslip):
        self.soil, self.rover, self.speed = soil, rover, float(speed)
        self.max_sideslip = float(max_sideslip)
        self.wheel = rover.wheel
        self.wheelbase = rover.front_axle + rover.rear_axle
        front, rear = rover.static_wheel_load
        self.front, self.rear = front, rear
        self.axle_height = rover.wheel_radius - static_sinkage(soil, self.wheel, rear)
        # towed resistance against load, tabulated once (it is smooth in the load)
        loads = np.linspace(0.15, 1.85, 18) * front
        self._towed_loads = loads
        self._towed_table = np.array([_towed(soil, self.wheel, w) for w in loads]).T

    def pitch_loads(self, rear_forces, front_fx, normal, moment=0.0):
        """(rear, front) load per wheel (N) from the pitch balance about the C.G. (M1).

        The coupling applies each wheel's fx at its axle and the soil's torque about it, so
        a driven wheel's torque T pitches the rover nose-up: d N_r - x_f N_f = -M_y with
        M_y = sum(-z_cg fx - T) + ``moment`` (N m, nose-down positive), N_r + N_f =
        ``normal`` (both axles' share of the weight, per wheel summed over the rover).
        rear_forces: [(fx, torque)] of the two rear wheels; front_fx: the front wheels' fx.
        """
        rover = self.rover
        my = moment - sum(rover.cg_above_axle * fx + tq for fx, tq in rear_forces)
        my -= rover.cg_above_axle * sum(front_fx)
        rear = (rover.front_axle * normal - my) / self.wheelbase
        return 0.5 * rear, 0.5 * (normal - rear)

    def towed(self, load):
        """(fx N (negative: resistance), sinkage m, cornering stiffness N/rad, lateral lever
        m) of a towed front wheel at ``load`` (N), from the table (:func:`_towed`)."""
        if not self._towed_loads[0] <= load <= self._towed_loads[-1]:
            return _towed(self.soil, self.wheel, load)
        return tuple(float(np.interp(load, self._towed_loads, row)) for row in self._towed_table)

    def towed_fx(self, load):
        """fx (N, negative: resistance) of a towed front wheel at ``load`` (N)."""
        return self.towed(load)[0]

    def caster(self, load, side, beta, sin_roll):
        """Body-frame force (Fx, Fy, N) and yaw moment (N m) about the C.G. of a free
        caster's wheel at ``load`` (N) on ``side`` (+1 left, -1 right), the rover moving at
        the body sideslip ``beta`` and rolled by asin(``sin_roll``) (left side down) (M3).

        The caster turns until its soil forces balance about the steering axis. On a rolled
        chassis the axis leans, and the wheel's net vertical force V (soil load less its
        weight) acting the trail t behind it steers it with V t sin(roll); the lateral force
        that balances it acts t - x_c behind the axis (x_c: its lever ahead of the axle),
        fy = V t sin(roll) / (t - x_c), at the slip angle fy / C_alpha."""
        rover = self.rover
        t = rover.caster_trail
        fx, _, stiffness, lever = self.towed(load)
        vertical = load - rover.front_wheel_mass * GRAVITY
        fy = vertical * t * sin_roll / max(t - lever, 1e-3)
        heading = beta - fy / stiffness  # the caster's heading in the body frame
        c, s = math.cos(heading), math.sin(heading)
        force_x, force_y = fx * c - fy * s, fx * s + fy * c
        x = rover.front_axle + t - t * c  # the wheel centre, the trail behind its axis
        y = side * rover.half_track - t * s
        return force_x, force_y, x * force_y - y * force_x + lever * fy

    def torque_ok(self, contact, slip, wheel_accel=0.0):
        """The motor gives the soil torque plus the spin-up torque at the wheel's speed."""
        rover = self.rover
        lo, hi = rover.motor_torque_range(_spin_rate(self.speed, slip, rover.wheel_radius))
        need = contact.torque + rover.wheel_inertia * wheel_accel
        return rover.gear_ratio * lo <= need <= rover.gear_ratio * hi

    def best_rear(self, load, slips, accel=0.0, sign=1.0):
        """(fx, torque) of a driven wheel at ``load`` at the slip of ``slips`` with the best
        sign * fx within the motor's torque at ``accel`` (m/s^2); None when none is."""
        best = None
        for s in slips:
            c = contact_at_load(self.soil, self.wheel, load, s)
            spin = _spin_rate(accel, s, self.rover.wheel_radius)
            if self.torque_ok(c, s, spin) and (best is None or sign * c.fx > sign * best[0]):
                best = (c.fx, c.torque)
        return best


def _accel(r: _Rover, sign: float) -> float:
    """Steady forward acceleration (sign 1) or braking deceleration (sign -1), m/s^2 (M2).

    a = (2 F_rear(a) + 2 F_front(a) - 2 I_f a / R^2) / m, the loads from the pitch balance of
    M1 (iterated with the forces); solved for a by Brent's method.
    """
    rover = r.rover
    m, R = rover.mass, rover.wheel_radius
    slips = DRIVE_SLIPS if sign > 0 else BRAKE_SLIPS

    def residual(a):  # a: signed acceleration
        rear, front = r.rear, r.front
        for _ in range(4):  # loads <-> forces, a fixed point (M1)
            if min(rear, front) <= 0.0:
                return -a  # a wheel lifts off: beyond any steady state
            best = r.best_rear(rear, slips, a, sign)
            if best is None:
                return -a  # the motors cannot give it
            fx, torque = best
            f_front = r.towed_fx(front)
            rear, front = r.pitch_loads([(fx, torque)] * 2, [f_front] * 2, m * GRAVITY)
        force = 2.0 * fx + 2.0 * f_front - 2.0 * rover.front_wheel_inertia * a / R**2
        return force / m - a

    if sign > 0:
        if residual(0.0) <= 0.0:
            return float(residual(0.0))  # cannot even hold its speed: the net deceleration
        return float(optimize.brentq(residual, 0.0, 20.0, xtol=1e-4))
    return float(-optimize.brentq(residual, -20.0, 0.0, xtol=1e-4))


def _hold(r: _Rover, push, direction, point, guess):
    """(z, sin(roll)): the rear slips, body sideslip and the rear axle's share of the roll
    transfer z = (s_l, s_r, beta, q) that hold speed and heading against a push (M3), with
    |beta| <= r.max_sideslip, and the roll they give; None when there are none.

    The roll transfer is statically indeterminate between the axles; the rigid chassis
    keeps the four wheel centres in one plane, so the rear wheels' sinkage difference
    equals the front wheels' (a driven wheel that slips digs in, rolls the rover toward
    it and loads the caster on its side)."""
    rover = r.rover
    d, e = rover.rear_axle, rover.half_track
    px, py = push * math.cos(direction), push * math.sin(direction)
    xp, yp, zp = point
    weight = rover.mass * GRAVITY
    cg_height = r.axle_height + rover.cg_above_axle

    def balance(z):
        """(loads, left contact, right contact, sin(roll)) at z, or None."""
        sl, sr, beta, q = (float(v) for v in z)
        if not (
            -0.95 <= sl <= 0.95 and -0.95 <= sr <= 0.95 and abs(beta) < 1.2 and -0.5 <= q <= 1.5
        ):
            return None
        rear, front, tilt = r.rear, r.front, 0.0
        try:
            for _ in range(4):  # loads <-> forces (M1) and roll
                # load onto the left wheels (N): the push's roll moment about the ground,
                # and the C.G. moving over the low side as the rover rolls
                roll = (py * (r.axle_height + zp) + weight * cg_height * tilt) / (2.0 * e)
                loads = (
                    rear + q * roll,
                    rear - q * roll,
                    front + (1 - q) * roll,
                    front - (1 - q) * roll,
                )
                if min(loads) <= 0.0:
                    return None
                cl = contact_at_load(r.soil, r.wheel, loads[0], sl, beta)
                cr = contact_at_load(r.soil, r.wheel, loads[1], sr, beta)
                tilt = (cl.sinkage - cr.sinkage) / (2.0 * e)  # sin(roll)
                f_front = (r.towed_fx(loads[2]), r.towed_fx(loads[3]))
                rear, front = r.pitch_loads(
                    [(cl.fx, cl.torque), (cr.fx, cr.torque)],
                    f_front,
                    weight,
                    moment=(zp - rover.cg_above_axle) * px,
                )
        except ValueError:
            return None
        return loads, cl, cr, tilt

    def residual(z):
        state = balance(z)
        if state is None:
            return np.full(4, 1e3)
        loads, cl, cr, tilt = state
        beta = float(z[2])
        left = r.caster(loads[2], 1.0, beta, tilt)
        right = r.caster(loads[3], -1.0, beta, tilt)
        fx = cl.fx + cr.fx + left[0] + right[0] + px
        fy = cl.fy + cr.fy + left[1] + right[1] + py
        mz = (
            -d * cl.fy
            - e * cl.fx
            + cl.yaw_moment
            - d * cr.fy
            + e * cr.fx
            + cr.yaw_moment
            + left[2]
            + right[2]
            + xp * py
            - yp * px
        )
        plane = (cl.sinkage - cr.sinkage) - (r.towed(loads[2])[1] - r.towed(loads[3])[1])
        return np.array([fx / 10.0, fy / 10.0, mz / 2.0, plane / 1e-3])

    sol = optimize.root(residual, guess, method="hybr", options={"xtol": 1e-8})
    if not sol.success or np.max(np.abs(residual(sol.x))) > 1e-4:
        return None
    sl, sr, beta, _ = sol.x
    if abs(beta) > r.max_sideslip:
        return None
    _, cl, cr, tilt = balance(sol.x)
    for s, c in ((sl, cl), (sr, cr)):
        if abs(s) > 0.9 or not r.torque_ok(c, s):
            return None
    return sol.x, tilt


def _continued(r: _Rover, push, direction, point, guess, lo):
    """``_hold`` at ``push``, continued from a balance ``guess`` at ``lo`` N in steps of at
    most 20 N (a far jump can land on no solution); None if a step has none."""
    steps = max(int(math.ceil((push - lo) / 20.0)), 1)
    held = None
    for p in np.linspace(lo, push, steps + 1)[1:]:
        held = _hold(r, p, direction, point, guess)
        if held is None:
            return None
        guess = held[0]
    return held


#: _hold's start at a 1 N push: light driving slips, no sideslip, the roll split evenly.
_FIRST_GUESS = np.array([0.2, 0.2, 0.0, 0.5])


def _max_push(r: _Rover, direction, point, tol=0.25) -> float:
    """Largest push (N) ``_hold`` balances: bisection from a 1 N push, each solve started
    from the last balanced one (M3; without a push the roll share q is undetermined)."""
    lo = 1.0
    held = _hold(r, lo, direction, point, _FIRST_GUESS)
    if held is None:
        return 0.0
    guess, hi = held[0], 20.0
    while True:  # bracket
        held = _hold(r, hi, direction, point, guess)
        if held is None:
            break
        lo, guess, hi = hi, held[0], 2.0 * hi
        if hi > 1e4:
            return math.inf
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        held = _hold(r, mid, direction, point, guess)
        if held is None:
            hi = mid
        else:
            lo, guess = mid, held[0]
    return lo


def _max_slope(r: _Rover) -> float:
    """Steepest slope (deg) climbed straight up at the envelope's speed (M4)."""
    rover = r.rover
    m, g = rover.mass, GRAVITY

    def surplus(theta):
        c, s = math.cos(theta), math.sin(theta)
        rear, front = r.rear * c, r.front * c
        for _ in range(4):  # loads <-> forces (M1)
            if min(rear, front) <= 0.0:
                return -1e3
            best = r.best_rear(rear, DRIVE_SLIPS)
            if best is None:
                return -1e3
            f_front = r.towed_fx(front)
            rear, front = r.pitch_loads([best] * 2, [f_front] * 2, m * g * c)
        return 2.0 * best[0] + 2.0 * f_front - m * g * s

    if surplus(0.0) <= 0.0:
        return 0.0
    hi = math.radians(60.0)
    if surplus(hi) > 0.0:
        return 60.0
    return math.degrees(optimize.brentq(surplus, 0.0, hi, xtol=1e-5))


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
    """(_Rover, push point) from the public arguments, checked (ValueError naming them)."""
    from terramj.physics import soil as soil_lib

    soil = soil_lib.get(soil)
    if not (math.isfinite(speed) and speed >= 0.0):
        raise ValueError(f"speed must be finite and >= 0 m/s, got {speed!r}")
    point = tuple(float(v) for v in (rover.chassis_com if push_point is None else push_point))
    if len(point) != 3 or not all(math.isfinite(v) for v in point):
        raise ValueError(f"push_point must be (forward, left, up) in m, got {push_point!r}")
    if not (math.isfinite(max_sideslip_deg) and 0.0 < max_sideslip_deg < 60.0):
        raise ValueError(f"max_sideslip_deg must be in (0, 60), got {max_sideslip_deg!r}")
    return _Rover(soil, rover, speed, math.radians(max_sideslip_deg)), point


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
    first = _hold(r, 1.0, direction, point, _FIRST_GUESS)
    held = (
        first
        if first is None or push == 1.0
        else _continued(r, push, direction, point, first[0], 1.0)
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
        accel_mps2=_accel(r, 1.0),
        brake_mps2=_accel(r, -1.0),
        max_push_N=_max_push(r, direction, point),
        lateral_accel_mps2=_max_push(r, math.pi / 2, (0.0, 0.0, rover.cg_above_axle)) / rover.mass,
        max_slope_deg=_max_slope(r),
        peak_slip=useful_slip(soil, r.wheel, r.rear),
        push_direction_deg=float(push_direction_deg),
        push_point=point,
    )
