"""Computed-torque control with the paper's closed form, a model-based reference point:

    τ = M̂(q)(q̈_d − Kp e − Kd ė) + Ĉ(q, q̇)q̇ + Ĝ(q)      (joint space, e = q − q_d)

With an exact model the closed loop is ë + Kd ė + Kp e = 0 (plus load and saturation effects).
"""

from __future__ import annotations

import numpy as np

from puma_ismc import paper_model as pm


class ComputedTorque:
    space = "joint"

    def __init__(self, Kp: float, Kd: float, params: pm.Table1 = pm.TABLE1):
        self.Kp = float(Kp)
        self.Kd = float(Kd)
        self.params = params
        self.reset()

    def reset(self) -> None:
        self.e = np.zeros(3)
        self.s = np.zeros(3)
        self.tau0 = np.zeros(3)

    def __call__(self, t, q, qd, ref_pos, ref_vel, ref_acc):
        e = q - ref_pos
        ed = qd - ref_vel
        v = ref_acc - self.Kp * e - self.Kd * ed
        self.e = e
        self.s = ed + (self.Kp / self.Kd) * e
        return pm.mass_matrix(q, self.params) @ v + pm.bias(q, qd, self.params)
