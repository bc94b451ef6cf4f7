"""urdf/efw_wings.urdf and rviz/efw.rviz: link and joint names, axes and limits against the nodes'
defaults; the rigid wing link at flap angle γ (URDF origins and axis rotation, composed here)
coincides with the cloud the wing node publishes at γ with no elastic displacement, for both
wings; the RViz config shows both wings' topics in base_link."""
import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import yaml

from efw_ros.core.kinematics import deformed_positions
from efw_ros.core.model_sources import wing_modal_model
from efw_ros.interfaces import topics

HALF_BODY = 0.05       # m: the hinge frames' distance from base_link (documented in the URDF)
SIDES = {"right": ("right_flap", "right_wing_hinge", "right_wing", -1.0),
         "left": ("left_flap", "left_wing_hinge", "left_wing", +1.0)}


@pytest.fixture(scope="module")
def urdf(root):
    return ET.parse(root / "urdf" / "efw_wings.urdf").getroot()


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    return wing_modal_model(cache_dir=str(tmp_path_factory.mktemp("urdf_cache")))


def _vec(text):
    return np.array([float(v) for v in text.split()])


def _rot(axis, angle):
    """Rodrigues: the rotation by ``angle`` about the unit ``axis``."""
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


def _rpy(rpy):
    r, p, y = rpy
    return _rot([0, 0, 1], y) @ _rot([0, 1, 0], p) @ _rot([1, 0, 0], r)


def _origin(el):
    o = el.find("origin")
    xyz = _vec(o.get("xyz", "0 0 0")) if o is not None else np.zeros(3)
    rpy = _vec(o.get("rpy", "0 0 0")) if o is not None else np.zeros(3)
    return _rpy(rpy), xyz


def _joint(urdf, name):
    (j,) = [j for j in urdf.findall("joint") if j.get("name") == name]
    return j


def _parent_joint(urdf, link):
    (j,) = [j for j in urdf.findall("joint") if j.find("child").get("link") == link]
    return j


def _pose(urdf, link, angles):
    """(R, p) of ``link`` in base_link: the chain of joint origins, revolute joints turned by
    ``angles[name]`` about their axis (URDF: T_parent_child = T_origin · Rot(axis, q))."""
    R, p = np.eye(3), np.zeros(3)
    chain = []
    while link != "base_link":
        j = _parent_joint(urdf, link)
        chain.append(j)
        link = j.find("parent").get("link")
    for j in reversed(chain):
        Ro, po = _origin(j)
        p = p + R @ po
        R = R @ Ro
        if j.get("type") == "revolute":
            R = R @ _rot(_vec(j.find("axis").get("xyz")), angles[j.get("name")])
    return R, p


def test_links_joints_axes_and_limits(urdf, root):
    assert urdf.get("name") == "efw_wings"
    assert {ln.get("name") for ln in urdf.findall("link")} == {"base_link", "right_wing_hinge", "left_wing_hinge",
                                                              "right_wing", "left_wing"}
    servo = yaml.safe_load((root / "config" / "servo_node.yaml").read_text())
    (block,) = [v for k, v in servo.items() if k.endswith("servo_node")]
    max_angle = block["ros__parameters"]["max_angle"]
    assert max_angle == 1.5
    for joint, hinge, wing, y_sign in SIDES.values():
        j = _joint(urdf, joint)
        assert j.get("type") == "revolute"
        assert (j.find("parent").get("link"), j.find("child").get("link")) == (hinge, wing)
        assert np.array_equal(_vec(j.find("axis").get("xyz")), [-y_sign, 0.0, 0.0])   # right +x, left -x
        lim = j.find("limit")
        assert (float(lim.get("lower")), float(lim.get("upper"))) == (-max_angle, max_angle)
        assert float(lim.get("effort")) > 0 and float(lim.get("velocity")) > 0
        mount = _parent_joint(urdf, hinge)
        assert mount.get("type") == "fixed" and mount.find("parent").get("link") == "base_link"
        R, p = _origin(mount)
        assert np.array_equal(R, np.eye(3)) and np.allclose(p, [0.0, y_sign * HALF_BODY, 0.0], atol=0)


@pytest.mark.parametrize("side", ["right", "left"])
@pytest.mark.parametrize("gamma", [0.0, 0.4, -1.1, 1.5])
def test_rigid_link_at_gamma_coincides_with_the_cloud(urdf, model, side, gamma):
    """The box's mid-plane corners, placed by the URDF at joint angle γ, are the cloud's corner nodes at
    flap angle γ (deformed_positions, w = 0) plus the hinge offset; every node of the undeformed cloud
    lies on the box, turned with it."""
    joint, hinge, wing, y_sign = SIDES[side]
    (link,) = [ln for ln in urdf.findall("link") if ln.get("name") == wing]
    vis = link.find("visual")
    size = _vec(vis.find("geometry").find("box").get("size"))
    Rv, pv = _origin(vis)
    assert size[0] == pytest.approx(0.3) and size[1] == pytest.approx(0.5) and size[2] == pytest.approx(0.001)
    corners_link = np.array([pv + Rv @ (np.array([sx, sy, 0.0]) * size / 2) for sx in (-1, 1) for sy in (-1, 1)])
    R, p = _pose(urdf, wing, {joint: gamma})
    corners = corners_link @ R.T + p
    Rh, ph = _pose(urdf, hinge, {})
    nodes = model.nodes
    chord, span = nodes[:, 0].max(), nodes[:, 1].max()
    plate = np.array([[x, y] for x in (0.0, chord) for y in (0.0, span)])
    ref = deformed_positions(plate, np.zeros(4), gamma, side=side) @ Rh.T + ph
    key = np.lexsort(np.round(corners.T, 9))
    np.testing.assert_allclose(corners[key], ref[np.lexsort(np.round(ref.T, 9))], atol=1e-12)
    # all nodes: at γ = 0 the link frame is the hinge frame (identity joint origin), the undeformed
    # cloud lies on the box, and at γ the cloud is that cloud carried by the link's pose
    Ro, po = _origin(_joint(urdf, joint))
    assert np.array_equal(Ro, np.eye(3)) and np.array_equal(po, np.zeros(3))
    cloud0 = deformed_positions(nodes, np.zeros(model.n_nodes), 0.0, side=side)
    in_box = (cloud0 - pv) @ Rv                     # the box's own axes
    assert np.all(np.abs(in_box) <= size / 2 + 1e-12)
    np.testing.assert_allclose(cloud0 @ R.T + p, deformed_positions(nodes, np.zeros(model.n_nodes), gamma,
                                                                    side=side) @ Rh.T + ph, atol=1e-12)
    # and positive γ is the downstroke: the tip goes down
    if gamma > 0:
        assert corners[:, 2].min() < -0.1


def test_rviz_config_shows_both_wings_in_base_link(root):
    cfg = yaml.safe_load((root / "rviz" / "efw.rviz").read_text())
    vm = cfg["Visualization Manager"]
    assert vm["Global Options"]["Fixed Frame"] == "base_link"
    shown = {(d["Class"], d["Topic"]["Value"]): d["Enabled"] for d in vm["Displays"] if "Topic" in d}
    for ns in ("left_wing", "right_wing"):
        assert shown[("rviz_default_plugins/Marker", topics.namespaced(ns, topics.MESH))]
        assert shown[("rviz_default_plugins/PointCloud2", topics.namespaced(ns, topics.POINTS))]
        assert shown[("rviz_default_plugins/Wrench", topics.namespaced(ns, topics.HINGE_WRENCH))]
    assert not shown[("rviz_default_plugins/Marker", "/" + topics.MESH)]        # the single wing: off
    (robot,) = [d for d in vm["Displays"] if d["Class"] == "rviz_default_plugins/RobotModel"]
    assert robot["Description Topic"]["Value"] == "/robot_description"
    (cloud,) = [d for d in vm["Displays"] if d.get("Topic", {}).get("Value") == "/right_wing/wing/points"]
    assert cloud["Channel Name"] == "w"
