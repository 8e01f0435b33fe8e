"""Derive the PUMA 560's link inertials and write ``assets/puma560.xml``.

Run ``python -m puma_ismc.mjcf`` to regenerate the file (``--check`` only compares). The inertials
are not typed in: they start from Armstrong, Khatib & Burdick's (1986) link data as restated in
Corke's ``mdl_puma560akb`` (with link 3's Izz = 0.086, the value that reproduces Table 1's I6),
are carried into eq. 25's frame, and five of them are then fitted, by Gauss-Newton least squares
against the closed form of ``puma_ismc.paper_model``, under physical-validity constraints.

Frames (see ``../shared/notes/puma560-model.md`` §5). Armstrong's frame A has z up and gravity
-z; eq. 25 is the forward kinematics of the *mirror image* of that arm. The MJCF builds that
mirror image in eq. 25's frame E = diag(1, 1, -1)·A, which is the ``base`` body's frame: z points
down, gravity is +z. Joint axes transform as pseudovectors (j1 = +z, j2 = j3 = -y in E), so
M(q) and G(q) are Armstrong's at the same q. The base body hangs under the world rotated 180°
about x, so the world keeps MuJoCo's z-up convention and default gravity: a point p of eq. 25
lies at ``base_pos + (p_x, -p_y, -p_z)`` in the world.

Two reconciliations, both forced by the paper:

* the wrist masses stay where Armstrong measured them, 20.3 mm *behind* the elbow axis
  (a3 = -0.0203, which gives G3(0) = +g4), while the point of eq. 25 (a3 = +0.0203, d2 = 0.1491)
  is a separate site, ``wrist_center``, fixed in link 3;
* link 3's principal moments (0.066, 0.0125, 0.086) violate A + B >= C. δ = 0.004 kg·m² is
  added to the two moments perpendicular to the elbow axis; the closed form sees link 3 only
  through its moment about that axis and the difference of the other two, so the only effect,
  +δ on m11, is absorbed by the fitted Izz of link 1. ``balanceinertia`` is not used.

The fitted parameters (see ``FIT_PARAMETERS``) are link 1's Izz (→ I1), the split of link 2's
moments about the upper-arm and vertical axes (→ I3), link 2's centre of mass along the upper
arm (→ g1), link 3's centre of mass along the forearm (→ g2 + g5), and link 3's moment about the
elbow axis (→ I6 + 2 I15). The residual fit errors are what ``python -m puma_ismc.model check``
prints; Table 1's constants are rounded to 3 digits and tied to each other by physics (e.g.
I12/a2 = -g4/g), so they cannot be met exactly.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass, replace
from pathlib import Path

import mujoco
import numpy as np

from puma_ismc import paper_model as pm
from puma_ismc.model import ASSET_PATH, lock_wrist

GRAVITY = 9.81  #: m/s²
BASE_HEIGHT = 0.6718  #: m, shoulder height above the floor (Corke's pedestal), visual only
LINK3_DELTA = 0.004  #: kg·m², added to link 3's two off-axis moments (validity, see module doc)
LINK2_MARGIN = 0.06  #: kg·m², added to link 2's off-axis moments so that the I3 fit stays valid

# Armstrong et al. (1986) via Corke's mdl_puma560akb: modified DH (Craig),
# T_i = Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i) Tz(d_i).
# Columns: alpha_{i-1} (rad), a_{i-1} (m), d_i (m), mass (kg), COM in frame i (m),
# principal moments about the COM along frame-i axes (kg·m²).
_H = np.pi / 2
ARMSTRONG_LINKS = (
    (0.0, 0.0, 0.0, 1.0, (0, 0, 0), (0.0, 0.0, 0.35)),  # mass not measured; on the j1 axis
    (-_H, 0.0, 0.2435, 17.4, (0.068, 0.006, -0.016), (0.130, 0.524, 0.539)),
    (0.0, 0.4318, -0.0934, 4.8, (0.0, -0.070, 0.014), (0.066, 0.0125, 0.086)),
    (_H, -0.0203, 0.4331, 0.82, (0.0, 0.0, -0.019), (1.8e-3, 1.8e-3, 1.3e-3)),
    (-_H, 0.0, 0.0, 0.34, (0.0, 0.0, 0.0), (0.3e-3, 0.3e-3, 0.4e-3)),
    (_H, 0.0, 0.0, 0.09, (0.0, 0.0, 0.032), (0.15e-3, 0.15e-3, 0.04e-3)),
)
LINK1_MASS_NOTE = "link 1's mass is irrelevant: its centre of mass is on the j1 axis"

_MIRROR = np.diag([1.0, 1.0, -1.0])  # A -> E


@dataclass(frozen=True)
class Link:
    """One body's inertial in eq. 25's frame E at q = 0: position of the body frame (its joint),
    centre of mass relative to it (m), mass (kg) and diagonal inertia about the COM (kg·m²)."""

    name: str
    pos: np.ndarray
    com: np.ndarray
    mass: float
    inertia: np.ndarray


def _dh(alpha: float, a: float, d: float) -> np.ndarray:
    ca, sa = np.cos(alpha), np.sin(alpha)
    Rx = np.array([[1, 0, 0, 0], [0, ca, -sa, 0], [0, sa, ca, 0], [0, 0, 0, 1.0]])
    Tx = np.eye(4)
    Tx[0, 3] = a
    Tz = np.eye(4)
    Tz[2, 3] = d
    return Rx @ Tx @ Tz


def armstrong_links() -> list[Link]:
    """Armstrong's links carried into E at q = 0 (before any adjustment)."""
    T = np.eye(4)
    links = []
    for i, (alpha, a, d, mass, com, moments) in enumerate(ARMSTRONG_LINKS, start=1):
        T = T @ _dh(alpha, a, d)
        R = T[:3, :3]
        origin_E = _MIRROR @ T[:3, 3]
        com_E = _MIRROR @ (T[:3, :3] @ np.array(com, float) + T[:3, 3])
        inertia_E = _MIRROR @ R @ np.diag(moments) @ R.T @ _MIRROR
        assert np.allclose(inertia_E, np.diag(np.diag(inertia_E)), atol=1e-12)
        links.append(Link(f"link{i}", origin_E, com_E - origin_E, mass, np.diag(inertia_E).copy()))
    # Joint 2 sits on the j1 axis; place its body at the shoulder (origin) for a clean tree.
    links[1] = replace(links[1], com=links[1].com + links[1].pos, pos=np.zeros(3))
    return links


FIT_PARAMETERS = (
    "link1 Izz (about j1)",
    "link2 I about vertical minus I about upper arm",
    "link2 COM along upper arm",
    "link3 COM along forearm",
    "link3 I about elbow axis",
)


def adjusted_links(p: np.ndarray) -> list[Link]:
    """Armstrong's links with the five fitted parameters ``p`` (see FIT_PARAMETERS) applied.

    p = (Izz1, u, r2x, r3, Iyy3): link 2's moments become (Ixx + m, Izz, Iyy + m - u) with the
    validity margin m = LINK2_MARGIN; link 3's become (Ixx + δ, Iyy3, Izz + δ).
    """
    L = armstrong_links()
    izz1, u, r2x, r3, iyy3 = p
    L[0] = replace(L[0], inertia=np.array([izz1 / 2 + 0.01, izz1 / 2 + 0.01, izz1]))
    i2 = L[1].inertia
    L[1] = replace(
        L[1],
        inertia=np.array([i2[0] + LINK2_MARGIN, i2[1], i2[2] + LINK2_MARGIN - u]),
        com=np.array([r2x, L[1].com[1], L[1].com[2]]),
    )
    i3 = L[2].inertia
    L[2] = replace(
        L[2],
        inertia=np.array([i3[0] + LINK3_DELTA, iyy3, i3[2] + LINK3_DELTA]),
        com=np.array([L[2].com[0], L[2].com[1], -r3]),
    )
    return L


def initial_parameters() -> np.ndarray:
    """The fit's start: Armstrong's own values (u = 0)."""
    L = armstrong_links()
    return np.array([0.35, 0.0, L[1].com[0], -L[2].com[2], L[2].inertia[1]])


def _v(x) -> str:
    return " ".join(f"{float(v):.6g}" if abs(v) > 1e-15 else "0" for v in np.ravel(x))


def render_xml(links: list[Link], *, timestep: float = 0.001, integrator: str = "RK4") -> str:
    """The MJCF text for the 6-DOF arm with the given inertials."""
    arm = pm.TABLE1.armature
    lim = pm.TORQUE_LIMITS
    lk = pm.LENGTHS
    l1, l2, l3, l4, l5, l6 = links
    wrist = l4.pos - l3.pos  # wrist centre relative to the elbow (Armstrong, a3 = -0.0203)
    elbow = l3.pos
    # eq. 25's point at q = 0, relative to the elbow body: (a2 + a3, d2, -d4) - elbow
    site = np.array([lk.a2 + lk.a3, lk.d2, -lk.d4]) - elbow

    def inertial(k: Link) -> str:
        return f'<inertial pos="{_v(k.com)}" mass="{k.mass:.6g}" diaginertia="{_v(k.inertia)}"/>'

    def joint(i: int, axis: str) -> str:
        return f'<joint name="j{i}" axis="{axis}" armature="{arm[i - 1]:.6g}"/>'

    motors = "\n".join(
        f'    <motor name="m{i}" joint="j{i}" gear="1" ctrlrange="{-lim[i - 1]:.6g} {lim[i - 1]:.6g}"'
        f' forcerange="{-lim[i - 1]:.6g} {lim[i - 1]:.6g}"/>'
        for i in range(1, 7)
    )
    sh_y = l2.com[1]  # upper arm runs in the plane of link 2's COM
    return f"""<!-- PUMA 560, generated by `python -m puma_ismc.mjcf`; do not edit by hand.
     Dynamics: Armstrong, Khatib & Burdick (1986) link data, fitted to Ablay's Table 1 / eq. 24.
     Kinematics: eq. 25 at site "wrist_center". Body "base" carries eq. 25's frame (z down). -->
<mujoco model="puma560">
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>
  <option timestep="{timestep:.6g}" integrator="{integrator}" gravity="0 0 -{GRAVITY:.6g}">
    <flag contact="disable"/>
  </option>
  <visual>
    <global offwidth="1280" offheight="720"/>
  </visual>
  <default>
    <geom contype="0" conaffinity="0" group="1"/>
    <joint damping="0" frictionloss="0"/>
    <default class="shell">
      <geom rgba="0.82 0.80 0.74 1"/>
    </default>
    <default class="hub">
      <geom rgba="0.25 0.25 0.28 1"/>
    </default>
  </default>
  <worldbody>
    <light pos="1 -1 3" dir="-0.3 0.3 -1" directional="true"/>
    <geom name="floor" type="plane" size="1.5 1.5 0.05" rgba="0.55 0.6 0.65 1"/>
    <body name="base" pos="0 0 {BASE_HEIGHT:.6g}" quat="0 1 0 0">
      <geom name="pedestal" class="hub" type="cylinder" fromto="0 0 0.12 0 0 {BASE_HEIGHT:.6g}" size="0.09"/>
      <body name="link1">
        {inertial(l1)}
        {joint(1, "0 0 1")}
        <geom name="turret" class="shell" type="cylinder" fromto="0 0 0.14 0 0 -0.1" size="0.1"/>
        <body name="link2">
          {inertial(l2)}
          {joint(2, "0 -1 0")}
          <geom name="shoulder" class="hub" type="cylinder" fromto="0 0.02 0 0 {sh_y + 0.06:.6g} 0" size="0.09"/>
          <geom name="upper_arm" class="shell" type="capsule" fromto="0 {sh_y:.6g} 0 {elbow[0]:.6g} {sh_y:.6g} 0" size="0.065"/>
          <body name="link3" pos="{_v(elbow)}">
            {inertial(l3)}
            {joint(3, "0 -1 0")}
            <geom name="elbow" class="hub" type="cylinder" fromto="0 -0.04 0 0 {sh_y - elbow[1] + 0.07:.6g} 0" size="0.06"/>
            <geom name="forearm" class="shell" type="capsule" fromto="0 0 0 {_v(wrist)}" size="0.045"/>
            <site name="wrist_center" pos="{_v(site)}" size="0.012" rgba="0.9 0.2 0.2 1"/>
            <body name="link4" pos="{_v(wrist)}">
              {inertial(l4)}
              {joint(4, "0 0 1")}
              <geom name="wrist_roll" class="hub" type="cylinder" fromto="0 0 0.06 0 0 0.0" size="0.035"/>
              <body name="link5">
                {inertial(l5)}
                {joint(5, "0 -1 0")}
                <geom name="wrist_pitch" class="shell" type="cylinder" fromto="0 -0.035 0 0 0.035 0" size="0.032"/>
                <body name="link6">
                  {inertial(l6)}
                  {joint(6, "0 0 1")}
                  <geom name="flange" class="hub" type="cylinder" fromto="0 0 -0.03 0 0 -0.056" size="0.022"/>
                  <site name="flange" pos="0 0 -0.056" size="0.008"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
{motors}
  </actuator>
  <keyframe>
    <key name="paper_reference" qpos="{" ".join(repr(float(v)) for v in pm.Q_REFERENCE)} 0 0 0"/>
  </keyframe>
</mujoco>
"""


def _locked(xml: str) -> mujoco.MjModel:
    spec = mujoco.MjSpec.from_string(xml)
    lock_wrist(spec)
    return spec.compile()


def _residuals(xml: str, states: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """Normalised mismatch between MuJoCo and the closed form: each block divided by its bound
    of issue #2 (M: 1e-3·‖M‖_F, G: 0.01 N·m, C q̇: 0.03 N·m)."""
    from puma_ismc.model import dynamics_terms

    m = _locked(xml)
    qs, qds = states
    M, G, H = dynamics_terms(m, qs, qds)
    Mc = pm.mass_matrix(qs)
    rM = (M - Mc)[:, np.triu_indices(3)[0], np.triu_indices(3)[1]]
    rM = rM / (1e-3 * np.linalg.norm(Mc, axis=(1, 2)))[:, None]
    rG = (G - pm.gravity(qs)) / 0.01
    rH = (H - pm.coriolis_centrifugal(qs, qds)) / 0.03
    return np.concatenate([rM.ravel(), rG.ravel(), rH.ravel()])


def fit_states(n: int = 200, seed: int = 2) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    qs = rng.uniform(-np.pi, np.pi, (n, 3))
    qds = rng.uniform(-1.0, 1.0, (n, 3))
    qds *= rng.uniform(0, 3.0, (n, 1)) / np.linalg.norm(qds, axis=1, keepdims=True)
    return qs, qds


def fit(iterations: int = 6, verbose: bool = False) -> np.ndarray:
    """Gauss-Newton fit of the five parameters (deterministic: fixed states and iteration count)."""
    states = fit_states()
    p = initial_parameters()
    steps = np.array([1e-5, 1e-5, 1e-6, 1e-6, 1e-6])
    for it in range(iterations):
        r0 = _residuals(render_xml(adjusted_links(p)), states)
        Jac = np.empty((r0.size, p.size))
        for j in range(p.size):
            dp = np.zeros_like(p)
            dp[j] = steps[j]
            Jac[:, j] = (_residuals(render_xml(adjusted_links(p + dp)), states) - r0) / steps[j]
        step, *_ = np.linalg.lstsq(Jac, -r0, rcond=None)
        p = p + step
        if verbose:
            print(f"iteration {it}: max normalised residual {np.abs(r0).max():.4f}")
    # Round to the precision written to the XML so that the file is a fixed point of the fit.
    return np.array([float(f"{v:.6g}") for v in p])


def build_xml(verbose: bool = False) -> tuple[str, np.ndarray]:
    """The MJCF text the repository should contain, and the fitted parameters."""
    p = fit(verbose=verbose)
    return render_xml(adjusted_links(p)), p


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m puma_ismc.mjcf", description=__doc__.split("\n")[0]
    )
    ap.add_argument("--check", action="store_true", help="only compare with the committed file")
    ap.add_argument("--out", type=Path, default=ASSET_PATH)
    args = ap.parse_args(argv)
    xml, p = build_xml(verbose=True)
    if args.check:
        same = args.out.exists() and args.out.read_text() == xml
        print(f"{args.out}: {'up to date' if same else 'DIFFERS from the generated model'}")
        return 0 if same else 1
    args.out.write_text(xml)
    for name, v in zip(FIT_PARAMETERS, p, strict=True):
        print(f"  {name:48s} {v:.6g}")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
