"""terramj: wheeled rovers on deformable soil in MuJoCo.

Bekker / Wong-Reece terramechanics (:mod:`terramj.physics.terramechanics`), soil presets
(:mod:`terramj.physics.soil`), rover parameters (:mod:`terramj.vehicle.rover`).
"""

import os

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


def _drop_stale_kernels() -> None:
    """numba's cache keyed on every kernel source, not on each file alone
    (:mod:`terramj.util.kernel_cache`)."""
    import pathlib

    from terramj.util.kernel_cache import drop_stale

    drop_stale(pathlib.Path(__file__).resolve().parent)


_drop_stale_kernels()


def _check_rendering_name() -> None:
    from terramj.viz.rendering import check_name  # loads nothing (os and sys only)

    check_name()


_check_rendering_name()
