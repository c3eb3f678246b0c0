"""Where a system is found: the shipped ones by name, a user's by ``system.module``, both loaded the same
way (an entry point ``package.module:factory`` whose factory returns a :class:`~smrac_ros.systems.System`),
so no module of the stack imports a system."""

from __future__ import annotations

import importlib
from dataclasses import replace
from typing import Dict, Optional

from smrac_ros.errors import ScenarioError, SetupError
from smrac_ros.systems.class_laws import with_class_law
from smrac_ros.systems.hardware import equip
from smrac_ros.systems.loop import run_system
from smrac_ros.systems.system import RunObjects, RunRecord, System, SystemPluginError


# the shipped systems: ``system.name`` -> the entry point of its System, loaded as a user's plug-in is
SHIPPED: Dict[str, str] = {"aircraft": "smrac_ros.aircraft.system:system",
                           "spacecraft": "smrac_ros.spacecraft.simulate:system"}
_LOADED: Dict[str, System] = {}


def shipped(name: str) -> System:
    """The shipped system called ``name`` (loaded once)."""
    if name not in _LOADED:
        _LOADED[name] = load_module_system(SHIPPED[name])
    return _LOADED[name]


def load_module_system(spec: str) -> System:
    """The system of ``system.module: package.module:factory`` (``SystemPluginError`` naming what fails)."""
    if ":" not in spec:
        raise SystemPluginError(f"system.module: expected 'package.module:factory', got {spec!r}")
    mod_name, attr = spec.split(":", 1)
    try:
        module = importlib.import_module(mod_name)
    except ImportError as exc:
        raise SystemPluginError(f"system.module: cannot import {mod_name!r} ({exc})") from None
    factory = getattr(module, attr, None)
    if not callable(factory):
        raise SystemPluginError(f"system.module: {mod_name} has no callable {attr!r}")
    try:
        system = factory()
    except Exception as exc:            # a user's code: whatever it raises becomes one line naming it
        raise SystemPluginError(f"system.module: {spec}() failed: {type(exc).__name__}: {exc}") from None
    if not isinstance(system, System):
        raise SystemPluginError(f"system.module: {spec} returned {type(system).__name__}, not a smrac_ros.systems.System")
    for f in system.fields:           # a shipped system's keys are checked against the class's by the scenario
        if spec not in SHIPPED.values() and not f.key.startswith(system.name + "."):
            raise SystemPluginError(f"system.module: {spec}: its key {f.key!r} must start with {system.name + '.'!r}")
    if system.hardware not in ("class", "own"):
        raise SystemPluginError(f"system.module: {spec}: hardware must be 'class' or 'own', got {system.hardware!r}")
    return replace(system, build=_guarded(system, spec))


def _guarded(system: System, spec: str):
    """The system's ``build``, with the class's hardware around its objects (``hardware.equip``, unless
    the system has its own) and whatever its own code raises turned into one line naming the system and
    the error (the tools print it and exit 2), but a ``ScenarioError`` (which names its key) and a
    ``SetupError`` (the machine's, exit 1)."""
    build, name = system.build, system.name
    if getattr(build, "guarded", False):
        return build

    def guarded_build(sc):
        try:
            objects = build(sc)
        except (ScenarioError, SetupError):
            raise
        except Exception as exc:              # the system's code: one line, not a traceback
            raise SystemPluginError(f"system {name} ({spec}): build failed: {type(exc).__name__}: {exc}") from None
        return equip(system, sc, with_class_law(system, sc, objects)) if system.hardware == "class" else objects
    guarded_build.guarded = True
    return guarded_build


def system_of(sc) -> System:
    """The system a scenario flies, configured for it (``system.module`` wins over ``system.name``)."""
    if sc["system.module"]:
        return load_module_system(sc["system.module"]).for_scenario(sc)
    if sc["system.name"] not in SHIPPED:
        raise SystemPluginError(f"system.name: {sc['system.name']!r} is not a shipped system ({', '.join(SHIPPED)}); "
                                "a system of your own is named by system.module")
    return shipped(sc["system.name"]).for_scenario(sc)


def run_sampled(sc, objects: Optional[RunObjects] = None) -> RunRecord:
    """Run the scenario's system (``system_of(sc)``) in the sampled-data loop (:func:`run_system`)."""
    return run_system(system_of(sc), sc, objects)
