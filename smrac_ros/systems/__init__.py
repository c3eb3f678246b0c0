"""The members of the class as systems: what the stack needs to know of one, and where it is found.

A system is a :class:`System`: its labels and units (sigma, omega, eta, the input), its own scenario
keys (``fields``, each under ``<name>.``) and the class's keys it reads (``reads``), and the three
things a run is made of, built from a scenario (``build``): the plant, the reference generator and
the law, with the sensors the law sees the plant through. :func:`run_system` flies any system in the
one sampled-data loop (:func:`run_sampled`: a scenario's own system), giving one
:class:`RunRecord`; ``metrics`` are the system's error definitions.

``system.name`` chooses a shipped system (``smrac_ros.systems.registry.SHIPPED``); a user's own
system is a Python entry point named in the scenario, ``system.module: package.module:factory``, whose
factory returns a ``System``. Both are loaded the same way (:mod:`smrac_ros.systems.registry`), and
nothing here imports a system.
"""

from smrac_ros.systems.class_parts import ClassController, ClassPlant
from smrac_ros.systems.loop import run_system, within_control
from smrac_ros.systems.registry import SHIPPED, load_module_system, run_sampled, shipped, system_of
from smrac_ros.systems.system import (ClassSample, PlantFailure, RunObjects, RunRecord, System, SystemPluginError,
                                     metrics)

__all__ = ["ClassController", "ClassPlant", "ClassSample", "PlantFailure", "RunObjects", "RunRecord", "SHIPPED", "System",
           "SystemPluginError", "load_module_system", "metrics", "run_sampled", "run_system",
           "shipped", "system_of", "within_control"]
