"""The benchmark's conditions: named, complete scenarios for ``terramj compare``.

Each condition is the default scenario (reference layout, moving obstacles, envelope-timed
reference on a governed clock) with a documented change; everything not named is the same
for every condition, every controller and every seed.

  * ``nominal``: the default scenario: ``seed_sand``, the 25 N decaying-cosine push, 2 m/s.
  * ``no_disturbance``: nominal without the push.
  * ``soil_mismatch_firm``: the controllers, the estimators and the reference assume
    ``seed_sand``; the true soil is the firmer ``sandy_loam``.
  * ``soil_mismatch_loose``: they assume ``sandy_loam`` (its envelope times the reference:
    faster corners and harder acceleration); the true soil is the looser ``seed_sand``.
  * ``soil_mismatch_patchy``: ``sandy_loam`` assumed and true, except for three unmapped
    patches of ``seed_sand`` (radius 8 m) on the diagonal from start to goal.
  * ``push_limit``: the nominal push's profile at 90 % of the envelope's push limit on
    ``seed_sand`` at 2 m/s (0.9 x 58 N).
  * ``reference``: the reference's 150 N push on ``seed_sand``, beyond this rover's envelope
    (README: the envelope's numbers).
  * ``fast``: 3 m/s nominal on the firm ``sandy_loam``.

``soil_mismatch`` names the three mismatch cases together.
"""

from __future__ import annotations

import dataclasses

from terramj.util.names import unknown_name
from terramj.world import disturbance as disturbance_lib

__all__ = ["Condition", "CONDITIONS", "GROUPS", "resolve", "run_one"]

#: Unmapped patches of the patchy case: (x, y, radius, soil), m.
PATCHES = tuple((c, c, 8.0, "seed_sand") for c in (28.0, 52.0, 76.0))
#: Share of the envelope's push limit of the push_limit condition.
PUSH_LIMIT_SHARE = 0.9


@dataclasses.dataclass(frozen=True)
class Condition:
    """A named scenario: ExperimentConfig fields that differ from the default scenario.

    ``push_share``: when set, the push's peak is that share of the envelope's push limit on
    the assumed soil at the nominal speed (computed, not typed in)."""

    name: str
    description: str
    overrides: tuple = ()  # (field, value) pairs of ExperimentConfig
    push_share: float | None = None

    def config(self, controller: str, seed: int, **extra):
        """The complete scenario (an ExperimentConfig) for one controller and seed."""
        from terramj.experiment import ExperimentConfig  # the closed loop: imported on use

        fields = {**dict(self.overrides), **extra}
        if self.push_share is not None:
            from terramj.vehicle.mobility import envelope

            default = {f.name: f.default for f in dataclasses.fields(ExperimentConfig)}
            soil = fields.get("assumed_soil") or fields.get("soil", default["soil"])
            limit = envelope(soil, speed=fields.get("speed", default["speed"])).max_push_N
            fields["disturbance"] = dataclasses.replace(
                disturbance_lib.get("default"), amplitude=round(self.push_share * limit, 1)
            )
        return ExperimentConfig(controller=controller, seed=seed, **fields)


CONDITIONS = {
    c.name: c
    for c in (
        Condition("nominal", "the default scenario: seed_sand, 25 N push, 2 m/s"),
        Condition("no_disturbance", "nominal without the push", (("disturbance", "none"),)),
        Condition(
            "soil_mismatch_firm",
            "seed_sand assumed, sandy_loam true",
            (("soil", "sandy_loam"), ("assumed_soil", "seed_sand")),
        ),
        Condition(
            "soil_mismatch_loose",
            "sandy_loam assumed, seed_sand true",
            (("soil", "seed_sand"), ("assumed_soil", "sandy_loam")),
        ),
        Condition(
            "soil_mismatch_patchy",
            "sandy_loam assumed and true, 3 unmapped seed_sand patches on the diagonal",
            (("soil", "sandy_loam"), ("soil_patches", PATCHES)),
        ),
        Condition(
            "push_limit",
            f"the nominal push at {PUSH_LIMIT_SHARE:.0%} of the envelope's push limit",
            push_share=PUSH_LIMIT_SHARE,
        ),
        Condition(
            "reference", "the reference's 150 N push on seed_sand", (("disturbance", "reference"),)
        ),
        Condition("fast", "3 m/s nominal on sandy_loam", (("soil", "sandy_loam"), ("speed", 3.0))),
    )
}
#: Names that stand for several conditions.
GROUPS = {"soil_mismatch": ("soil_mismatch_firm", "soil_mismatch_loose", "soil_mismatch_patchy")}


def resolve(names) -> tuple[str, ...]:
    """Condition names (groups expanded, order kept, duplicates dropped); ValueError naming
    the valid ones for an unknown name."""
    out = []
    for name in names:
        if name in GROUPS:
            out.extend(GROUPS[name])
        elif name in CONDITIONS:
            out.append(name)
        else:
            raise ValueError(unknown_name("condition", name, [*CONDITIONS, *GROUPS]))
    return tuple(dict.fromkeys(out))


def run_one(condition: str, controller: str, seed: int, extra: dict | None = None) -> dict:
    """One run of ``condition``: its metrics, with ``status`` "ok" (it ran to its end, at the
    goal or not) or "error" (the exception's text in ``error``)."""
    from terramj.experiment import run_experiment  # the closed loop: imported on use

    head = {"condition": condition, "controller": controller, "seed": int(seed)}
    try:
        metrics = run_experiment(CONDITIONS[condition].config(controller, seed, **(extra or {})))
    except Exception as exc:  # a failed run is a result: recorded, never dropped
        from terramj.planning import PlanningError

        failure = "planning" if isinstance(exc, PlanningError) else "error"
        error = f"{type(exc).__name__}: {exc}"
        return {**head, "status": "error", "error": error, "failure": failure}
    return {**head, "status": "ok", "error": None, **metrics.metrics}
