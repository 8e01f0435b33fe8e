"""Switching functions that stand in for sgn(s) in the ISMC's |s|^α sgn(s) (eq. 10, 11, 23).

Only the sgn factor is replaced; |s|^α stays. The paper uses sgn(s_i) ≈ sat(s_i/5) (φ = 5).

Each comes in two forms: :func:`switch` on arrays, and :func:`switch_float` on one Python float
(the fast path of a single episode). Where both exist they give the same bits: comparisons,
one multiplication and IEEE selection, no library function whose vectorised numpy loop may
round differently from ``math`` (tanh has no float form for that reason).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal

import numpy as np

Switching = Literal["sign", "sat", "tanh"]
SWITCHING_CHOICES: tuple[str, ...] = ("sign", "sat", "tanh")


def _check(kind: str, phi: float | np.ndarray) -> np.ndarray:
    if kind not in SWITCHING_CHOICES:
        raise ValueError(f"switching={kind!r} is not allowed; choose one of {SWITCHING_CHOICES}")
    phi = np.asarray(phi, float)
    if kind != "sign" and not (phi > 0).all():
        raise ValueError(f"phi must be > 0, got {phi}")
    return phi


def switch(kind: Switching, phi: float | np.ndarray):
    """Return f(s) ≈ sgn(s) on arrays: exact ``sign`` (sgn(0) = 0), ``sat`` = clip(s/φ, −1, 1),
    or ``tanh`` = tanh(s/φ). φ > 0 is the boundary-layer width (units of s); it may be an array
    (one φ per episode of a batch)."""
    phi = _check(kind, phi)
    if kind == "sign":
        return np.sign
    # constants held as arrays: a Python float operand costs numpy ≈ 0.2 µs per call to
    # convert, a tenth of an ISMC step (the same values, bit for bit)
    inv = np.asarray(1.0 / phi)
    lo, hi = np.asarray(-1.0), np.asarray(1.0)
    minimum, maximum, tanh = np.minimum, np.maximum, np.tanh
    if kind == "sat":
        # minimum/maximum: the same values as np.clip, at a quarter of its call overhead
        return lambda s: minimum(maximum(s * inv, lo), hi)
    return lambda s: tanh(s * inv)


def switch_float(kind: Switching, phi: float) -> Callable[[float], float] | None:
    """:func:`switch` on one float, bit for bit the same as the array form (NaN stays NaN, and
    sgn(±0) = +0 as ``np.sign`` gives); None for ``tanh``, which has no such form."""
    inv = float(1.0 / _check(kind, phi))
    if kind == "sign":
        return lambda s: 1.0 if s > 0.0 else -1.0 if s < 0.0 else s - s
    if kind == "sat":

        def sat(s: float) -> float:
            y = s * inv
            return -1.0 if y < -1.0 else 1.0 if y > 1.0 else y

        return sat
    return None
