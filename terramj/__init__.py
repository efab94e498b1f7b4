"""terramj: wheeled rovers on deformable soil in MuJoCo.

Bekker / Wong-Reece terramechanics (:mod:`terramj.physics.terramechanics`), soil presets
(:mod:`terramj.physics.soil`), rover parameters (:mod:`terramj.vehicle.rover`).
"""

import os
import sys

__version__ = "0.1.0"


def _find_top_level_packages() -> None:
    """The suite and the models live in the checkout's top-level ``tasks/`` and ``assets/``,
    installed as ``terramj.tasks`` and ``terramj.assets``. Imported from a source checkout
    without that mapping (``python -m terramj`` in its root, or a Ray worker started there),
    they are found beside this package."""
    here = os.path.dirname(os.path.abspath(__file__))
    root = os.path.dirname(here)
    if not os.path.isdir(os.path.join(here, "tasks")) and all(
        os.path.isfile(os.path.join(root, name, "__init__.py")) for name in ("tasks", "assets")
    ):
        __path__.append(root)  # noqa: F821  (the package's own search path)


_find_top_level_packages()

#: Why offscreen rendering is unavailable (None if it is): dm_control chooses its OpenGL
#: backend when it is first imported and fails there, for every command, on a MUJOCO_GL
#: it cannot use. terramj tries the backend once, here; if it fails, it records why and
#: imports dm_control with rendering disabled, so that everything but drawing a frame works
#: and the first frame raises with this message (``terramj.viz.video.check_rendering``).
RENDERING_PROBLEM = None


def _choose_rendering() -> None:
    global RENDERING_PROBLEM
    # Headless rendering by default: EGL works with Mesa's software renderer and on GPUs.
    requested = os.environ.setdefault("MUJOCO_GL", "egl")
    if "dm_control._render" in sys.modules:
        return
    try:
        import dm_control._render  # noqa: F401  (chooses and loads the backend)
    except Exception as exc:  # an unknown name, or a backend whose library is missing
        RENDERING_PROBLEM = f"MUJOCO_GL={requested!r} cannot be used ({type(exc).__name__}: {exc})"
        for name in [m for m in sys.modules if m.startswith("dm_control._render")]:
            del sys.modules[name]
        os.environ["MUJOCO_GL"] = "disable"


_choose_rendering()
