"""A third member of the class that lives only here: a point mass in 3-D (a multicopter's translation).

sigma = position p [m], omega = velocity v [m/s], J = I; v' = A g + B u + d with g = [v, |v| v, 1]
(linear and quadratic drag and a constant), B = I / m, d the wind's force / m. The known mass and
drag are off by ``pointmass.error`` of the truth. The reference: a circle in the horizontal plane
and a steady climb. Loaded by ``system.module: support.pointmass_system:pointmass``.

``planar`` is the same point mass in the plane (n = 2: the circle alone), a system whose degrees of
freedom are not 3 (``system.module: support.pointmass_system:planar``).
"""

from __future__ import annotations

import math

import numpy as np

from smrac_ros.core import SmracGains, StructuredModel
from smrac_ros.core.model import LawTerms
from smrac_ros.scenario import Field
from smrac_ros.systems import ClassController, ClassPlant, RunObjects, System


class Circle:
    """p_r = (R cos wt, R sin wt, c t): J = I, so sigma_r' = omega_r exactly."""

    def __init__(self, radius, period, climb, dims=3):
        self.R, self.w, self.c, self.dims = radius, 2 * math.pi / period, climb, dims

    def sample(self, t):
        R, w, d = self.R, self.w, self.dims
        p = np.array([R * math.cos(w * t), R * math.sin(w * t), self.c * t])[:d]
        v = np.array([-R * w * math.sin(w * t), R * w * math.cos(w * t), self.c])[:d]
        a = np.array([-R * w * w * math.cos(w * t), -R * w * w * math.sin(w * t), 0.0])[:d]

        class Sample:
            sigma_r, omega_r, omega_r_dot = p, v, a

            @staticmethod
            def as_vector():
                return np.concatenate([p, v, a])
        return Sample()


def _model(d=3):
    g = lambda s, v, e: np.concatenate([v, np.linalg.norm(v) * v, [1.0]])      # noqa: E731
    return StructuredModel(lambda s: np.eye(d), g, lambda s, v, e: np.zeros(d),
                           J_dot=lambda s, sd: np.zeros((d, d)), J_inv=lambda s: np.eye(d),
                           stack=PointMasses.of)


class PointMasses:
    """N point masses' model at once (``StructuredModel.stack``): what a batch of members evaluates instead of
    calling ``_model``'s functions member by member."""

    def __init__(self, n, d=3):
        self.n, self.d = n, d

    @classmethod
    def of(cls, models):
        return cls(len(models), models[0].J(None).shape[0])

    def _g(self, v):
        return np.concatenate([v, np.sqrt(np.einsum("ni,ni->n", v, v))[:, None] * v, np.ones((len(v), 1))], 1)

    def law_terms(self, sigma, omega, eta, sigma_r, omega_r):
        N, d = len(sigma), self.d
        I, Z = np.broadcast_to(np.eye(d), (N, d, d)), np.zeros((N, d, d))
        return LawTerms(I, I, I, Z, Z, omega.copy(), omega_r.copy(), self._g(omega), np.zeros((N, d)))

    def dynamics(self, sigma, omega, eta):
        N, d = len(sigma), self.d
        return np.broadcast_to(np.eye(d), (N, d, d)), self._g(omega), np.zeros((N, d))

    def keep(self, rows):
        return PointMasses(len(rows), self.d)


def _params(mass, drag, quad, wind):
    d = len(wind)
    A = np.zeros((d, 2 * d + 1))
    A[:, 0:d] = -drag / mass * np.eye(d)
    A[:, d:2 * d] = -quad / mass * np.eye(d)
    A[:, 2 * d] = np.asarray(wind) / mass
    return A, np.eye(d) / mass


def build(sc, prefix="pointmass") -> RunObjects:
    m, e = sc[f"{prefix}.mass_kg"], sc[f"{prefix}.error"]
    wind = np.asarray(sc[f"{prefix}.wind_n"], float)
    d = len(wind)
    A_true, B_true = _params(m, 0.4, 0.1, wind)
    A_0, B_0 = _params(m * (1 + e), 0.4 * (1 - e), 0.1 * (1 - e), np.zeros(d))
    ref = Circle(sc[f"{prefix}.radius_m"], sc[f"{prefix}.period_s"], 0.5, d)
    r0 = ref.sample(0.0)
    x0 = np.concatenate([r0.sigma_r + np.array(sc[f"{prefix}.initial_offset_m"]), r0.omega_r])
    limit = np.full(d, sc[f"{prefix}.force_max_n"])
    model = _model(d)
    gains = SmracGains(np.diag(sc["controller.Am_diag"]), sc["controller.lam"], np.diag(sc["controller.R_diag"]),
                       np.diag(sc["controller.Gamma1_diag"]), np.diag(sc["controller.Gamma2_diag"]),
                       adapt=sc["controller.adapt"] and sc["controller.law"] != "dynamic_inversion")
    plant = ClassPlant(model, A_true, B_true, x0, u_min=-limit, u_max=limit, substeps=sc["scenario.plant_substeps"])
    ctrl = ClassController(model, gains, A_0, B_0, -limit, limit, sc.dt_ns * 1e-9)
    return RunObjects(plant, ref, ctrl, x0, A_true, B_true)


def pointmass() -> System:
    """The plug-in's factory (``system.module: support.pointmass_system:pointmass``)."""
    return _point_mass("pointmass", 3)


def planar() -> System:
    """The point mass in the plane (``system.module: support.pointmass_system:planar``): n = 2, so every
    per-axis key, topic layout and batch takes two degrees of freedom."""
    return _point_mass("planar", 2)


def _point_mass(name: str, d: int) -> System:
    """The point mass in ``d`` dimensions, its keys under ``name``."""
    axes = ("x", "y", "z")[:d]
    return System(
        name=name, sigma_labels=axes, omega_labels=tuple(f"v_{a}" for a in axes), eta_labels=(),
        units={"sigma": "m", "omega": "m/s", "eta": "", "input": "N"}, input_name="force",
        input_labels=tuple(f"F_{a}" for a in axes), build=lambda sc: build(sc, name),
        uncertainty=f"{name}.error=0.0,0.3,0.6",
        reference_key=lambda sc: (sc[f"{name}.radius_m"], sc[f"{name}.period_s"]),
        errors=lambda X, R: np.sqrt(np.einsum("ni,ni->n", X[:, 0:d] - R[:, 0:d], X[:, 0:d] - R[:, 0:d])),
        error=lambda x, r: float(np.linalg.norm(x[0:d] - r[0:d])), error_unit="m", departure=50.0,
        reads=("scenario.plant_substeps", "controller.Am_diag", "controller.lam", "controller.R_diag",
               "controller.Gamma1_diag", "controller.Gamma2_diag", "controller.adapt"),
        fields=(Field(f"{name}.mass_kg", "float", 2.0, "True mass [kg]", 0.01, 1e4),
                Field(f"{name}.error", "float", 0.3, "Known mass and drag off by this fraction", 0.0, 0.9),
                Field(f"{name}.wind_n", "floats", [0.5, -0.3, 0.0][:d], "Constant wind force [N]", -1e3, 1e3, d),
                Field(f"{name}.radius_m", "float", 5.0, "Radius of the circle [m]", 0.0, 1e4),
                Field(f"{name}.period_s", "float", 20.0, "Its period [s]", 0.1, 1e5),
                Field(f"{name}.initial_offset_m", "floats", [1.0, -1.0, 0.5][:d], "Start off the reference [m]",
                      -1e3, 1e3, d),
                Field(f"{name}.force_max_n", "float", 50.0, "Force limit per axis [N]", 1e-6, 1e6)))


def broken() -> System:
    """The point mass with a ``build`` that fails in the plug-in's own code (``system.module:
    support.pointmass_system:broken``): the tools name it in one line."""
    from dataclasses import replace

    def build_fails(sc):
        return 1 / 0
    return replace(pointmass(), build=build_fails)


def own_hardware() -> System:
    """The point mass with hardware of its own (``System.hardware`` "own", none here): the class's
    actuators, sensors and faults are not put around it, and their keys are refused."""
    from dataclasses import replace
    return replace(pointmass(), hardware="own")


def takes_a_class_key() -> System:
    """A system named ``controller`` whose own key ``controller.nu`` is one of the class's: refused by name."""
    from dataclasses import replace
    return replace(pointmass(), name="controller",
                   fields=(Field("controller.nu", "float", 0.0, "a second meaning of the class's key"),))


# the point mass's base scenario as the campaign and frozen-loop tests fly it (12 s at 50 Hz, gains of its own)
BASE_YAML = """\
/**:
  ros__parameters:
    system: {name: pointmass, module: "support.pointmass_system:pointmass"}
    scenario: {name: pointmass, duration: 12.0, control_rate_hz: 50.0, plant_substeps: 2}
    controller: {Am_diag: [-1.0, -1.0, -1.0], lam: 1.0, Gamma1_diag: [1.0, 1.0, 1.0],
                 Gamma2_diag: [0.01, 0.01, 0.01]}
"""


def write_base(folder):
    """``folder``/pointmass.yaml holding ``BASE_YAML``; returns its path."""
    path = folder / "pointmass.yaml"
    path.write_text(BASE_YAML)
    return path
