"""The model-free continuous integral sliding mode controller (ISMC), eq. 10 and eq. 23.

    τ  = −K0 s − K1 |s|^α sgn(s) − τ0          (joint space, eq. 10; task space: F, f0, eq. 23)
    τ̇0 = K2 |s|^α sgn(s)
    s  = ė + K e

sgn is replaced by the chosen switching function (``switching.py``). τ0 starts at 0 and is
integrated with forward Euler at the control period: the τ0 used at step k is
τ0(k) = τ0(k−1) + dt K2 |s(k−1)|^α sgn(s(k−1)).

Sign convention: the torque *subtracts* τ0, so at a steady state of eq. 24,
τ0 → −(G(q) + τ_l) (eq. 17 reads G = −K2 ∫|s|^α sgn(s) dt = −τ0). The paper's Fig. 6 plots
τ0 → G + τ_l, i.e. the compensated torque −τ0; reports compare −τ0 with G + τ_l.
"""

from __future__ import annotations

import numpy as np

from puma_ismc.controllers.base import Space, SpaceController
from puma_ismc.controllers.switching import Switching, switch


class ISMCLaw:
    """Eq. 10 / eq. 23 on an error e and its rate ė, with a control period ``dt`` (s)."""

    def __init__(
        self,
        K0: float | np.ndarray,
        K1: float | np.ndarray,
        K2: float | np.ndarray,
        K: float | np.ndarray,
        alpha: float,
        dt: float,
        switching: Switching = "sat",
        phi: float | np.ndarray = 5.0,
    ):
        self.K0, self.K1, self.K2, self.K = (np.asarray(g, float) for g in (K0, K1, K2, K))
        self.alpha = float(alpha)
        self.dt = float(dt)
        self._sw = switch(switching, phi)
        self._dtK2 = self.dt * self.K2
        self._negK0 = -self.K0
        self.reset()

    def reset(self, shape: tuple[int, ...] = (3,)) -> None:
        self.s = np.zeros(shape)
        self.tau0 = np.zeros(shape)
        self._tau0_next = np.zeros(shape)

    def __call__(self, e: np.ndarray, ed: np.ndarray) -> np.ndarray:
        s = ed + self.K * e
        w = np.power(np.abs(s), self.alpha) * self._sw(s)  # |s|^α sgn(s), eq. 11
        self.s = s
        self.tau0 = tau0 = self._tau0_next
        self._tau0_next = tau0 + self._dtK2 * w
        return self._negK0 * s - self.K1 * w - tau0


def ismc_controller(
    K0: float | np.ndarray,
    K1: float | np.ndarray,
    K2: float | np.ndarray,
    K: float | np.ndarray,
    alpha: float,
    dt: float,
    switching: Switching = "sat",
    phi: float | np.ndarray = 5.0,
    space: Space = "joint",
) -> SpaceController:
    """The model-free ISMC (no model term), in joint space (eq. 10) or task space (eq. 23,
    τ = Jᵀ F). Paper gains, joint: K0 = 60, K1 = 50, K2 = 200, K = 5, α = 0.5; task: ×10 on
    K0, K1, K2."""
    return SpaceController(ISMCLaw(K0, K1, K2, K, alpha, dt, switching, phi), space, "none")
