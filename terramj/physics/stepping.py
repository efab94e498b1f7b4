"""Stepping MuJoCo with the soil forces: the one loop every simulation of terramj runs (the
tasks' Physics, the single-wheel and soil-bin rigs, the benchmarks).

At each physics step: ``before()`` (e.g. the moving obstacles written into their mocap
targets), the soil forces of the present state (``SoilCoupling.bound(data)``, between
``mj_step1`` and ``mj_step2``), the step, and ``after()`` on the new state's kinematics
(e.g. contact counting). It assumes the position/velocity stages of the current state are
computed (``mj_forward`` or ``mj_step1`` ran) and leaves them computed for the new state, as
dm_control does.

:func:`free_steps` runs the same steps without ``before``/``after`` in one compiled call:
the soil kernel, ``mj_step2`` and ``mj_step1`` called from numba (MuJoCo's own functions,
linked from the library the bindings load), so a stretch of steps that needs no Python
between them costs no interpreter time. Same operations in the same order: the same bits.
"""

from __future__ import annotations

import glob
import os

import llvmlite.binding
import mujoco
import numba
from numba import types

from terramj.physics.coupling import soil_forces_kernel

__all__ = ["step", "free_steps", "LINKED"]


def _link_mujoco() -> bool:
    """Make MuJoCo's C library (the one the bindings load, in their package folder) known
    to numba's linker; False where it is not found there (``free_steps`` then steps in
    Python)."""
    folder = os.path.dirname(mujoco.__file__)
    names = sorted(glob.glob(os.path.join(folder, "libmujoco.so*")))
    names += sorted(glob.glob(os.path.join(folder, "libmujoco*.dylib")))
    names += sorted(glob.glob(os.path.join(folder, "mujoco.dll")))
    for name in names:
        try:
            llvmlite.binding.load_library_permanently(name)
        except RuntimeError:
            continue
        return True
    return False


LINKED = _link_mujoco()
# void mj_step1/2(const mjModel*, mjData*): the pointers passed as integers (same registers)
_mj_step1 = types.ExternalFunction("mj_step1", types.void(types.intp, types.intp))
_mj_step2 = types.ExternalFunction("mj_step2", types.void(types.intp, types.intp))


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


def free_steps(model, data, coupling, nstep: int) -> None:
    """``step(model, data, coupling, nstep)`` (no ``before``/``after``) in one compiled call
    (in Python where MuJoCo's library could not be linked, :data:`LINKED`)."""
    if nstep <= 0:
        return
    if not LINKED:
        step(model, data, coupling, nstep)
        return
    _, arguments = coupling.bound(data)
    _free_steps(model._address, data._address, nstep, arguments)
    coupling.steps += nstep


@numba.njit(cache=True, nogil=True)
def _free_steps(model, data, nstep, arguments):
    for _ in range(nstep):
        soil_forces_kernel(*arguments)
        _mj_step2(model, data)
        _mj_step1(model, data)
