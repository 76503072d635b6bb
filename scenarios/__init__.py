"""Scenarios: the model of a drive-by experiment, presets, files, runs, studies and the CLI.

>>> import scenarios
>>> sc = scenarios.paper("C", seed=1)          # paper Tables 2-3
>>> run = scenarios.run(sc, engine="reference")
>>> run.metrics["err2"]
"""

from .model import GRAVITY, Bridge, Pass, Physics, Scenario, Sensor, Vehicle, paper
from .roughness import ISO_CLASSES, ISO_GD_N0, Roughness, iso_class_limits
from .files import from_dict, load, save
from .runs import Run, run  # noqa: E402

__all__ = ["Bridge", "Vehicle", "Pass", "Sensor", "Physics", "Scenario", "Roughness", "paper",
           "run", "Run", "load", "save", "from_dict", "ISO_CLASSES", "ISO_GD_N0",
           "iso_class_limits", "GRAVITY"]
