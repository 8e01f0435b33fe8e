"""Load the MuJoCo PUMA 560 and check it against the paper's closed form.

``load(wrist="locked")`` gives the 3-DOF arm the paper simulates (wrist welded at q4 = q5 = q6 = 0),
``load(wrist="free")`` the 6-DOF arm. ``python -m puma_ismc.model check`` prints the fidelity table.

Frames: eq. 25's frame is the ``base`` body's frame (z down, gravity +z there); use
:func:`site_position` and :func:`site_jacobian` to read the wrist centre in it.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from puma_ismc import paper_model as pm
from puma_ismc.exceptions import ModelError
from puma_ismc.resources import asset_path

ASSET_PATH = asset_path("puma560.xml")
WRIST_OPTIONS = ("locked", "free")
WRIST_JOINTS = ("j4", "j5", "j6")
SITE = "wrist_center"
BASE = "base"

#: Bounds of issue #2 for the locked model against the closed form.
BOUNDS = {"M_rel": 1e-3, "G_Nm": 0.01, "Cqd_Nm": 0.03, "pos_m": 1e-9, "jac": 1e-9}


def lock_wrist(spec: mujoco.MjSpec) -> None:
    """Weld the wrist at q4 = q5 = q6 = 0 in ``spec``: delete the wrist joints (their bodies then
    move with link 3), their motors, and the wrist entries of every keyframe."""
    nq_arm = 3
    for act in list(spec.actuators):
        if act.target in WRIST_JOINTS:
            spec.delete(act)
    for name in WRIST_JOINTS:
        spec.delete(spec.joint(name))
    for key in spec.keys:
        key.qpos = list(key.qpos)[:nq_arm]


def load_spec(path: str | Path | None = None, wrist: str = "locked") -> mujoco.MjSpec:
    """The MjSpec of the arm; raise ``ValueError`` for an unknown ``wrist`` and
    :class:`ModelError` naming the file for a missing or malformed MJCF."""
    if wrist not in WRIST_OPTIONS:
        raise ValueError(f"wrist={wrist!r} is not allowed; choose one of {WRIST_OPTIONS}")
    path = Path(path) if path is not None else ASSET_PATH
    if not path.is_file():
        raise ModelError(f"MJCF file not found: {path}")
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except Exception as exc:  # MuJoCo raises ValueError with its parser message
        raise ModelError(f"cannot parse MJCF file {path}: {exc}") from exc
    if wrist == "locked":
        lock_wrist(spec)
    return spec


def load(wrist: str = "locked", path: str | Path | None = None) -> mujoco.MjModel:
    """Compile the PUMA 560: ``wrist="locked"`` (3 DOF, the paper's plant) or ``"free"`` (6 DOF)."""
    spec = load_spec(path, wrist)
    try:
        return spec.compile()
    except Exception as exc:
        raise ModelError(f"MuJoCo cannot compile {path or ASSET_PATH}: {exc}") from exc


def base_frame(m: mujoco.MjModel, d: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
    """World position and rotation matrix of eq. 25's frame (the base body)."""
    b = m.body(BASE).id
    return d.xpos[b].copy(), d.xmat[b].reshape(3, 3).copy()


def site_position(m: mujoco.MjModel, d: mujoco.MjData) -> np.ndarray:
    """Wrist-centre position in eq. 25's frame (m); needs ``mj_kinematics`` or later."""
    p0, R = base_frame(m, d)
    return R.T @ (d.site_xpos[m.site(SITE).id] - p0)


def site_jacobian(m: mujoco.MjModel, d: mujoco.MjData) -> np.ndarray:
    """Translational Jacobian of the wrist centre in eq. 25's frame (m/rad), nv columns."""
    jacp = np.zeros((3, m.nv))
    mujoco.mj_jacSite(m, d, jacp, None, m.site(SITE).id)
    _, R = base_frame(m, d)
    return R.T @ jacp


def dynamics_terms(
    m: mujoco.MjModel, qs: np.ndarray, qds: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """MuJoCo's M(q) (``mj_fullM``), G(q) and C(q, q̇)q̇ (both from ``qfrc_bias``) at many states.

    ``qs`` and ``qds`` have shape (n, nv). Returns arrays of shape (n, nv, nv), (n, nv), (n, nv).
    """
    d = mujoco.MjData(m)
    n = len(qs)
    M = np.zeros((n, m.nv, m.nv))
    G = np.zeros((n, m.nv))
    H = np.zeros((n, m.nv))
    for i in range(n):
        d.qpos[:] = qs[i]
        d.qvel[:] = 0
        mujoco.mj_forward(m, d)
        mujoco.mj_fullM(m, d, M[i])
        G[i] = d.qfrc_bias
        d.qvel[:] = qds[i]
        mujoco.mj_forward(m, d)
        H[i] = d.qfrc_bias - G[i]
    return M, G, H


@dataclass(frozen=True)
class Fidelity:
    """Largest errors of the locked MuJoCo model against the closed form over ``n`` states."""

    n: int
    M_rel: float  #: max ‖M_mj − M‖_F / ‖M‖_F
    G_Nm: float  #: max |ΔG|, N·m
    Cqd_Nm: float  #: max |Δ(C q̇)|, N·m
    pos_m: float  #: max |Δx| of the wrist site against eq. 25, m
    jac: float  #: max |ΔJ| against eq. 26, m/rad

    def failures(self) -> list[str]:
        return [k for k, b in BOUNDS.items() if getattr(self, k) > b]


def random_states(n: int, seed: int = 0, qd_max: float = 3.0) -> tuple[np.ndarray, np.ndarray]:
    """q uniform over the whole circle, q̇ uniform in direction with |q̇| ≤ qd_max rad/s."""
    rng = np.random.default_rng(seed)
    qs = rng.uniform(-np.pi, np.pi, (n, 3))
    dirs = rng.normal(size=(n, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    qds = dirs * qd_max * rng.uniform(0, 1, (n, 1)) ** (1 / 3)
    return qs, qds


def fidelity(m: mujoco.MjModel | None = None, n: int = 1000, seed: int = 0) -> Fidelity:
    """Compare the locked model with the closed form (eq. 24–26) over ``n`` random states."""
    m = m if m is not None else load("locked")
    qs, qds = random_states(n, seed)
    M, G, H = dynamics_terms(m, qs, qds)
    Mc = pm.mass_matrix(qs)
    d = mujoco.MjData(m)
    pos_err = jac_err = 0.0
    for q in qs:
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        pos_err = max(pos_err, np.abs(site_position(m, d) - pm.forward_kinematics(q)).max())
        jac_err = max(jac_err, np.abs(site_jacobian(m, d) - pm.jacobian(q)).max())
    return Fidelity(
        n=n,
        M_rel=float((np.linalg.norm(M - Mc, axis=(1, 2)) / np.linalg.norm(Mc, axis=(1, 2))).max()),
        G_Nm=float(np.abs(G - pm.gravity(qs)).max()),
        Cqd_Nm=float(np.abs(H - pm.coriolis_centrifugal(qs, qds)).max()),
        pos_m=float(pos_err),
        jac=float(jac_err),
    )


def format_fidelity(f: Fidelity) -> str:
    rows = [
        ("mass matrix, rel. Frobenius", "M_rel", ""),
        ("gravity |ΔG|", "G_Nm", "N·m"),
        ("velocity terms |Δ(C q̇)|", "Cqd_Nm", "N·m"),
        ("wrist site position (eq. 25)", "pos_m", "m"),
        ("wrist site Jacobian (eq. 26)", "jac", "m/rad"),
    ]
    out = [
        f"Locked MuJoCo PUMA 560 vs the paper's closed form, {f.n} random states "
        "(q on the whole circle, |q̇| ≤ 3 rad/s)",
        f"{'quantity':32s} {'max error':>11s} {'bound':>9s} {'unit':6s} ok",
    ]
    for label, key, unit in rows:
        v, b = getattr(f, key), BOUNDS[key]
        out.append(f"{label:32s} {v:11.3e} {b:9.0e} {unit:6s} {'yes' if v <= b else 'NO'}")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m puma_ismc.model")
    sub = ap.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("check", help="fidelity of the locked model against the closed form")
    c.add_argument("-n", type=int, default=1000, help="number of random states (default 1000)")
    c.add_argument("--seed", type=int, default=0)
    c.add_argument("--model", type=Path, default=None, help="MJCF file (default: assets/)")
    args = ap.parse_args(argv)
    if args.n < 1:
        ap.error(f"-n must be a positive integer, got {args.n}")
    try:
        m = load("locked", args.model)
    except ModelError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    f = fidelity(m, n=args.n, seed=args.seed)
    print(format_fidelity(f))
    bad = f.failures()
    if bad:
        print(f"FAILED: {', '.join(bad)} above the bound")
        return 1
    print("all bounds hold")
    return 0


if __name__ == "__main__":
    sys.exit(main())
