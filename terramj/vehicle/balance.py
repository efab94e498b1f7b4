"""The rover's quasi-static force balances behind the traction envelope (docs/model.md
M1-M4): the loads from the pitch and roll balances, the towed front wheels, the motors'
limits, steady acceleration and braking (M2), holding a push (M3) and climbing (M4).
:mod:`terramj.vehicle.mobility` states the envelope from them."""

from __future__ import annotations

import math

import numpy as np
from scipy import optimize

from terramj.physics.soil import Soil
from terramj.physics.terramechanics import Wheel, contact_at_load, static_sinkage
from terramj.vehicle.rover import GRAVITY

__all__ = [
    "DRIVE_SLIPS",
    "BRAKE_SLIPS",
    "FIRST_GUESS",
    "towed_slip",
    "QuasiStaticRover",
    "acceleration",
    "hold",
    "continued",
    "max_push",
    "max_slope",
]

#: Slips searched for the best driving / braking force of a driven wheel.
DRIVE_SLIPS = np.linspace(0.0, 0.9, 46)
BRAKE_SLIPS = np.linspace(-0.9, 0.0, 46)
#: Slip angle (rad) at which a caster's cornering stiffness and lateral lever are taken.
_CASTER_PROBE_ANGLE = 0.02


def towed_slip(soil: Soil, wheel: Wheel, load: float) -> float:
    """Slip of a free-rolling (towed) wheel: the axle torque is zero there (negative slip)."""

    def torque(slip):
        return contact_at_load(soil, wheel, load, slip).torque

    return optimize.brentq(torque, -0.95, 0.5, xtol=1e-10)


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


class QuasiStaticRover:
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


def acceleration(r: QuasiStaticRover, sign: float) -> float:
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


class _PushBalance:
    """M3's equations for a push of ``push`` N toward ``direction`` (rad, body frame) at
    ``point`` (forward, left, up; m) in the unknowns z = (s_l, s_r, beta, q): the rear
    slips, the body sideslip and the rear axle's share of the roll transfer."""

    def __init__(self, r: QuasiStaticRover, push, direction, point):
        self.r = r
        self.px, self.py = push * math.cos(direction), push * math.sin(direction)
        self.point = point
        self.weight = r.rover.mass * GRAVITY
        self.cg_height = r.axle_height + r.rover.cg_above_axle

    def balance(self, z):
        """(loads, left contact, right contact, sin(roll)) at z, or None.

        The roll transfer is statically indeterminate between the axles; the rigid chassis
        keeps the four wheel centres in one plane, so the rear wheels' sinkage difference
        equals the front wheels' (a driven wheel that slips digs in, rolls the rover toward
        it and loads the caster on its side)."""
        r, rover = self.r, self.r.rover
        e = rover.half_track
        _, _, zp = self.point
        sl, sr, beta, q = (float(v) for v in z)
        if not (
            -0.95 <= sl <= 0.95 and -0.95 <= sr <= 0.95 and abs(beta) < 1.2 and -1.5 <= q <= 2.5
        ):
            return None
        rear, front, tilt = r.rear, r.front, 0.0
        try:
            for _ in range(4):  # loads <-> forces (M1) and roll
                # load onto the left wheels (N): the push's roll moment about the ground,
                # and the C.G. moving over the low side as the rover rolls
                roll = (self.py * (r.axle_height + zp) + self.weight * self.cg_height * tilt) / (
                    2.0 * e
                )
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
                    self.weight,
                    moment=(zp - rover.cg_above_axle) * self.px,
                )
        except ValueError:
            return None
        return loads, cl, cr, tilt

    def residual(self, z) -> np.ndarray:
        """Force, yaw moment and the chassis plane's residuals at z (scaled)."""
        state = self.balance(z)
        if state is None:
            return np.full(4, 1e3)
        r, rover, (xp, yp, _), px, py = self.r, self.r.rover, self.point, self.px, self.py
        d, e = rover.rear_axle, rover.half_track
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


def hold(r: QuasiStaticRover, push, direction, point, guess):
    """(z, sin(roll)): the rear slips, body sideslip and the rear axle's share of the roll
    transfer z = (s_l, s_r, beta, q) that hold speed and heading against a push (M3), with
    |beta| <= r.max_sideslip, and the roll they give; None when there are none."""
    problem = _PushBalance(r, push, direction, point)
    sol = optimize.root(problem.residual, guess, method="hybr", options={"xtol": 1e-8})
    if not sol.success or np.max(np.abs(problem.residual(sol.x))) > 1e-4:
        return None
    sl, sr, beta, _ = sol.x
    if abs(beta) > r.max_sideslip:
        return None
    _, cl, cr, tilt = problem.balance(sol.x)
    for s, c in ((sl, cl), (sr, cr)):
        if abs(s) > 0.9 or not r.torque_ok(c, s):
            return None
    return sol.x, tilt


def continued(r: QuasiStaticRover, push, direction, point, guess, lo):
    """``hold`` at ``push``, continued from a balance ``guess`` at ``lo`` N in steps of at
    most 20 N (a far jump can land on no solution); None if a step has none."""
    steps = max(int(math.ceil((push - lo) / 20.0)), 1)
    held = None
    for p in np.linspace(lo, push, steps + 1)[1:]:
        held = hold(r, p, direction, point, guess)
        if held is None:
            return None
        guess = held[0]
    return held


#: hold's start at a 1 N push: light driving slips, no sideslip, the roll split evenly.
FIRST_GUESS = np.array([0.2, 0.2, 0.0, 0.5])


def max_push(r: QuasiStaticRover, direction, point, tol=0.25) -> float:
    """Largest push (N) ``hold`` balances: bisection from a 1 N push, each solve started
    from the last balanced one (M3; without a push the roll share q is undetermined)."""
    lo = 1.0
    held = hold(r, lo, direction, point, FIRST_GUESS)
    if held is None:
        return 0.0
    guess, hi = held[0], 20.0
    while True:  # bracket
        held = hold(r, hi, direction, point, guess)
        if held is None:
            break
        lo, guess, hi = hi, held[0], 2.0 * hi
        if hi > 1e4:
            return math.inf
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        held = hold(r, mid, direction, point, guess)
        if held is None:
            hi = mid
        else:
            lo, guess = mid, held[0]
    return lo


def max_slope(r: QuasiStaticRover) -> float:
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
