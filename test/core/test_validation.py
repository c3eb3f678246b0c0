"""Each validation error names the offending argument."""

import numpy as np
import pytest

from smrac_ros.core import SmracController, SmracGains, StructuredModel
from support.systems import polar_mass

GOOD = dict(Am=-2 * np.eye(2), lam=1.0, R=np.eye(2), Gamma1=np.eye(2), Gamma2=np.eye(2))


@pytest.mark.parametrize("field, value, match", [
    ("Am", np.array([[1.0, 0.0], [0.0, -1.0]]), "Am: must be Hurwitz"),
    ("Am", np.ones((2, 3)), "Am: expected a square matrix"),
    ("Am", np.array([[np.nan, 0.0], [0.0, -1.0]]), "Am: contains non-finite"),
    ("lam", 0.0, "lam: must be > 0"),
    ("lam", -1.0, "lam: must be > 0"),
    ("lam", float("inf"), "lam: must be finite"),
    ("lam", "fast", "lam: expected a number"),
    ("R", np.array([[1.0, 0.5], [0.0, 1.0]]), "R: must be symmetric"),
    ("R", -np.eye(2), "R: must be positive definite"),
    ("R", np.eye(3), r"R: expected shape \(2, 2\)"),
    ("Gamma1", np.diag([1.0, -1.0]), "Gamma1: must be positive definite"),
    ("Gamma2", np.array([[1.0, 2.0], [0.0, 1.0]]), "Gamma2: must be symmetric"),
    ("nu", -0.1, "nu: must be >= 0"),
    ("dead_zone", [0.1, -0.1], "dead_zone: must be finite and >= 0"),
    ("dead_zone", [0.1, 0.1, 0.1], r"dead_zone: expected a scalar or shape \(2,\)"),
    ("b_floor", 1.5, r"b_floor: must lie in \(0, 1\)"),
])
def test_gain_errors_name_the_field(field, value, match):
    kw = dict(GOOD)
    kw[field] = value
    with pytest.raises(ValueError, match=match):
        SmracGains(**kw)


def test_controller_errors_name_the_argument():
    inst = polar_mass()
    gains = SmracGains(**GOOD)
    with pytest.raises(ValueError, match=r"A_hat: expected shape \(2, p\)"):
        SmracController(inst.model, gains, np.zeros((3, 5)), inst.B_r)
    with pytest.raises(ValueError, match=r"B_hat: expected shape \(2, 2\)"):
        SmracController(inst.model, gains, inst.A_r, np.eye(3))
    with pytest.raises(ValueError, match="B_hat: must be invertible"):
        SmracController(inst.model, gains, inst.A_r, np.zeros((2, 2)))
    with pytest.raises(ValueError, match="A_hat: contains non-finite"):
        SmracController(inst.model, gains, np.full((2, 5), np.nan), inst.B_r)
    with pytest.raises(ValueError, match="B_mask: expected shape"):
        SmracController(inst.model, gains, inst.A_r, inst.B_r, B_mask=np.ones((3, 3)))
    with pytest.raises(ValueError, match="A_mask: masks need a diagonal Gamma"):
        SmracController(inst.model, SmracGains(**{**GOOD, "Gamma1": [[2.0, 0.5], [0.5, 2.0]]}),
                        inst.A_r, inst.B_r, A_mask=np.ones((2, 5)))
    with pytest.raises(ValueError, match="u_min/u_max"):
        SmracController(inst.model, gains, inst.A_r, inst.B_r, u_min=[1, 1], u_max=[0, 2])
    with pytest.raises(ValueError, match="model: expected a StructuredModel"):
        SmracController(object(), gains, inst.A_r, inst.B_r)


def test_non_finite_and_mis_shaped_inputs_are_named():
    inst = polar_mass()
    ctrl = SmracController(inst.model, SmracGains(**GOOD), inst.A_r, inst.B_r)
    z = np.array([2.0, 0.1])
    with pytest.raises(ValueError, match="omega: contains non-finite"):
        ctrl.command(z, np.array([np.inf, 0.0]), None, z, z, z)
    with pytest.raises(ValueError, match="omega_r_dot: contains non-finite"):
        ctrl.command(z, z, None, z, z, np.array([np.nan, 0.0]))
    bad_g = StructuredModel(inst.model.J, lambda s, w, e: np.zeros(4), inst.model.H)
    with pytest.raises(ValueError, match=r"g\(sigma, omega, eta\): expected shape \(5,\)"):
        SmracController(bad_g, SmracGains(**GOOD), inst.A_r, inst.B_r).command(z, z, None, z, z, z)
    with pytest.raises(ValueError, match="J: must be callable"):
        StructuredModel(None, inst.model.g, inst.model.H)


def test_closed_form_sigma_min_matches_numpy_svd():
    """The 3 x 3 fast path of min_singular_value_B_hat against numpy's svd, from well
    conditioned to nearly singular and rank-deficient matrices."""
    from smrac_ros.core.law import _sigma_min3
    rng = np.random.default_rng(11)
    for k in range(4000):
        B = rng.normal(size=(3, 3)) * 10.0 ** rng.uniform(-3, 3)
        U, S, Vt = np.linalg.svd(B)
        if k % 3 == 1:
            S[2] = S[0] * 10.0 ** rng.uniform(-12, -2)                  # nearly singular
        elif k % 3 == 2:
            S[1] = S[0] * 10.0 ** rng.uniform(-6, -1)                   # two small
            S[2] = S[1] * rng.uniform(0.1, 1.0)
        B = U @ np.diag(S) @ Vt
        sv = np.linalg.svd(B, compute_uv=False)
        got = _sigma_min3(B)
        assert abs(got - sv[-1]) <= 1e-9 * sv[0], (k, got, sv)
        if sv[-1] > 1e-3 * sv[0]:
            assert abs(got - sv[-1]) <= 1e-10 * sv[-1], (k, got, sv)
    for B in (np.eye(3), np.diag([3.0, 2.0, 1.0]), np.diag([5.0, 5.0, 0.5]), np.zeros((3, 3)), np.diag([1.0, 0.0, 0.0]),
              np.ones((3, 3))):
        np.testing.assert_allclose(_sigma_min3(B), np.linalg.svd(B, compute_uv=False)[-1], rtol=1e-12, atol=1e-15)
