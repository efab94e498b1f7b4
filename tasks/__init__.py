"""The terramj dm_control suite (installed as ``terramj.tasks``).

from terramj import tasks
env = tasks.load("rover", "drive", task_kwargs={"soil": "seed_sand", "random": 0})
"""

from __future__ import annotations

from terramj.viz import rendering

rendering.defer()  # before dm_control's first import: the backend is loaded at the first frame

from dm_control.rl import control  # noqa: E402

from terramj.tasks import rover  # noqa: E402
from terramj.util.names import check_name  # noqa: E402

_DOMAINS = {"rover": rover}

ALL_TASKS = tuple((domain, task) for domain in sorted(_DOMAINS) for task in _DOMAINS[domain].SUITE)


def load(
    domain_name: str,
    task_name: str,
    task_kwargs: dict | None = None,
    environment_kwargs: dict | None = None,
) -> control.Environment:
    """A ``control.Environment`` for ``domain_name``/``task_name``.

    task_kwargs go to the task factory (``soil``: preset name or Soil, ``random``: seed or
    RandomState, ``time_limit``, ...); environment_kwargs to ``control.Environment``, and
    ``physics_timestep`` there (s) replaces the scene's 2 ms (it must divide the 20 ms
    control step)."""
    suite = _DOMAINS[check_name("domain", domain_name, _DOMAINS)].SUITE
    check_name("task", task_name, suite)
    kwargs = dict(task_kwargs or {})
    if environment_kwargs is not None:
        kwargs["environment_kwargs"] = environment_kwargs
    return suite[task_name](**kwargs)
