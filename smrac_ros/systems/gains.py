"""SMRAC's gains from a scenario's ``controller.*`` keys, for any system.

Every shipped system's ``build`` takes them from here.
"""

from __future__ import annotations

import numpy as np

from smrac_ros.core import SmracGains
from smrac_ros.errors import ScenarioError

GAIN_KEYS = ("controller.law", "controller.Am_diag", "controller.lam", "controller.R_diag", "controller.Gamma1_diag",
             "controller.Gamma2_diag", "controller.nu", "controller.dead_zone", "controller.adapt", "controller.b_floor",
             "controller.propagate_inverse", "controller.hedge", "controller.e_mod", "controller.normalize",
             "controller.box_fraction", "controller.filter_bandwidth_rad_s")


def scenario_key(sc, keys) -> tuple:
    """The values of ``keys`` as a hashable tuple (lists as tuples): a cache key."""
    return tuple(tuple(v) if isinstance(v, list) else v for v in (sc[k] for k in keys))


def gains(sc, cache=None) -> SmracGains:
    """SmracGains from the controller.* keys (errors re-raised naming the scenario key).

    ``cache``: an optional dict keeping the gains of each distinct set of controller keys
    (SmracGains is immutable; its construction solves the Lyapunov equation and checks it).
    """
    if cache is not None:
        key = ("gains",) + scenario_key(sc, GAIN_KEYS)
        if key not in cache:
            cache[key] = gains(sc)
        return cache[key]
    floor = sc["controller.b_floor"]
    try:
        return SmracGains(np.diag(sc["controller.Am_diag"]), sc["controller.lam"], np.diag(sc["controller.R_diag"]),
                          np.diag(sc["controller.Gamma1_diag"]), np.diag(sc["controller.Gamma2_diag"]),
                          nu=sc["controller.nu"], dead_zone=np.array(sc["controller.dead_zone"]),
                          adapt=sc["controller.adapt"] and sc["controller.law"] != "dynamic_inversion", b_floor=floor if floor > 0 else None,
                          propagate_inverse=sc["controller.propagate_inverse"], hedge=sc["controller.hedge"],
                          e_mod=sc["controller.e_mod"], normalize=sc["controller.normalize"],
                          box_fraction=sc["controller.box_fraction"] or None,
                          filter_bandwidth=sc["controller.filter_bandwidth_rad_s"])
    except ValueError as exc:
        raise ScenarioError(f"controller.{exc}") from None
