"""The laws practitioners fly, beside SMRAC, on the same outer loop: INDI and L1.

Both take SMRAC's outer loop unchanged (``smrac_ros.core.desired_acceleration``: y = s' + lambda s,
and the angular acceleration nu that makes y' = A_m y), so that only the inner law differs; both
have the interface of :class:`smrac_ros.aircraft.controller.AircraftController` (``command``,
``step_estimates``, ``diagnostics``, ``estimates``), so every simulator and ``controller_node`` flies
them as they fly SMRAC. Their diagnostics start with the ten columns SMRAC reports (y, y^T P y,
dead-zone and projection flags, saturation flags, sigma_min of the B they use), so reports and
metrics read every law alike, and go on with the law's own signals (``diagnostic_labels``).

**INDI** (incremental nonlinear dynamic inversion; Sieberling, Chu and Mulder, JGCD 2010; Smeur,
Chu and de Croon, JGCD 2016): the plant's own response replaces the model terms,

    u_k = delta_f + B0^-1 (nu_k - omega_dot_f),

where omega_dot_f is the derivative of the measured rates through a second-order low-pass
filter (natural frequency ``filter_bandwidth``, damping ``filter_damping``) and delta_f the
measured surface positions through the same filter (synchronised, so both lag alike). B0 is the
known model's control effectiveness. With ``surfaces="model"`` (an airplane without surface
sensors) delta comes from the law's own copy of the actuator (delay, lag, rate and position
limits) driven by its commands.

**L1** (Hovakimyan and Cao, *L1 Adaptive Control Theory*, SIAM 2010; Xargay, Hovakimyan and Cao,
ACC 2010, for MIMO systems): dynamic inversion with the known model, u_bl = B0^-1 (nu - A0 g - H),
augmented by an L1 adaptive element on the rates,

    predictor      omega_hat' = -a (omega_hat - omega) + A0 g + B0 delta + H + sigma_hat
    adaptation     sigma_hat_k = -a e^(-a T) / (1 - e^(-a T)) (omega_hat_k - omega_k)   (piecewise constant)
    control        u = u_bl - B0^-1 eta,   eta = C(s) sigma_hat,   C(s) = w_c / (s + w_c),

with T the control period, a the predictor's pole (``predictor_pole``) and w_c the filter's
bandwidth (``bandwidth``). With a constant uncertainty sigma the piecewise-constant law settles at
sigma_hat = e^(-a T) sigma (omega_tilde is -Phi(T) sigma after every period), so a T must be small:
at the control rate of 100 Hz a = 100 rad/s would leave 63 % of a disturbance unlearned.
sigma_hat is the lumped uncertainty in angular acceleration: model error and disturbance alike. The predictor is driven by the measured surface positions by default
(``predictor_input="measured"``), or by the command (the classic form, ``"command"``).
"""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Optional, Tuple

import numpy as np

from smrac_ros.aircraft import model as ac
from smrac_ros.aircraft.controller import DIAGNOSTIC_LABELS
from smrac_ros.aircraft.maneuver import ReferenceSample
from smrac_ros.core import SmracGains, desired_acceleration
from smrac_ros.core.composite import FilteredRls, SecondOrderFilter  # noqa: F401 (SecondOrderFilter: re-exported)
from smrac_ros.core.law import _solve3
from smrac_ros.aircraft.keys import LAWS       # controller.law's values, defined once
from smrac_ros.systems.class_laws import FixedEstimates       # what a law that learns nothing offers of its model


class _OuterLoop:
    """What every law shares: the known model, SMRAC's outer loop, the limits, the diagnostics' head."""

    law = ""
    extra_labels: Tuple[str, ...] = ()

    def __init__(self, nominal: ac.AircraftParams, gains: SmracGains, alpha_beta_loop: bool = False,
                 k_alpha: float = 1.0, k_beta: float = 1.0) -> None:
        from smrac_ros.aircraft.controller import AircraftController
        # the SMRAC wrapper supplies the alpha/beta loop's reference modification, the model and P
        self._outer = AircraftController(nominal, gains.replaced(adapt=False), alpha_beta_loop, k_alpha, k_beta)
        self.nominal = nominal
        self.model = self._outer.smrac.model
        self.A_0, self.B_0 = ac.a_matrix(nominal), ac.b_matrix(nominal)
        self.estimates = FixedEstimates(self.A_0, self.B_0, self.law)
        self._Am, self._lam, self._P = gains.Am, gains.lam, gains.P
        self._lo, self._hi = np.asarray(nominal.surface_min, float), np.asarray(nominal.surface_max, float)
        self.y = np.zeros(3)
        self.alpha_beta_loop = self._outer.alpha_beta_loop
        self.k_alpha, self.k_beta = self._outer.k_alpha, self._outer.k_beta

    @property
    def diagnostic_labels(self) -> Tuple[str, ...]:
        return DIAGNOSTIC_LABELS + self.extra_labels

    def _nu(self, x, ref: ReferenceSample):
        omega_r, omega_r_dot = ref.omega_r, ref.omega_r_dot
        if self._outer.alpha_beta_loop:
            d_omega, d_omega_dot = self._outer._rate_modification(x, ref)
            omega_r, omega_r_dot = omega_r + d_omega, omega_r_dot + d_omega_dot
        _J, self.y, nu = desired_acceleration(self.model, self._Am, self._lam, x[0:3], x[3:6], ref.sigma_r,
                                              omega_r, omega_r_dot)
        return nu

    def _limit(self, u: np.ndarray) -> np.ndarray:
        clipped = np.minimum(np.maximum(u, self._lo), self._hi)
        self.estimates.saturated = clipped != u
        return clipped

    def _head(self) -> list:
        y = self.y
        e = self.estimates
        return (y.tolist() + [float(y.dot(self._P).dot(y)), float(e.dead_zone_active), float(e.projection_active)]
                + [float(s) for s in e.saturated.tolist()] + [e.min_singular_value_B_hat()])

    def reset_estimates(self) -> None:
        """Nothing learned to forget but the law's own filter states."""


class IndiController(_OuterLoop):
    """Incremental NDI on SMRAC's outer loop (see the module docstring).

    Parameters
    ----------
    nominal, gains, alpha_beta_loop, k_alpha, k_beta :
        As :class:`AircraftController` (only A_m, lambda and R of ``gains`` are used).
    sample_time : float
        Control period [s].
    filter_bandwidth : float
        Natural frequency of the synchronised second-order filters [rad/s].
    filter_damping : float
        Their damping ratio.
    surfaces : {"measured", "model"}
        Where delta comes from: the surface sensors, or the law's own actuator model.
    actuator : ActuatedPlant, optional
        With ``surfaces="model"``: the actuator the law assumes (delay, lag, limits).
    """

    law = "indi"
    extra_labels = ("nu_p", "nu_q", "nu_r", "omega_dot_f_p", "omega_dot_f_q", "omega_dot_f_r",
                    "delta_f_aileron", "delta_f_rudder", "delta_f_elevator")

    def __init__(self, nominal, gains, alpha_beta_loop=False, k_alpha=1.0, k_beta=1.0, *, sample_time: float,
                 filter_bandwidth: float = 160.0, filter_damping: float = 0.7, surfaces: str = "measured",
                 actuator=None) -> None:
        super().__init__(nominal, gains, alpha_beta_loop, k_alpha, k_beta)
        if surfaces not in ("measured", "model"):
            raise ValueError(f"surfaces: 'measured' or 'model', got {surfaces!r}")
        if surfaces == "model" and actuator is None:
            raise ValueError("surfaces 'model' needs the actuator model")
        self.dt = float(sample_time)
        self.surfaces_source = surfaces
        self._actuator = actuator
        self._rates = SecondOrderFilter(filter_bandwidth, filter_damping, self.dt)
        self._deflections = SecondOrderFilter(filter_bandwidth, filter_damping, self.dt)
        self._nu_k = np.zeros(3)
        self._omega_dot_f = np.zeros(3)
        self._delta_f = None
        self._x = None
        self._u_prev: Optional[np.ndarray] = None

    def command(self, x, ref: ReferenceSample) -> np.ndarray:
        """Surface command [rad] for the measured state ``x`` (8,) and reference sample ``ref``."""
        self._x = x
        nu = self._nu(x, ref)
        self._omega_dot_f = self._rates.peek()[1] if self._rates._started else np.zeros(3)
        delta_f = ref.u_r if self._delta_f is None else self._delta_f    # the first step: start from trim
        self._nu_k = nu
        u = delta_f + _solve3(self.estimates.B_hat, nu - self._omega_dot_f)   # INDI: B_0, constant
        return self._limit(u)

    def step_estimates(self, dt: float, u, surfaces=None) -> None:
        """Advance the filters by one period with this step's rates and surface positions.

        On the first step the actuators start on the first command (a trimmed start, as
        ``AircraftPlant.actuate``), so that command is taken as their position.
        """
        delta = self._surface_positions(u, surfaces)
        if self.surfaces_source == "model":
            self._actuator.actuate(u, dt)       # what the surfaces do over the coming period
        self._u_prev = np.asarray(u, float)
        self._rates.update(self._x[3:6])
        self._deflections.update(delta)
        self._delta_f = self._deflections.peek()[0]

    def _surface_positions(self, u, surfaces) -> np.ndarray:
        """delta at this step: the sensors' (or, with ``surfaces="model"``, the law's actuator model's,
        before this period); on the first step the command (a trimmed start)."""
        first = self._u_prev is None
        if self.surfaces_source == "model":
            return np.asarray(u, float) if first else self._actuator.surfaces
        return np.asarray(u if (first or surfaces is None) else surfaces, dtype=float)

    def diagnostics(self) -> np.ndarray:
        delta_f = self._delta_f if self._delta_f is not None else np.zeros(3)
        return np.array(self._head() + self._nu_k.tolist() + self._omega_dot_f.tolist() + delta_f.tolist())

    def reset_estimates(self) -> None:
        self._rates._started = self._deflections._started = False
        self._delta_f = None


class IncrementalSmracController(IndiController):
    """SMRAC's structured outer loop and model, INDI's inner law, and B_hat learned from the plant.

    The inner law is INDI's, u = delta_f + B_hat^-1 (nu - omega_dot_f), with nu SMRAC's desired
    angular acceleration (y' = A_m y). B_hat is not the known B_0 but the B of a
    :class:`smrac_ros.core.composite.FilteredRls` on the structured model, omega_dot_f - H_f =
    A g_f + B delta_f + d: the class's own regression on what the sensors give, with SMRAC's
    structure masks (only the entries the structure leaves free are learned), clipped to a box of
    +- ``box_fraction`` |B_0| around the known model. A_hat and d_hat are learned alongside; they
    serve no command here, but they are the learned model: recorded as ``A_hat``, ``B_hat`` and on
    ``/controller/diagnostics``, so that the model can be monitored and compared with the truth.

    Parameters
    ----------
    nominal, gains, alpha_beta_loop, k_alpha, k_beta, sample_time, filter_bandwidth, filter_damping, surfaces, actuator :
        As :class:`IndiController` (its filters and surface source).
    rls_filter_bandwidth : float
        omega_n of the estimator's filter F(s) [rad/s].
    forgetting : float
        Its forgetting factor per sample.
    prior_fraction : float
        How far (a fraction of each entry) the known model is taken to be off.
    box_fraction : float
        B_hat stays within B_0 +- box_fraction |B_0| (below 1: no entry changes sign).
    adapt : bool
        Learning on. Off from the start (``controller.adapt: false``, the ``no_adaptation`` cases):
        the estimator takes no sample and B_hat stays B_0, so the law is INDI on the known model, step
        for step. ``ros2 param set controller.adapt`` switches it while running (off: B_hat holds).
    """

    law = "incremental_smrac"
    extra_labels = IndiController.extra_labels + ("d_hat_p", "d_hat_q", "d_hat_r")

    def __init__(self, nominal, gains, alpha_beta_loop=False, k_alpha=1.0, k_beta=1.0, *, sample_time: float,
                 filter_bandwidth: float = 160.0, filter_damping: float = 0.7, surfaces: str = "measured",
                 actuator=None, rls_filter_bandwidth: float = 10.0, forgetting: float = 0.999,
                 prior_fraction: float = 0.3, box_fraction: float = 0.8, adapt: bool = True) -> None:
        super().__init__(nominal, gains, alpha_beta_loop, k_alpha, k_beta, sample_time=sample_time,
                         filter_bandwidth=filter_bandwidth, filter_damping=filter_damping, surfaces=surfaces,
                         actuator=actuator)
        A_mask, B_mask = ac.structure_masks(nominal)
        self._rls_args = (self.A_0, self.B_0, A_mask, B_mask, self.dt, rls_filter_bandwidth, forgetting, prior_fraction)
        self.rls = FilteredRls(*self._rls_args)
        half = float(box_fraction) * np.abs(self.B_0)
        self._B_lo, self._B_hi = self.B_0 - half, self.B_0 + half
        self.estimates.gains = SimpleNamespace(adapt=bool(adapt))
        self.estimates.learns = True

    def step_estimates(self, dt: float, u, surfaces=None) -> None:
        """INDI's filters, then one estimator sample on this step's measured state and surface positions."""
        delta = self._surface_positions(u, surfaces)
        x = self._x
        sigma, omega, eta = x[0:3], x[3:6], x[6:8]
        if self.estimates.gains.adapt:
            self.rls.update(omega, self.model.g(sigma, omega, eta), self.model.H(sigma, omega, eta), delta)
        super().step_estimates(dt, u, surfaces)
        B_new = np.minimum(np.maximum(self.rls.B_hat, self._B_lo), self._B_hi)
        self.estimates.projection_active = bool((B_new != self.rls.B_hat).any())
        self.estimates.set(self.rls.A_hat.copy(), B_new)

    def diagnostics(self) -> np.ndarray:
        return np.concatenate([super().diagnostics(), self.rls.d_hat])

    def reset_estimates(self) -> None:
        """Back to the known model: the estimator restarts from its prior, the filters from rest."""
        super().reset_estimates()
        self.rls = FilteredRls(*self._rls_args)
        self.estimates.set(self.A_0.copy(), self.B_0.copy())


class L1Controller(_OuterLoop):
    """L1 adaptive augmentation of dynamic inversion on SMRAC's outer loop (see the module docstring).

    Parameters
    ----------
    nominal, gains, alpha_beta_loop, k_alpha, k_beta :
        As :class:`AircraftController`.
    sample_time : float
        Control period T [s]: the adaptation's piecewise-constant interval.
    bandwidth : float
        w_c of the low-pass filter C(s) on the adaptive part [rad/s].
    predictor_pole : float
        a > 0 of the state predictor [rad/s].
    predictor_input : {"measured", "command"}
        What drives the predictor's B0 delta: the measured surface positions, or the command.
    """

    law = "l1"
    extra_labels = ("sigma_hat_p", "sigma_hat_q", "sigma_hat_r", "eta_p", "eta_q", "eta_r",
                    "omega_tilde_p", "omega_tilde_q", "omega_tilde_r")

    def __init__(self, nominal, gains, alpha_beta_loop=False, k_alpha=1.0, k_beta=1.0, *, sample_time: float,
                 bandwidth: float = 40.0, predictor_pole: float = 3.0, predictor_input: str = "measured") -> None:
        super().__init__(nominal, gains, alpha_beta_loop, k_alpha, k_beta)
        if predictor_input not in ("measured", "command"):
            raise ValueError(f"predictor_input: 'measured' or 'command', got {predictor_input!r}")
        self.T = float(sample_time)
        self.a = float(predictor_pole)
        self.predictor_input = predictor_input
        decay = math.exp(-self.a * self.T)
        self._decay = decay
        self.Phi = (1.0 - decay) / self.a                     # Phi(T) = a^-1 (1 - e^(-a T))
        self._adapt_gain = -decay / self.Phi                  # sigma_hat = gain * omega_tilde
        self._eta_decay = math.exp(-float(bandwidth) * self.T)   # C(s), exact for a held sigma_hat
        self.omega_hat: Optional[np.ndarray] = None
        self.sigma_hat = np.zeros(3)
        self.eta = np.zeros(3)
        self.omega_tilde = np.zeros(3)
        self._stepped = False

    def command(self, x, ref: ReferenceSample) -> np.ndarray:
        """Surface command [rad] for the measured state ``x`` (8,) and reference sample ``ref``."""
        sigma, omega, eta = x[0:3], x[3:6], x[6:8]
        if self.omega_hat is None:
            self.omega_hat = np.array(omega, dtype=float)
        self.omega_tilde = self.omega_hat - omega
        self.sigma_hat = self._adapt_gain * self.omega_tilde                       # piecewise-constant law
        self.eta = self._eta_decay * self.eta + (1.0 - self._eta_decay) * self.sigma_hat   # C(s)
        nu = self._nu(x, ref)
        g, H = self.model.g(sigma, omega, eta), self.model.H(sigma, omega, eta)
        self._omega, self._g, self._H = np.array(omega, dtype=float), g, H
        u = _solve3(self.B_0, nu - self.A_0.dot(g) - H - self.eta)
        return self._limit(u)

    def step_estimates(self, dt: float, u, surfaces=None) -> None:
        """Advance the state predictor over the period (exact for its linear part, inputs held).

        On the first step the surfaces are taken to be at the first command (a trimmed start).
        """
        first = not self._stepped
        self._stepped = True
        delta = np.asarray(u if (first or surfaces is None or self.predictor_input == "command") else surfaces,
                           dtype=float)
        f = self.A_0.dot(self._g) + self.B_0.dot(delta) + self._H + self.sigma_hat
        # omega_hat' = -a (omega_hat - omega_k) + f, held over the period
        self.omega_hat = self._decay * self.omega_hat + (1.0 - self._decay) * (self._omega + f / self.a)

    def diagnostics(self) -> np.ndarray:
        return np.array(self._head() + self.sigma_hat.tolist() + self.eta.tolist() + self.omega_tilde.tolist())

    def reset_estimates(self) -> None:
        self.omega_hat, self._stepped = None, False
        self.sigma_hat, self.eta = np.zeros(3), np.zeros(3)
