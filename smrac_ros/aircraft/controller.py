"""The SMRAC controller applied to the aircraft, with the paper's optional alpha/beta loop."""

from __future__ import annotations

import numpy as np

from smrac_ros.aircraft import model as ac
from smrac_ros.aircraft.maneuver import ReferenceSample
from smrac_ros.core import SmracGains
from smrac_ros.systems.class_parts import ClassController, SmracRows
from smrac_ros.systems.system import law_diagnostic_labels

DIAGNOSTIC_LABELS = law_diagnostic_labels(ac.STATE_LABELS[3:6], ac.SURFACE_LABELS)     # the class's, on its labels

HINGE_SPAN = np.radians(10.0)     # a hinge's pitch_terms_max is what it adds 10 deg past its breakpoint


class AircraftController(ClassController):
    """SMRAC on sigma = [phi, theta, psi], omega = [p, q, r], eta = [alpha, beta], as the class's loop takes a law.

    ``controller.law`` smrac and dynamic_inversion (adaptation off); the other laws on the same
    outer loop are the class's (:mod:`smrac_ros.systems.class_laws`), built on this one.

    Parameters
    ----------
    nominal : AircraftParams
        The model the controller knows (initial A_hat, B_hat; z_alpha, y_beta; limits).
    gains : SmracGains
    alpha_beta_loop : bool
        The paper's stabilisation of the alpha/beta subsystems through the rates: desired rates
        from the alpha/beta errors modify the reference q and r,
        ``q_r += -k_alpha (alpha - alpha_r)``, ``r_r += k_beta (beta - beta_r)``, with their
        derivatives from the nominal alpha'/beta' equations (z_alpha, y_beta "well known").
        The paper leaves the loop's form and gains open (it cites Ref. 24 and does not use it
        in its figures); the modified rates no longer satisfy Eq. (3) with sigma_r, so the
        attitude and the air-data loops then share the error.
    k_alpha, k_beta : float
        Loop gains [1/s].
    sample_time : float, optional
        Control period [s] (the low-pass filter option needs it).
    initial_estimates : (A_hat, B_hat), optional
        Where the adaptation starts (e.g. what an earlier flight learned); default the nominal model.
    pitch_terms_max : float
        Extra pitch terms of ``nominal`` (``AircraftParams.pitch_terms``): the most each may add to
        q' [rad/s^2] (a hinge over 10 deg past its breakpoint). With ``gains.box_fraction`` it is
        the least half-width of their coefficients' box, which a zero nominal would otherwise close.
    """

    def __init__(self, nominal: ac.AircraftParams, gains: SmracGains, alpha_beta_loop: bool = False,
                 k_alpha: float = 1.0, k_beta: float = 1.0, sample_time=None, initial_estimates=None,
                 pitch_terms_max: float = 1.0) -> None:
        self.nominal = nominal
        A_mask, B_mask = ac.structure_masks(nominal)
        A_0, B_0 = initial_estimates if initial_estimates is not None else (ac.a_matrix(nominal), ac.b_matrix(nominal))
        half = np.zeros(A_mask.shape)
        for j, term in enumerate(nominal.pitch_terms):
            half[1, 10 + j] = pitch_terms_max if term.breakpoint is None else pitch_terms_max / HINGE_SPAN
        super().__init__(ac.structured_model(nominal), gains, A_0, B_0, u_min=nominal.surface_min,
                         u_max=nominal.surface_max, sample_time=sample_time, A_mask=A_mask, B_mask=B_mask,
                         A_box_halfwidth=half)
        self.diagnostic_labels = DIAGNOSTIC_LABELS
        self.alpha_beta_loop = bool(alpha_beta_loop)
        self.k_alpha = float(k_alpha)
        self.k_beta = float(k_beta)
        self._started = False
        self._rates = None                              # the alpha/beta loop's rates, when it is on
        self.reference_rates = TrackedRates(self)       # the class's laws on this outer loop take them from here

    def _tracked_rates(self, x, eta, ref: ReferenceSample):
        """(omega_r, omega_r_dot) the outer loop tracks for the measured ``x`` (sigma, omega) and ``eta`` (alpha,
        beta): the reference's, modified by the alpha/beta loop when it is on (:class:`AlphaBetaRows`, this
        member as a batch of one)."""
        if not self.alpha_beta_loop:
            return ref.omega_r, ref.omega_r_dot
        if self._rates is None:
            self._rates = AlphaBetaRows([self])
        omega_r, omega_r_dot = self._rates(np.asarray(x, dtype=float)[None], np.asarray(eta, dtype=float)[None],
                                           ref.as_vector()[None])
        return omega_r[0], omega_r_dot[0]

    def command(self, x, eta, ref: ReferenceSample) -> np.ndarray:
        """Surface command [rad] for the measured ``x`` = (phi, theta, psi, p, q, r), ``eta`` = (alpha, beta) and
        the reference sample ``ref``."""
        omega_r, omega_r_dot = self._tracked_rates(x, eta, ref)
        return self.smrac.command(x[0:3], x[3:6], eta, ref.sigma_r, omega_r, omega_r_dot)

    def step_estimates(self, dt: float, u, surfaces=None) -> None:
        """Advance A_hat, B_hat by the discrete rule of ``SmracController.step_estimates``.

        ``surfaces`` are the measured surface positions at this instant (the hedged law uses
        them). On the first step the plant's actuators start on the first command (trimmed
        start, ``AircraftPlant.actuate``), so that command is taken as their position.
        """
        if not self._started:
            surfaces, self._started = u, True
        super().step_estimates(dt, u, surfaces)

    def reset_estimates(self) -> None:
        """Back to the nominal model's A and B (not ``initial_estimates``: the adaptation restarts from the model)."""
        self.smrac.reset_estimates(ac.a_matrix(self.nominal), ac.b_matrix(self.nominal))

    @staticmethod
    def stack_rows(controllers) -> SmracRows:
        """N airplanes' SMRAC laws as one, for the class's batch engine: the alpha/beta loop's rates of every
        member (:class:`AlphaBetaRows`), the actuators starting on the first command."""
        controllers = list(controllers)
        rates = AlphaBetaRows(controllers)
        return SmracRows([c.smrac for c in controllers], reference_rows=rates if rates.any else None,
                         first_input_commanded=True)


class TrackedRates:
    """``AircraftController._tracked_rates`` over the class's (x, eta), the hook the class's laws take
    (``class_laws.class_law``'s ``reference_rates``); :meth:`stack_rows` is its batch form."""

    def __init__(self, controller: AircraftController) -> None:
        self.controller = controller

    def __call__(self, x, eta, ref: ReferenceSample):
        return self.controller._tracked_rates(x, eta, ref)

    @staticmethod
    def stack_rows(hooks) -> "AlphaBetaRows":
        return AlphaBetaRows([h.controller for h in hooks])


class AlphaBetaRows:
    """The rates N members' outer loops track (``AircraftController._tracked_rates`` over a leading member
    axis): the reference's, modified by the alpha/beta loop of the members that fly it.

    Called as ``rows(x, eta, ref, t)`` with the class's (N, 6) states, (N, 2) air data and the reference
    vectors (N, 14: sigma_r, omega_r, omega_r_dot, u_r, alpha_r, beta_r).
    """

    def __init__(self, controllers) -> None:
        def col(f):
            return np.array([f(c) for c in controllers], dtype=float)
        self.za, self.yb = col(lambda c: c.nominal["za"]), col(lambda c: c.nominal["yb"])
        self.alpha0, self.g_over_V = col(lambda c: c.nominal.alpha0), col(lambda c: c.nominal.g_over_V)
        self.cos_theta0 = np.cos(col(lambda c: c.nominal.theta0))
        self.sin_alpha0, self.cos_alpha0 = np.sin(self.alpha0), np.cos(self.alpha0)
        self.on = col(lambda c: c.alpha_beta_loop)
        self.k_alpha, self.k_beta = col(lambda c: c.k_alpha), col(lambda c: c.k_beta)
        self.any = bool(self.on.any())

    def _alpha_beta_rates(self, x):
        """``model.alpha_beta_rates`` of the nominal model of every member at its 8-state row (on the reference's
        state: alpha_r', beta_r', exact on both references)."""
        da = x[:, 6] - self.alpha0
        G = self.g_over_V * (np.cos(x[:, 1]) * np.cos(x[:, 0]) - self.cos_theta0)
        a_dot = x[:, 4] - x[:, 3] * x[:, 7] + self.za * da + G
        b_dot = (self.yb * x[:, 7] + x[:, 3] * (self.sin_alpha0 + da) - x[:, 5] * self.cos_alpha0
                 + self.g_over_V * np.cos(x[:, 1]) * np.sin(x[:, 0]))
        return np.stack([a_dot, b_dot], -1)

    def __call__(self, x, eta, ref, t: float = 0.0):
        """(omega_r, omega_r_dot), each (N, 3)."""
        omega_r, omega_r_dot = ref[:, 3:6].copy(), ref[:, 6:9].copy()
        if not self.any:
            return omega_r, omega_r_dot
        state = np.concatenate([x, eta], 1)
        e_ab = eta - ref[:, 12:14]
        e_ab_dot = self._alpha_beta_rates(state) - self._alpha_beta_rates(np.concatenate([ref[:, 0:6], ref[:, 12:14]], 1))
        omega_r[:, 1] -= self.on * self.k_alpha * e_ab[:, 0]
        omega_r[:, 2] += self.on * self.k_beta * e_ab[:, 1]
        omega_r_dot[:, 1] -= self.on * self.k_alpha * e_ab_dot[:, 0]
        omega_r_dot[:, 2] += self.on * self.k_beta * e_ab_dot[:, 1]
        return omega_r, omega_r_dot

    def keep_rows(self, rows) -> None:
        """Keep members ``rows`` only (a batch dropping its departed members)."""
        for name, v in list(vars(self).items()):
            if isinstance(v, np.ndarray):
                setattr(self, name, v[rows])
