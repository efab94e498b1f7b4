"""Stepping MuJoCo with the soil forces: the one loop every simulation of terramj runs (the
tasks' Physics, the single-wheel and soil-bin rigs, the benchmarks).

At each physics step: ``before()`` (e.g. the moving obstacles written into their mocap
targets), the soil forces of the present state (``SoilCoupling.bound(data)``, between
``mj_step1`` and ``mj_step2``), the step, and ``after()`` on the new state's kinematics
(e.g. contact counting). It assumes the position/velocity stages of the current state are
computed (``mj_forward`` or ``mj_step1`` ran) and leaves them computed for the new state, as
dm_control does.
"""

from __future__ import annotations

import mujoco

__all__ = ["step"]


def step(model, data, coupling, nstep: int = 1, before=None, after=None) -> None:
    """``nstep`` physics steps of ``data`` with ``coupling``'s soil forces at every one."""
    kernel, arguments = coupling.bound(data)  # the same arrays at every step
    for _ in range(nstep):
        if before is not None:
            before()
        kernel(*arguments)
        mujoco.mj_step2(model, data)
        mujoco.mj_step1(model, data)
        if after is not None:
            after()
    coupling.steps += nstep
