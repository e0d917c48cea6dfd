"""The registry of experiments, with every scenario module imported so that it registers."""

from dualservo.experiments import pour, wok  # noqa: F401
from dualservo.experiments.scenario import SCENARIOS, Scenario

__all__ = ["SCENARIOS", "Scenario"]
