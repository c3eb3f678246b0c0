"""The airplane as a member of the class: its :class:`~smrac_ros.systems.System`, registered and loaded
as every other system is (``smrac_ros.systems.registry.SHIPPED``).

The class's loop sees x = (sigma, omega) = (phi, theta, psi, p, q, r), eta = (alpha, beta) and the
input the three surfaces [rad] (``smrac_ros.aircraft.adapters``); its campaigns report what
``smrac_ros.aircraft.campaign`` says, its runs what ``smrac_ros.aircraft.report`` does.
"""

from __future__ import annotations

from smrac_ros.aircraft import campaign, keys
from smrac_ros.aircraft import model as ac
from smrac_ros.aircraft.adapters import air_data, attitude_error_deg, describe, run_objects
from smrac_ros.aircraft.maneuver import ReferenceSample
from smrac_ros.systems.system import System


def _configure(system: System, sc) -> System:
    from dataclasses import replace
    return replace(system, departure=sc["scenario.departure_deg"])


def _report():
    """smrac_ros.aircraft.report (the maneuver's phases, the paper's figures), imported when a report is made."""
    from smrac_ros.aircraft import report
    return report


SYSTEM = System(name="aircraft", sigma_labels=ac.STATE_LABELS[0:3], omega_labels=ac.STATE_LABELS[3:6],
                eta_labels=ac.STATE_LABELS[6:8], units={"sigma": "rad", "omega": "rad/s", "eta": "rad", "input": "rad"},
                input_name="surfaces", input_labels=ac.SURFACE_LABELS,
                reference_extra=tuple(f"u_r_{s}" for s in ac.SURFACE_LABELS) + ("alpha_r", "beta_r"),
                build=run_objects, error=attitude_error_deg,
                error_unit="deg", fields=keys.FIELDS, reads=keys.READS, configure=_configure, describe=describe,
                write_report=lambda *a: _report().write_records(*a), print_summary=lambda *a: _report().print_summary(*a),
                metric_keys=campaign.METRIC_KEYS, laws=keys.LAWS, backends=keys.BACKENDS,
                backend_defaults=keys.BACKEND_DEFAULTS, check_scenario=keys.check, uncertainty=keys.UNCERTAINTY,
                rank_by="all.attitude.peak",
                run_members=campaign.run_members,
                compare_columns=campaign.COMPARE_COLUMNS, compare_markdown=campaign.compare_markdown,
                fault_cases=campaign.FAULT_CASES, fault_metric="after_fault.attitude.peak",
                compare_plots=campaign.COMPARE_PLOTS, trace_label="|attitude error| per axis [deg]",
                summary_metrics=campaign.SUMMARY_METRICS,
                frames={"sigma": "world_euler", "omega": "body_stability", "omega_dot": "body_stability"},
                applied_prefix="surface_", state_vectors=(("air_data", "air_data"),), state_vector_values=air_data,
                reference_sample=ReferenceSample.from_vector, hardware="own",
                reference_key=lambda sc: _reference_key(sc), errors=lambda X, R: _errors(X, R),
                stack_plants=lambda plants: _stack_plants(plants))


def _reference_key(sc):
    from smrac_ros.aircraft.build import reference_key      # the build's (its module builds the airframe)
    return reference_key(sc)


def _stack_plants(plants):
    """The structured airframes as one (``batched.AircraftPlants``; its module steps them)."""
    from smrac_ros.aircraft.batched import AircraftPlants
    return AircraftPlants.of(plants)


def _errors(X, R):
    """``attitude_error_deg`` of every member: the largest Euler-angle error [deg]."""
    import numpy as np
    return np.degrees(np.max(np.abs(X[:, 0:3] - R[:, 0:3]), axis=1))


def system() -> System:
    """The airplane as the registry loads it (``smrac_ros.systems.registry.SHIPPED``)."""
    return SYSTEM
