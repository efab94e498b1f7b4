"""``terramj soils`` (the mobility table), ``terramj bench`` (measured rates) and
``terramj plan-bench`` (the planners compared)."""

from __future__ import annotations

import json

from terramj.cli import args as types
from terramj.cli.outcomes import DONE, REFUSED, output_file

__all__ = ["add_parsers"]


def add_parsers(sub) -> None:
    from terramj.planning.bench import FIELD_KINDS

    soils = sub.add_parser(
        "soils", help="mobility table of every soil preset for the rover's wheel"
    )
    soils.add_argument(
        "--width",
        type=types.positive_float,
        action="append",
        help="wheel width in m (repeatable; default: the rover's 0.15 m)",
    )
    soils.add_argument(
        "--load", type=types.positive_float, help="wheel load in N (default: m g / 4 = 147.2 N)"
    )
    soils.set_defaults(func=_cmd_soils)
    bench = sub.add_parser("bench", help="print a JSON object of measured rates")
    bench.add_argument(
        "--quick",
        action="store_true",
        help="shorter runs for the closed loop and the video (4 s, the video's once): "
        "a check that every measurement runs, not the numbers to quote",
    )
    bench.set_defaults(func=_cmd_bench)
    pb = sub.add_parser(
        "plan-bench",
        help="CAPSO vs APSO, PSO, pyswarms and OMPL RRT* on "
        "seeded fields; prints a table, writes JSON",
    )
    pb.add_argument(
        "--fields",
        type=types.positive_int,
        default=20,
        help="seeded fields of each kind, static and dynamic (default 20)",
    )
    pb.add_argument(
        "--ompl-seconds",
        type=types.positive_float,
        default=1.0,
        help="RRT* planning time per field (default 1 s)",
    )
    pb.add_argument(
        "--obstacles",
        type=types.positive_int,
        default=8,
        help="static obstacles per field (default 8; mixed fields with more are all random)",
    )
    pb.add_argument(
        "--layout",
        type=types.choice(list(FIELD_KINDS), "layout"),
        default="mixed",
        help="fields: mixed (reference and random layouts in turn, the default), random, or "
        "corridor (large obstacles, half of them on the straight line start -> goal)",
    )
    pb.add_argument("--out", default="plan_bench.json", help="JSON file to write")
    pb.set_defaults(func=_cmd_plan_bench)


def _cmd_soils(args) -> int:
    from terramj.physics.soil import PRESETS
    from terramj.physics.terramechanics import Wheel
    from terramj.vehicle.mobility import (
        MAX_SIDESLIP_DEG,
        envelope,
        format_table,
        mobility_table,
        rover_net_pull,
    )
    from terramj.vehicle.rover import GRAVITY, NOMINAL_SPEED, ROVER

    load = args.load or ROVER.mass * GRAVITY / 4
    for width in args.width or [ROVER.wheel_width]:
        wheel = Wheel(ROVER.wheel_radius, width)
        print(format_table(mobility_table(wheel, load), wheel))
        print()
    front, rear = ROVER.static_wheel_load
    print(
        f"rover as built (b = {ROVER.wheel_width} m): 2 driven rear wheels at {rear:.1f} N, "
        f"2 towed front wheels at {front:.1f} N"
    )
    print(
        f"traction envelope at {NOMINAL_SPEED} m/s (terramj.mobility.envelope): lateral push "
        f"at the chassis centre of mass, heading held within {MAX_SIDESLIP_DEG:.0f} deg"
    )
    print(
        f"{'soil':<14} {'best net pull N':>15} {'accel m/s2':>10} {'brake m/s2':>10} "
        f"{'max push N':>10} {'lat acc m/s2':>12} {'max slope deg':>13} {'peak slip':>9}"
    )
    for name, soil in PRESETS.items():
        try:
            e = envelope(soil, speed=NOMINAL_SPEED)
            print(
                f"{name:<14} {rover_net_pull(soil):15.1f} {e.accel_mps2:10.2f} "
                f"{e.brake_mps2:10.2f} {e.max_push_N:10.0f} {e.lateral_accel_mps2:12.2f} "
                f"{e.max_slope_deg:13.1f} {e.peak_slip:9.2f}"
            )
        except ValueError:
            print(f"{name:<14} {'sinks':>15}")
    return 0


def _cmd_bench(args) -> int:
    from terramj.benchmark.performance import run_bench

    print(json.dumps(run_bench(quick=args.quick), indent=2))
    return DONE


def _cmd_plan_bench(args) -> int:
    out = output_file(args.out, "plan-bench")
    if out is None:
        return REFUSED
    from terramj.planning.bench import main as plan_bench_main

    plan_bench_main(
        str(out),
        n_fields=args.fields,
        ompl_seconds=args.ompl_seconds,
        n_static=args.obstacles,
        layout=args.layout,
    )
    print(f"wrote {out}")
    return DONE
