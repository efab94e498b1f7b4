"""The offscreen rendering backend, chosen when the first frame is drawn.

dm_control picks its OpenGL backend from ``MUJOCO_GL`` when it is first imported and fails
there, for every use of it, on a backend it cannot load. terramj imports dm_control with
rendering off instead (:func:`defer`, called by ``terramj.tasks`` before its first import
of dm_control) and loads the requested backend (``MUJOCO_GL``, default ``egl``: headless
with Mesa's software renderer, and on GPUs) when a frame is first asked for
(:func:`backend_problem`, called by ``Physics.render`` and the video). So everything but
drawing a frame works with an unusable ``MUJOCO_GL``, and the first frame says why it
cannot be drawn. A dm_control imported before terramj keeps the backend it chose.
"""

from __future__ import annotations

import os
import sys

__all__ = ["check_name", "defer", "backend_problem", "release", "DEFAULT_BACKEND"]

DEFAULT_BACKEND = "egl"
_DISABLED = "disable"
#: The MUJOCO_GL values that both dm_control and MuJoCo accept.
KNOWN = ("egl", "osmesa", "glfw", "disable", "disabled", "off", "false", "0")
#: The backend asked for, while it is not loaded yet (None: nothing deferred), and why it
#: cannot be used (None: it can, or it has not been tried).
_deferred: dict = {"requested": None, "problem": None}


def check_name() -> None:
    """A ``MUJOCO_GL`` that names no backend makes ``import mujoco`` itself fail: note why,
    and import without rendering (``terramj`` calls this when imported; it loads nothing)."""
    requested = os.environ.get("MUJOCO_GL")
    if requested is not None and requested.lower().strip() not in KNOWN:
        valid = ", ".join(KNOWN[:3])
        _deferred["problem"] = f"MUJOCO_GL={requested!r} cannot be used (it must be one of {valid})"
        os.environ["MUJOCO_GL"] = _DISABLED


def defer() -> None:
    """Import dm_control's renderer module with rendering off, remembering ``MUJOCO_GL``."""
    if "dm_control._render" in sys.modules or _deferred["problem"]:
        return  # chosen already (by dm_control imported before terramj, or by us)
    requested = os.environ.get("MUJOCO_GL") or DEFAULT_BACKEND
    os.environ["MUJOCO_GL"] = _DISABLED
    try:
        import dm_control._render  # noqa: F401  (records BACKEND = disabled)
    finally:
        os.environ["MUJOCO_GL"] = requested  # children (workers, ffmpeg) see the user's
    _deferred["requested"] = requested


def backend_problem() -> str | None:
    """Load the deferred backend (once); why it cannot be used, else None."""
    requested = _deferred["requested"]
    if requested is None:
        return _deferred["problem"]
    _deferred["requested"] = None
    from dm_control import _render

    importers = [(names, load) for names, load in _render._ALL_RENDERERS if requested in names]
    try:
        if not importers:
            valid = sorted({n for names, _ in _render._ALL_RENDERERS for n in names})
            raise RuntimeError(f"MUJOCO_GL must be one of {valid}")
        ((names, load),) = importers
        renderer = load()
        _check_library(names[0])
        _render.Renderer = renderer
        _render.BACKEND = names[0]
        _render.USING_GPU = names[0] in _render.constants.EGL + _render.constants.GLFW
    except Exception as exc:  # an unknown name, or a backend whose library is missing
        _deferred["problem"] = (
            f"MUJOCO_GL={requested!r} cannot be used ({type(exc).__name__}: {exc})"
        )
    return _deferred["problem"]


def _check_library(backend: str) -> None:
    """RuntimeError where PyOpenGL loaded the backend's module but not its library (it would
    fail at the first context, and again, noisily, when that context is collected)."""
    if backend == "osmesa":
        from OpenGL import osmesa

        if not bool(osmesa.OSMesaCreateContextExt):
            raise RuntimeError("the OSMesa library was not found")
    elif backend == "egl":
        from OpenGL import EGL

        if not bool(EGL.eglGetDisplay):
            raise RuntimeError("the EGL library was not found")


def release(physics) -> None:
    """Free ``physics``' rendering contexts now, and quietly.

    dm_control frees an OpenGL context when it is collected and again, for every context
    still alive, in an ``atexit`` hook; a context left unusable (a run interrupted while it
    drew a frame) then makes the hook print an EGL traceback after the command's one-line
    message. Freed here, a failure to free is dropped and the context marked done, so that
    neither the hook nor the collector touches it again. The Physics draws no frame after.
    """
    contexts = getattr(physics, "_contexts", None)
    if not contexts:
        return
    physics._contexts = None
    try:
        contexts.mujoco.free()  # frees the GL context after it
    except Exception:  # an unusable context: nothing left that can be freed
        pass
    executor = getattr(contexts.gl, "_render_executor", None)
    if executor is not None and hasattr(executor, "_terminated"):
        executor._terminated = True
