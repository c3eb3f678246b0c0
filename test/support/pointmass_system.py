"""A third member of the class that lives only here: a point mass in 3-D (a multicopter's translation).

sigma = position p [m], omega = velocity v [m/s], J = I; v' = A g + B u + d with g = [v, |v| v, 1]
(linear and quadratic drag and a constant), B = I / m, d the wind's force / m. The known mass and
drag are off by ``pointmass.error`` of the truth. The reference: a circle in the horizontal plane
and a steady climb. Loaded by ``system.module: support.pointmass_system:pointmass``.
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

    def __init__(self, radius, period, climb):
        self.R, self.w, self.c = radius, 2 * math.pi / period, climb

    def sample(self, t):
        R, w = self.R, self.w
        p = np.array([R * math.cos(w * t), R * math.sin(w * t), self.c * t])
        v = np.array([-R * w * math.sin(w * t), R * w * math.cos(w * t), self.c])
        a = np.array([-R * w * w * math.cos(w * t), -R * w * w * math.sin(w * t), 0.0])

        class Sample:
            sigma_r, omega_r, omega_r_dot = p, v, a

            @staticmethod
            def as_vector():
                return np.concatenate([p, v, a])
        return Sample()


def _model():
    g = lambda s, v, e: np.concatenate([v, np.linalg.norm(v) * v, [1.0]])      # noqa: E731
    return StructuredModel(lambda s: np.eye(3), g, lambda s, v, e: np.zeros(3),
                           J_dot=lambda s, sd: np.zeros((3, 3)), J_inv=lambda s: np.eye(3),
                           stack=PointMasses.of)


class PointMasses:
    """N point masses' model at once (``StructuredModel.stack``): what a batch of members evaluates instead of
    calling ``_model``'s functions member by member."""

    def __init__(self, n):
        self.n = n

    @classmethod
    def of(cls, models):
        return cls(len(models))

    def _g(self, v):
        return np.concatenate([v, np.sqrt(np.einsum("ni,ni->n", v, v))[:, None] * v, np.ones((len(v), 1))], 1)

    def law_terms(self, sigma, omega, eta, sigma_r, omega_r):
        N = len(sigma)
        I, Z = np.broadcast_to(np.eye(3), (N, 3, 3)), np.zeros((N, 3, 3))
        return LawTerms(I, I, I, Z, Z, omega.copy(), omega_r.copy(), self._g(omega), np.zeros((N, 3)))

    def dynamics(self, sigma, omega, eta):
        N = len(sigma)
        return np.broadcast_to(np.eye(3), (N, 3, 3)), self._g(omega), np.zeros((N, 3))

    def keep(self, rows):
        return PointMasses(len(rows))


def _params(mass, drag, quad, wind):
    A = np.zeros((3, 7))
    A[:, 0:3] = -drag / mass * np.eye(3)
    A[:, 3:6] = -quad / mass * np.eye(3)
    A[:, 6] = np.asarray(wind) / mass
    return A, np.eye(3) / mass


def build(sc) -> RunObjects:
    m, e = sc["pointmass.mass_kg"], sc["pointmass.error"]
    A_true, B_true = _params(m, 0.4, 0.1, sc["pointmass.wind_n"])
    A_0, B_0 = _params(m * (1 + e), 0.4 * (1 - e), 0.1 * (1 - e), [0.0, 0.0, 0.0])
    ref = Circle(sc["pointmass.radius_m"], sc["pointmass.period_s"], 0.5)
    r0 = ref.sample(0.0)
    x0 = np.concatenate([r0.sigma_r + np.array(sc["pointmass.initial_offset_m"]), r0.omega_r])
    limit = np.full(3, sc["pointmass.force_max_n"])
    model = _model()
    gains = SmracGains(np.diag(sc["controller.Am_diag"]), sc["controller.lam"], np.diag(sc["controller.R_diag"]),
                       np.diag(sc["controller.Gamma1_diag"]), np.diag(sc["controller.Gamma2_diag"]),
                       adapt=sc["controller.adapt"] and sc["controller.law"] != "dynamic_inversion")
    plant = ClassPlant(model, A_true, B_true, x0, u_min=-limit, u_max=limit, substeps=sc["scenario.plant_substeps"])
    ctrl = ClassController(model, gains, A_0, B_0, -limit, limit, sc.dt_ns * 1e-9)
    return RunObjects(plant, ref, ctrl, x0, A_true, B_true)


def pointmass() -> System:
    """The plug-in's factory (``system.module: support.pointmass_system:pointmass``)."""
    return System(
        name="pointmass", sigma_labels=("x", "y", "z"), omega_labels=("v_x", "v_y", "v_z"), eta_labels=(),
        units={"sigma": "m", "omega": "m/s", "eta": "", "input": "N"}, input_name="force",
        input_labels=("F_x", "F_y", "F_z"), build=build, uncertainty="pointmass.error=0.0,0.3,0.6",
        reference_key=lambda sc: (sc["pointmass.radius_m"], sc["pointmass.period_s"]),
        errors=lambda X, R: np.sqrt(np.einsum("ni,ni->n", X[:, 0:3] - R[:, 0:3], X[:, 0:3] - R[:, 0:3])),
        error=lambda x, r: float(np.linalg.norm(x[0:3] - r[0:3])), error_unit="m", departure=50.0,
        reads=("scenario.plant_substeps", "controller.Am_diag", "controller.lam", "controller.R_diag",
               "controller.Gamma1_diag", "controller.Gamma2_diag", "controller.adapt"),
        fields=(Field("pointmass.mass_kg", "float", 2.0, "True mass [kg]", 0.01, 1e4),
                Field("pointmass.error", "float", 0.3, "Known mass and drag off by this fraction", 0.0, 0.9),
                Field("pointmass.wind_n", "floats", [0.5, -0.3, 0.0], "Constant wind force [N]", -1e3, 1e3, 3),
                Field("pointmass.radius_m", "float", 5.0, "Radius of the circle [m]", 0.0, 1e4),
                Field("pointmass.period_s", "float", 20.0, "Its period [s]", 0.1, 1e5),
                Field("pointmass.initial_offset_m", "floats", [1.0, -1.0, 0.5], "Start off the reference [m]",
                      -1e3, 1e3, 3),
                Field("pointmass.force_max_n", "float", 50.0, "Force limit per axis [N]", 1e-6, 1e6)))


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
