"""The spacecraft over a leading member axis, for the class's batch engine (``smrac_ros.systems.batch``):
our RK4 hub and wheels of N craft (:class:`SpacecraftPlants`), the attitude errors (:func:`errors_deg`)
and what makes two members' references the same (:func:`reference_key`); the model's terms of N craft
are ``model.SpacecraftModels``. Each is the one-member code's arithmetic, row
by row (tests hold a batch to the loop to 1e-9).
"""

from __future__ import annotations

import numpy as np

from smrac_ros.spacecraft import batch_kernel, mrp
from smrac_ros.spacecraft import model as scm
from smrac_ros.spacecraft.plant import SpacecraftPlant, rk4_substeps

REFERENCE_KEYS = ("spacecraft.sigma_start", "spacecraft.sigma_target", "spacecraft.slew_start_s",
                  "spacecraft.slew_duration_s", "spacecraft.track_rate_dps", "spacecraft.track_start_s",
                  "spacecraft.track_ramp_s")


def reference_key(sc) -> tuple:
    """The keys the reference is built from (``simulate.build``): members equal in them share its samples."""
    return tuple(tuple(v) if isinstance(v, list) else v for v in (sc[k] for k in REFERENCE_KEYS))


def errors_deg(X, R) -> np.ndarray:
    """``simulate.error_deg`` of every member: the principal angle of B relative to R [deg]."""
    angle = batch_kernel.error_angles(X[:, 0:3], R[:, 0:3])
    for i in np.flatnonzero(np.isnan(angle)):      # 180 deg apart in these sets: through the DCMs (rare)
        angle[i] = mrp.error_angle(X[i, 0:3], R[i, 0:3])
    return np.degrees(angle)


class SpacecraftPlants:
    """N of our spacecraft plants (``plant.SpacecraftPlant``) stepped together: RK4 of the hub (and wheels)."""

    def __init__(self, plants) -> None:
        self.plants = list(plants)
        p0 = self.plants[0]
        self.substeps, self.has_wheels = p0.substeps, p0.wheels is not None
        self.I = np.stack([p.I for p in self.plants])
        self.I_inv = np.stack([p.I_inv for p in self.plants])
        self.d = np.stack([p.d for p in self.plants])
        self.x = np.stack([p.x for p in self.plants])
        self.Omega = np.stack([p.Omega for p in self.plants])
        self.applied = np.stack([p.applied for p in self.plants])
        self._x0, self._Omega0 = self.x.copy(), self.Omega.copy()
        self.delta_A, self.delta_B = None, None      # a damage fault's (N, 3, 7), (N, 3, 3), once one comes
        if self.has_wheels:
            w = [p.wheels for p in self.plants]
            self.G_s = np.stack([v.G_s for v in w])
            self.J_s = np.array([v.J_s for v in w])
            self.w_torque_max = np.array([v.torque_max for v in w])
            self.w_speed_max = np.array([v.speed_max for v in w])
        else:
            self.torque_max = np.stack([np.asarray(p.truth.torque_max, dtype=float) for p in self.plants])

    @classmethod
    def of(cls, plants):
        """The plants as one, or None when they cannot step together (another backend, wheels on some only,
        a damaged truth, different substeps)."""
        plants = list(plants)
        if not all(type(p) is SpacecraftPlant and p._damage is None for p in plants):
            return None
        if len({p.wheels is None for p in plants}) > 1 or len({p.substeps for p in plants}) > 1:
            return None
        return cls(plants)

    @property
    def eta(self) -> np.ndarray:
        return self.Omega.copy() if self.has_wheels else np.zeros((len(self.x), 0))

    def reset_rows(self, rows) -> None:
        """Members ``rows`` back at their start (a departed member's frozen rows)."""
        self.x[rows], self.Omega[rows] = self._x0[rows], self._Omega0[rows]

    def damage_rows(self, rows, delta_A, delta_B) -> None:
        """From now on members ``rows``' omega' gains delta_A g(omega) + delta_B torque (``SpacecraftPlant.damage``)."""
        if self.delta_A is None:
            self.delta_A, self.delta_B = np.zeros((len(self.x), 3, 7)), np.zeros((len(self.x), 3, 3))
            self._damaged = np.zeros(len(self.x), dtype=bool)
        for r, dA, dB in zip(rows, delta_A, delta_B):
            self.delta_A[r], self.delta_B[r] = dA, dB
            self._damaged[r] = True

    def _actuate(self, u, Omega):
        """(body torque, motor torques) for the commands ``u`` (``SpacecraftPlant.actuate``)."""
        if not self.has_wheels:
            return np.clip(u, -self.torque_max, self.torque_max), None
        tq = self.w_torque_max[:, None]
        u_s = np.clip(-np.linalg.solve(self.G_s, u[..., None])[..., 0], -tq, tq)
        u_s = np.where((np.abs(Omega) >= self.w_speed_max[:, None]) & (np.sign(u_s) == np.sign(Omega)), 0.0, u_s)
        return -np.einsum("nij,nj->ni", self.G_s, u_s), u_s

    def _f(self, s, w, W, torque, u_s):
        h = np.einsum("nij,nj->ni", self.I, w)
        if self.has_wheels:
            h = h + np.einsum("nij,nj->ni", self.G_s, self.J_s[:, None] * W)
        w_dot = np.einsum("nij,nj->ni", self.I_inv, torque + self.d - mrp.cross_rows(w, h))
        if self.delta_A is not None:
            hit = self._damaged[:, None]
            w_dot = np.where(hit, w_dot + np.einsum("nij,nj->ni", self.delta_A, scm.regressor_rows(w))
                             + np.einsum("nij,nj->ni", self.delta_B, torque), w_dot)
        s_dot = np.einsum("nij,nj->ni", mrp.J_rows(s), w)
        if not self.has_wheels:
            return s_dot, w_dot, np.zeros_like(W)
        return s_dot, w_dot, u_s / self.J_s[:, None] - np.einsum("nji,nj->ni", self.G_s, w_dot)

    def step(self, u, dt: float) -> np.ndarray:
        """One control period of every member with its command held (``SpacecraftPlant.step``)."""
        h = dt / self.substeps
        if not self.has_wheels and self.delta_A is None:
            self.x, self.applied = batch_kernel.rk4_hubs(self.x, u, self.I, self.I_inv, self.d, self.torque_max, h,
                                                         self.substeps)
            return self.x.copy()
        s, w, W, self.applied = rk4_substeps(self._f, lambda W: self._actuate(u, W), self.x[:, 0:3].copy(),
                                             self.x[:, 3:6].copy(), self.Omega.copy(), h, self.substeps,
                                             mrp.short_set_rows)
        self.x = np.concatenate([s, w], 1)
        self.Omega = W
        return self.x.copy()
