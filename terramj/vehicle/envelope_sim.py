"""The traction envelope's push limit (docs/model.md M3) against the simulation.

:func:`pushed_run` drives the rover of the ``drive`` task straight at a speed while a
lateral push at the chassis centre of mass is ramped in and then held; a PI loop on the
summed wheel command holds the speed, a PID loop on their difference holds the heading, and
the rover is free to crab. :func:`push_comparison` puts the simulation's steady state next
to M3's balance (:func:`terramj.vehicle.mobility.push_balance`) at each push.

``python -m terramj.vehicle.envelope_sim [SOIL] [SPEED]`` prints both: the numbers docs/model.md
quotes for ``seed_sand`` at 1 m/s.
"""

from __future__ import annotations

import math
import sys

import numpy as np

__all__ = ["pushed_run", "held", "push_comparison", "simulated_push_limit", "main"]

#: Columns of :func:`pushed_run`'s log.
LOG_FIELDS = (
    "t",
    "speed",
    "heading_change_deg",
    "sideslip_deg",
    "slip_left",
    "slip_right",
    "sin_roll",
)


def pushed_run(
    soil, push: float, speed: float, ramp: float = 15.0, hold: float = 15.0
) -> np.ndarray:
    """Straight run at ``speed`` (m/s) on ``soil`` with a lateral push (toward the left) at
    the chassis centre of mass, ramped to ``push`` N over ``ramp`` s from t = 5 s, then held
    for ``hold`` s. One row of ``LOG_FIELDS`` per control step; sin_roll from the rear
    wheels' sinkage difference over the track (left side down positive)."""
    from terramj import tasks
    from terramj.vehicle.rover import CONTROL_PERIOD, ROVER
    from terramj.vehicle.sensing import measure

    env = tasks.load(
        "rover",
        "drive",
        task_kwargs={"soil": soil, "random": 0, "time_limit": 5.0 + ramp + hold + 1.0},
    )
    env.reset()
    ph = env.physics
    chassis = ph.model.name2id("chassis", "body")
    heading0 = measure(ph).heading
    speed_integral = heading_integral = 0.0
    log = []
    for _ in range(int(round((5.0 + ramp + hold) / CONTROL_PERIOD))):
        m = measure(ph)
        error = speed - float(np.hypot(*m.velocity))
        speed_integral = np.clip(speed_integral + error * CONTROL_PERIOD, -1.0, 1.0)
        common = 1.0 * error + speed_integral + 0.1
        dh = (m.heading - heading0 + math.pi) % (2.0 * math.pi) - math.pi
        heading_integral = np.clip(heading_integral + dh * CONTROL_PERIOD, -1.0, 1.0)
        turn = -4.0 * dh - 1.0 * m.yaw_rate - 2.0 * heading_integral
        p = push * min(max((m.t - 5.0) / ramp, 0.0), 1.0)
        ph.data.xfrc_applied[chassis, :3] = (-math.sin(m.heading) * p, math.cos(m.heading) * p, 0.0)
        env.step(np.clip([common - turn, common + turn], -1.0, 1.0))
        state = ph.coupling.state
        log.append(
            (
                m.t,
                float(np.hypot(*m.velocity)),
                math.degrees(dh),
                math.degrees(math.atan2(m.velocity[1], m.velocity[0])),
                state[0, 1],
                state[1, 1],
                (state[0, 0] - state[1, 0]) / (2.0 * ROVER.half_track),
            )
        )
    return np.array(log)


def held(log: np.ndarray, speed: float) -> bool:
    """Whether a :func:`pushed_run` held its speed (within 5 %) and heading (within 1 deg)
    over its last 5 s."""
    from terramj.vehicle.rover import CONTROL_PERIOD

    tail = log[-int(round(5.0 / CONTROL_PERIOD)) :]
    return bool(tail[:, 1].min() > 0.95 * speed and np.abs(tail[:, 2]).max() < 1.0)


def simulated_push_limit(soil, speed: float, lo: float, hi: float, tol: float = 0.5) -> float:
    """The largest push (N) the simulated rover holds, by bisection between a push it holds
    (``lo``) and one it does not (``hi``), to ``tol`` N."""
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if held(pushed_run(soil, mid, speed), speed):
            lo = mid
        else:
            hi = mid
    return lo


def push_comparison(soil="seed_sand", speed: float = 1.0, pushes=None) -> list[dict]:
    """For each push (N; default 40 N and 0.85, 0.9, 1.0, 1.15 x the envelope's limit):
    the simulation's mean over the last 5 s of :func:`pushed_run` and M3's balance (None
    where M3 has none)."""
    from terramj.vehicle.mobility import envelope, push_balance
    from terramj.vehicle.rover import CONTROL_PERIOD

    limit = envelope(soil, speed=speed).max_push_N
    if pushes is None:
        pushes = [40.0] + [f * limit for f in (0.85, 0.9, 1.0, 1.15)]
    rows = []
    last = int(round(5.0 / CONTROL_PERIOD))
    for push in pushes:
        log = pushed_run(soil, push, speed)
        tail = log[-last:]
        sim = {name: float(tail[:, k].mean()) for k, name in enumerate(LOG_FIELDS)}
        sim["held"] = held(log, speed)
        rows.append(
            {
                "push_N": float(push),
                "fraction_of_limit": float(push / limit),
                "simulation": sim,
                "m3": push_balance(soil, push, speed),
            }
        )
    return rows


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    soil = argv[0] if argv else "seed_sand"
    speed = float(argv[1]) if len(argv) > 1 else 1.0
    from terramj.vehicle.mobility import envelope

    limit = envelope(soil, speed=speed).max_push_N
    print(f"{soil} at {speed:g} m/s: envelope push limit {limit:.1f} N")
    print(
        f"{'push N':>7} {'x limit':>7} | {'sim slips':>11} {'sideslip':>8} {'sin roll':>8} "
        f"{'held':>5} | {'M3 slips':>11} {'sideslip':>8} {'sin roll':>8}"
    )
    rows = push_comparison(soil, speed)
    for row in rows:
        s, b = row["simulation"], row["m3"]
        m3 = (
            "none"
            if b is None
            else f"{b.slip_left:5.2f} {b.slip_right:5.2f} {b.sideslip_deg:8.1f} {b.sin_roll:8.4f}"
        )
        print(
            f"{row['push_N']:7.1f} {row['fraction_of_limit']:7.2f} | "
            f"{s['slip_left']:5.2f} {s['slip_right']:5.2f} {s['sideslip_deg']:8.1f} "
            f"{s['sin_roll']:8.4f} {'yes' if s['held'] else 'no':>5} | {m3}"
        )
    kept = [r["push_N"] for r in rows if r["simulation"]["held"]]
    lost = [r["push_N"] for r in rows if not r["simulation"]["held"]]
    if kept and lost and max(kept) < min(lost):
        sim_limit = simulated_push_limit(soil, speed, max(kept), min(lost))
        print(
            f"the simulated rover holds up to {sim_limit:.1f} N: "
            f"{sim_limit / limit:.2f} x the envelope's limit"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
