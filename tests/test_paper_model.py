"""The closed form of eq. 24–26 is checked against mechanics, not against printouts."""

import numpy as np
import pytest

from puma_ismc import paper_model as pm

RNG = np.random.default_rng(7)
QS = RNG.uniform(-np.pi, np.pi, (300, 3))
QDS = RNG.uniform(-3, 3, (300, 3))
H = 1e-6  # central-difference step (rad): truncation ~H², round-off ~eps/H ≈ 1e-10


def _dM(q: np.ndarray) -> np.ndarray:
    """∂M_ij/∂q_k by central differences, shape (3, 3, 3) indexed [i, j, k]."""
    out = np.empty((3, 3, 3))
    for k in range(3):
        dq = np.zeros(3)
        dq[k] = H
        out[:, :, k] = (pm.mass_matrix(q + dq) - pm.mass_matrix(q - dq)) / (2 * H)
    return out


def test_mass_matrix_symmetric_positive_definite():
    M = pm.mass_matrix(QS)
    assert M.shape == (300, 3, 3)
    np.testing.assert_array_equal(M, np.swapaxes(M, 1, 2))
    assert np.linalg.eigvalsh(M).min() > 0.1  # armature alone gives ≥ Im3 = 0.827 on m33


def test_mass_matrix_batched_equals_single():
    np.testing.assert_array_equal(pm.mass_matrix(QS)[5], pm.mass_matrix(QS[5]))


def test_velocity_terms_are_christoffel_symbols_of_M():
    # (C q̇)_i = Σ_jk Γ_ijk q̇_j q̇_k, Γ_ijk = ½(∂_k M_ij + ∂_j M_ik − ∂_i M_jk)
    for q, qd in zip(QS[:100], QDS[:100], strict=True):
        dM = _dM(q)
        gamma = 0.5 * (dM + np.transpose(dM, (0, 2, 1)) - np.transpose(dM, (2, 0, 1)))
        expected = np.einsum("ijk,j,k->i", gamma, qd, qd)
        # FD error ≲ 1e-9 per Γ entry, times |q̇|² ≤ 27 and 9 terms: 1e-6 N·m is generous
        np.testing.assert_allclose(pm.coriolis_centrifugal(q, qd), expected, atol=1e-6)


def test_skew_symmetry_of_Mdot_minus_2C():
    # eq. 2: q̇ᵀ(Ṁ − 2C)q̇ = 0, i.e. q̇ᵀ C q̇ = ½ q̇ᵀ Ṁ q̇ (power balance of the velocity terms)
    for q, qd in zip(QS[:50], QDS[:50], strict=True):
        Mdot = np.einsum("ijk,k->ij", _dM(q), qd)
        assert abs(qd @ pm.coriolis_centrifugal(q, qd) - 0.5 * qd @ Mdot @ qd) < 1e-6


def test_gravity_is_gradient_of_potential():
    for q in QS[:100]:
        grad = np.array(
            [
                (pm.potential_energy(q + H * e) - pm.potential_energy(q - H * e)) / (2 * H)
                for e in np.eye(3)
            ]
        )
        np.testing.assert_allclose(pm.gravity(q), grad, atol=1e-7)


def test_gravity_values_of_the_paper():
    # G(0) = (0, g1 + g4, g4): the "L" pose, upper arm horizontal, forearm up.
    p = pm.TABLE1
    np.testing.assert_allclose(pm.gravity(np.zeros(3)), [0, p.g1 + p.g4, p.g4], atol=1e-12)


def test_jacobian_equals_finite_differences_of_fk():
    for q in QS[:100]:
        J_fd = np.stack(
            [
                (pm.forward_kinematics(q + H * e) - pm.forward_kinematics(q - H * e)) / (2 * H)
                for e in np.eye(3)
            ],
            axis=1,
        )
        np.testing.assert_allclose(pm.jacobian(q), J_fd, atol=1e-8)


def test_fk_zero_pose():
    L = pm.LENGTHS
    np.testing.assert_allclose(
        pm.forward_kinematics(np.zeros(3)), [L.a2 + L.a3, L.d2, -L.d4], atol=1e-15
    )


@pytest.mark.parametrize("name, value", [("I6", 0.333), ("I7", 0.298)])
def test_table1_typos_corrected(name, value):
    assert getattr(pm.TABLE1, name) == value
