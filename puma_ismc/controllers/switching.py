"""Switching functions that stand in for sgn(s) in the ISMC's |s|^α sgn(s) (eq. 10, 11, 23).

Only the sgn factor is replaced; |s|^α stays. The paper uses sgn(s_i) ≈ sat(s_i/5) (φ = 5).
"""

from __future__ import annotations

from typing import Literal

import numpy as np

Switching = Literal["sign", "sat", "tanh"]
SWITCHING_CHOICES: tuple[str, ...] = ("sign", "sat", "tanh")


def switch(kind: Switching, phi: float | np.ndarray):
    """Return f(s) ≈ sgn(s): exact ``sign`` (sgn(0) = 0), ``sat`` = clip(s/φ, −1, 1), or
    ``tanh`` = tanh(s/φ). φ > 0 is the boundary-layer width (units of s); it may be an array
    (one φ per episode of a batch)."""
    if kind == "sign":
        return np.sign
    phi = np.asarray(phi, float)
    if not (phi > 0).all():
        raise ValueError(f"phi must be > 0, got {phi}")
    inv = 1.0 / phi
    if kind == "sat":
        # minimum/maximum: the same values as np.clip, at a quarter of its call overhead
        return lambda s: np.minimum(np.maximum(s * inv, -1.0), 1.0)
    if kind == "tanh":
        return lambda s: np.tanh(s * inv)
    raise ValueError(f"switching={kind!r} is not allowed; choose one of {SWITCHING_CHOICES}")
