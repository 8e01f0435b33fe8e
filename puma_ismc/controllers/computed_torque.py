"""Computed-torque control with the paper's closed form, a model-based reference point:

    τ = M̂(q)(q̈_d − Kp e − Kd ė) + Ĉ(q, q̇)q̇ + Ĝ(q)      (joint space, e = q − q_d)

With an exact model the closed loop is ë + Kd ė + Kp e = 0 (plus load and saturation effects).
"""

from __future__ import annotations

import numpy as np

from puma_ismc import paper_model as pm
from puma_ismc.controllers.base import matvec


class ComputedTorque:
    space = "joint"

    def __init__(
        self, Kp: float | np.ndarray, Kd: float | np.ndarray, params: pm.Table1 = pm.TABLE1
    ):
        self.Kp = np.asarray(Kp, float)
        self.Kd = np.asarray(Kd, float)
        self.params = params
        self.reset()

    def reset(self, shape: tuple[int, ...] = (3,)) -> None:
        self.e = np.zeros(shape)
        self.s = np.zeros(shape)
        self.tau0 = np.zeros(shape)

    def __call__(self, t, q, qd, ref_pos, ref_vel, ref_acc):
        e = q - ref_pos
        ed = qd - ref_vel
        v = ref_acc - self.Kp * e - self.Kd * ed
        self.e = e
        self.s = ed + (self.Kp / self.Kd) * e
        return matvec(pm.mass_matrix(q, self.params), v) + pm.bias(q, qd, self.params)
