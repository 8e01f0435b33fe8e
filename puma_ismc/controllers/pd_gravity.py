"""PD plus gravity, eq. 5: τ = −Kp e − Kd ė + Ĝ(q) (joint space), and its task-space form
τ = Jᵀ(−Kp e − Kd ė) + Ĝ(q)."""

from __future__ import annotations

import numpy as np

from puma_ismc import paper_model as pm
from puma_ismc.controllers.base import GravityAt, Space, SpaceController


class PDLaw:
    """u = −Kp e − Kd ė. Records s = ė + (Kp/Kd) e, so that u = −Kd s (PD's sliding variable)."""

    def __init__(self, Kp: float | np.ndarray, Kd: float | np.ndarray):
        self.Kp = np.asarray(Kp, float)
        self.Kd = np.asarray(Kd, float)
        self._lam = self.Kp / self.Kd
        self.reset()

    def reset(self, shape: tuple[int, ...] = (3,)) -> None:
        self.s = np.zeros(shape)
        self.tau0 = np.zeros(shape)

    def __call__(self, e: np.ndarray, ed: np.ndarray) -> np.ndarray:
        self.s = ed + self._lam * e
        return -self.Kd * self.s


def pd_gravity_controller(
    Kp: float | np.ndarray,
    Kd: float | np.ndarray,
    space: Space = "joint",
    gravity_at: GravityAt = "measured",
    params: pm.Table1 = pm.TABLE1,
) -> SpaceController:
    """PD plus gravity (eq. 5). Paper gains: joint Kp = 500, Kd = 100; task Kp = 5000, Kd = 1000."""
    return SpaceController(PDLaw(Kp, Kd), space, gravity_at, params)
