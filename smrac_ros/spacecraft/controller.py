"""SMRAC on the spacecraft: the core law on sigma (MRPs), omega, eta (wheel speeds, or none).

The one thing the craft adds to the core is the MRP set. The plant stores sigma of norm <= 1 and so does
the reference, but near 180 deg the two can sit in different sets while the attitudes are close,
and s = sigma - sigma_r would then be large. The law therefore takes the measured sigma in the set
nearest sigma_r (``mrp.nearest_set``): both MRPs describe the same attitude and J(sigma) omega is
the rate of either, so the class's Eqs. (1)-(2) hold in the set chosen, and s stays small across a
switch (its size is kept: the shadow map is a reflection on the unit sphere, where switches happen).
"""

from __future__ import annotations

import numpy as np

from smrac_ros.core import SmracGains
from smrac_ros.spacecraft import model as scm
from smrac_ros.spacecraft import batch_kernel, mrp
from smrac_ros.spacecraft.reference import AttitudeSample
from smrac_ros.systems.class_parts import ClassController, SmracRows


class SpacecraftController(ClassController):
    """SMRAC (Eq. 17, adaptive laws 21-25, 32) with the torque limits and the MRP set handled.

    Parameters
    ----------
    known : SpacecraftParams
        The model the law starts from: A_0 = A(I_known) with no disturbance column, B_0 = I_known^-1.
    gains : SmracGains
    sample_time : float
        Control period [s].
    saturation_freeze : bool
        Hold A_hat, B_hat over a period whose command the torque limit clipped. Beyond the paper: the
        error then grows by the torque the actuator could not give, which no parameter error caused,
        and Eqs. (21)-(22) would wind the estimates up on it (with Gamma1 0.1 the disturbed case
        diverges after the saturated first seconds; frozen, it is stable up to Gamma1 1).
    """

    def __init__(self, known: scm.SpacecraftParams, gains: SmracGains, sample_time: float,
                 saturation_freeze: bool = False) -> None:
        A_0 = scm.a_matrix(known.inertia, wheels=known.wheels)
        B_0 = scm.b_matrix(known.inertia, wheels=known.wheels)
        limit = known.body_torque_limit
        # controller.box_fraction bounds B_hat only: entry (i, j) within B_0 +- fraction sqrt(|B_0ii B_0jj|),
        # the scale of the inverse inertia (products of inertia adapt too); A_hat (the gyroscopic
        # coefficients and the disturbance, which starts at 0) is not boxed
        scale = np.sqrt(np.outer(np.abs(np.diag(B_0)), np.abs(np.diag(B_0))))
        box = gains.box_fraction
        super().__init__(scm.structured_model(known), gains, A_0, B_0, u_min=-limit, u_max=limit,
                         sample_time=sample_time, A_box_halfwidth=np.full(A_0.shape, np.inf) if box else None,
                         B_box_halfwidth=box * scale if box else None)
        self.saturation_freeze = bool(saturation_freeze)

    @staticmethod
    def measured_sigma(x, ref: AttitudeSample) -> np.ndarray:
        """The measured sigma in the MRP set nearest sigma_r (what every law of the craft takes)."""
        return mrp.nearest_set(x[0:3], ref.sigma_r)

    def command(self, x, eta, ref: AttitudeSample) -> np.ndarray:
        """Body-torque command [N m] for the measured sigma, omega (``x``, 6) and wheel speeds ``eta``."""
        sigma = self.measured_sigma(x, ref)
        return self.smrac.command(sigma, x[3:6], eta, ref.sigma_r, ref.omega_r, ref.omega_r_dot)

    def step_estimates(self, dt: float, u, applied=None) -> None:
        """One step of the adaptive laws with the command ``u`` (Eqs. 21-22, discrete), unless frozen."""
        if self.saturation_freeze and self.smrac.saturated.any():
            return
        super().step_estimates(dt, u, applied)

    @staticmethod
    def stack_rows(controllers) -> SmracRows:
        """The members' laws as one, for the batch engine (``smrac_ros.systems.batch``): the MRP set nearest
        the reference and the saturation freeze, member by member."""
        controllers = list(controllers)
        return SmracRows([c.smrac for c in controllers], sigma_rows=batch_kernel.nearest_sets,
                         saturation_freeze=np.array([c.saturation_freeze for c in controllers]))


SpacecraftController.measured_sigma.rows = batch_kernel.nearest_sets     # the same for every member of a batch
