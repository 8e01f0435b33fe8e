"""The MJCF PUMA 560 against the closed form, the torque limits and bad input."""

import mujoco
import numpy as np
import pytest

from puma_ismc import mjcf
from puma_ismc import paper_model as pm
from puma_ismc.model import (
    ASSET_PATH,
    BOUNDS,
    ModelError,
    dynamics_terms,
    fidelity,
    load,
    site_position,
)


@pytest.fixture(scope="module")
def locked():
    return load("locked")


def test_fidelity_bounds_of_issue_2(locked):
    f = fidelity(locked, n=1000, seed=0)
    for key, bound in BOUNDS.items():
        assert getattr(f, key) <= bound, (key, getattr(f, key))


def test_committed_xml_is_what_the_script_produces():
    xml, _ = mjcf.build_xml()
    assert ASSET_PATH.read_text() == xml, "run `python -m puma_ismc.mjcf` and commit the result"


def test_inertials_physically_valid_without_balanceinertia():
    text = ASSET_PATH.read_text()
    assert "balanceinertia" not in text
    m = load("free")
    for b in range(1, m.nbody):
        if m.body_jntnum[b] == 0:
            continue  # the static base body carries no inertial
        A, B, C = m.body_inertia[b]
        assert A + B >= C and B + C >= A and A + C >= B, m.body(b).name
        assert m.body_mass[b] > 0


def test_armature_is_motor_inertia_and_no_friction_or_damping():
    m = load("free")
    np.testing.assert_allclose(m.dof_armature, pm.TABLE1.armature)
    assert not m.dof_damping.any() and not m.dof_frictionloss.any()


def test_locked_model_has_three_dofs_and_same_bodies():
    ml, mf = load("locked"), load("free")
    assert (ml.nq, ml.nv, ml.nu) == (3, 3, 3)
    assert (mf.nq, mf.nv, mf.nu) == (6, 6, 6)
    np.testing.assert_allclose(ml.body_subtreemass[0], mf.body_subtreemass[0])


def test_keyframe_is_paper_reference(locked):
    np.testing.assert_allclose(
        locked.key("paper_reference").qpos, [np.pi / 4, np.pi / 2, -np.pi / 4], atol=1e-6
    )


def test_gravity_signs_match_paper_at_zero(locked):
    M, G, _ = dynamics_terms(locked, np.zeros((1, 3)), np.zeros((1, 3)))
    # within the fit's G tolerance of (0, g1 + g4, g4)
    np.testing.assert_allclose(G[0], pm.gravity(np.zeros(3)), atol=BOUNDS["G_Nm"])


def test_site_is_eq25_in_world_too(locked):
    d = mujoco.MjData(locked)
    d.qpos[:] = [0.3, -0.7, 1.1]
    mujoco.mj_kinematics(locked, d)
    np.testing.assert_allclose(site_position(locked, d), pm.forward_kinematics(d.qpos), atol=1e-12)


@pytest.mark.parametrize("wrist", ["locked", "free"])
def test_huge_command_gives_exactly_the_paper_limit(wrist):
    m = load(wrist)
    d = mujoco.MjData(m)
    sign = np.array([1, -1, 1, -1, 1, -1])[: m.nu]
    d.ctrl[:] = 1e6 * sign
    mujoco.mj_step(m, d)
    np.testing.assert_array_equal(d.actuator_force, pm.TORQUE_LIMITS[: m.nu] * sign)
    # and qfrc_actuator carries the clamped torque into the dynamics
    np.testing.assert_array_equal(d.qfrc_actuator, pm.TORQUE_LIMITS[: m.nu] * sign)


def test_unknown_wrist_option_lists_choices():
    with pytest.raises(ValueError, match=r"'welded'.*locked.*free"):
        load("welded")


def test_missing_mjcf_names_file(tmp_path):
    with pytest.raises(ModelError, match="nope.xml"):
        load(path=tmp_path / "nope.xml")


def test_malformed_mjcf_names_file_and_mujoco_message(tmp_path):
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body></worldbody></mujoco>")
    with pytest.raises(ModelError, match="bad.xml") as exc:
        load(path=bad)
    assert "XML" in str(exc.value) or "Error" in str(exc.value)


def test_check_command_exits_zero(capsys):
    from puma_ismc.model import main

    assert main(["check", "-n", "200"]) == 0
    assert "all bounds hold" in capsys.readouterr().out
