"""PD plus gravity, eq. 5: τ = −Kp e − Kd ė + Ĝ(q) (joint space), and its task-space form
τ = Jᵀ(−Kp e − Kd ė) + Ĝ(q)."""

from __future__ import annotations

import numpy as np

from puma_ismc import paper_model as pm
from puma_ismc.controllers.base import GravityAt, Space, SpaceController


class PDLaw:
    """u = −Kp e − Kd ė. Records s = ė + (Kp/Kd) e, so that u = −Kd s (PD's sliding variable)."""

    def __init__(self, Kp: float | np.ndarray, Kd: float | np.ndarray):
        self.Kp = np.broadcast_to(np.asarray(Kp, float), (3,)).copy()
        self.Kd = np.broadcast_to(np.asarray(Kd, float), (3,)).copy()
        self._lam = self.Kp / self.Kd
        self.reset()

    def reset(self) -> None:
        self.s = np.zeros(3)
        self.tau0 = np.zeros(3)

    def __call__(self, e: np.ndarray, ed: np.ndarray) -> np.ndarray:
        self.s = ed + self._lam * e
        return -self.Kd * self.s


def pd_gravity_controller(
    Kp: float,
    Kd: float,
    space: Space = "joint",
    gravity_at: GravityAt = "measured",
    params: pm.Table1 = pm.TABLE1,
) -> SpaceController:
    """PD plus gravity (eq. 5). Paper gains: joint Kp = 500, Kd = 100; task Kp = 5000, Kd = 1000."""
    return SpaceController(PDLaw(Kp, Kd), space, gravity_at, params)
