"""Path planning: CAPSO and its relatives on the E26 cost, with moving-obstacle re-planning.

from terramj.planning import plan, Obstacle
result = plan((5, 5), (100, 100), [Obstacle((50, 50), 5.0)], bounds=(105, 105))
"""

from terramj.planning.cost import PlanningProblem
from terramj.planning.planner import METHODS, PlanningError, PlanResult, plan, replan
from terramj.world.obstacles import EntrapmentRegion, Obstacle

__all__ = [
    "plan",
    "replan",
    "Obstacle",
    "EntrapmentRegion",
    "PlanResult",
    "PlanningError",
    "PlanningProblem",
    "METHODS",
]
