"""`load_robot`, the `Robot` pytree and the lean kinematics, checked against MuJoCo (MJX and C).

All in float64 (tests/conftest.py). Random configurations are uniform within the joint limits.
"""

import functools
import math
import re
import types
import xml.etree.ElementTree as ET

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx

from jaxgrasp.errors import RobotError
from jaxgrasp.robots import (
    body_poses,
    load_robot,
    robot_xml_path,
    sphere_centers,
    tcp_and_spheres,
    tcp_poses,
)
from jaxgrasp.robots.robot import SPHERE_GROUP

ROBOTS = ("ur5", "yumi")
UR5_JOINTS = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)
YUMI_JOINTS = tuple(f"yumi_joint_{i}_{{}}" for i in (1, 2, 7, 3, 4, 5, 6))


def _random_q(robot, num: int, seed: int = 0) -> np.ndarray:
    """`num` configurations `(num, dof)` uniform within `[q_min, q_max]`."""
    rng = np.random.default_rng(seed)
    lo, hi = np.asarray(robot.q_min), np.asarray(robot.q_max)
    return lo + (hi - lo) * rng.random((num, robot.dof))


def _sphere_geoms(model: mujoco.MjModel) -> np.ndarray:
    sphere = model.geom_type == int(mujoco.mjtGeom.mjGEOM_SPHERE)
    return np.flatnonzero(sphere & (model.geom_group == SPHERE_GROUP))


# ---------------------------------------------------------------------------------------------
# Loading and metadata


def test_ur5_metadata():
    robot = load_robot("ur5")
    assert robot.name == "ur5" and robot.arm_names == ("arm",) and robot.dof == 6
    assert robot.joint_names == UR5_JOINTS
    assert robot.arm("arm").q_indices == tuple(range(6))
    assert robot.q_min.shape == robot.q_max.shape == (6,)
    assert load_robot("ur5") is robot  # cached: one model per file


def test_yumi_metadata_two_arms_of_seven_joints():
    robot = load_robot("yumi")
    assert robot.name == "yumi" and robot.arm_names == ("right", "left") and robot.dof == 14
    for arm, side, offset in ((robot.arm("right"), "r", 0), (robot.arm("left"), "l", 7)):
        assert arm.dof == 7
        assert arm.joint_names == tuple(j.format(side) for j in YUMI_JOINTS)
        assert arm.q_indices == tuple(range(offset, offset + 7))
    assert robot.joint_names == robot.arm("right").joint_names + robot.arm("left").joint_names
    with pytest.raises(RobotError, match="has no arm 'middle'"):
        robot.arm("middle")


@pytest.mark.parametrize("name", ROBOTS)
def test_limits_equal_mjcf_ranges(name):
    """`q_min`/`q_max` are the `range` attributes of the MJCF joints (read with ElementTree)."""
    robot = load_robot(name)
    root = ET.parse(robot_xml_path(name)).getroot()
    assert root.find("compiler").get("angle") == "radian"
    ranges = {j.get("name"): j.get("range") for j in root.iter("joint") if j.get("name")}
    expected = np.array([[float(x) for x in ranges[j].split()] for j in robot.joint_names])
    np.testing.assert_array_equal(robot.q_min, expected[:, 0])
    np.testing.assert_array_equal(robot.q_max, expected[:, 1])
    assert np.all(expected[:, 0] < expected[:, 1])


@pytest.mark.parametrize("name", ROBOTS)
def test_every_arm_has_spheres_and_self_pairs_skip_neighbours(name):
    robot = load_robot(name)
    model = mujoco.MjModel.from_xml_path(str(robot_xml_path(name)))
    geoms = _sphere_geoms(model)
    assert robot.num_spheres == len(geoms) == robot.sphere_radius.shape[0]
    assert robot.sphere_body == tuple(int(b) for b in model.geom_bodyid[geoms])
    np.testing.assert_array_equal(robot.sphere_radius, model.geom_size[geoms, 0])
    for arm in robot.arms:
        assert len(robot.spheres_of_bodies(arm.chain_bodies)) > 0
        assert len(robot.spheres_of_bodies(arm.gripper_bodies)) > 0
        # every moving body of the arm carries at least one sphere
        assert set(arm.chain_bodies) <= set(robot.sphere_body)
    pairs = robot.self_pair_index
    assert pairs.ndim == 2 and pairs.shape[1] == 2 and len(pairs) > 0
    assert np.all(pairs[:, 0] < pairs[:, 1])
    assert len({tuple(p) for p in pairs}) == len(pairs)
    parent = model.body_parentid
    for a, b in pairs:
        ba, bb = robot.sphere_body[a], robot.sphere_body[b]
        assert ba != bb, "same-body pair"
        assert parent[ba] != bb and parent[bb] != ba, "adjacent-body pair"


# ---------------------------------------------------------------------------------------------
# Kinematics against MuJoCo


@jax.jit
def _fk(robot, q):
    """What the lean kinematics computes for one `q`, as one compiled program that the tests below
    share (compiling is most of their run time)."""
    rots, poss = body_poses(robot, robot.qpos_from_q(q))
    return rots, poss, *tcp_poses(robot, q), sphere_centers(robot, q)


@jax.jit
@functools.partial(jax.jacfwd, argnums=1)
def _jacobians(robot, q):
    return tcp_poses(robot, q)[1], sphere_centers(robot, q)


@pytest.mark.parametrize("name", ROBOTS)
def test_lean_fk_equals_mjx_and_mujoco_c(name):
    robot = load_robot(name)
    m = robot.mjx_model
    c_model = mujoco.MjModel.from_xml_path(str(robot_xml_path(name)))
    c_data = mujoco.MjData(c_model)
    tcp_sites = np.array([arm.tcp_site for arm in robot.arms])
    geoms = _sphere_geoms(c_model)
    qs = jnp.asarray(_random_q(robot, 5))
    qposs = robot.qpos_from_q(qs)
    fields = ("xpos", "xmat", "site_xpos", "site_xmat", "geom_xpos")

    @jax.jit
    def reference(qpos):  # returning only these fields lets XLA drop the rest (faster to compile)
        d = mjx.kinematics(m, mjx.make_data(m).replace(qpos=qpos))
        return {f: getattr(d, f) for f in fields}

    for i, q in enumerate(qs):
        rots, poss, r_tcp, p_tcp, centres = _fk(robot, q)
        assert rots.dtype == p_tcp.dtype == centres.dtype == jnp.float64
        d = types.SimpleNamespace(**jax.device_get(reference(qposs[i])))
        c_data.qpos[:] = np.asarray(qposs[i])
        mujoco.mj_kinematics(c_model, c_data)
        for ref in (d, c_data):
            np.testing.assert_allclose(poss, ref.xpos, rtol=0, atol=1e-12)
            np.testing.assert_allclose(rots, np.reshape(ref.xmat, (-1, 3, 3)), rtol=0, atol=1e-12)
            np.testing.assert_allclose(p_tcp, ref.site_xpos[tcp_sites], rtol=0, atol=1e-12)
            site_rot = np.reshape(ref.site_xmat, (-1, 3, 3))[tcp_sites]
            np.testing.assert_allclose(r_tcp, site_rot, rtol=0, atol=1e-12)
            np.testing.assert_allclose(centres, ref.geom_xpos[geoms], rtol=0, atol=1e-12)


def _central_differences(f, q: np.ndarray, step: float) -> list[np.ndarray]:
    """Jacobians `(*out.shape, dof)` of each output of `f` at `q` by central differences."""
    columns = []
    for i in range(q.shape[0]):
        dq = np.zeros_like(q)
        dq[i] = step
        pairs = zip(f(q + dq), f(q - dq), strict=True)
        columns.append([(np.asarray(a) - np.asarray(b)) / (2 * step) for a, b in pairs])
    return [np.stack(c, axis=-1) for c in zip(*columns, strict=True)]


@pytest.mark.parametrize("name", ROBOTS)
def test_jacobians_equal_central_differences(name):
    """`jacfwd` of TCP positions and sphere centres equals central differences.

    Tolerance: with step h = 1e-6 the truncation error is h^2 / 6 |f'''| ~ 1e-13 (lengths ~1 m, so
    |f'''| ~ 1 m) and the rounding error is eps |f| / h ~ 2e-16 / 1e-6 ~ 2e-10; 1e-7 leaves a factor
    of ~500 of margin, while a wrong axis, sign or lever arm shows up as an error of 1e-2 or more.
    """
    robot = load_robot(name)
    for q in _random_q(robot, 2, seed=1):
        jacs = _jacobians(robot, jnp.asarray(q))
        fds = _central_differences(lambda q: _fk(robot, jnp.asarray(q))[3:5], q, 1e-6)
        assert jacs[0].shape == (len(robot.arms), 3, robot.dof)
        assert jacs[1].shape == (robot.num_spheres, 3, robot.dof)
        for jac, fd in zip(jacs, fds, strict=True):
            np.testing.assert_allclose(jac, fd, rtol=1e-7, atol=1e-7)
            assert np.abs(fd).max() > 0.1  # the comparison is not between zeros


def test_vmap_equals_loop():
    robot = load_robot("yumi")
    qs = jnp.asarray(_random_q(robot, 64, seed=2))
    r_batch, p_batch = jax.jit(jax.vmap(tcp_poses, in_axes=(None, 0)))(robot, qs)
    assert r_batch.shape == (64, 2, 3, 3) and p_batch.shape == (64, 2, 3)
    for i in range(64):
        _, _, r, p, _ = _fk(robot, qs[i])
        np.testing.assert_allclose(r_batch[i], r, rtol=0, atol=1e-12)
        np.testing.assert_allclose(p_batch[i], p, rtol=0, atol=1e-12)


def test_jitted_fk_compiles_once():
    """The robot is passed as a pytree argument; new configurations (and the same robot) reuse the
    compiled function. `tcp_and_spheres` gives what `tcp_poses` and `sphere_centers` give."""
    robot = load_robot("ur5")
    traces = []

    def fk(robot, q):
        traces.append(1)  # runs only while tracing
        return tcp_and_spheres(robot, q)

    fk_jit = jax.jit(fk)
    q0, q1 = (jnp.asarray(q) for q in _random_q(robot, 2, seed=4))
    _, p0, _ = fk_jit(robot, q0)
    r1, p1, centres1 = fk_jit(robot, q1)
    assert len(traces) == 1
    assert not np.allclose(p0, p1)
    for a, b in zip((r1, p1, centres1), _fk(robot, q1)[2:], strict=True):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)


# ---------------------------------------------------------------------------------------------
# Errors and URDF files

_MJCF = """<mujoco>
  <compiler angle="radian"/>
  {custom}
  <worldbody>
    <body name="link1">
      <joint name="j1" axis="0 0 1" range="-1 1"/>
      <geom type="sphere" size="0.05" group="3" contype="0" conaffinity="0"/>
      <site name="tcp" pos="0.1 0 0"/>
    </body>
  </worldbody>
</mujoco>
"""


@pytest.mark.parametrize(
    "custom, message",
    [
        ("", "no arm metadata"),
        (
            '<custom><text name="jaxgrasp:arm:arm" data="joints=j1 j_missing;tcp=tcp"/></custom>',
            "arm 'arm' names joint 'j_missing', which the model lacks",
        ),
        (
            '<custom><text name="jaxgrasp:arm:arm" data="joints=j1"/></custom>',
            "arm 'arm' metadata lacks 'tcp='",
        ),
    ],
)
def test_bad_mjcf_raises_robot_error(tmp_path, custom, message):
    path = tmp_path / "tiny.xml"
    path.write_text(_MJCF.format(custom=custom))
    with pytest.raises(RobotError, match=re.escape(message)):
        load_robot(path)


def test_minimal_mjcf_loads(tmp_path):
    path = tmp_path / "tiny.xml"
    custom = '<custom><text name="jaxgrasp:arm:arm" data="joints=j1;tcp=tcp"/></custom>'
    path.write_text(_MJCF.format(custom=custom))
    robot = load_robot(str(path))
    assert robot.name == "tiny" and robot.dof == 1 and robot.num_spheres == 1
    p = _fk(robot, jnp.array([0.5]))[3]
    np.testing.assert_allclose(p, [[0.1 * math.cos(0.5), 0.1 * math.sin(0.5), 0.0]], atol=1e-15)
    assert robot.arms[0].reach == pytest.approx(0.1)  # a hinge keeps the TCP 0.1 m from its anchor


@pytest.mark.parametrize(
    "arg, message",
    [
        ("panda", "unknown robot 'panda': use one of ['ur5', 'yumi']"),
        ("{tmp}/missing.xml", "missing.xml' does not exist"),
        ("{tmp}/missing.urdf", "missing.urdf' does not exist"),
        ("{tmp}/robot.yaml", "or a path to an .xml (MJCF) or .urdf file"),
    ],
)
def test_bad_names_and_paths_raise_robot_error(tmp_path, arg, message):
    (tmp_path / "robot.yaml").write_text("not a robot\n")  # exists, but has the wrong suffix
    with pytest.raises(RobotError, match=re.escape(message)):
        load_robot(arg.format(tmp=tmp_path))


def test_broken_mjcf_raises_robot_error(tmp_path):
    path = tmp_path / "broken.xml"
    path.write_text("<mujoco><worldbody><body></mujoco>")
    with pytest.raises(RobotError, match="not a valid MJCF model") as error:
        load_robot(path)
    assert "\n" not in str(error.value)  # MuJoCo's compiler message spans lines; the CLI prints one


@pytest.mark.parametrize("name", ROBOTS)
def test_reach_bounds_the_tcp_distance_over_random_configurations(name):
    robot = load_robot(name)
    model = mujoco.MjModel.from_xml_path(str(robot_xml_path(name)))
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    for arm in robot.arms:
        distances = []
        for _ in range(300):
            data.qpos[:] = np.asarray(robot.qpos_home)
            q = rng.uniform(np.asarray(robot.q_min)[list(arm.q_indices)], np.asarray(robot.q_max)[list(arm.q_indices)])
            data.qpos[list(arm.qpos_indices)] = q
            mujoco.mj_kinematics(model, data)
            distances.append(np.linalg.norm(data.site_xpos[arm.tcp_site] - np.asarray(arm.base)))
        assert max(distances) <= arm.reach + 1e-9
        assert max(distances) > 0.9 * arm.reach  # a bound, and a tight one


_URDF = """<robot name="toy">
  <link name="base"><visual><geometry><box size="0.1 0.1 0.1"/></geometry></visual></link>
  <link name="link1">
    <visual>
      <origin xyz="0 0 0.15"/><geometry><cylinder radius="0.03" length="0.3"/></geometry>
    </visual>
  </link>
  <link name="link2"/>
  <link name="tool"/>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="link1"/><origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/>
  </joint>
  <joint name="j2" type="revolute">
    <parent link="link1"/><child link="link2"/><origin xyz="0 0 0.3"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="1" velocity="1"/>
  </joint>
  <joint name="tip" type="fixed">
    <parent link="link2"/><child link="tool"/><origin xyz="0.25 0 0"/>
  </joint>
</robot>
"""


def test_urdf_loads_and_tcp_matches_hand_computation(tmp_path):
    path = tmp_path / "toy.urdf"
    path.write_text(_URDF)
    robot = load_robot(path)
    assert robot.name == "toy" and robot.arm_names == ("arm",) and robot.joint_names == ("j1", "j2")
    np.testing.assert_array_equal(robot.q_min, [-3, -2])
    np.testing.assert_array_equal(robot.q_max, [3, 2])
    assert robot.num_spheres > 0
    for q1, q2 in [(0.0, 0.0), (0.3, -0.4), (-2.5, 1.7)]:
        _, _, r, p, _ = _fk(robot, jnp.array([q1, q2]))
        # T_world_tool = Trans(0 0 0.4) Rz(q1) Ry(q2) Trans(0.25 0 0)
        c1, s1, c2, s2 = math.cos(q1), math.sin(q1), math.cos(q2), math.sin(q2)
        rz = np.array([[c1, -s1, 0], [s1, c1, 0], [0, 0, 1]])
        ry = np.array([[c2, 0, s2], [0, 1, 0], [-s2, 0, c2]])
        np.testing.assert_allclose(r[0], rz @ ry, rtol=0, atol=1e-12)
        expected = [0.25 * c1 * c2, 0.25 * s1 * c2, 0.4 - 0.25 * s2]
        np.testing.assert_allclose(p[0], expected, rtol=0, atol=1e-12)
