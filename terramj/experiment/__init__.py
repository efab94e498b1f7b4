"""The closed loop (docs/model.md R1-R4, Q1-Q6): its configuration (:mod:`.config`), the
schedule that yields, re-times and re-plans (:mod:`.schedule`), the loop itself
(:mod:`.loop`), its log (:mod:`.recorder`), the metrics (:mod:`.metrics`) and the
``terramj run`` job that writes a run's outputs (:mod:`.job`)."""

from terramj.experiment.config import ExperimentConfig, ExperimentResult
from terramj.experiment.loop import run_experiment
from terramj.experiment.metrics import metrics

__all__ = ["ExperimentConfig", "ExperimentResult", "run_experiment", "metrics"]
