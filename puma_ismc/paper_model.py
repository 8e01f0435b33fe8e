"""The paper's closed-form PUMA 560 model (Ablay, section 3), wrist locked at q4 = q5 = q6 = 0.

Everything here is the *paper's* model: eq. 24 with Table 1's constants, the torque limits of
section 3, the forward kinematics of eq. 25 and its Jacobian, eq. 26. The MuJoCo model in
``assets/puma560.xml`` is fitted to reproduce these functions (see ``puma_ismc.mjcf``).

Units: rad, rad/s, kg·m², N·m, m. Joint order (q1, q2, q3). Positions are in *eq. 25's frame*:
the robot's base frame with z pointing **down** (gravity is +z there), see
``../shared/notes/puma560-model.md`` §5 and the README.

Corrections of the printed paper (each is repeated where the code uses it):

* Table 1: I6 = 0.333 and I7 = 0.298 kg·m² (printed as 333 and 298). Recursive Newton-Euler on
  Armstrong's link data gives I6 + 2·I15 = 0.3362 and I7 + I21 + 2·I15 = 0.3010.
* m22 contains I12·C3, not I12·C2: an entry of M for joint 2 cannot depend on q2 (the arm's
  inertia about joint 2 is invariant under rotation about joint 2), and b223 = ∂m22/∂q3, as
  printed, needs C3.
* C223 and S223 (used in b112, never defined in the paper) are cos(2q2 + q3) and sin(2q2 + q3);
  SSi = sin², CCi = cos², SCi = sin·cos.
* b115 lacks the coefficient I20 (wrist term; irrelevant with the wrist locked, not used here).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

__all__ = [
    "TABLE1",
    "TORQUE_LIMITS",
    "TORQUE_LIMITS_ARM",
    "Lengths",
    "LENGTHS",
    "Q_REFERENCE",
    "Space",
    "Table1",
    "bias",
    "coriolis_centrifugal",
    "forward_kinematics",
    "gravity",
    "jacobian",
    "mass_matrix",
    "potential_energy",
    "task_kinematics",
]

#: The paper's two spaces: a controller's reference and errors are joint angles (rad, section
#: 3.1) or the wrist centre in eq. 25's frame (m, section 3.2).
Space = Literal["joint", "task"]

# The paper's experiment conditions (section 3), each defined here only: the episode config's
# defaults (puma_ismc/config.py) and the defaults of the classes that apply them (sensors,
# disturbances, references) read them.

#: The paper's constant joint reference q_d = (π/4, π/2, −π/4), rad (section 3.1).
Q_REFERENCE = np.array([np.pi / 4, np.pi / 2, -np.pi / 4])
#: The sinusoidal joint reference q_c + A sin(ω t): the paper plots one but gives no formula;
#: our choice A = 0.5 rad, ω = 1 rad/s about q_c = :data:`Q_REFERENCE` (README, "Choices").
SINUSOID_AMPLITUDE = 0.5
SINUSOID_OMEGA = 1.0
#: The task-space circle of section 3.2 in eq. 25's frame: centre (m), radius (m), ω (rad/s).
CIRCLE_CENTER = (0.25, 0.25, 0.0)
CIRCLE_RADIUS = 0.1
CIRCLE_OMEGA = 1.0
#: Measurement noise of section 3: Gaussian, σ(q) = 0.172° and σ(q̇) = 0.5°/s (deg, deg/s).
NOISE_SIGMA_Q_DEG = 0.172
NOISE_SIGMA_QD_DEG = 0.5
#: The step load of section 3: 10 N·m on joints 1–3 from t = 5 s (N·m, s).
LOAD_TORQUE = (10.0, 10.0, 10.0)
LOAD_TIME = 5.0

#: Torque limits of the six joints, N·m (section 3: |τ1| ≤ 97.6, ..., |τ6| ≤ 21.3).
TORQUE_LIMITS = np.array([97.6, 186.4, 89.4, 24.2, 20.1, 21.3])
#: Torque limits of the three arm joints, N·m.
TORQUE_LIMITS_ARM = TORQUE_LIMITS[:3].copy()


@dataclass(frozen=True)
class Table1:
    """Table 1 of the paper: inertial constants I1..I23 and Im1..Im6 (kg·m²), gravity g1..g5 (N·m).

    Im1..Im6 are the motor and drive inertias as seen at the joint (MuJoCo ``armature``).
    """

    I1: float = 1.43
    I2: float = 1.75
    I3: float = 1.38
    I4: float = 0.69
    I5: float = 0.372
    I6: float = 0.333  # printed "333": typo (RNE on Armstrong's data gives I6 + 2·I15 = 0.3362)
    I7: float = 0.298  # printed "298": typo (RNE gives I7 + I21 + 2·I15 = 0.3010)
    I8: float = -0.134
    I9: float = 0.0238
    I10: float = -0.0213
    I11: float = -0.0142
    I12: float = -0.011
    I13: float = -0.00379
    I14: float = 0.00164
    I15: float = 0.00125
    I16: float = 0.00124
    I17: float = 0.000642
    I18: float = 0.000431
    I19: float = 0.0003
    I20: float = -0.000202
    I21: float = -0.0001
    I22: float = -0.000058
    I23: float = 0.00004
    Im1: float = 1.14
    Im2: float = 4.71
    Im3: float = 0.827
    Im4: float = 0.2
    Im5: float = 0.179
    Im6: float = 0.193
    g1: float = -37.2
    g2: float = -8.44
    g3: float = 1.02
    g4: float = 0.249
    g5: float = -0.0282

    @property
    def armature(self) -> np.ndarray:
        """Im1..Im6 as an array, kg·m²."""
        return np.array([self.Im1, self.Im2, self.Im3, self.Im4, self.Im5, self.Im6])


TABLE1 = Table1()


@dataclass(frozen=True)
class Lengths:
    """Link lengths of eq. 25 and eq. 26, m, as printed beside eq. 25.

    Table 2 prints d2 = 0.14909 and d4 = 0.43307 (the same lengths to 5 digits); eq. 25's text
    gives the values below, which are the ones used with the equations.
    """

    a2: float = 0.4318
    a3: float = 0.0203
    d2: float = 0.1491
    d4: float = 0.4331


LENGTHS = Lengths()


def _trig(q: np.ndarray):
    q = np.asarray(q, dtype=float)
    q1, q2, q3 = q[..., 0], q[..., 1], q[..., 2]
    return (np.sin(q1), np.cos(q1), np.sin(q2), np.cos(q2), np.sin(q3), np.cos(q3),
            np.sin(q2 + q3), np.cos(q2 + q3))  # fmt: skip


def mass_matrix(q: np.ndarray, p: Table1 = TABLE1) -> np.ndarray:
    """M(q) of eq. 24, 3×3 block of joints 1–3 (kg·m²), motor inertias included.

    ``q`` has shape (..., 3); the result has shape (..., 3, 3).
    """
    _, _, S2, C2, S3, C3, S23, C23 = _trig(q)
    m11 = (
        p.Im1
        + p.I1
        + p.I3 * C2 * C2
        + (p.I7 + p.I21 + 2 * p.I15) * S23 * S23
        + (p.I10 + 2 * p.I22) * S23 * C23
        + p.I11 * S2 * C2
        + 2 * C2 * (p.I5 * S23 + p.I12 * C23 + p.I16 * S23)
    )
    m12 = p.I4 * S2 + (p.I8 - p.I18) * C23 + p.I9 * C2 + p.I13 * S23
    m13 = (p.I8 - p.I18) * C23 + p.I13 * S23
    # Printed with I12·C2; corrected to I12·C3 (m22 cannot depend on q2; b223 = ∂m22/∂q3).
    m22 = p.Im2 + p.I2 + p.I6 + 2 * (p.I5 * S3 + p.I12 * C3 + p.I15 + p.I16 * S3)
    m23 = p.I5 * S3 + p.I6 + p.I12 * C3 + p.I16 * S3 + 2 * p.I15
    m33 = np.broadcast_to(p.Im3 + p.I6 + 2 * p.I15, np.shape(m11))
    return np.stack(
        [
            np.stack([m11, m12, m13], axis=-1),
            np.stack([m12, m22, m23], axis=-1),
            np.stack([m13, m23, m33], axis=-1),
        ],
        axis=-2,
    )


def coriolis_centrifugal(q: np.ndarray, qd: np.ndarray, p: Table1 = TABLE1) -> np.ndarray:
    """The velocity terms of eq. 24, B(q)[q̇_i q̇_j] + C(q)[q̇_i²], as a torque vector (N·m).

    This is what the issue calls C(q, q̇)q̇. b_ijk multiplies q̇_j q̇_k in τ_i, c_ij multiplies
    q̇_j². C223 and S223 (undefined in the paper) are read as cos/sin(2q2 + q3). The b_ijk not
    printed (b212, b213, b312, b323) are zero for this geometry.
    """
    q = np.asarray(q, dtype=float)
    _, _, S2, C2, S3, C3, S23, C23 = _trig(q)
    qd = np.asarray(qd, dtype=float)
    v1, v2, v3 = qd[..., 0], qd[..., 1], qd[..., 2]
    C223 = np.cos(2 * q[..., 1] + q[..., 2])
    S223 = np.sin(2 * q[..., 1] + q[..., 2])
    I7s = p.I7 + 2 * p.I15 + p.I21
    cos_2_23 = 1 - 2 * S23 * S23  # cos(2(q2 + q3))
    b112 = (
        2 * (-p.I3 * S2 * C2 + (p.I5 + p.I16) * C223 + I7s * S23 * C23 - p.I12 * S223)
        + (p.I10 + 2 * p.I22) * cos_2_23
        + p.I11 * (1 - 2 * S2 * S2)
    )
    b113 = (
        2 * ((p.I5 + p.I16) * C2 * C23 + I7s * S23 * C23 - p.I12 * C2 * S23 + p.I22 * cos_2_23)
        + p.I10 * cos_2_23
    )
    b123 = 2 * (-p.I8 * S23 + p.I13 * C23 + p.I18 * S23)
    b223 = 2 * (-p.I12 * S3 + p.I5 * C3 + p.I16 * C3)
    c12 = p.I4 * C2 - p.I8 * S23 - p.I9 * S2 + p.I13 * C23 + p.I18 * S23
    c13 = 0.5 * b123
    c21 = -0.5 * b112
    c23 = 0.5 * b223
    c31 = -0.5 * b113
    c32 = -c23
    h1 = b112 * v1 * v2 + b113 * v1 * v3 + b123 * v2 * v3 + c12 * v2 * v2 + c13 * v3 * v3
    h2 = b223 * v2 * v3 + c21 * v1 * v1 + c23 * v3 * v3
    h3 = c31 * v1 * v1 + c32 * v2 * v2
    return np.stack([h1, h2, h3], axis=-1)


def gravity(q: np.ndarray, p: Table1 = TABLE1) -> np.ndarray:
    """G(q) of eq. 24 (N·m): the torque that holds the arm still, G1 = 0.

    Sign convention of Armstrong et al.: at q = 0 (upper arm horizontal, forearm vertical up),
    G = (0, g1 + g4, g4) = (0, -36.95, 0.249).
    """
    S2, C2, S23, C23 = _arm_trig(q)  # only the four sines/cosines G needs: a controller's step
    G3 = p.g2 * S23 + p.g4 * C23 + p.g5 * S23
    G2 = p.g1 * C2 + p.g3 * S2 + G3
    out = np.zeros((*S2.shape, 3))  # (filled in place: np.stack costs as much as G)
    out[..., 1], out[..., 2] = G2, G3
    return out


def potential_energy(q: np.ndarray, p: Table1 = TABLE1) -> np.ndarray:
    """A potential V(q) (J, up to a constant) with G = ∂V/∂q: G is conservative."""
    _, _, S2, C2, _, _, S23, C23 = _trig(q)
    return p.g1 * S2 - p.g3 * C2 - (p.g2 + p.g5) * C23 + p.g4 * S23


def bias(q: np.ndarray, qd: np.ndarray, p: Table1 = TABLE1) -> np.ndarray:
    """C(q, q̇)q̇ + G(q), N·m (MuJoCo's ``qfrc_bias`` for the same robot)."""
    return coriolis_centrifugal(q, qd, p) + gravity(q, p)


def _arm_trig(q: np.ndarray):
    """sin and cos of q2 and q2 + q3, each of shape q.shape[:-1]: the four of the eight of
    :func:`_trig` that G uses (a sine costs ≈ 10 ns per element)."""
    q = np.asarray(q, dtype=float)
    q2, q23 = q[..., 1], q[..., 1] + q[..., 2]
    return np.sin(q2), np.cos(q2), np.sin(q23), np.cos(q23)


def _wrist_trig(q: np.ndarray):
    """sin and cos of q1, q2 and q2 + q3: the six of the eight of :func:`_trig` that eqs.
    25–26 use (most of FK's time)."""
    q1 = np.asarray(q, dtype=float)[..., 0]
    return (np.sin(q1), np.cos(q1), *_arm_trig(q))


def forward_kinematics(q: np.ndarray, L: Lengths = LENGTHS) -> np.ndarray:
    """Eq. 25: wrist-centre position (m) in eq. 25's frame. Shape (..., 3)."""
    S1, C1, S2, C2, S23, C23 = _wrist_trig(q)
    r = L.a2 * C2 + L.a3 * C23 + L.d4 * S23
    x = C1 * r - L.d2 * S1
    y = S1 * r + L.d2 * C1
    z = L.a2 * S2 + L.a3 * S23 - L.d4 * C23
    return np.stack([x, y, z], axis=-1)


def jacobian(q: np.ndarray, L: Lengths = LENGTHS) -> np.ndarray:
    """Eq. 26: J = ∂x/∂q of eq. 25 (m/rad). Shape (..., 3, 3)."""
    S1, C1, S2, C2, S23, C23 = _wrist_trig(q)
    r = L.a2 * C2 + L.a3 * C23 + L.d4 * S23
    dr2 = -L.a2 * S2 - L.a3 * S23 + L.d4 * C23
    dr3 = -L.a3 * S23 + L.d4 * C23
    zero = np.zeros_like(r)
    return np.stack(
        [
            np.stack([-S1 * r - L.d2 * C1, C1 * dr2, C1 * dr3], axis=-1),
            np.stack([C1 * r - L.d2 * S1, S1 * dr2, S1 * dr3], axis=-1),
            np.stack([zero, L.d4 * S23 + L.a3 * C23 + L.a2 * C2, L.d4 * S23 + L.a3 * C23], axis=-1),
        ],
        axis=-2,
    )


# --- fast path of eq. 25, 26 and 19-20 for the task-space controllers ------------------------
#
# A controller step needs x(q) (eq. 25), J q̇ (eq. 19) and Jᵀ F (eq. 20) at one measured q, a
# few dozen flops that numpy spends ~30 µs on for a (3,) q (one ufunc call per term, np.stack).
# Here the sines and cosines come from ``math`` and the rest is +, −, × only, written once in
# :func:`_wrist_terms` and :func:`_jqd_jtf` for Python floats (one episode) and (B,) arrays (a
# batch): IEEE arithmetic gives the same bits either way, and the batch takes its sines from
# ``math`` too (per element), so a batched episode equals a single one bit for bit. The values
# equal :func:`forward_kinematics` and :func:`jacobian` to rounding (≈ 1e-16, tested), not bit
# for bit: the terms are grouped differently.

_A2, _A3, _D2, _D4 = LENGTHS.a2, LENGTHS.a3, LENGTHS.d2, LENGTHS.d4


def _wrist_terms(S1, C1, S2, C2, S23, C23):
    """Eq. 25's x, y, z and eq. 26's entries (m, m/rad) from sin/cos of q1, q2, q2 + q3.

    J = [[−y, C1·dr2, C1·dr3], [x, S1·dr2, S1·dr3], [0, j21, j22]]; floats or arrays alike.
    """
    w = _A3 * C23 + _D4 * S23  # = j22
    r = _A2 * C2 + w  # = j21
    x = C1 * r - _D2 * S1
    y = S1 * r + _D2 * C1
    z = _A2 * S2 + _A3 * S23 - _D4 * C23
    dr3 = _D4 * C23 - _A3 * S23
    dr2 = dr3 - _A2 * S2
    return x, y, z, dr2, dr3, r, w


def _jqd(S1, C1, x, y, dr2, dr3, j21, j22, v1, v2, v3):
    """J q̇ (eq. 19, m/s) from :func:`_wrist_terms`' values; floats or arrays alike."""
    g = dr2 * v2 + dr3 * v3
    return C1 * g - y * v1, S1 * g + x * v1, j21 * v2 + j22 * v3


def _jtf(S1, C1, x, y, dr2, dr3, j21, j22, f1, f2, f3):
    """Jᵀ F (eq. 20, N·m) from :func:`_wrist_terms`' values; floats or arrays alike."""
    h = C1 * f1 + S1 * f2
    return x * f2 - y * f1, dr2 * h + j21 * f3, dr3 * h + j22 * f3


def _sin_cos(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """math.sin and math.cos of each element of a (B,) array (the single-episode path's bits)."""
    vals = v.tolist()
    return np.array([math.sin(a) for a in vals]), np.array([math.cos(a) for a in vals])


def task_kinematics_floats(
    q: Sequence[float], qd: Sequence[float]
) -> tuple[tuple[float, float, float], tuple[float, float, float], Callable[..., tuple]]:
    """:func:`task_kinematics` of one episode on Python floats: x (m) and J q̇ (m/s) as tuples,
    and F ↦ Jᵀ F (eq. 20) taking the three components of F (N) and returning three N·m."""
    q1, q2, q3 = q
    q23 = q2 + q3
    S1, C1, S2, C2 = math.sin(q1), math.cos(q1), math.sin(q2), math.cos(q2)
    S23, C23 = math.sin(q23), math.cos(q23)
    x, y, z, dr2, dr3, j21, j22 = _wrist_terms(S1, C1, S2, C2, S23, C23)
    terms = (S1, C1, x, y, dr2, dr3, j21, j22)

    def jac_t(f1: float, f2: float, f3: float) -> tuple:
        return _jtf(*terms, f1, f2, f3)

    return (x, y, z), _jqd(*terms, *qd), jac_t


def task_kinematics(
    q: np.ndarray, qd: np.ndarray
) -> tuple[np.ndarray, np.ndarray, Callable[[np.ndarray], np.ndarray]]:
    """Eq. 25 at ``q`` (x, m), eq. 19's J q̇ (m/s) and the map F ↦ Jᵀ F of eq. 20 (N → N·m), in
    eq. 25's frame, for q, q̇ of shape (3,) (rad, rad/s) or (B, 3); the fast path of a
    task-space controller step (see the comment above :func:`_wrist_terms`)."""
    if np.ndim(q) == 1:
        x, xd, jtf = task_kinematics_floats(q.tolist(), qd.tolist())

        def jac_t(f: np.ndarray) -> np.ndarray:
            return np.array(jtf(*f.tolist()))

        return np.array(x), np.array(xd), jac_t
    q = np.asarray(q, float)
    (S1, C1), (S2, C2) = _sin_cos(q[:, 0]), _sin_cos(q[:, 1])
    S23, C23 = _sin_cos(q[:, 1] + q[:, 2])
    x, y, z, dr2, dr3, j21, j22 = _wrist_terms(S1, C1, S2, C2, S23, C23)
    terms = (S1, C1, x, y, dr2, dr3, j21, j22)

    def jac_t_batch(f: np.ndarray) -> np.ndarray:
        return np.stack(_jtf(*terms, f[:, 0], f[:, 1], f[:, 2]), axis=-1)

    xd = np.stack(_jqd(*terms, qd[:, 0], qd[:, 1], qd[:, 2]), axis=-1)
    return np.stack((x, y, z), axis=-1), xd, jac_t_batch
