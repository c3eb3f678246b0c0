"""The practitioners' laws over the class, for every system of the class's hardware: INDI, the
incremental SMRAC and L1 on SMRAC's outer loop (:class:`ClassIndi`, :class:`ClassIncrementalSmrac`,
:class:`ClassL1`), built from the system's own SMRAC law (its
structured model, gains, known A_0 and B_0 and input limits), so no system writes them again.

**INDI** (incremental nonlinear dynamic inversion; Sieberling, Chu and Mulder, JGCD 2010; Smeur,
Chu and de Croon, JGCD 2016): the plant's own response replaces the model terms,

    u_k = u_f + B_0^-1 (nu_k - omega_dot_f),

with nu SMRAC's desired angular acceleration (``smrac_ros.core.desired_acceleration``: y' = A_m y),
omega_dot_f the derivative of the measured omega through a second-order low-pass filter
(``controller.indi_filter_rad_s``, ``controller.indi_filter_damping``) and u_f the measured actuator
positions through the same filter (synchronised, so both lag alike).

**L1**: see :class:`ClassL1`.

A system's own needs come in through hooks, not through laws of its own: the MRP set the law takes of
the measured attitude (``sigma_of``: the spacecraft's), a reference modified by the measured state
(``reference_rates``: the aircraft's alpha/beta loop), the reference's own input to start the first
increment from (``ref.u_r``: the aircraft's trim), and a model of the actuators for a system without
position sensors (``input_model``).
"""

from __future__ import annotations

import math
from dataclasses import replace
from types import SimpleNamespace
from typing import Sequence, Tuple

import numpy as np

from smrac_ros.core import desired_acceleration
from smrac_ros.core.composite import FilteredRls, SecondOrderFilter
from smrac_ros.core.law import _sigma_min3, _solve3
from smrac_ros.errors import ScenarioError
from smrac_ros.systems.hardware import actuated_input
from smrac_ros.systems.system import law_diagnostic_labels

LAW_KEYS = ("controller.indi_filter_rad_s", "controller.indi_filter_damping", "controller.indi_inputs",
            "controller.l1_bandwidth_rad_s",
            "controller.l1_predictor_pole_rad_s", "controller.l1_predictor_input", "controller.rls_filter_rad_s",
            "controller.rls_forgetting", "controller.rls_prior_fraction", "controller.rls_box_fraction")
# the controller.law values the class gives every system of its hardware
CLASS_LAWS = ("indi", "l1", "incremental_smrac")


class FixedEstimates:
    """What the node and the records read of a law's model when the law learns none (INDI, L1).

    The same attributes as :class:`smrac_ros.core.SmracController` offers for them: A_hat and
    B_hat (the known model, constant), the saturation and projection flags, sigma_min(B_hat).
    """

    def __init__(self, A_0: np.ndarray, B_0: np.ndarray, law: str) -> None:
        self.A_hat, self.B_hat = A_0.copy(), B_0.copy()
        self.law = law
        self.gains = SimpleNamespace(adapt=False)        # what /diagnostics reports as "adaptation"
        self.learns = False                              # set by a law that learns its model: adapt may change
        self.saturated = np.zeros(B_0.shape[1], dtype=bool)
        self.projection_active = False
        self.dead_zone_active = False
        self._sigma_min = self._singular(self.B_hat)

    @staticmethod
    def _singular(B) -> float:
        return _sigma_min3(B) if B.shape == (3, 3) else float(np.linalg.svd(B, compute_uv=False)[-1])

    def min_singular_value_B_hat(self) -> float:
        return self._sigma_min

    def set(self, A_hat: np.ndarray, B_hat: np.ndarray) -> None:
        """A law that learns its model (the aircraft's incremental SMRAC) sets it here."""
        self.A_hat, self.B_hat = A_hat, B_hat
        self._sigma_min = self._singular(B_hat)

    def retune(self, **changes) -> None:
        """A law that learns its model may switch the learning (``adapt``); no law here has other gains."""
        others = sorted(set(changes) - ({"adapt"} if self.learns else set()))
        if others:
            raise ValueError(f"law {self.law} has no adaptation gains to change ({', '.join(others)})")
        if "adapt" in changes:
            self.gains.adapt = bool(changes["adapt"])


def _solve(B: np.ndarray, v: np.ndarray) -> np.ndarray:
    """B^-1 v: by the adjugate for 3 x 3 (``core.law._solve3``, what SMRAC's law takes), else numpy's."""
    return _solve3(B, v) if B.shape == (3, 3) else np.linalg.solve(B, v)


class _ClassOuterLoop:
    """What the class's laws share: the system's SMRAC law's model and outer loop (y, nu), its known
    A_0, B_0 and input limits, the estimates the node reads, and the class's diagnostics.

    Parameters
    ----------
    smrac : SmracController
        The system's own SMRAC law: its model, A_m, lambda and P, its known A_0, B_0 and input limits.
    sigma_of : callable, optional
        ``sigma_of(x, ref) -> sigma`` the law takes of the measured state (the spacecraft's MRP set
        nearest the reference); default ``x[:n]``.
    reference_rates : callable, optional
        ``reference_rates(x, eta, ref) -> (omega_r, omega_r_dot)``: the rates the outer loop tracks, when
        the system modifies the reference's (the aircraft's alpha/beta loop); default the reference's own.
    labels : (omega labels, input labels), optional
        The names of the diagnostics' columns (``diagnostic_labels``).
    """

    law = ""

    def __init__(self, smrac, sigma_of=None, reference_rates=None, labels=None) -> None:
        self.model, self.n = smrac.model, smrac.B_0.shape[0]
        self._Am, self._lam, self._P = smrac.gains.Am, smrac.gains.lam, smrac.gains.P
        self.A_0, self.B_0 = smrac.A_0.copy(), smrac.B_0.copy()
        self._lo, self._hi = smrac._u_lo.copy(), smrac._u_hi.copy()
        self.estimates = FixedEstimates(self.A_0, self.B_0, self.law)
        self._sigma_of = sigma_of or (lambda x, ref: x[:self.n])
        self._reference_rates = reference_rates
        numbered = tuple(str(i + 1) for i in range(self.n))
        self._omega_labels, self._input_labels = labels or (numbered, numbered)
        self.y = np.zeros(self.n)

    @property
    def diagnostic_labels(self) -> Tuple[str, ...]:
        """The class's (``systems.system.law_diagnostic_labels``), then the law's own signals."""
        return law_diagnostic_labels(self._omega_labels, self._input_labels) + self._own_labels()

    def _own_labels(self) -> Tuple[str, ...]:
        return ()

    def _nu(self, x, eta, ref):
        """(sigma as the law takes it, omega, nu): SMRAC's desired acceleration, y' = A_m y."""
        n = self.n
        sigma, omega = self._sigma_of(x, ref), x[n:2 * n]
        omega_r, omega_r_dot = (ref.omega_r, ref.omega_r_dot) if self._reference_rates is None else \
            self._reference_rates(x, eta, ref)
        _J, self.y, nu = desired_acceleration(self.model, self._Am, self._lam, sigma, omega, ref.sigma_r,
                                              omega_r, omega_r_dot)
        return sigma, omega, nu

    def _limit(self, u) -> np.ndarray:
        clipped = np.minimum(np.maximum(u, self._lo), self._hi)
        self.estimates.saturated = clipped != u
        return clipped

    def limit_inputs(self, u_min, u_max) -> None:
        """Narrow the input limits where ``u_min``, ``u_max`` are tighter (the scenario's actuators)."""
        self._lo, self._hi = np.maximum(self._lo, u_min), np.minimum(self._hi, u_max)

    def diagnostics(self) -> np.ndarray:
        """The class's diagnostics (``System.diagnostic_labels``): y, y^T P y, the dead-zone and projection
        flags (no dead zone; the projection: the incremental SMRAC's box), saturation per input,
        sigma_min(B_hat); then the law's own signals."""
        y, e = self.y, self.estimates
        return np.array(y.tolist() + [float(y.dot(self._P).dot(y)), 0.0, float(e.projection_active)]
                        + [float(s) for s in e.saturated.tolist()] + [e.min_singular_value_B_hat()]
                        + self._own_signals())

    def _own_signals(self) -> list:
        return []


class ClassIndi(_ClassOuterLoop):
    """INDI on SMRAC's outer loop for any member of the class (see the module docstring).

    Parameters
    ----------
    smrac, sigma_of, reference_rates, labels :
        As :class:`_ClassOuterLoop`.
    sample_time : float
    filter_bandwidth, filter_damping : float
        The synchronised second-order filters on omega and the actuator positions.
    input_model : ActuatedInput, optional
        The law's own copy of the actuators (``smrac_ros.systems.actuators.ActuatedInput``), driven by its
        commands: the positions u_f filters come from it instead of the sensors (an airplane without
        surface sensors).
    """

    law = "indi"

    def __init__(self, smrac, sample_time: float, filter_bandwidth: float = 160.0, filter_damping: float = 0.7,
                 sigma_of=None, reference_rates=None, labels=None, input_model=None) -> None:
        super().__init__(smrac, sigma_of, reference_rates, labels)
        self._rates = SecondOrderFilter(filter_bandwidth, filter_damping, sample_time, self.n)
        self._inputs = SecondOrderFilter(filter_bandwidth, filter_damping, sample_time, self.n)
        self._input_model = input_model
        self.inputs_source = "measured" if input_model is None else "model"
        self._omega, self._u_f, self._first = None, None, True
        self._nu_k, self._omega_dot_f = np.zeros(self.n), np.zeros(self.n)

    def command(self, x, eta, ref) -> np.ndarray:
        """The input for the measured ``x`` (sigma, omega), ``eta`` and the reference sample ``ref``.

        The increment builds on the filtered positions u_f; before there are any, on the reference's own
        input when it carries one (``ref.u_r``: the aircraft's trim), else on the model's inversion."""
        sigma, omega, nu = self._nu(x, eta, ref)
        self._omega, self._sigma, self._eta, self._nu_k = omega, sigma, eta, nu
        self._omega_dot_f = self._rates.peek()[1] if self._rates._started else np.zeros(self.n)
        u_f = self._u_f if self._u_f is not None else getattr(ref, "u_r", None)
        if u_f is None:
            u = _solve(self.B_0, nu - self.A_0.dot(self.model.g(sigma, omega, eta)) - self.model.H(sigma, omega, eta))
        else:
            u = u_f + _solve(self.estimates.B_hat, nu - self._omega_dot_f)    # INDI: B_0; incremental: B_hat
        return self._limit(u)

    def _positions(self, u, applied) -> np.ndarray:
        """The actuator positions at this step: the sensors' (or the law's own actuator model's, before this
        period); the command on the first step (the actuators start on it)."""
        if self._first:
            return np.asarray(u, dtype=float)
        if self._input_model is not None:
            return self._input_model.positions
        return np.asarray(u if applied is None else applied, dtype=float)

    def step_estimates(self, dt: float, u, applied=None) -> None:
        """Advance the filters by one period with this step's omega and actuator positions."""
        positions = self._positions(u, applied)
        if self._input_model is not None:
            self._input_model.actuate(u, dt)       # what the actuators do over the coming period
        self._first = False
        self._rates.update(self._omega)
        self._inputs.update(positions)
        self._u_f = self._inputs.peek()[0]

    def _own_labels(self) -> Tuple[str, ...]:
        return (tuple(f"nu_{w}" for w in self._omega_labels) + tuple(f"omega_dot_f_{w}" for w in self._omega_labels)
                + tuple(f"delta_f_{u}" for u in self._input_labels))

    def _own_signals(self) -> list:
        u_f = self._u_f if self._u_f is not None else np.zeros(self.n)
        return self._nu_k.tolist() + self._omega_dot_f.tolist() + u_f.tolist()

    def reset_estimates(self) -> None:
        """Nothing learned to forget but the filters' states (the actuators are where they are: no first step)."""
        self._rates._started = self._inputs._started = False
        self._u_f = None


class ClassIncrementalSmrac(ClassIndi):
    """SMRAC's structured outer loop and model, INDI's inner law, and B_hat learned from the plant.

    u = u_f + B_hat^-1 (nu - omega_dot_f), B_hat the B of a :class:`smrac_ros.core.composite.FilteredRls`
    on the structured model (omega_dot_f - H_f = A g_f + B u_f + d; the entries learned are the SMRAC
    law's masks, or the known model's nonzero ones), clipped to B_0 +- ``box_fraction`` abs(B_0).
    A_hat and d_hat are learned alongside and recorded; they serve no command. With the SMRAC law's
    ``adapt`` off (``controller.adapt: false``) the estimator takes no sample and B_hat stays B_0: INDI
    on the known model, step for step.

    Parameters
    ----------
    smrac, sample_time, filter_bandwidth, filter_damping, sigma_of, reference_rates, labels, input_model :
        As :class:`ClassIndi`.
    rls_filter_bandwidth, forgetting, prior_fraction : float
        The estimator's filter F(s) [rad/s], forgetting factor per sample, and how far (a fraction of
        each entry) the known model is taken to be off.
    box_fraction : float
    """

    law = "incremental_smrac"

    def __init__(self, smrac, sample_time: float, filter_bandwidth: float = 160.0, filter_damping: float = 0.7,
                 sigma_of=None, reference_rates=None, labels=None, input_model=None, *,
                 rls_filter_bandwidth: float = 10.0, forgetting: float = 0.999, prior_fraction: float = 0.3,
                 box_fraction: float = 0.8) -> None:
        super().__init__(smrac, sample_time, filter_bandwidth, filter_damping, sigma_of, reference_rates, labels,
                         input_model)
        # the structure: the SMRAC law's masks, else the known model's nonzero entries (d is learned apart)
        masks = [M != 0 if mask is None else mask for M, mask in ((self.A_0, smrac.A_mask), (self.B_0, smrac.B_mask))]
        self._rls_args = (self.A_0, self.B_0, *masks, sample_time, rls_filter_bandwidth, forgetting, prior_fraction)
        self.rls = FilteredRls(*self._rls_args)
        half = float(box_fraction) * np.abs(self.B_0)
        self._B_lo, self._B_hi = self.B_0 - half, self.B_0 + half
        self.estimates.gains = SimpleNamespace(adapt=bool(smrac.gains.adapt))
        self.estimates.learns = True

    def step_estimates(self, dt: float, u, applied=None) -> None:
        """One estimator sample on this step's measurements and actuator positions, then INDI's filters."""
        if self.estimates.gains.adapt:
            omega = self._omega
            self.rls.update(omega, self.model.g(self._sigma, omega, self._eta), self.model.H(self._sigma, omega, self._eta),
                            self._positions(u, applied))
        super().step_estimates(dt, u, applied)
        B_new = np.minimum(np.maximum(self.rls.B_hat, self._B_lo), self._B_hi)
        self.estimates.projection_active = bool((B_new != self.rls.B_hat).any())
        self.estimates.set(self.rls.A_hat.copy(), B_new)

    def _own_labels(self) -> Tuple[str, ...]:
        return super()._own_labels() + tuple(f"d_hat_{w}" for w in self._omega_labels)

    def _own_signals(self) -> list:
        return super()._own_signals() + self.rls.d_hat.tolist()

    def reset_estimates(self) -> None:
        """Back to the known model: the estimator restarts from its prior, the filters from rest."""
        super().reset_estimates()
        self.rls = FilteredRls(*self._rls_args)
        self.estimates.set(self.A_0.copy(), self.B_0.copy())


class ClassL1(_ClassOuterLoop):
    """L1 adaptive augmentation of dynamic inversion on SMRAC's outer loop, for any member of the class.

    u = B_0^-1 (nu - A_0 g - H - eta_f), eta_f = C(s) sigma_hat with C(s) = w_c / (s + w_c), and the
    piecewise-constant adaptation sigma_hat = -e^(-a T) / Phi(T) (omega_hat - omega), Phi(T) = a^-1 (1 - e^(-a T)),
    of the predictor omega_hat' = -a (omega_hat - omega) + A_0 g + B_0 u_p + H + sigma_hat (Hovakimyan and
    Cao, 2010), with u_p the measured actuator positions (``predictor_input`` "measured") or the command.
    With a constant uncertainty sigma it settles at sigma_hat = e^(-a T) sigma, so a T must be small.

    Parameters
    ----------
    smrac, sigma_of, reference_rates, labels : as :class:`_ClassOuterLoop`.
    sample_time : float
        T, the adaptation's piecewise-constant interval [s].
    bandwidth, predictor_pole : float
        w_c and a [rad/s].
    predictor_input : {"measured", "command"}
    """

    law = "l1"

    def __init__(self, smrac, sample_time: float, bandwidth: float = 40.0, predictor_pole: float = 3.0,
                 predictor_input: str = "measured", sigma_of=None, reference_rates=None, labels=None) -> None:
        super().__init__(smrac, sigma_of, reference_rates, labels)
        if predictor_input not in ("measured", "command"):
            raise ValueError(f"predictor_input: 'measured' or 'command', got {predictor_input!r}")
        T, a = float(sample_time), float(predictor_pole)
        self.a, self.predictor_input = a, predictor_input
        self._decay = math.exp(-a * T)
        self.Phi = (1.0 - self._decay) / a                       # Phi(T) = a^-1 (1 - e^(-a T))
        self._adapt_gain = -self._decay / self.Phi                 # sigma_hat = gain * omega_tilde
        self._eta_decay = math.exp(-float(bandwidth) * T)          # C(s), exact for a held sigma_hat
        self.reset_estimates()

    def command(self, x, eta, ref) -> np.ndarray:
        sigma, omega, nu = self._nu(x, eta, ref)
        if self.omega_hat is None:
            self.omega_hat = np.array(omega, dtype=float)
        self.omega_tilde = self.omega_hat - omega
        self.sigma_hat = self._adapt_gain * self.omega_tilde                                    # piecewise-constant law
        self.eta_f = self._eta_decay * self.eta_f + (1.0 - self._eta_decay) * self.sigma_hat   # C(s)
        g, H = self.model.g(sigma, omega, eta), self.model.H(sigma, omega, eta)
        self._omega, self._g, self._H = np.array(omega, dtype=float), g, H
        return self._limit(_solve(self.B_0, nu - self.A_0.dot(g) - H - self.eta_f))

    def step_estimates(self, dt: float, u, applied=None) -> None:
        """The predictor over the period, exact for its linear part with its inputs held (the command on the
        first step: the actuators start on it)."""
        u_p = np.asarray(u if (self._first or applied is None or self.predictor_input == "command") else applied,
                         dtype=float)
        self._first = False
        f = self.A_0.dot(self._g) + self.B_0.dot(u_p) + self._H + self.sigma_hat
        self.omega_hat = self._decay * self.omega_hat + (1.0 - self._decay) * (self._omega + f / self.a)

    def _own_labels(self) -> Tuple[str, ...]:
        w = self._omega_labels
        return tuple(f"sigma_hat_{v}" for v in w) + tuple(f"eta_{v}" for v in w) + tuple(f"omega_tilde_{v}" for v in w)

    def _own_signals(self) -> list:
        return self.sigma_hat.tolist() + self.eta_f.tolist() + self.omega_tilde.tolist()

    def reset_estimates(self) -> None:
        """The predictor starts again on the next measurement."""
        self.omega_hat, self._first = None, True
        self.sigma_hat, self.eta_f, self.omega_tilde = np.zeros(self.n), np.zeros(self.n), np.zeros(self.n)


def with_class_law(system, sc, objects):
    """``objects`` flying ``controller.law`` when it is one of the class's (``CLASS_LAWS``), built from the
    system's own SMRAC law (:func:`class_law`); as they are otherwise."""
    law = sc["controller.law"]
    if law not in CLASS_LAWS:
        return objects
    smrac = getattr(objects.controller, "estimates", None)
    if not hasattr(smrac, "gains") or not hasattr(smrac, "_u_lo"):
        raise ScenarioError(f"controller.law: {law}: system {system.name}'s build gives no SMRAC law to build it on")
    input_model = None
    if sc["controller.indi_inputs"] == "model" and law != "l1":      # the law's own copy of the scenario's actuators
        input_model = actuated_input(system, sc)
    ctrl = class_law(sc, smrac, (system.omega_labels, system.input_labels),
                     sigma_of=getattr(objects.controller, "measured_sigma", None), input_model=input_model)
    return replace(objects, controller=ctrl)


def class_law(sc, smrac, labels, sigma_of=None, reference_rates=None, input_model=None):
    """The class's law of ``controller.law`` (one of ``CLASS_LAWS``) on the SMRAC law ``smrac``, with the
    scenario's filter and estimator keys (``LAW_KEYS``); the hooks as :class:`_ClassOuterLoop`'s and
    :class:`ClassIndi`'s."""
    law, dt = sc["controller.law"], sc.dt_ns * 1e-9
    hooks = dict(sigma_of=sigma_of, reference_rates=reference_rates, labels=labels)
    if law == "l1":
        return ClassL1(smrac, dt, sc["controller.l1_bandwidth_rad_s"], sc["controller.l1_predictor_pole_rad_s"],
                       sc["controller.l1_predictor_input"], **hooks)
    filters = (smrac, dt, sc["controller.indi_filter_rad_s"], sc["controller.indi_filter_damping"])
    if law == "indi":
        return ClassIndi(*filters, **hooks, input_model=input_model)
    return ClassIncrementalSmrac(*filters, **hooks, input_model=input_model,
                                 rls_filter_bandwidth=sc["controller.rls_filter_rad_s"],
                                 forgetting=sc["controller.rls_forgetting"],
                                 prior_fraction=sc["controller.rls_prior_fraction"],
                                 box_fraction=sc["controller.rls_box_fraction"])


def law_choices(system) -> Sequence[str]:
    """The ``controller.law`` values ``system`` flies: its own ``laws`` and, on the class's hardware, the class's."""
    return tuple(system.laws) + tuple(l for l in CLASS_LAWS if system.hardware == "class" and l not in system.laws)
