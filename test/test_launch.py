"""The launch files without the launch package (not installable here): a stand-in `launch` and
`launch_ros` (tiny classes recording their arguments, written to a temporary directory) lets
generate_launch_description() run; the node actions it returns are then resolved with the
declared defaults or given arguments. Checked: which nodes start, in which namespaces, with which
parameter files and per-wing parameters, and that these agree with the URDF's joints and hinge
frames and with rclpy's rule for parameter-file node names. The real `ros2 launch` was checked by
hand (docs/nodes.md "Two wings")."""
import importlib.util
import re
import sys
import xml.etree.ElementTree as ET

import pytest
import yaml
from nodetools import RosHarness, start_node

STANDIN = {
    "launch/__init__.py": '''
class LaunchDescription:
    def __init__(self, entities=()):
        self.entities = list(entities)
''',
    "launch/actions.py": '''
class DeclareLaunchArgument:
    def __init__(self, name, default_value=None, description=""):
        self.name, self.default_value, self.description = name, default_value, description
''',
    "launch/substitutions.py": '''
class LaunchConfiguration:
    def __init__(self, variable_name):
        self.variable_name = variable_name
''',
    "launch_ros/__init__.py": "",
    "launch_ros/actions.py": '''
class Node:
    def __init__(self, **kwargs):
        self.kwargs = kwargs
''',
    "launch_ros/parameter_descriptions.py": '''
class ParameterValue:
    def __init__(self, value, value_type=None):
        self.value, self.value_type = value, value_type
''',
}


@pytest.fixture(scope="module")
def standin(tmp_path_factory):
    d = tmp_path_factory.mktemp("launch_standin")
    for rel, src in STANDIN.items():
        (d / rel).parent.mkdir(parents=True, exist_ok=True)
        (d / rel).write_text(src)
    saved = {k: sys.modules.pop(k) for k in list(sys.modules) if k.split(".")[0] in ("launch", "launch_ros")}
    sys.path.insert(0, str(d))
    yield d
    sys.path.remove(str(d))
    for k in [k for k in sys.modules if k.split(".")[0] in ("launch", "launch_ros")]:
        del sys.modules[k]
    sys.modules.update(saved)


def describe(root, name):
    spec = importlib.util.spec_from_file_location(name.replace(".", "_"), root / "launch" / name)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.generate_launch_description()


def resolve(value, args):
    """A launch value with the arguments substituted (strings, lists of parts, ParameterValue, dicts)."""
    cls = type(value).__name__
    if cls == "LaunchConfiguration":
        return args[value.variable_name]
    if cls == "ParameterValue":
        v = resolve(value.value, args)
        return {"true": True, "false": False}[v.lower()] if value.value_type is bool else value.value_type(v)
    if isinstance(value, list):
        parts = [resolve(v, args) for v in value]
        return "".join(parts) if all(isinstance(p, str) for p in parts) else parts
    if isinstance(value, dict):
        return {k: resolve(v, args) for k, v in value.items()}
    return value


def nodes(description, **given):
    declared = {a.name: a.default_value for a in description.entities if type(a).__name__ == "DeclareLaunchArgument"}
    assert set(given) <= set(declared), set(given) - set(declared)
    args = dict(declared, **given)
    return declared, [resolve(a.kwargs, args) for a in description.entities if type(a).__name__ == "Node"]


def fq_namespace(ns: str) -> str:
    """launch_ros: a relative namespace is under the root."""
    ns = ns or "/"
    return ns if ns.startswith("/") else "/" + ns


def rclpy_matches(key: str, fqn: str) -> bool:
    """rclpy's rule for a parameter file's node name (rclpy/src/rclpy/node.cpp): a leading '/' is
    added, then '/*' becomes '(/\\w+)' (so '/**' is '(/\\w+)*') and the key must match the whole name."""
    key = key if key.startswith("/") else "/" + key
    return re.fullmatch(key.replace("/*", r"(/\w+)"), fqn) is not None


def test_single_wing_launch_with_a_namespace(standin, root):
    declared, ns = nodes(describe(root, "efw.launch.py"))
    assert set(declared) == {"namespace", "use_sim_time", "servo_params", "wing_params"} and declared["namespace"] == ""
    assert [(n["executable"], n["name"], fq_namespace(n["namespace"])) for n in ns] == [
        ("servo_node", "servo_node", "/"), ("wing_node", "wing_node", "/")]
    _, ns = nodes(describe(root, "efw.launch.py"), namespace="robot", use_sim_time="true")
    assert [fq_namespace(n["namespace"]) for n in ns] == ["/robot", "/robot"]
    assert all(n["parameters"][1] == {"use_sim_time": True} for n in ns)


def test_pair_launch_two_wings_agree_with_the_urdf(standin, root):
    declared, ns = nodes(describe(root, "efw_pair.launch.py"))
    assert set(declared) == {"namespace", "use_sim_time", "servo_params", "wing_params"}
    got = [(n["executable"], fq_namespace(n["namespace"])) for n in ns]
    assert got == [("servo_node", "/left_wing"), ("wing_node", "/left_wing"),
                   ("servo_node", "/right_wing"), ("wing_node", "/right_wing")]
    urdf = ET.parse(root / "urdf" / "efw_wings.urdf").getroot()
    joints = {j.get("name"): j.find("parent").get("link") for j in urdf.findall("joint") if j.get("type") == "revolute"}
    for n in ns:
        side = "left" if "left" in n["namespace"] else "right"
        files, per_wing = n["parameters"]
        assert files == declared[f"{n['executable'].split('_')[0]}_params"] and files.endswith(f"{n['executable']}.yaml")
        assert per_wing["use_sim_time"] is False and per_wing["joint_name"] == f"{side}_flap"
        assert joints[per_wing["joint_name"]] == f"{side}_wing_hinge"        # the URDF's joint, its hinge frame
        if n["executable"] == "wing_node":
            assert per_wing["side"] == side and per_wing["frame_id"] == f"{side}_wing_hinge"
        # the installed parameter file's block applies to the namespaced node (rclpy's rule)
        fqn = f"{fq_namespace(n['namespace'])}/{n['name']}"
        keys = list(yaml.safe_load((root / "config" / f"{n['executable']}.yaml").read_text()))
        assert [k for k in keys if rclpy_matches(k, fqn)] == keys, (keys, fqn)
        assert not rclpy_matches(n["name"], fqn)            # the old key, 'servo_node', would not have
    _, ns = nodes(describe(root, "efw_pair.launch.py"), namespace="robot", use_sim_time="true")
    assert [fq_namespace(n["namespace"]) for n in ns][::2] == ["/robot/left_wing", "/robot/right_wing"]
    assert all(n["parameters"][1]["use_sim_time"] is True for n in ns)


def test_namespaced_servo_reads_the_wildcard_parameter_file(tmp_path, root):
    """A real servo_node in /left_wing reads a parameter file keyed '/**/servo_node' (what the
    launch files pass), with a value differing from the default so that it shows."""
    cfg = yaml.safe_load((root / "config" / "servo_node.yaml").read_text())
    (key,) = cfg
    cfg[key]["ros__parameters"]["zeta_c"] = 0.75
    f = tmp_path / "servo.yaml"
    f.write_text(yaml.safe_dump(cfg))
    servo = start_node("efw_ros.ros.servo_node", {"joint_name": "left_flap"}, params_files=[f],
                       remap={"__ns": "/left_wing"})
    try:
        with RosHarness("launch_params_test") as ros:
            got = ros.get_parameters("/left_wing/servo_node", ["zeta_c", "joint_name"], timeout=30)
        assert got == {"zeta_c": 0.75, "joint_name": "left_flap"}
    finally:
        servo.close()
