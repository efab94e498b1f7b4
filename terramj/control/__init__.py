"""Path-following controllers behind one protocol (:class:`Controller`): ``make(name)``.

from terramj.control import make
controller = make("eismc_rbf")
controller.reset(Reference(plan_result.waypoints, plan_result.times))
action = controller(measurement)     # rear motor commands [left, right] in [-1, 1]
"""

from terramj.control.base import Controller
from terramj.control.geometric import PurePursuit, Stanley
from terramj.control.kanayama import Kanayama
from terramj.control.mpc import MPCFollower
from terramj.control.sliding import EISMCRBF, GWNNController, Type2FuzzySMC
from terramj.planning.trajectory import Reference
from terramj.util.names import check_name
from terramj.vehicle.sensing import Measurement

__all__ = ["make", "CONTROLLERS", "Controller", "Measurement", "Reference"]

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
