"""A URDF of the compiled plant, for Foxglove's and RViz's robot views (``/robot_description``).

:func:`urdf_xml` turns an ``MjModel`` into URDF: one link per MuJoCo body (same names, the world
body is the root link ``world``), one joint per non-world body: the body's hinge (``revolute``
when limited, else ``continuous``; ``prismatic`` for a slide) with MuJoCo's joint name, or a
``fixed`` joint ``<parent>_to_<child>`` for a joint-less body (``world_to_base``, the payload).
The joint origin is the body's pose in its parent (MuJoCo's ``body_pos``, ``body_quat``), the
axis MuJoCo's ``jnt_axis`` in the body frame, so every URDF link frame is the MuJoCo body frame
and ``/tf`` (parent → child per joint) drives the URDF. Visuals are the viewers' primitives
(:mod:`puma_ismc.viewers.geometry`: box, sphere, cylinder; a capsule as a cylinder and two
spheres), inertials MuJoCo's (mass kg, centre of mass and principal axes, inertia kg·m²).
Units: m, rad, kg; rpy as URDF's fixed-axis roll-pitch-yaw.

``python -m puma_ismc.urdf --out puma560.urdf`` writes the default plant's URDF.
"""

from __future__ import annotations

import argparse
import math
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from puma_ismc.viewers import geometry

ROOT_LINK = "world"


@dataclass(frozen=True)
class TreeJoint:
    """One URDF joint: ``child`` placed in ``parent`` at ``pos`` (m), ``quat`` (w, x, y, z),
    then moved along / about ``axis`` (unit, child frame) by the joint coordinate."""

    name: str
    type: str  #: "revolute", "continuous", "prismatic" or "fixed"
    parent: str
    child: str
    pos: tuple[float, float, float]
    quat: tuple[float, float, float, float]
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    range: tuple[float, float] | None = None  #: rad or m, when limited
    effort: float | None = None  #: N·m or N, the actuator's force limit


def rpy(quat_wxyz) -> tuple[float, float, float]:
    """URDF roll, pitch, yaw (rad) of a quaternion: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    R = np.empty(9)
    mujoco.mju_quat2Mat(R, np.asarray(quat_wxyz, float))
    R = R.reshape(3, 3)
    roll = math.atan2(R[2, 1], R[2, 2])
    pitch = math.atan2(-R[2, 0], math.hypot(R[2, 1], R[2, 2]))
    yaw = math.atan2(R[1, 0], R[0, 0])
    return roll, pitch, yaw


def _effort(m: mujoco.MjModel, j: int) -> float | None:
    for a in range(m.nactuator):
        if (
            int(m.actuator_trntype[a]) == int(mujoco.mjtTrn.mjTRN_JOINT)
            and m.actuator_trnid[a, 0] == j
        ):
            lo, hi = (
                m.actuator_forcerange[a] if m.actuator_forcelimited[a] else m.actuator_ctrlrange[a]
            )
            return float(max(abs(lo), abs(hi)) * abs(m.actuator_gear[a, 0]))
    return None


def kinematic_tree(m: mujoco.MjModel) -> list[TreeJoint]:
    """The URDF joints of ``m``, one per non-world body in MuJoCo's body order.

    Raises ``ValueError`` for what URDF cannot say with link frame = body frame: a body with
    more than one joint, a ball or free joint, or a joint not at its body's origin."""
    out = []
    for b in range(1, m.nbody):
        child, parent = m.body(b).name, m.body(int(m.body_parentid[b])).name
        pos = tuple(float(v) for v in m.body_pos[b])
        quat = tuple(float(v) for v in m.body_quat[b])
        nj = int(m.body_jntnum[b])
        if nj == 0:
            out.append(TreeJoint(f"{parent}_to_{child}", "fixed", parent, child, pos, quat))
            continue
        j = int(m.body_jntadr[b])
        kind = int(m.jnt_type[j])
        if nj > 1 or kind not in (
            int(mujoco.mjtJoint.mjJNT_HINGE),
            int(mujoco.mjtJoint.mjJNT_SLIDE),
        ):
            raise ValueError(f"body {child!r}: URDF needs one hinge or slide joint per body")
        if np.any(m.jnt_pos[j] != 0):
            raise ValueError(f"joint {m.joint(j).name!r}: not at the origin of body {child!r}")
        hinge = kind == int(mujoco.mjtJoint.mjJNT_HINGE)
        limited = bool(m.jnt_limited[j])
        typ = ("revolute" if limited else "continuous") if hinge else "prismatic"
        rng = tuple(float(v) for v in m.jnt_range[j]) if limited or not hinge else None
        out.append(
            TreeJoint(
                m.joint(j).name,
                typ,
                parent,
                child,
                pos,
                quat,
                tuple(float(v) for v in m.jnt_axis[j]),
                rng,
                _effort(m, j),
            )  # fmt: skip
        )
    return out


def _f(v: float) -> str:
    return repr(float(v))


def _origin(parent: ET.Element, pos, quat) -> None:
    ET.SubElement(
        parent,
        "origin",
        xyz=" ".join(_f(v) for v in pos),
        rpy=" ".join(_f(v) for v in rpy(quat)),
    )


def _visual(link: ET.Element, p: geometry.Primitive, materials: dict) -> None:
    vis = ET.SubElement(link, "visual", name=p.name)
    _origin(vis, p.pos, p.quat)
    g = ET.SubElement(vis, "geometry")
    if p.kind == "box":
        ET.SubElement(g, "box", size=" ".join(_f(v) for v in p.size))
    elif p.kind == "cylinder":
        ET.SubElement(g, "cylinder", radius=_f(p.size[0] / 2), length=_f(p.size[2]))
    else:  # sphere; URDF has no ellipsoid: its enclosing sphere
        if p.kind == "ellipsoid":
            warnings.warn(f"URDF: ellipsoid {p.name!r} drawn as a sphere", stacklevel=3)
        ET.SubElement(g, "sphere", radius=_f(max(p.size) / 2))
    rgba = " ".join(_f(v) for v in p.rgba)
    name = materials.setdefault(rgba, f"rgba{len(materials)}")
    mat = ET.SubElement(vis, "material", name=name)
    ET.SubElement(mat, "color", rgba=rgba)


def urdf_xml(m: mujoco.MjModel, name: str = "puma560") -> str:
    """The URDF text of ``m`` (see the module docstring); floats in ``repr``, exact."""
    robot = ET.Element("robot", name=name)
    prims: dict[str, list[geometry.Primitive]] = {}
    for g in geometry.visual_geoms(m):
        prims.setdefault(g.body, []).extend(geometry.primitives(g))
    materials: dict[str, str] = {}
    for b in range(m.nbody):
        bname = m.body(b).name if b else ROOT_LINK
        link = ET.SubElement(robot, "link", name=bname)
        for p in prims.get(m.body(b).name, []):
            _visual(link, p, materials)
        if b and m.body_mass[b] > 0:
            inertial = ET.SubElement(link, "inertial")
            _origin(inertial, m.body_ipos[b], m.body_iquat[b])
            ET.SubElement(inertial, "mass", value=_f(m.body_mass[b]))
            I = m.body_inertia[b]
            ET.SubElement(
                inertial, "inertia", ixx=_f(I[0]), ixy="0", ixz="0", iyy=_f(I[1]), iyz="0",
                izz=_f(I[2]),
            )  # fmt: skip
    for tj in kinematic_tree(m):
        joint = ET.SubElement(robot, "joint", name=tj.name, type=tj.type)
        ET.SubElement(joint, "parent", link=tj.parent if tj.parent != "world" else ROOT_LINK)
        ET.SubElement(joint, "child", link=tj.child)
        _origin(joint, tj.pos, tj.quat)
        if tj.type != "fixed":
            ET.SubElement(joint, "axis", xyz=" ".join(_f(v) for v in tj.axis))
            lim = {"effort": _f(tj.effort or 0.0), "velocity": "0"}
            if tj.range is not None:
                lim |= {"lower": _f(tj.range[0]), "upper": _f(tj.range[1])}
            ET.SubElement(joint, "limit", **lim)
    ET.indent(robot)
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m puma_ismc.urdf", description=__doc__.split("\n")[0]
    )
    ap.add_argument("--out", required=True, help="URDF file to write")
    ap.add_argument("--payload-mass", type=float, default=0.0, help="payload, kg (default 0)")
    args = ap.parse_args(argv)
    from puma_ismc.config import EpisodeConfig, VariationConfig
    from puma_ismc.episode import prepare_plant

    cfg = EpisodeConfig(variation=VariationConfig(payload_mass=args.payload_mass))
    Path(args.out).write_text(urdf_xml(prepare_plant(cfg)))
    print(args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
