"""The bundled MJCF models (UR5, YuMi) and the URDF importer, checked with `mujoco` bindings only.

Reference frames were computed once from the public reference URDFs (ROS ur_description UR5,
OrebroUniversity yumi_description) with yourdfpy (`URDF.get_transform(link, root)` after
`update_cfg`) and pasted below; the tests never read those files.
"""

import math
import re
from pathlib import Path

import mujoco
import numpy as np
import pytest

from jaxgrasp.errors import RobotError
from jaxgrasp.robots.urdf_import import mjcf_from_urdf

ROBOTS = Path(__file__).resolve().parent.parent / "assets" / "robots"
UR5_XML = ROBOTS / "ur5" / "ur5.xml"
YUMI_XML = ROBOTS / "yumi" / "yumi.xml"
BOX, CAPSULE, CYLINDER, SPHERE = (
    int(t)
    for t in (
        mujoco.mjtGeom.mjGEOM_BOX,
        mujoco.mjtGeom.mjGEOM_CAPSULE,
        mujoco.mjtGeom.mjGEOM_CYLINDER,
        mujoco.mjtGeom.mjGEOM_SPHERE,
    )
)
HINGE, SLIDE = int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)
SPHERE_TOL = 0.006
"""Coverage tolerance (m): every sampled visual surface point lies within radius + 6 mm of a sphere
of its body. The models were designed for 5 mm; the worst points (box corners, cylinder rims) are
included in the samples."""


def _model(path: Path) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(path))


def _arms(model: mujoco.MjModel) -> dict[str, dict[str, str]]:
    """`{arm: {"joints": ..., "tcp": ..., "gripper": ...}}` from the `jaxgrasp:arm:*` texts."""
    arms = {}
    for i in range(model.ntext):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_TEXT, i)
        if name.startswith("jaxgrasp:arm:"):
            data = model.text_data[model.text_adr[i] : model.text_adr[i] + model.text_size[i] - 1]
            fields = dict(item.split("=", 1) for item in data.decode().split(";"))
            arms[name.removeprefix("jaxgrasp:arm:")] = fields
    return arms


def _forward(model: mujoco.MjModel, values: dict[str, float]) -> mujoco.MjData:
    """Kinematics at qpos = 0 except the named joints."""
    data = mujoco.MjData(model)
    for name, value in values.items():
        data.qpos[model.joint(name).qposadr[0]] = value
    mujoco.mj_kinematics(model, data)
    return data


def _pose(data: mujoco.MjData, body: str) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = data.body(body).xmat.reshape(3, 3)
    T[:3, 3] = data.body(body).xpos
    return T


def _is_descendant(model: mujoco.MjModel, body: int, ancestor: int) -> bool:
    while body != ancestor and body != 0:
        body = model.body_parentid[body]
    return body == ancestor


UR5_ARM = "shoulder_pan_joint shoulder_lift_joint elbow_joint wrist_1_joint wrist_2_joint wrist_3_joint"
YUMI_ARM = " ".join(f"yumi_joint_{i}_{{s}}" for i in (1, 2, 7, 3, 4, 5, 6))


@pytest.mark.parametrize(
    "path, expected",
    [
        (UR5_XML, {"arm": (UR5_ARM, "tcp", "gripper_base")}),
        (
            YUMI_XML,
            {
                "right": (YUMI_ARM.format(s="r"), "tcp_r", "gripper_r_base"),
                "left": (YUMI_ARM.format(s="l"), "tcp_l", "gripper_l_base"),
            },
        ),
    ],
)
def test_model_metadata_and_joints(path, expected):
    model = _model(path)
    arms = _arms(model)
    assert {k: (a["joints"], a["tcp"], a["gripper"]) for k, a in arms.items()} == expected
    for arm in arms.values():
        names = arm["joints"].split()
        bodies = [model.joint(n).bodyid[0] for n in names]
        for name in names:
            assert model.joint(name).type[0] == HINGE
            assert model.jnt_limited[model.joint(name).id] == 1
            lo, hi = model.joint(name).range
            assert lo < 0 < hi
        # chain order: each joint's body lies below the previous one's; the gripper below the last
        for parent, child in zip(bodies[:-1], bodies[1:], strict=True):
            assert _is_descendant(model, child, parent)
        gripper = model.body(arm["gripper"]).id
        assert _is_descendant(model, gripper, bodies[-1])
        assert _is_descendant(model, model.site(arm["tcp"]).bodyid[0], gripper)
    # every joint is either an arm joint or a limited finger slide inside a gripper
    arm_joints = {n for a in arms.values() for n in a["joints"].split()}
    grippers = [model.body(a["gripper"]).id for a in arms.values()]
    for j in range(model.njnt):
        if model.joint(j).name not in arm_joints:
            assert model.jnt_type[j] == SLIDE
            assert tuple(model.jnt_range[j]) == (0.0, 0.025)
            assert any(_is_descendant(model, model.jnt_bodyid[j], g) for g in grippers)
    for g in range(model.ngeom):
        assert model.geom_contype[g] == 0 and model.geom_conaffinity[g] == 0
        sphere = model.geom_type[g] == SPHERE
        assert model.geom_group[g] == (3 if sphere else 1)


@pytest.mark.parametrize("path", [UR5_XML, YUMI_XML])
def test_home_keyframe_tcp_axes_and_fingers(path):
    """Home: fingers open 14 mm; TCP z points down and from the gripper base past the fingers;
    the finger slide axes are the TCP's y axis."""
    model = _model(path)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_kinematics(model, data)
    arm_joints = {n for a in _arms(model).values() for n in a["joints"].split()}
    for j in range(model.njnt):
        if model.joint(j).name not in arm_joints:
            assert data.qpos[model.jnt_qposadr[j]] == pytest.approx(0.014)
    for arm in _arms(model).values():
        site = data.site(arm["tcp"])
        R = site.xmat.reshape(3, 3)
        assert R[:, 2] @ [0, 0, -1] > 0.99
        to_tcp = site.xpos - data.body(arm["gripper"]).xpos
        assert 0.1 < to_tcp @ R[:, 2] < 0.16 and np.linalg.norm(np.cross(to_tcp, R[:, 2])) < 1e-9
        gripper = model.body(arm["gripper"]).id
        for j in range(model.njnt):
            if _is_descendant(model, model.jnt_bodyid[j], gripper):
                assert abs(data.xaxis[j] @ R[:, 1]) == pytest.approx(1.0, abs=1e-12)
        assert 0.1 < site.xpos[2] < 0.35 and 0.3 < site.xpos[0] < 0.55


@pytest.mark.parametrize("index", range(3))
def test_ur5_frames_match_reference(index):
    model = _model(UR5_XML)
    data = _forward(model, dict(zip(UR5_ARM.split(), UR5_CONFIGS[index], strict=True)))
    for body, (pos, mat) in UR5_FRAMES[index].items():
        np.testing.assert_allclose(data.body(body).xpos, pos, atol=1e-6, err_msg=body)
        np.testing.assert_allclose(data.body(body).xmat, mat, atol=1e-6, err_msg=body)


@pytest.mark.parametrize("index", range(3))
def test_yumi_frames_match_reference(index):
    model = _model(YUMI_XML)
    q_right, q_left, opening = YUMI_CONFIGS[index]
    values = dict(
        zip(
            YUMI_ARM.format(s="r").split() + YUMI_ARM.format(s="l").split(),
            q_right + q_left,
            strict=True,
        )
    )
    for s in "rl":  # the URDF's gripper_*_joint_m mimics gripper_*_joint
        values[f"gripper_{s}_joint"] = values[f"gripper_{s}_joint_m"] = opening
    data = _forward(model, values)
    for body, (pos, mat) in YUMI_FRAMES[index].items():
        np.testing.assert_allclose(data.body(body).xpos, pos, atol=1e-6, err_msg=body)
        np.testing.assert_allclose(data.body(body).xmat, mat, atol=1e-6, err_msg=body)


def _dh(q: np.ndarray) -> np.ndarray:
    """UR5 flange pose in the DH base frame: prod_i Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i)."""
    d = [0.089159, 0, 0, 0.10915, 0.09465, 0.0823]
    a = [0, -0.425, -0.39225, 0, 0, 0]
    alpha = [math.pi / 2, 0, 0, math.pi / 2, -math.pi / 2, 0]
    T = np.eye(4)
    for qi, di, ai, al in zip(q, d, a, alpha, strict=True):
        c, s, ca, sa = math.cos(qi), math.sin(qi), math.cos(al), math.sin(al)
        T = T @ np.array(
            [
                [c, -s * ca, s * sa, ai * c],
                [s, c * ca, -c * sa, ai * s],
                [0, sa, ca, di],
                [0, 0, 0, 1],
            ]
        )
    return T


def test_ur5_flange_matches_denavit_hartenberg():
    """base_link -> tool0 = Rz(pi) (base_link -> DH base, the URDF's `base`) . DH(q); tool0 is
    wrist_3_link . (xyz 0 0.0823 0, rpy -pi/2 0 0) and coincides with the DH flange frame."""
    T_base_link_dh = np.diag([-1.0, -1.0, 1.0, 1.0])
    T_wrist3_tool0 = np.array([[1.0, 0, 0, 0], [0, 0, 1, 0.0823], [0, -1, 0, 0], [0, 0, 0, 1]])
    model = _model(UR5_XML)
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = rng.uniform(-math.pi, math.pi, 6)
        data = _forward(model, dict(zip(UR5_ARM.split(), q, strict=True)))
        T_tool0 = _pose(data, "wrist_3_link") @ T_wrist3_tool0
        np.testing.assert_allclose(T_tool0, T_base_link_dh @ _dh(q), rtol=0, atol=1e-9)
        np.testing.assert_allclose(_pose(data, "gripper_base"), T_tool0, rtol=0, atol=1e-9)


def _surface_points(model: mujoco.MjModel, g: int, n: int = 200) -> np.ndarray:
    """About `n` points on the surface of visual geom `g`, in its body frame; box corners and
    cylinder rims (the points farthest from covering spheres) are always included."""
    rng = np.random.default_rng(g)
    size, kind = model.geom_size[g], int(model.geom_type[g])
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    if kind == BOX:
        p = rng.uniform(-1, 1, (n, 3)) * size
        face = rng.integers(0, 3, n)
        p[np.arange(n), face] = np.sign(u[np.arange(n), face]) * size[face]
        corners = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T * size
        p = np.concatenate([p, corners])
    elif kind in (CYLINDER, CAPSULE):
        r, h = size[0], size[1]
        phi = rng.uniform(0, 2 * np.pi, n)
        ring = np.stack([np.cos(phi), np.sin(phi), 0 * phi], -1)
        side = r * ring + np.outer(rng.uniform(-h, h, n), [0, 0, 1])
        if kind == CYLINDER:
            rho = r * np.sqrt(rng.uniform(0, 1, (n, 1)))
            ends = np.where(rng.random((n, 1)) < 0.5, -h, h) * [0, 0, 1]
            rims = r * ring + np.where(phi[:, None] < np.pi, -h, h) * [0, 0, 1]
            p = np.concatenate([side, rho * ring + ends, rims])
        else:
            caps = r * u + np.sign(u[:, 2:]) * [0, 0, h]
            p = np.concatenate([side, caps])
    else:
        raise AssertionError(f"unexpected visual geom type {kind}")
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, model.geom_quat[g])
    return p @ R.reshape(3, 3).T + model.geom_pos[g]


@pytest.mark.parametrize("path, count_range", [(UR5_XML, (25, 40)), (YUMI_XML, (60, 90))])
def test_spheres_cover_visual_geoms(path, count_range):
    model = _model(path)
    sphere = model.geom_type == SPHERE
    assert count_range[0] <= sphere.sum() <= count_range[1]
    for b in range(1, model.nbody):
        mine = model.geom_bodyid == b
        visual = np.flatnonzero(mine & ~sphere)
        centres, radii = model.geom_pos[mine & sphere], model.geom_size[mine & sphere, 0]
        if visual.size:
            assert radii.size, f"body {model.body(b).name} has visual geoms but no spheres"
        for g in visual:
            p = _surface_points(model, g)
            gap = np.min(np.linalg.norm(p[:, None] - centres[None], axis=-1) - radii, axis=1)
            assert gap.max() <= SPHERE_TOL, (model.body(b).name, g, gap.max())


def _toy_urdf(link1_geometry: bool = True, j1_type: str = "revolute") -> str:
    """base --j1 (z, 0.1 up)--> link1 --j2 (y, 0.3 up, range 0.2..1.5)--> link2 --fixed--> tool
    (0.2 along link2's x, tool z = link2 x)."""
    cylinder = '<origin xyz="0 0 0.15"/><geometry><cylinder radius="0.03" length="0.3"/></geometry>'
    link1 = f"<visual>{cylinder}</visual><collision>{cylinder}</collision>" if link1_geometry else ""
    limit = '<limit lower="-2" upper="2" effort="1" velocity="1"/>' if j1_type == "revolute" else ""
    return f"""<?xml version="1.0"?>
<robot name="toy">
  <link name="base">
    <visual><origin xyz="0 0 0.05"/><geometry><box size="0.2 0.16 0.1"/></geometry></visual>
  </link>
  <joint name="j1" type="{j1_type}">
    <parent link="base"/><child link="link1"/><origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>{limit}
  </joint>
  <link name="link1">{link1}</link>
  <joint name="j2" type="revolute">
    <parent link="link1"/><child link="link2"/><origin xyz="0 0 0.3"/><axis xyz="0 1 0"/>
    <limit lower="0.2" upper="1.5" effort="1" velocity="1"/>
  </joint>
  <link name="link2">
    <visual><origin xyz="0.1 0 0"/><geometry><box size="0.2 0.04 0.04"/></geometry></visual>
  </link>
  <joint name="tool_joint" type="fixed">
    <parent link="link2"/><child link="tool"/><origin xyz="0.2 0 0" rpy="0 1.5707963267948966 0"/>
  </joint>
  <link name="tool"/>
</robot>
"""


def test_mjcf_from_urdf_kinematics_spheres_metadata(tmp_path):
    path = tmp_path / "toy.urdf"
    path.write_text(_toy_urdf())
    model = mujoco.MjModel.from_xml_string(mjcf_from_urdf(path))
    assert _arms(model) == {"arm": {"joints": "j1 j2", "tcp": "tcp", "gripper": "tool"}}
    np.testing.assert_allclose(model.key("home").qpos, [0.0, 0.2])  # 0 clipped into 0.2..1.5
    np.testing.assert_allclose(model.jnt_range, [[-2, 2], [0.2, 1.5]])
    for q1, q2 in [(0.3, 0.4), (-1.1, 0.9), (1.7, 1.2)]:
        data = _forward(model, {"j1": q1, "j2": q2})
        # tcp = (0 0 0.4) + Rz(q1) Ry(q2) (0.2 0 0); its z axis = Rz(q1) Ry(q2) x
        axis = np.array([math.cos(q1) * math.cos(q2), math.sin(q1) * math.cos(q2), -math.sin(q2)])
        np.testing.assert_allclose(data.site("tcp").xpos, [0, 0, 0.4] + 0.2 * axis, atol=1e-12)
        np.testing.assert_allclose(data.site("tcp").xmat.reshape(3, 3)[:, 2], axis, atol=1e-12)
    sphere = model.geom_type == SPHERE
    for body in ("base", "link1", "link2"):
        on_body = model.geom_bodyid == model.body(body).id
        assert np.all(model.geom_group[on_body & sphere] == 3)
        assert np.sum(on_body & sphere) >= 1 and np.sum(on_body & ~sphere) == 1
        for g in np.flatnonzero(on_body & ~sphere):  # primitives are covered exactly (tol 0)
            p = _surface_points(model, g)
            centres, radii = model.geom_pos[on_body & sphere], model.geom_size[on_body & sphere, 0]
            gap = np.min(np.linalg.norm(p[:, None] - centres[None], axis=-1) - radii, axis=1)
            assert gap.max() <= 1e-9
    assert not np.any(model.geom_bodyid == model.body("tool").id)  # a bare frame: no geoms


def test_mjcf_from_urdf_chain_spheres_and_continuous_joint(tmp_path):
    """A link without primitives gets spheres along the segment to its child joint."""
    path = tmp_path / "toy.urdf"
    path.write_text(_toy_urdf(link1_geometry=False, j1_type="continuous"))
    model = mujoco.MjModel.from_xml_string(mjcf_from_urdf(path, tcp_link="link2"))
    assert _arms(model)["arm"] == {"joints": "j1 j2", "tcp": "tcp", "gripper": "link2"}
    np.testing.assert_allclose(model.jnt_range[0], [-2 * math.pi, 2 * math.pi])
    link1 = model.geom_bodyid == model.body("link1").id
    centres = model.geom_pos[link1]
    assert np.all(model.geom_type[link1] == SPHERE)
    np.testing.assert_allclose(centres[:, :2], 0, atol=1e-12)
    z = np.sort(centres[:, 2])
    assert z[0] == 0 and z[-1] == pytest.approx(0.3) and np.diff(z).max() <= model.geom_size[link1, 0].min()


_FINGER = """<link name="tool"/>
  <joint name="finger_joint" type="prismatic">
    <parent link="tool"/><child link="finger"/><origin xyz="0 0 0.05"/><axis xyz="0 1 0"/>
    <limit lower="0" upper="0.02" effort="1" velocity="1"/>
  </joint>
  <link name="finger"/>"""


def test_mjcf_from_urdf_keeps_a_prismatic_finger_out_of_the_arm(tmp_path):
    path = tmp_path / "toy.urdf"
    path.write_text(_toy_urdf().replace('<link name="tool"/>', _FINGER))
    model = mujoco.MjModel.from_xml_string(mjcf_from_urdf(path))  # the finger is deeper, but the TCP stays above it
    assert _arms(model) == {"arm": {"joints": "j1 j2", "tcp": "tcp", "gripper": "tool"}}
    assert model.jnt_type[model.joint("finger_joint").id] == mujoco.mjtJoint.mjJNT_SLIDE
    with pytest.raises(RobotError, match="tcp_link 'finger' lies below prismatic joint 'finger_joint'"):
        mjcf_from_urdf(path, tcp_link="finger")


@pytest.mark.parametrize(
    "content, tcp_link, message",
    [
        (None, None, "does not exist"),
        ("<robot name='x'><link name='a'>", None, "not well-formed XML"),
        ("<mujoco/>", None, "the root element is <mujoco>; a URDF has <robot>"),
        ("<robot name='x'><link/></robot>", None, "not a readable URDF"),
        ("TOY", "gripper", "tcp_link 'gripper' is not a link"),
        ("TOY", "base", "no movable joint"),
    ],
)
def test_mjcf_from_urdf_errors(tmp_path, content, tcp_link, message):
    path = tmp_path / "robot.urdf"
    if content is not None:
        path.write_text(_toy_urdf() if content == "TOY" else content)
    with pytest.raises(RobotError, match=re.escape(message)) as info:
        mjcf_from_urdf(path, tcp_link=tcp_link)
    assert "robot.urdf" in str(info.value)


# Reference values from the URDFs (see the module docstring): body frames relative to base_link /
# yumi_body, (xpos, xmat row-major).
UR5_CONFIGS = [
    [0.3, -1.1, 1.4, -0.7, 0.9, 0.5],
    [-1.2, -0.4, -2.1, 1.3, -0.6, 2.2],
    [2.5, -2.3, 0.8, -2.6, 1.7, -1.1],
]
UR5_FRAMES = [
    {
        "shoulder_link": (
            (0.0, 0.0, 0.089159),
            (0.9553364891, -0.2955202067, 0.0, 0.2955202067, 0.9553364891, 0.0, 0.0, 0.0, 1.0),
        ),
        "upper_arm_link": (
            (-0.0401464201, 0.129782462, 0.089159),
            (
                0.8514029104,
                -0.2955202067,
                0.4333369261,
                0.2633697832,
                0.9553364891,
                0.1340468195,
                -0.4535961214,
                0.0,
                0.8912073601,
            ),
        ),
        "forearm_link": (
            (0.1793955423, 0.0723985826, 0.467922128),
            (
                -0.2823212367,
                -0.2955202067,
                0.9126678075,
                -0.0873321925,
                0.9553364891,
                0.2823212367,
                -0.9553364891,
                0.0,
                -0.2955202067,
            ),
        ),
        "wrist_3_link": (
            (0.545118329, 0.2828777968, 0.2648259039),
            (
                -0.8615196709,
                0.5055691961,
                -0.046729484,
                0.4530734143,
                0.8070621089,
                0.3786492225,
                0.2291469789,
                0.3050418666,
                -0.9243598443,
            ),
        ),
        "gripper_base": (
            (0.5867266738, 0.3492990084, 0.2899308495),
            (
                -0.8615196709,
                0.046729484,
                0.5055691961,
                0.4530734143,
                -0.3786492224,
                0.8070621089,
                0.2291469789,
                0.9243598443,
                0.3050418666,
            ),
        ),
    },
    {
        "shoulder_link": (
            (0.0, 0.0, 0.089159),
            (0.3623577545, 0.932039086, 0.0, -0.932039086, 0.3623577545, 0.0, 0.0, 0.0, 1.0),
        ),
        "upper_arm_link": (
            (0.1266175098, 0.0492263009, 0.089159),
            (
                0.1411087561,
                0.932039086,
                0.3337535935,
                -0.3629531158,
                0.3623577545,
                -0.858464847,
                -0.921060994,
                0.0,
                0.3894183423,
            ),
        ),
        "forearm_link": (
            (0.1568977085, -0.3589954822, 0.2546617955),
            (
                0.2168610223,
                0.932039086,
                -0.2903006015,
                -0.5577994302,
                0.3623577545,
                0.7466971632,
                0.8011436155,
                0.0,
                0.5984721441,
            ),
        ),
        "wrist_3_link": (
            (0.1616732275, -0.1146264064, 0.4551153325),
            (
                0.1004304043,
                0.6951057211,
                -0.7118579706,
                0.6587072064,
                0.4897643606,
                0.5711704538,
                0.745666514,
                -0.5262688548,
                -0.408683915,
            ),
        ),
        "gripper_base": (
            (0.2188804284, -0.0743187995, 0.4118034058),
            (
                0.1004304043,
                0.7118579706,
                0.6951057211,
                0.6587072064,
                -0.5711704538,
                0.4897643606,
                0.745666514,
                0.408683915,
                -0.5262688548,
            ),
        ),
    },
    {
        "shoulder_link": (
            (0.0, 0.0, 0.089159),
            (-0.8011436155, -0.5984721441, 0.0, 0.5984721441, -0.8011436155, 0.0, 0.0, 0.0, 1.0),
        ),
        "upper_arm_link": (
            (-0.0813024408, -0.1088353602, 0.089159),
            (
                -0.5974169698,
                -0.5984721441,
                0.5337827806,
                0.4462837972,
                -0.8011436155,
                -0.398747639,
                0.6662760213,
                0.0,
                0.7457052122,
            ),
        ),
        "forearm_link": (
            (0.2171923566, -0.182406216, 0.4060837152),
            (
                -0.7991367401,
                -0.5984721441,
                -0.0566706575,
                0.5969729634,
                -0.8011436155,
                0.0423342447,
                -0.0707372017,
                0.0,
                0.9974949866,
            ),
        ),
        "wrist_3_link": (
            (0.2013538976, -0.2866585895, 0.8517582102),
            (
                0.3419498549,
                0.533787883,
                0.773395625,
                -0.8169106786,
                -0.2379257362,
                0.5254029761,
                0.4644644657,
                -0.8114566162,
                0.3546983507,
            ),
        ),
        "gripper_base": (
            (0.2452846404, -0.3062398776, 0.7849753307),
            (
                0.3419498549,
                -0.773395625,
                0.533787883,
                -0.8169106786,
                -0.5254029761,
                -0.2379257362,
                0.4644644657,
                -0.3546983507,
                -0.8114566162,
            ),
        ),
    },
]
# (right arm q in chain order 1 2 7 3 4 5 6, left arm q, finger opening)
YUMI_CONFIGS = [
    ([0.4, -0.9, 0.7, -0.5, 1.1, 0.6, -0.8], [-0.5, -1.0, -0.6, 0.4, -1.2, 0.7, 0.9], 0.01),
    ([-1.3, -2.0, 2.1, 0.9, -2.4, 1.8, 2.6], [1.1, 0.5, -2.2, -1.7, 3.0, -1.2, -3.1], 0.02),
    ([2.2, 0.3, -1.5, -1.9, 0.4, -0.9, 1.4], [-2.6, -2.3, 1.9, 1.2, -0.3, 2.1, -0.4], 0.005),
]
YUMI_FRAMES = [
    {
        "yumi_link_2_r": (
            (0.1203915013, -0.1320885339, 0.4685988631),
            (
                -0.938581721,
                0.1263450897,
                -0.3210938669,
                -0.2578115672,
                -0.8752644952,
                0.4092007566,
                -0.229341555,
                0.4668500634,
                0.8540804818,
            ),
        ),
        "yumi_link_4_r": (
            (0.2017335292, -0.325237439, 0.6233090385),
            (
                -0.1341142186,
                0.5090287638,
                -0.8502370811,
                -0.98903592,
                -0.0152345217,
                0.1468872301,
                0.0618168699,
                0.8606146797,
                0.5054908977,
            ),
        ),
        "yumi_link_7_r": (
            (0.3364402136, -0.3577048171, 0.8965043292),
            (
                0.2385788333,
                0.9707582704,
                0.0266180513,
                -0.9237404611,
                0.2183957254,
                0.3146535677,
                0.2996392845,
                -0.0996578521,
                0.9488332897,
            ),
        ),
        "gripper_r_base": (
            (0.33662654, -0.3555022421, 0.9031461622),
            (
                -0.2385788333,
                -0.9707582704,
                0.0266180513,
                0.9237404611,
                -0.2183957254,
                0.3146535677,
                -0.2996392845,
                0.0996578521,
                0.9488332897,
            ),
        ),
        "gripper_r_finger_r": (
            (0.3475501879, -0.3369835709, 0.9849121254),
            (
                -0.2385788333,
                -0.9707582704,
                0.0266180513,
                0.9237404611,
                -0.2183957254,
                0.3146535677,
                -0.2996392845,
                0.0996578521,
                0.9488332897,
            ),
        ),
        "gripper_r_finger_l": (
            (0.3301587538, -0.3213479061, 0.9802148917),
            (
                0.2385788333,
                0.9707582704,
                0.0266180513,
                -0.9237404611,
                0.2183957254,
                0.3146535677,
                0.2996392845,
                -0.0996578521,
                0.9488332897,
            ),
        ),
        "yumi_link_2_l": (
            (0.121393684, 0.1331370978, 0.4661096172),
            (
                -0.9286698253,
                0.0599397612,
                0.3660322126,
                0.1883692767,
                0.9263340015,
                0.3262243603,
                -0.319514274,
                0.3719039428,
                -0.8715492448,
            ),
        ),
        "yumi_link_4_l": (
            (0.1877761025, 0.346289305, 0.6009049525),
            (
                0.2731994811,
                0.4922562797,
                0.8264658484,
                0.7209371658,
                -0.6735863993,
                0.1628832887,
                0.6368764767,
                0.5513303164,
                -0.5389093019,
            ),
        ),
        "yumi_link_7_l": (
            (0.3270094862, 0.1599908428, 0.8014157532),
            (
                0.5752895055,
                -0.7970970384,
                -0.1835164739,
                0.4067554811,
                0.4734433091,
                -0.7812819029,
                0.7096421376,
                0.3748169479,
                0.5965905565,
            ),
        ),
        "gripper_l_base": (
            (0.3257248708, 0.1545218694, 0.8055918871),
            (
                -0.5752895055,
                0.7970970384,
                -0.1835164739,
                -0.4067554811,
                -0.4734433091,
                -0.7812819029,
                -0.7096421376,
                -0.3748169479,
                0.5965905565,
            ),
        ),
        "gripper_l_finger_r": (
            (0.3109363063, 0.0962735105, 0.8650592482),
            (
                -0.5752895055,
                0.7970970384,
                -0.1835164739,
                -0.4067554811,
                -0.4734433091,
                -0.7812819029,
                -0.7096421376,
                -0.3748169479,
                0.5965905565,
            ),
        ),
        "gripper_l_finger_l": (
            (0.3097927777, 0.0819836379, 0.8459937851),
            (
                0.5752895055,
                -0.7970970384,
                -0.1835164739,
                0.4067554811,
                0.4734433091,
                -0.7812819029,
                0.7096421376,
                0.3748169479,
                0.5965905565,
            ),
        ),
    },
    {
        "yumi_link_2_r": (
            (0.1272454527, -0.0912689442, 0.4864511609),
            (
                -0.6334117097,
                -0.5714186135,
                0.5217953374,
                0.096868396,
                0.6104581155,
                0.786102667,
                -0.7677278944,
                0.5484721117,
                -0.3313189141,
            ),
        ),
        "yumi_link_4_r": (
            (0.0079730743, 0.0898584928, 0.6192470269),
            (
                -0.2528631812,
                0.5288166849,
                -0.8101932642,
                0.9493174506,
                -0.0259826707,
                -0.3132431625,
                -0.1866991955,
                -0.8483382666,
                -0.4954448463,
            ),
        ),
        "yumi_link_7_r": (
            (0.170433112, 0.1768591523, 0.3822496354),
            (
                -0.9075529558,
                0.3505547192,
                0.2312120698,
                0.0556865263,
                -0.4452607913,
                0.8936676331,
                0.4162290753,
                0.823926099,
                0.3845765727,
            ),
        ),
        "gripper_r_base": (
            (0.1720515965, 0.1831148257, 0.3849416714),
            (
                0.9075529558,
                -0.3505547192,
                0.2312120698,
                -0.0556865263,
                0.4452607913,
                0.8936676331,
                -0.4162290753,
                -0.823926099,
                0.3845765727,
            ),
        ),
        "gripper_r_finger_r": (
            (0.1755315933, 0.256134342, 0.4308108317),
            (
                0.9075529558,
                -0.3505547192,
                0.2312120698,
                -0.0556865263,
                0.4452607913,
                0.8936676331,
                -0.4162290753,
                -0.823926099,
                0.3845765727,
            ),
        ),
        "gripper_r_finger_l": (
            (0.2072765002, 0.2596952712, 0.4034506294),
            (
                -0.9075529558,
                0.3505547192,
                0.2312120698,
                0.0556865263,
                -0.4452607913,
                0.8936676331,
                0.4162290753,
                0.823926099,
                0.3845765727,
            ),
        ),
        "yumi_link_2_l": (
            (0.1243525004, 0.0961447831, 0.4879126721),
            (
                0.0806516274,
                0.883299062,
                -0.4618204003,
                -0.1447887715,
                0.4687975455,
                0.8713581772,
                0.9861701307,
                -0.0034100466,
                0.165701071,
            ),
        ),
        "yumi_link_4_l": (
            (0.361760598, 0.1853465917, 0.4761646967),
            (
                -0.5311441146,
                0.8217132024,
                0.2065752709,
                0.7227140387,
                0.5666383081,
                -0.3957340597,
                -0.4422333635,
                -0.0608969685,
                -0.8948302696,
            ),
        ),
        "yumi_link_7_l": (
            (0.5508334585, 0.349997759, 0.448544357),
            (
                0.5737671696,
                -0.3035832027,
                0.7606763268,
                0.7870206099,
                0.4614373965,
                -0.4094802666,
                -0.226693173,
                0.8336142802,
                0.5036838663,
            ),
        ),
        "gripper_l_base": (
            (0.5561581928, 0.3471313971, 0.4520701441),
            (
                -0.5737671696,
                0.3035832027,
                0.7606763268,
                -0.7870206099,
                -0.4614373965,
                -0.4094802666,
                0.226693173,
                -0.8336142802,
                0.5036838663,
            ),
        ),
        "gripper_l_finger_r": (
            (0.629328854, 0.3315976541, 0.495113113),
            (
                -0.5737671696,
                0.3035832027,
                0.7606763268,
                -0.7870206099,
                -0.4614373965,
                -0.4094802666,
                0.226693173,
                -0.8336142802,
                0.5036838663,
            ),
        ),
        "gripper_l_finger_l": (
            (0.6103247488, 0.2941181435, 0.4933438543),
            (
                0.5737671696,
                -0.3035832027,
                0.7606763268,
                0.7870206099,
                0.4614373965,
                -0.4094802666,
                -0.226693173,
                0.8336142802,
                0.5036838663,
            ),
        ),
    },
    {
        "yumi_link_2_r": (
            (0.1476083888, -0.1129016681, 0.4354315752),
            (
                0.6443657223,
                0.6524722983,
                -0.3988392105,
                -0.2982036423,
                -0.2658719705,
                -0.9167260676,
                -0.704178531,
                0.70964216,
                0.0232508315,
            ),
        ),
        "yumi_link_4_r": (
            (0.3071659757, -0.1316585772, 0.6361893179),
            (
                -0.5442806681,
                0.5035527768,
                -0.6709643472,
                -0.7993325703,
                -0.5540397362,
                0.2326100015,
                -0.2546094978,
                0.6629287833,
                0.7040592531,
            ),
        ),
        "yumi_link_7_r": (
            (0.4139910687, -0.3194569005, 0.7931248129),
            (
                0.7254730638,
                0.6768056894,
                0.1249915698,
                0.0820238764,
                0.0952911144,
                -0.9920643564,
                -0.6833453866,
                0.7299682612,
                0.0136169105,
            ),
        ),
        "gripper_r_base": (
            (0.4148660097, -0.326401351, 0.7932201313),
            (
                -0.7254730638,
                -0.6768056894,
                0.1249915698,
                -0.0820238764,
                -0.0952911144,
                -0.9920643564,
                0.6833453866,
                -0.7299682612,
                0.0136169105,
            ),
        ),
        "gripper_r_finger_r": (
            (0.4333544064, -0.408407626, 0.7956879335),
            (
                -0.7254730638,
                -0.6768056894,
                0.1249915698,
                -0.0820238764,
                -0.0952911144,
                -0.9920643564,
                0.6833453866,
                -0.7299682612,
                0.0136169105,
            ),
        ),
        "gripper_r_finger_l": (
            (0.4173012018, -0.4104666493, 0.7930317999),
            (
                0.7254730638,
                0.6768056894,
                0.1249915698,
                0.0820238764,
                0.0952911144,
                -0.9920643564,
                -0.6833453866,
                0.7299682612,
                0.0136169105,
            ),
        ),
        "yumi_link_2_l": (
            (0.1512477916, 0.101800296, 0.4372052905),
            (
                -0.9692094051,
                -0.1367148083,
                0.2047979255,
                -0.1462228273,
                -0.3496358632,
                -0.9254045861,
                0.1981212101,
                -0.92685696,
                0.3188795412,
            ),
        ),
        "yumi_link_4_l": (
            (0.140925971, -0.0204219348, 0.2134214835),
            (
                -0.1609509574,
                0.084109113,
                -0.9833719776,
                -0.98694927,
                -0.0085756683,
                0.1608029735,
                0.0050919236,
                0.9964196481,
                0.0843916897,
            ),
        ),
        "yumi_link_7_l": (
            (0.186604255, -0.0039481857, 0.4843569571),
            (
                -0.0738158399,
                0.9371166905,
                0.3411209906,
                0.5829152236,
                -0.2369946418,
                0.7772022786,
                0.8091730741,
                0.2562144575,
                -0.5287656266,
            ),
        ),
        "gripper_l_base": (
            (0.1889921019, 0.0014922302, 0.4806555977),
            (
                0.0738158399,
                -0.9371166905,
                0.3411209906,
                -0.5829152236,
                0.2369946418,
                0.7772022786,
                -0.8091730741,
                -0.2562144575,
                -0.5287656266,
            ),
        ),
        "gripper_l_finger_r": (
            (0.2232661081, 0.0679181719, 0.4421091741),
            (
                0.0738158399,
                -0.9371166905,
                0.3411209906,
                -0.5829152236,
                0.2369946418,
                0.7772022786,
                -0.8091730741,
                -0.2562144575,
                -0.5287656266,
            ),
        ),
        "gripper_l_finger_l": (
            (0.2118217495, 0.06516995, 0.4306866555),
            (
                -0.0738158399,
                0.9371166905,
                0.3411209906,
                0.5829152236,
                -0.2369946418,
                0.7772022786,
                0.8091730741,
                0.2562144575,
                -0.5287656266,
            ),
        ),
    },
]
