"""The URDF of the plant: MuJoCo's bodies and joints, exact forward kinematics, the /tf tree."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from puma_ismc import urdf
from puma_ismc.config import EpisodeConfig, VariationConfig
from puma_ismc.episode import prepare_plant
from puma_ismc.viewers import geometry

yourdfpy = pytest.importorskip("yourdfpy")


@pytest.fixture(scope="module", params=[0.0, 2.0], ids=["bare", "payload"])
def plant(request):
    return prepare_plant(EpisodeConfig(variation=VariationConfig(payload_mass=request.param)))


def test_urdf_forward_kinematics_equals_mujoco(plant, tmp_path):
    path = tmp_path / "p.urdf"
    assert urdf.main(["--out", str(path), "--payload-mass", "0"]) == 0
    path.write_text(urdf.urdf_xml(plant))
    robot = yourdfpy.URDF.load(str(path), load_meshes=False, build_scene_graph=True)
    joints = [plant.joint(j).name for j in range(plant.njnt)]
    assert list(robot.actuated_joint_names) == joints
    assert set(robot.link_map) == {"world", *geometry.body_names(plant)}
    d = mujoco.MjData(plant)
    rng = np.random.default_rng(0)
    for _ in range(10):
        q = rng.uniform(-np.pi, np.pi, plant.nq)
        d.qpos[:] = q
        mujoco.mj_kinematics(plant, d)
        robot.update_cfg(dict(zip(joints, q, strict=True)))
        for b in range(1, plant.nbody):
            T = robot.get_transform(plant.body(b).name, "world")
            np.testing.assert_allclose(T[:3, 3], d.xpos[b], atol=1e-12)
            np.testing.assert_allclose(T[:3, :3], d.xmat[b].reshape(3, 3), atol=1e-12)


def test_inertials_and_joint_types(plant):
    import io

    robot = yourdfpy.URDF.load(io.StringIO(urdf.urdf_xml(plant)), load_meshes=False)
    for b in range(1, plant.nbody):
        link = robot.link_map[plant.body(b).name]
        if plant.body_mass[b] > 0:
            assert link.inertial.mass == plant.body_mass[b]
            np.testing.assert_array_equal(np.diag(link.inertial.inertia), plant.body_inertia[b])
    assert robot.joint_map["world_to_base"].type == "fixed"
    assert robot.joint_map["j1"].type == "continuous"


def test_tf_tree_composes_to_world_poses(plant):
    rng = np.random.default_rng(1)
    q = rng.uniform(-np.pi, np.pi, (5, plant.nq))
    pos, quat = geometry.body_poses(plant, q, int(mujoco.mjtState.mjSTATE_QPOS))
    rel_pos, rel_quat = geometry.relative_poses(plant, pos, quat)
    wpos, wquat = geometry.compose_poses(
        geometry.body_parents(plant), geometry.body_names(plant), rel_pos, rel_quat
    )
    np.testing.assert_allclose(wpos, pos, atol=1e-12)
    np.testing.assert_allclose(wquat, quat, atol=1e-12)
