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

Each law is written once, over a leading member axis (its ``*_rows`` methods, arrays (N, ...)): a
campaign's batch steps N members through them at once (:func:`stack`), and one member, as the loop and
the nodes fly it (``command``, ``step_estimates``), is the batch of one.

A system's own needs come in through hooks, not through laws of its own: the attitude set the law takes
of the measured attitude (``sigma_of``, for a system whose set must be chosen nearest the reference), a
reference modified by the measured state (``reference_rates``), the reference's own input to start the
first increment from (``ref.u_r``: a system's trimmed start), and a model of the actuators for a system
without position sensors (``input_model``).
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Sequence, Tuple

import numpy as np

from smrac_ros.core import law_kernels
from smrac_ros.core.composite import FilteredRls, SecondOrderFilter, keep_rows, stack_rows
from smrac_ros.core.law import sigma_min, sigma_min_rows
from smrac_ros.core.model import stack_models
from smrac_ros.errors import ScenarioError
from smrac_ros.systems.hardware import actuated_input
from smrac_ros.systems.system import ClassSample, law_diagnostic_labels

LAW_KEYS = ("controller.indi_filter_rad_s", "controller.indi_filter_damping", "controller.indi_inputs",
            "controller.l1_bandwidth_rad_s",
            "controller.l1_predictor_pole_rad_s", "controller.l1_predictor_input", "controller.rls_filter_rad_s",
            "controller.rls_forgetting", "controller.rls_prior_fraction", "controller.rls_box_fraction",
            "controller.lms_gain", "controller.rls_indi_forgetting", "controller.lms_filter_rad_s",
            "controller.rls_indi_filter_rad_s")
# the controller.law values the class gives every system of its hardware
CLASS_LAWS = ("indi", "l1", "incremental_smrac", "adaptive_indi", "rls_indi")
# the keys that one law alone reads (``class_law``): a member of any other law flies the same whatever they hold
LAW_OWN_KEYS = {"l1": ("controller.l1_bandwidth_rad_s", "controller.l1_predictor_pole_rad_s",
                       "controller.l1_predictor_input"),
                "incremental_smrac": ("controller.rls_filter_rad_s", "controller.rls_forgetting"),
                "adaptive_indi": ("controller.lms_gain", "controller.lms_filter_rad_s"),
                "rls_indi": ("controller.rls_indi_forgetting", "controller.rls_indi_filter_rad_s")}


def _mv(M, v):
    """M[m] v[m] of every member."""
    return np.einsum("nij,nj->ni", M, v)


def stack(laws):
    """One law of the members of ``laws`` (each a class law of the same kind, usually of one member): their
    member-axis state (``ROWS``, and that of the filters and estimators in ``NESTED``) joined in order."""
    laws = list(laws)
    out = stack_rows(laws)
    out.members = [m for law in laws for m in law.members]
    out.model = stack_models(out.members)
    out.estimates = FixedEstimates(out)
    return out


def keep(law, rows) -> None:
    """Keep members ``rows`` of ``law`` only (a campaign's batch drops its departed members)."""
    keep_rows(law, rows)
    law.members = [law.members[i] for i in rows]
    law.model = law.model.keep(rows)


def _effectiveness_scale(B_0: np.ndarray) -> np.ndarray:
    """abs(B_0) of every entry (N, n, m), an entry with B_0 = 0 taking its row's largest: the size a free
    entry known as 0 is given (its box, the least squares' prior), where zero would hold it at 0."""
    return np.where(B_0 != 0, np.abs(B_0), np.abs(B_0).max(axis=-1, keepdims=True))


def _effectiveness_box(B_0: np.ndarray, fraction: float):
    """(B_lo, B_hi) = B_0 -+ ``fraction`` of :func:`_effectiveness_scale`: no nonzero entry changes sign."""
    half = float(fraction) * _effectiveness_scale(B_0)
    return B_0 - half, B_0 + half


class _Adaptation:
    """``estimates.gains`` of a class law: ``adapt`` is member 0's learning switch (a law that learns)."""

    def __init__(self, law) -> None:
        self._law = law

    @property
    def adapt(self) -> bool:
        return bool(self._law.adapt[0])

    @adapt.setter
    def adapt(self, value) -> None:
        self._law.adapt[0] = bool(value)


class FixedEstimates:
    """What the node and the records read of a class law's model (member 0's), as
    :class:`smrac_ros.core.SmracController` offers it: A_hat and B_hat (the known model, or the incremental
    SMRAC's learned one), the saturation and projection flags, sigma_min(B_hat), ``gains.adapt``."""

    dead_zone_active = False

    def __init__(self, law) -> None:
        self._law = law
        self.law = law.law
        self.gains = _Adaptation(law)
        self._sigma_min = (None, 0.0)            # (the B_hat it is of, sigma_min): INDI's never changes

    @property
    def A_hat(self) -> np.ndarray:
        return self._law.A_hat[0]

    @property
    def B_hat(self) -> np.ndarray:
        return self._law.B_hat[0]

    @property
    def saturated(self) -> np.ndarray:
        return self._law.saturated[0]

    @property
    def projection_active(self) -> bool:
        return bool(self._law.projection_active[0])

    def min_singular_value_B_hat(self) -> float:
        B = self._law.B_hat
        if self._sigma_min[0] is not B:
            self._sigma_min = (B, sigma_min(B[0]))
        return self._sigma_min[1]

    def retune(self, **changes) -> None:
        """A law that learns its model may switch the learning (``adapt``); no law here has other gains."""
        others = sorted(set(changes) - ({"adapt"} if self._law.learns else set()))
        if others:
            raise ValueError(f"law {self.law} has no adaptation gains to change ({', '.join(others)})")
        if "adapt" in changes:
            self.gains.adapt = changes["adapt"]


class _ClassOuterLoop:
    """What the class's laws share: the system's SMRAC law's model and outer loop (y, nu), its known
    A_0, B_0 and input limits, the estimates the node reads, and the class's diagnostics.

    Parameters
    ----------
    smrac : SmracController
        The system's own SMRAC law: its model, A_m, lambda and P, its known A_0, B_0 and input limits.
    sigma_of : callable, optional
        ``sigma_of(x, ref) -> sigma`` the law takes of the measured state (for a system whose attitude
        set must be chosen nearest the reference); default ``x[:n]``.
    reference_rates : callable, optional
        ``reference_rates(x, eta, ref) -> (omega_r, omega_r_dot)``: the rates the outer loop tracks, when
        the system modifies the reference's by the measured state; default the reference's own.
    labels : (omega labels, input labels), optional
        The names of the diagnostics' columns (``diagnostic_labels``).

    Every array attribute named in ``ROWS`` has the member first: A_0 (N, n, p), y (N, n), ...
    """

    law = ""
    learns = False
    ROWS = ("A_0", "B_0", "A_hat", "B_hat", "lo", "hi", "Am", "lam", "P", "adapt", "y", "saturated",
            "projection_active")

    def __init__(self, smrac, sigma_of=None, reference_rates=None, labels=None) -> None:
        L = smrac.law
        self.members, self.model = list(L.members), L.model
        self.n = L.B_0.shape[1]
        self.A_0, self.B_0 = L.A_0.copy(), L.B_0.copy()
        self.A_hat, self.B_hat = L.A_0.copy(), L.B_0.copy()
        self.lo, self.hi = L.lo.copy(), L.hi.copy()
        self.Am, self.lam, self.P = L.Am.copy(), L.lam.copy(), L.P.copy()
        self.adapt = L.adapt.copy() if self.learns else np.zeros(1, dtype=bool)
        self.y = np.zeros((1, self.n))
        self.saturated = np.zeros((1, self.n), dtype=bool)
        self.projection_active = np.zeros(1, dtype=bool)
        self.estimates = FixedEstimates(self)
        self._own_sigma_of = sigma_of is not None
        self._sigma_of = sigma_of or (lambda x, ref: x[:self.n])
        self._reference_rates = reference_rates
        numbered = tuple(str(i + 1) for i in range(self.n))
        self._omega_labels, self._input_labels = labels or (numbered, numbered)

    @property
    def diagnostic_labels(self) -> Tuple[str, ...]:
        """The class's (``systems.system.law_diagnostic_labels``), then the law's own signals."""
        return law_diagnostic_labels(self._omega_labels, self._input_labels) + self._own_labels()

    def _own_labels(self) -> Tuple[str, ...]:
        return ()

    # -- one member: the hooks, then the batch of one -------------------------------------------
    def command(self, x, eta, ref) -> np.ndarray:
        """The input for the measured ``x`` (sigma, omega), ``eta`` and the reference sample ``ref``."""
        n = self.n
        sigma, omega = self._sigma_of(x, ref), x[n:2 * n]
        omega_r, omega_r_dot = (ref.omega_r, ref.omega_r_dot) if self._reference_rates is None else \
            self._reference_rates(x, eta, ref)
        u_r = getattr(ref, "u_r", None)
        return self.command_rows(sigma[None], np.asarray(omega)[None], None if eta is None else np.asarray(eta)[None],
                                 np.asarray(ref.sigma_r)[None], np.asarray(omega_r)[None],
                                 np.asarray(omega_r_dot)[None], None if u_r is None else np.asarray(u_r)[None])[0]

    def diagnostics(self) -> np.ndarray:
        """The class's diagnostics (``System.diagnostic_labels``) of the last step: y, y^T P y, the dead-zone
        and projection flags (no dead zone; the projection: the incremental SMRAC's box), saturation per
        input, sigma_min(B_hat); then the law's own signals."""
        y, e = self.y[0], self.estimates
        return np.array(y.tolist() + [float(y.dot(self.P[0]).dot(y)), 0.0, float(e.projection_active)]
                        + [float(s) for s in e.saturated.tolist()] + [e.min_singular_value_B_hat()]
                        + [v for a in self.own_signal_rows() for v in a[0].tolist()])

    # -- every member ----------------------------------------------------------------------------
    def _outer_rows(self, sigma, omega, eta, sigma_r, omega_r, omega_r_dot):
        """(the model's terms, nu): SMRAC's desired acceleration, y' = A_m y, of every member."""
        T = self.model.law_terms(sigma, omega, eta, sigma_r, omega_r)
        self.y, nu = law_kernels.outer_loop(T.J_inv, T.J_r, T.J_dot, T.J_r_dot, T.sigma_dot, T.sigma_r_dot,
                                            sigma - sigma_r, omega, omega_r, omega_r_dot, self.Am, self.lam)
        return T, nu

    def _limit(self, u) -> np.ndarray:
        clipped = np.minimum(np.maximum(u, self.lo), self.hi)
        self.saturated = clipped != u
        return clipped

    def limit_inputs(self, u_min, u_max) -> None:
        """Narrow the input limits where ``u_min``, ``u_max`` are tighter (the scenario's actuators)."""
        self.lo, self.hi = np.maximum(self.lo, u_min), np.minimum(self.hi, u_max)

    def own_signal_rows(self) -> list:
        """The law's own diagnostics of every member: arrays (N, k), in ``_own_labels``' order."""
        return []

    @staticmethod
    def stack_rows(controllers) -> "ClassLawRows":
        """The members' laws as one, for the batch engine (``smrac_ros.systems.batch``)."""
        return ClassLawRows(controllers)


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
        commands: the positions u_f filters come from it instead of the sensors (a system without
        actuator position sensors). A batch of members computes these positions itself.
    """

    law = "indi"
    ROWS = _ClassOuterLoop.ROWS + ("u_f", "has_u_f", "first", "nu_k", "omega_dot_f", "omega_seen")
    NESTED = ("rates", "inputs")

    def __init__(self, smrac, sample_time: float, filter_bandwidth: float = 160.0, filter_damping: float = 0.7,
                 sigma_of=None, reference_rates=None, labels=None, input_model=None) -> None:
        super().__init__(smrac, sigma_of, reference_rates, labels)
        n = self.n
        self.rates = SecondOrderFilter(filter_bandwidth, filter_damping, sample_time, n)
        self.inputs = SecondOrderFilter(filter_bandwidth, filter_damping, sample_time, n)
        self._input_model = input_model
        self.u_f, self.has_u_f, self.first = np.zeros((1, n)), np.zeros(1, dtype=bool), np.ones(1, dtype=bool)
        self.nu_k, self.omega_dot_f, self.omega_seen = np.zeros((1, n)), np.zeros((1, n)), np.zeros((1, n))

    def command_rows(self, sigma, omega, eta, sigma_r, omega_r, omega_r_dot, u_r=None) -> np.ndarray:
        """u (N, n) of every member (each argument (N, ...); ``eta``, ``u_r`` may be None).

        The increment builds on the filtered positions u_f; before there are any, on the reference's own
        input when it carries one (``u_r``: a system's trimmed start), else on the model's inversion."""
        T, nu = self._outer_rows(sigma, omega, eta, sigma_r, omega_r, omega_r_dot)
        self._terms, self.omega_seen, self.nu_k = T, omega, nu
        self.omega_dot_f = np.where(self.rates.started[:, None], self.rates.z[:, 1], 0.0)
        u = law_kernels.solve_rows(self.B_hat, nu - self.omega_dot_f)       # INDI: B_0; incremental: B_hat
        if u_r is not None:
            u = np.where(self.has_u_f[:, None], self.u_f, u_r) + u
        else:
            u = self.u_f + u
            if not self.has_u_f.all():
                inverted = law_kernels.solve_rows(self.B_0, nu - _mv(self.A_0, T.g) - T.H)
                u = np.where(self.has_u_f[:, None], u, inverted)
        return self._limit(u)

    def step_estimates(self, dt: float, u, applied=None) -> None:
        """Advance the filters by one period with this step's omega and actuator positions: the sensors' (or
        the law's own actuator model's, before this period); the command on the first step (the actuators
        start on it)."""
        if self._input_model is not None and not self.first[0]:
            positions = self._input_model.positions
        else:
            positions = np.asarray(u if applied is None else applied, dtype=float)
        if self._input_model is not None:
            self._input_model.actuate(u, dt)       # what the actuators do over the coming period
        self.step_rows(np.asarray(u, dtype=float)[None], np.asarray(positions, dtype=float)[None])

    def step_rows(self, u, positions) -> np.ndarray:
        """Every member's filters over one period: this step's omega and actuator positions (N, n); returns
        the positions they took, the command on a member's first step (its actuators start on it)."""
        positions = np.where(self.first[:, None], u, positions)
        self.first = np.zeros_like(self.first)
        self.rates.update_rows(self.omega_seen)
        self.inputs.update_rows(positions)
        self.u_f = self.inputs.z[:, 0].copy()
        self.has_u_f = np.ones_like(self.has_u_f)
        return positions

    def _own_labels(self) -> Tuple[str, ...]:
        return (tuple(f"nu_{w}" for w in self._omega_labels) + tuple(f"omega_dot_f_{w}" for w in self._omega_labels)
                + tuple(f"delta_f_{u}" for u in self._input_labels))

    def own_signal_rows(self) -> list:
        return [self.nu_k, self.omega_dot_f, np.where(self.has_u_f[:, None], self.u_f, 0.0)]

    def reset_estimates(self) -> None:
        """Nothing learned to forget but the filters' states (the actuators are where they are: no first step)."""
        self.rates.started[:] = self.inputs.started[:] = False
        self.has_u_f[:] = False


class ClassIncrementalSmrac(ClassIndi):
    """SMRAC's structured outer loop and model, INDI's inner law, and B_hat learned from the plant.

    u = u_f + B_hat^-1 (nu - omega_dot_f), B_hat the B of a :class:`smrac_ros.core.composite.FilteredRls`
    on the structured model (omega_dot_f - H_f = A g_f + B u_f + d; the entries learned are the SMRAC
    law's masks, or the known model's nonzero ones), clipped to B_0 +- ``box_fraction`` abs(B_0) (a zero
    entry: its row's largest).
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
    learns = True
    ROWS = ClassIndi.ROWS + ("B_lo", "B_hi")
    NESTED = ClassIndi.NESTED + ("rls",)

    def __init__(self, smrac, sample_time: float, filter_bandwidth: float = 160.0, filter_damping: float = 0.7,
                 sigma_of=None, reference_rates=None, labels=None, input_model=None, *,
                 rls_filter_bandwidth: float = 10.0, forgetting: float = 0.999, prior_fraction: float = 0.3,
                 box_fraction: float = 0.8) -> None:
        super().__init__(smrac, sample_time, filter_bandwidth, filter_damping, sigma_of, reference_rates, labels,
                         input_model)
        # the structure: the SMRAC law's masks, else the known model's nonzero entries (d is learned apart)
        A_0, B_0 = self.A_0[0], self.B_0[0]
        masks = [M != 0 if mask is None else mask for M, mask in ((A_0, smrac.A_mask), (B_0, smrac.B_mask))]
        self.rls = FilteredRls(A_0, B_0, *masks, sample_time, rls_filter_bandwidth, forgetting, prior_fraction)
        self.B_lo, self.B_hi = _effectiveness_box(self.B_0, box_fraction)

    def step_rows(self, u, positions) -> None:
        """INDI's filters, and one estimator sample of every learning member on this step's measurements and the
        actuator positions they took (the two are independent); B_hat is the estimator's, boxed."""
        positions = super().step_rows(u, positions)
        if self.adapt.any():
            T = self._terms
            self.rls.update(self.omega_seen, T.g, T.H, positions, active=self.adapt)
        B_rls = self.rls.B_hat
        B_new = np.minimum(np.maximum(B_rls, self.B_lo), self.B_hi)
        self.projection_active = (B_new != B_rls).any(axis=(1, 2))
        self.A_hat, self.B_hat = self.rls.A_hat.copy(), B_new

    def _own_labels(self) -> Tuple[str, ...]:
        return super()._own_labels() + tuple(f"d_hat_{w}" for w in self._omega_labels)

    def own_signal_rows(self) -> list:
        return super().own_signal_rows() + [self.rls.d_hat]

    def reset_estimates(self) -> None:
        """Back to the known model: every member's estimator restarts from its prior, the filters from rest."""
        super().reset_estimates()
        self.rls.restart()
        self.A_hat, self.B_hat = self.A_0.copy(), self.B_0.copy()


class _LearnedEffectiveness(ClassIndi):
    """INDI with its control effectiveness B_hat learned from its own increments (the adaptive INDIs).

    Between two samples the synchronised filters' increments obey Delta omega_dot_f = B Delta u_f, the
    model terms' own change over one period neglected (INDI's time-scale separation). As Smeur et al., the
    estimator takes them per second, omega_ddot_f = Delta omega_dot_f / T and u_dot_f = Delta u_f / T. Each
    row of B_hat (an axis) regresses omega_ddot_f on u_dot_f over the entries the structure leaves free (the
    SMRAC law's B mask, or the known B_0's nonzero entries); B_hat is clipped to B_0 +- ``box_fraction``
    abs(B_0) (no nonzero entry changes sign; a zero one takes its row's largest abs(B_0)) and serves the next
    command. No sample is taken over the filters'
    start-up (about four time constants: they start at rest on the first sample), nor with the SMRAC
    law's ``adapt`` off, where the law is INDI on the known model, step for step.

    The increments come from a synchronised pair of the estimator's own (``estimator_bandwidth``), fed as
    INDI's: by default at INDI's bandwidth, Smeur's single pair. A pair near the sample rate biases the
    regression low even in open loop (its rate differentiates a held omega about half a sample behind the
    positions: b_hat / b about 0.75 at 160 rad/s and 100 Hz behind a 20-rad/s actuator, 0.99 at 40 rad/s).
    """

    learns = True
    ROWS = ClassIndi.ROWS + ("B_lo", "B_hi", "B_mask", "warmup", "k", "u_f_last", "omega_dot_f_last", "T")
    NESTED = ClassIndi.NESTED + ("increment_rates", "increment_inputs")

    def __init__(self, smrac, sample_time: float, filter_bandwidth: float = 160.0, filter_damping: float = 0.7,
                 sigma_of=None, reference_rates=None, labels=None, input_model=None, *,
                 box_fraction: float = 0.8, estimator_bandwidth: float = 0.0) -> None:
        super().__init__(smrac, sample_time, filter_bandwidth, filter_damping, sigma_of, reference_rates, labels,
                         input_model)
        B_0 = self.B_0[0]
        self.B_mask = (B_0 != 0 if smrac.B_mask is None else np.asarray(smrac.B_mask, bool))[None]
        self.B_lo, self.B_hi = _effectiveness_box(self.B_0, box_fraction)
        bandwidth = float(estimator_bandwidth) or filter_bandwidth      # 0: INDI's (the same states as its pair)
        self.increment_rates = SecondOrderFilter(bandwidth, filter_damping, sample_time, self.n)
        self.increment_inputs = SecondOrderFilter(bandwidth, filter_damping, sample_time, self.n)
        self.warmup = np.array([int(math.ceil(4.0 / (filter_damping * bandwidth * sample_time)))])
        self.k = np.zeros(1, dtype=int)
        self.u_f_last, self.omega_dot_f_last = np.zeros((1, self.n)), np.zeros((1, self.n))
        self.T = np.array([float(sample_time)])

    def step_rows(self, u, positions) -> None:
        """INDI's filters over the period, then one step of the estimator of every learning member on the
        filters' increments; B_hat boxed."""
        positions = super().step_rows(u, positions)                  # as INDI's pair took them
        self.increment_rates.update_rows(self.omega_seen)
        self.increment_inputs.update_rows(positions)
        u_f, omega_dot_f = self.increment_inputs.z[:, 0], self.increment_rates.z[:, 1]
        self.k = self.k + self.adapt
        learn = self.adapt & (self.k > self.warmup)
        if learn.any():
            T = self.T[:, None]
            B = self._learn(self.B_hat.copy(), (u_f - self.u_f_last) / T, (omega_dot_f - self.omega_dot_f_last) / T,
                            learn)
            B_new = np.minimum(np.maximum(B, self.B_lo), self.B_hi)
            self.projection_active = np.where(learn, (B_new != B).any(axis=(1, 2)), self.projection_active)
            self.B_hat = np.where(learn[:, None, None], B_new, self.B_hat)
        self.u_f_last, self.omega_dot_f_last = u_f.copy(), omega_dot_f.copy()

    def _learn(self, B, du, dw, learn) -> np.ndarray:
        """B (N, n, m) after one sample of u_dot_f ``du`` (N, m) and omega_ddot_f ``dw`` (N, n) (rows ``learn``)."""
        raise NotImplementedError

    def reset_estimates(self) -> None:
        """Back to the known model; the filters start again from rest."""
        super().reset_estimates()
        self.increment_rates.started[:] = self.increment_inputs.started[:] = False
        self.B_hat = self.B_0.copy()
        self.k = np.zeros_like(self.k)
        self.projection_active = np.zeros_like(self.projection_active)


class ClassAdaptiveIndi(_LearnedEffectiveness):
    """INDI with B_hat learned by least mean squares on the increments (Smeur, Chu and de Croon, JGCD
    39(3), 2016), with its clamp (:class:`_LearnedEffectiveness`): for each axis i, ::

        B_hat_i += mu (omega_ddot_f,i - B_hat_i u_dot_f) u_dot_f^T / (eps + |u_dot_f|^2).

    Smeur et al. take a constant gain per input; the step here is normalised by the input rate's size
    (normalised LMS, stable for 0 < mu < 2), so that one mu serves every system's input units. eps is
    the square of each free input's half range per second, summed over the row (1 for an unlimited
    input): an input moving slower than that teaches in proportion to its rate squared, so that a
    still input's round-off and noise do not steer B_hat.

    Parameters
    ----------
    smrac, sample_time, filter_bandwidth, filter_damping, sigma_of, reference_rates, labels, input_model :
        As :class:`ClassIndi`.
    gain : float
        mu, in (0, 2).
    box_fraction : float
    estimator_bandwidth : float
        The increments' own filter pair [rad/s] (0: INDI's, :class:`_LearnedEffectiveness`).
    """

    law = "adaptive_indi"
    ROWS = _LearnedEffectiveness.ROWS + ("mu", "eps")

    def __init__(self, smrac, sample_time: float, filter_bandwidth: float = 160.0, filter_damping: float = 0.7,
                 sigma_of=None, reference_rates=None, labels=None, input_model=None, *, gain: float = 0.01,
                 box_fraction: float = 0.8, estimator_bandwidth: float = 0.0) -> None:
        super().__init__(smrac, sample_time, filter_bandwidth, filter_damping, sigma_of, reference_rates, labels,
                         input_model, box_fraction=box_fraction, estimator_bandwidth=estimator_bandwidth)
        if not 0.0 < gain < 2.0:
            raise ValueError(f"gain: the normalised LMS step must be in (0, 2), got {gain!r}")
        self.mu = np.array([float(gain)])
        self.eps = self._eps()

    def _eps(self) -> np.ndarray:
        """eps of every row: the free inputs' half ranges squared, summed [input unit / s]^2 (1 for an unlimited one)."""
        span = np.where(np.isfinite(self.hi - self.lo), 0.5 * (self.hi - self.lo), 1.0)       # (N, m)
        return np.einsum("nij,nj->ni", self.B_mask.astype(float), span ** 2)

    def limit_inputs(self, u_min, u_max) -> None:
        """Narrow the input limits (the scenario's actuators); eps follows the ranges that are left."""
        super().limit_inputs(u_min, u_max)
        self.eps = self._eps()

    def _learn(self, B, du, dw, learn) -> np.ndarray:
        free = self.B_mask.astype(float)
        e = dw - _mv(B, du)                                               # (N, n): the increment's residual
        step = self.mu[:, None] * e / (self.eps + np.einsum("nij,nj->ni", free, du * du))
        return np.where(learn[:, None, None], B + free * step[:, :, None] * du[:, None, :], B)


class ClassRlsIndi(_LearnedEffectiveness):
    """INDI with B_hat learned by recursive least squares on the increments, with exponential forgetting
    (the RLS form of the adaptive INDI; Blaha et al., 2024), clamped as :class:`_LearnedEffectiveness`.
    Each axis's row of B is fitted alone, with a covariance started at ``(prior_fraction abs(B_0))^2`` on
    its free entries (a free entry with B_0 = 0: the row's largest abs(B_0)) and held to at most 10 times
    its initial trace, so that forgetting with the actuators still cannot wind it up (the compiled
    ``law_kernels.rls_rows_step``, the incremental SMRAC's).

    Parameters
    ----------
    smrac, sample_time, filter_bandwidth, filter_damping, sigma_of, reference_rates, labels, input_model :
        As :class:`ClassIndi`.
    forgetting : float
        Forgetting factor per sample, in (0, 1].
    prior_fraction, box_fraction, estimator_bandwidth : float
        As :class:`ClassIncrementalSmrac` and :class:`ClassAdaptiveIndi`.
    """

    law = "rls_indi"
    covariance_cap = 10.0
    ROWS = _LearnedEffectiveness.ROWS + ("theta", "cov", "trace_cap", "forgetting", "prior")

    def __init__(self, smrac, sample_time: float, filter_bandwidth: float = 160.0, filter_damping: float = 0.7,
                 sigma_of=None, reference_rates=None, labels=None, input_model=None, *, forgetting: float = 0.9999,
                 prior_fraction: float = 0.3, box_fraction: float = 0.8, estimator_bandwidth: float = 0.0) -> None:
        super().__init__(smrac, sample_time, filter_bandwidth, filter_damping, sigma_of, reference_rates, labels,
                         input_model, box_fraction=box_fraction, estimator_bandwidth=estimator_bandwidth)
        if not 0.0 < forgetting <= 1.0:
            raise ValueError(f"forgetting: must be in (0, 1], got {forgetting!r}")
        self.forgetting = np.array([float(forgetting)])
        self.prior = np.array([float(prior_fraction)])
        self._restart_fit()

    def _restart_fit(self) -> None:
        B_0, mask = self.B_0, self.B_mask
        sd = self.prior[:, None, None] * _effectiveness_scale(B_0) * mask
        self.theta = B_0.copy()
        self.cov = np.einsum("nij,jk->nijk", sd ** 2, np.eye(B_0.shape[2]))      # (N, n, m, m): a row's covariance
        self.trace_cap = self.covariance_cap * np.einsum("nijj->ni", self.cov)

    def _learn(self, B, du, dw, learn) -> np.ndarray:
        law_kernels.rls_rows_step(self.theta, self.cov, self.B_mask.astype(float), du, dw, self.forgetting,
                                  self.trace_cap, learn)
        return np.where(learn[:, None, None], self.theta, B)

    def reset_estimates(self) -> None:
        super().reset_estimates()
        self._restart_fit()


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
    ROWS = _ClassOuterLoop.ROWS + ("a", "decay", "Phi", "adapt_gain", "eta_decay", "command_input", "omega_hat",
                                   "has_hat", "omega_tilde", "sigma_hat", "eta_f", "first", "omega_seen", "g_seen",
                                   "H_seen")

    def __init__(self, smrac, sample_time: float, bandwidth: float = 40.0, predictor_pole: float = 3.0,
                 predictor_input: str = "measured", sigma_of=None, reference_rates=None, labels=None) -> None:
        super().__init__(smrac, sigma_of, reference_rates, labels)
        if predictor_input not in ("measured", "command"):
            raise ValueError(f"predictor_input: 'measured' or 'command', got {predictor_input!r}")
        T, a = float(sample_time), float(predictor_pole)
        decay = math.exp(-a * T)
        Phi = (1.0 - decay) / a                                      # Phi(T) = a^-1 (1 - e^(-a T))
        self.a, self.decay, self.Phi = np.array([a]), np.array([decay]), np.array([Phi])
        self.adapt_gain = np.array([-decay / Phi])                    # sigma_hat = gain * omega_tilde
        self.eta_decay = np.array([math.exp(-float(bandwidth) * T)])  # C(s), exact for a held sigma_hat
        self.command_input = np.array([predictor_input == "command"])
        n, p = self.n, self.A_0.shape[2]
        self.omega_seen, self.g_seen, self.H_seen = np.zeros((1, n)), np.zeros((1, p)), np.zeros((1, n))
        self.reset_estimates()

    def command_rows(self, sigma, omega, eta, sigma_r, omega_r, omega_r_dot, u_r=None) -> np.ndarray:
        """u (N, n) of every member (each argument (N, ...); L1 takes no ``u_r``)."""
        T, nu = self._outer_rows(sigma, omega, eta, sigma_r, omega_r, omega_r_dot)
        self.omega_hat = np.where(self.has_hat[:, None], self.omega_hat, omega)
        self.has_hat = np.ones_like(self.has_hat)
        self.omega_tilde = self.omega_hat - omega
        self.sigma_hat = self.adapt_gain[:, None] * self.omega_tilde                          # piecewise-constant law
        e = self.eta_decay[:, None]
        self.eta_f = e * self.eta_f + (1.0 - e) * self.sigma_hat                               # C(s)
        self.omega_seen, self.g_seen, self.H_seen = np.array(omega, dtype=float), T.g, T.H
        return self._limit(law_kernels.solve_rows(self.B_0, nu - _mv(self.A_0, T.g) - T.H - self.eta_f))

    def step_estimates(self, dt: float, u, applied=None) -> None:
        """The predictor over the period (``applied``: the measured actuator positions; the command without)."""
        u = np.asarray(u, dtype=float)[None]
        self.step_rows(u, u if applied is None else np.asarray(applied, dtype=float)[None])

    def step_rows(self, u, applied) -> None:
        """Every member's predictor over the period, exact for its linear part with its inputs held (the command
        on the first step: the actuators start on it; always, with ``predictor_input`` command)."""
        u_p = np.where((self.first | self.command_input)[:, None], u, applied)
        self.first = np.zeros_like(self.first)
        f = _mv(self.A_0, self.g_seen) + _mv(self.B_0, u_p) + self.H_seen + self.sigma_hat
        d = self.decay[:, None]
        self.omega_hat = d * self.omega_hat + (1.0 - d) * (self.omega_seen + f / self.a[:, None])

    def _own_labels(self) -> Tuple[str, ...]:
        w = self._omega_labels
        return tuple(f"sigma_hat_{v}" for v in w) + tuple(f"eta_{v}" for v in w) + tuple(f"omega_tilde_{v}" for v in w)

    def own_signal_rows(self) -> list:
        return [self.sigma_hat, self.eta_f, self.omega_tilde]

    def reset_estimates(self) -> None:
        """The predictor starts again on the next measurement."""
        N, n = len(self.a), self.n
        self.omega_hat, self.has_hat = np.zeros((N, n)), np.zeros(N, dtype=bool)
        self.first = np.ones(N, dtype=bool)
        self.sigma_hat, self.eta_f, self.omega_tilde = np.zeros((N, n)), np.zeros((N, n)), np.zeros((N, n))


class ClassLawRows:
    """N members' class law (:func:`stack`) as the batch engine steps it, from the states and reference
    vectors of every member (each (N, ...)); the hooks of the members' laws row by row: the system's
    ``sigma_of`` in its batch form when it has one (``rows`` of the hook), the law's own actuator model
    member by member.
    """

    # the reference sample of a vector, for the members' hooks (``System.sample_of``; the batch engine sets it)
    sample_of = None

    def __init__(self, controllers) -> None:
        controllers = list(controllers)
        c0 = controllers[0]
        self._reference_rates = [c._reference_rates for c in controllers] if c0._reference_rates is not None else None
        # the hook's batch form, when the system gives one (the rates of every member at once)
        stack_hooks = getattr(c0._reference_rates, "stack_rows", None)
        self._rate_rows = stack_hooks(self._reference_rates) if stack_hooks is not None else None
        self.law = stack(controllers)
        self.n = c0.n
        self._sigma_of = c0._sigma_of if getattr(c0, "_own_sigma_of", False) else None
        # the reference vector carries the input after sigma_r, omega_r, omega_r_dot (a system's trim input)
        self.u_r_columns = getattr(c0, "u_r_columns", False)
        self._input_models = [getattr(c, "_input_model", None) for c in controllers]
        if not any(m is not None for m in self._input_models):
            self._input_models = None

    @property
    def A_hat(self) -> np.ndarray:
        return self.law.A_hat

    @property
    def B_hat(self) -> np.ndarray:
        return self.law.B_hat

    def _sample(self, t, r):
        n = self.n
        return ClassSample(t, r[0:n], r[n:2 * n], r[2 * n:3 * n]) if self.sample_of is None else self.sample_of(t, r)

    def command_rows(self, x, eta, ref, t: float = 0.0) -> np.ndarray:
        """u (N, n) for the measured states ``x`` (N, 2n), ``eta`` and reference vectors ``ref`` (N, >= 3n) at ``t``."""
        n = self.n
        sigma_r = ref[:, 0:n]
        sigma = x[:, 0:n]
        omega_r, omega_r_dot = ref[:, n:2 * n], ref[:, 2 * n:3 * n]
        if self._rate_rows is not None:
            omega_r, omega_r_dot = self._rate_rows(x, eta, ref, t)
        elif self._reference_rates is not None:            # the system's hook, member by member
            rates = [hook(xi, ei, self._sample(t, r)) for hook, xi, ei, r in zip(self._reference_rates, x, eta, ref)]
            omega_r, omega_r_dot = (np.stack([np.asarray(v[j], dtype=float) for v in rates]) for j in (0, 1))
        if self._sigma_of is not None:
            rows = getattr(self._sigma_of, "rows", None)
            sigma = rows(sigma, sigma_r) if rows is not None else np.stack(
                [self._sigma_of(xi, self._sample(t, r)) for xi, r in zip(x, ref)])
        u_r = ref[:, 3 * n:4 * n] if self.u_r_columns else None
        return self.law.command_rows(sigma, x[:, n:2 * n], eta, sigma_r, omega_r, omega_r_dot, u_r)

    def step_rows(self, dt: float, u, applied) -> None:
        """One step of every member's filters, estimator or predictor (the law's own actuator model moved)."""
        if self._input_models is not None and self.law.law != "l1":
            applied = np.array(applied, dtype=float)
            for i, m in enumerate(self._input_models):
                if m is not None:
                    if not self.law.first[i]:
                        applied[i] = m.positions
                    m.actuate(u[i], dt)
        self.law.step_rows(u, applied)

    def keep_rows(self, rows) -> None:
        """Keep members ``rows`` only (a batch dropping its departed members)."""
        keep(self.law, rows)
        for name in ("_reference_rates", "_input_models"):
            if getattr(self, name) is not None:
                setattr(self, name, [getattr(self, name)[i] for i in rows])
        if hasattr(self._rate_rows, "keep_rows"):
            self._rate_rows.keep_rows(rows)

    def diagnostic_rows(self) -> np.ndarray:
        """The class's diagnostics of every member, then the law's own (``diagnostic_labels``)."""
        L = self.law
        V = np.einsum("ni,nij,nj->n", L.y, L.P, L.y)
        sig = sigma_min_rows(L.B_hat)
        return np.concatenate([L.y, V[:, None], np.zeros((len(V), 1)), L.projection_active[:, None].astype(float),
                               L.saturated.astype(float), sig[:, None]] + L.own_signal_rows(), 1)


def with_class_law(system, sc, objects):
    """``objects`` flying ``controller.law`` when it is one of the class's (``CLASS_LAWS``), built from the
    system's own SMRAC law (:func:`class_law`); as they are otherwise."""
    law = sc["controller.law"]
    if law not in CLASS_LAWS:
        return objects
    smrac = getattr(objects.controller, "estimates", None)
    if not hasattr(smrac, "gains") or not hasattr(smrac, "input_limits"):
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
    if law == "adaptive_indi":
        return ClassAdaptiveIndi(*filters, **hooks, input_model=input_model, gain=sc["controller.lms_gain"],
                                 box_fraction=sc["controller.rls_box_fraction"],
                                 estimator_bandwidth=sc["controller.lms_filter_rad_s"])
    if law == "rls_indi":
        return ClassRlsIndi(*filters, **hooks, input_model=input_model, forgetting=sc["controller.rls_indi_forgetting"],
                            prior_fraction=sc["controller.rls_prior_fraction"],
                            box_fraction=sc["controller.rls_box_fraction"],
                            estimator_bandwidth=sc["controller.rls_indi_filter_rad_s"])
    return ClassIncrementalSmrac(*filters, **hooks, input_model=input_model,
                                 rls_filter_bandwidth=sc["controller.rls_filter_rad_s"],
                                 forgetting=sc["controller.rls_forgetting"],
                                 prior_fraction=sc["controller.rls_prior_fraction"],
                                 box_fraction=sc["controller.rls_box_fraction"])


def law_choices(system) -> Sequence[str]:
    """The ``controller.law`` values ``system`` flies: its own ``laws`` and, on the class's hardware, the class's."""
    return tuple(system.laws) + tuple(l for l in CLASS_LAWS if system.hardware == "class" and l not in system.laws)
