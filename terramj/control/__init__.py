"""Path-following controllers behind one protocol (:class:`Controller`): ``make(name)``.

from terramj.control import make
controller = make("eismc_rbf")
controller.reset(Reference(plan_result.waypoints, plan_result.times))
action = controller(measurement)     # rear motor commands [left, right] in [-1, 1]
"""

import inspect

from terramj.control.base import Controller
from terramj.control.geometric import PurePursuit, Stanley
from terramj.control.kanayama import Kanayama
from terramj.control.mpc import MPCFollower
from terramj.control.sliding import EISMCRBF, GWNNController, Type2FuzzySMC
from terramj.planning.trajectory import Reference
from terramj.util.names import check_name
from terramj.vehicle.sensing import Measurement

__all__ = ["make", "check_params", "CONTROLLERS", "Controller", "Measurement", "Reference"]

CONTROLLERS = {
    "eismc_rbf": EISMCRBF,
    "type2_fuzzy": Type2FuzzySMC,
    "gwnn": GWNNController,
    "kanayama": Kanayama,
    "pure_pursuit": PurePursuit,
    "stanley": Stanley,
    "mpc": MPCFollower,
}


def make(name: str, **params) -> Controller:
    """A controller by name (a key of :data:`CONTROLLERS`)."""
    return CONTROLLERS[check_name("controller", name, CONTROLLERS)](**params)


def parameters(name: str) -> dict[str, inspect.Parameter]:
    """The constructor keywords of controller ``name``, its class's and its bases' (a
    subclass's default over its base's)."""
    cls = CONTROLLERS[check_name("controller", name, CONTROLLERS)]
    out = {}
    for klass in reversed(cls.__mro__):
        if "__init__" in vars(klass):
            for p in inspect.signature(klass.__init__).parameters.values():
                if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY) and p.name != "self":
                    out[p.name] = p
    return out


def keywords(name: str) -> set[str]:
    """The constructor keywords of controller ``name``."""
    return set(parameters(name))


def check_params(name: str, params: dict, field: str = "params") -> None:
    """ValueError naming ``field`` where ``params`` holds a keyword the controller lacks."""
    unknown = sorted(set(params) - keywords(name))
    if unknown:
        raise ValueError(
            f"{field} for {name!r}: unknown keyword(s) {', '.join(unknown)}; valid: "
            f"{', '.join(sorted(keywords(name)))}"
        )
