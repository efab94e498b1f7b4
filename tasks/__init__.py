"""The terramj dm_control suite (installed as ``terramj.tasks``).

from terramj import tasks
env = tasks.load("rover", "drive", task_kwargs={"soil": "seed_sand", "random": 0})
"""

from __future__ import annotations

from dm_control.rl import control

from terramj.tasks import rover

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
    RandomState, ``time_limit``, ...); environment_kwargs to ``control.Environment``.
    """
    if domain_name not in _DOMAINS:
        raise ValueError(f"unknown domain {domain_name!r}; valid domains: {', '.join(_DOMAINS)}")
    suite = _DOMAINS[domain_name].SUITE
    if task_name not in suite:
        raise ValueError(
            f"unknown task {task_name!r} in domain {domain_name!r}; valid tasks: {', '.join(suite)}"
        )
    kwargs = dict(task_kwargs or {})
    if environment_kwargs is not None:
        kwargs["environment_kwargs"] = environment_kwargs
    return suite[task_name](**kwargs)
