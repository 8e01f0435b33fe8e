"""The controller protocol, and the joint/task-space plumbing every controller shares.

A controller is reset at the start of an episode, then called once per control period with the
time (s), the *measured* q (rad) and q̇ (rad/s) and the reference sampled at that time; it
returns the commanded joint torques (N·m). It may keep state. After each call it exposes the
error ``e``, the sliding variable ``s`` and the integral state ``tau0`` of that step, which the
episode loop records.
"""

from __future__ import annotations

from typing import Literal, Protocol, runtime_checkable

import numpy as np

from puma_ismc import paper_model as pm

Space = Literal["joint", "task"]
GravityAt = Literal["measured", "reference", "none"]


@runtime_checkable
class Controller(Protocol):
    """What the episode loop needs from a controller.

    Arrays have shape (3,) for one episode or (B, 3) for a batch of B episodes run together
    (``puma_ismc.batch``); the same code serves both, elementwise, so both give the same numbers.
    """

    space: Space  #: the space of ``ref_*``, ``e`` and ``s``: joint (rad) or task (m, eq. 25 frame)
    e: np.ndarray  #: error of the last call, q − q_d (rad) or x − x_d (m)
    s: np.ndarray  #: sliding variable of the last call, ė + K e
    tau0: np.ndarray  #: integral state of the last call (N·m in joint space, N in task space)

    def reset(self, shape: tuple[int, ...] = (3,)) -> None: ...

    def __call__(
        self,
        t: float,
        q: np.ndarray,
        qd: np.ndarray,
        ref_pos: np.ndarray,
        ref_vel: np.ndarray,
        ref_acc: np.ndarray,
    ) -> np.ndarray: ...


def matvec(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """A x for 3×3 A, written out so that (3,) and batched (B, 3) inputs give identical bits."""
    return (
        A[..., :, 0] * x[..., 0, None]
        + A[..., :, 1] * x[..., 1, None]
        + A[..., :, 2] * x[..., 2, None]
    )


def matvec_t(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Aᵀ x for 3×3 A, written out like :func:`matvec`."""
    return (
        A[..., 0, :] * x[..., 0, None]
        + A[..., 1, :] * x[..., 1, None]
        + A[..., 2, :] * x[..., 2, None]
    )


class ErrorLaw(Protocol):
    """A model-free law u(e, ė) in one space: joint (u in N·m) or task (u = F in N, eq. 23)."""

    s: np.ndarray
    tau0: np.ndarray

    def reset(self, shape: tuple[int, ...] = (3,)) -> None: ...

    def __call__(self, e: np.ndarray, ed: np.ndarray) -> np.ndarray: ...


class SpaceController:
    """An :class:`ErrorLaw` applied in joint space (τ = u) or task space (τ = Jᵀ F, eq. 20),
    plus an optional gravity estimate Ĝ from the closed form (eq. 5).

    In task space e = x − x_d with x from eq. 25 and ẋ = J q̇ (eq. 19) at the *measured* q, q̇.
    ``gravity_at``: "measured" gives Ĝ(q), "reference" Ĝ(q_d) (joint space only: the paper's
    "PD plus desired gravity"), "none" no model term (the ISMC).
    """

    def __init__(
        self,
        law: ErrorLaw,
        space: Space = "joint",
        gravity_at: GravityAt = "none",
        params: pm.Table1 = pm.TABLE1,
    ):
        if space == "task" and gravity_at == "reference":
            raise ValueError(
                "gravity_at='reference' needs a joint reference; use 'measured' in task space"
            )
        self.law = law
        self.space = space
        self.gravity_at = gravity_at
        self.params = params
        self.reset()

    def reset(self, shape: tuple[int, ...] = (3,)) -> None:
        self.law.reset(shape)
        self.e = np.zeros(shape)
        self.s = np.zeros(shape)
        self.tau0 = np.zeros(shape)

    def __call__(self, t, q, qd, ref_pos, ref_vel, ref_acc):
        if self.space == "joint":
            e = q - ref_pos
            ed = qd - ref_vel
            tau = self.law(e, ed)
        else:
            J = pm.jacobian(q)
            e = pm.forward_kinematics(q) - ref_pos
            ed = matvec(J, qd) - ref_vel
            tau = matvec_t(J, self.law(e, ed))  # eq. 20
        if self.gravity_at == "measured":
            tau = tau + pm.gravity(q, self.params)
        elif self.gravity_at == "reference":
            tau = tau + pm.gravity(ref_pos, self.params)
        self.e, self.s, self.tau0 = e, self.law.s, self.law.tau0
        return tau
