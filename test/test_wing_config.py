"""The wing YAML: the paper's file, section properties against hand values, and bad input that
names the field."""
import math

import pytest
import yaml

from efw_ros.core.errors import InputError
from efw_ros.core.resources import installed_config
from efw_ros.core.wing_config import from_dict, load_wing_config

PAPER = {
    "plate": {"chord": 0.300, "span": 0.500, "thickness": 0.001},
    "material": {"youngs_modulus": 70.0e9, "shear_modulus": 26.0e9, "density": 2710.0},
    "rod": {"radius": 0.002, "wall_thickness": None},
    "mesh": {"span_elements": 25, "chord_elements": 15},
    "support": {"clamped": [0.0, 0.0], "pinned": [0.0, 0.020]},
    "modes": {"count": 10, "damping": 0.07},
}


def test_paper_wing_file(config_dir):
    cfg = load_wing_config(config_dir / "rrs_wing.yaml")
    assert cfg == from_dict(PAPER)
    assert cfg.material.poisson_ratio == pytest.approx(70.0 / 52.0 - 1.0, rel=1e-15)  # ν = E/2G − 1
    assert cfg.rod.area == pytest.approx(math.pi * 0.002 ** 2, rel=1e-15)              # 1.2566e-5 m²
    assert cfg.rod.second_moment == pytest.approx(math.pi * 0.002 ** 4 / 4, rel=1e-15)
    assert cfg.rod.polar_moment == pytest.approx(math.pi * 0.002 ** 4 / 2, rel=1e-15)
    assert cfg.modes.damping_per_mode() == (0.07,) * 10
    assert installed_config("rrs_wing.yaml").is_file()


def test_tube_rod_and_digest():
    tube = dict(PAPER, rod={"radius": 0.002, "wall_thickness": 0.0005})
    cfg = from_dict(tube)
    assert cfg.rod.area == pytest.approx(math.pi * (0.002 ** 2 - 0.0015 ** 2), rel=1e-14)
    assert cfg.digest() != from_dict(PAPER).digest()
    assert from_dict(PAPER).digest() == from_dict(PAPER).digest()


@pytest.mark.parametrize("section, key, value, field", [
    ("plate", "chord", 0.0, "plate.chord"),
    ("plate", "span", -0.5, "plate.span"),
    ("plate", "thickness", float("nan"), "plate.thickness"),
    ("material", "youngs_modulus", float("inf"), "material.youngs_modulus"),
    ("material", "density", "heavy", "material.density"),
    ("material", "shear_modulus", 10.0e9, "material.shear_modulus"),     # ν = 2.5: not a material
    ("rod", "radius", 0.0, "rod.radius"),
    ("rod", "wall_thickness", 0.003, "rod.wall_thickness"),              # wall > radius
    ("mesh", "span_elements", 0, "mesh.span_elements"),
    ("mesh", "chord_elements", 2.5, "mesh.chord_elements"),
    ("support", "clamped", [0.0, 0.4], "support.clamped"),               # beyond the 0.3 m root edge
    ("support", "pinned", [0.02, 0.01], "support.pinned"),
    ("support", "pinned", [0.0], "support.pinned"),
    ("modes", "count", 0, "modes.count"),
    ("modes", "damping", [0.07, 0.07], "modes.damping"),                 # neither 1 nor 10 values
    ("modes", "damping", -0.1, "modes.damping[0]"),
    ("modes", "damping", 1.0, "modes.damping[0]"),
    ("plate", "width", 1.0, "plate.width"),                              # unknown key
])
def test_bad_field_is_named(section, key, value, field):
    data = {k: dict(v) if isinstance(v, dict) else v for k, v in PAPER.items()}
    data[section][key] = value
    with pytest.raises(InputError) as err:
        from_dict(data)
    assert err.value.field == field


def test_bad_files(tmp_path):
    with pytest.raises(InputError, match="no such file") as err:
        load_wing_config(tmp_path / "missing.yaml")
    assert err.value.field == "wing_config"
    bad = tmp_path / "bad.yaml"
    bad.write_text("plate: {chord: 0.3\n  span: [\n")
    with pytest.raises(InputError, match="malformed YAML") as err:
        load_wing_config(bad)
    assert err.value.field == "wing_config"
    top = tmp_path / "list.yaml"
    top.write_text(yaml.safe_dump([1, 2]))
    with pytest.raises(InputError, match="mapping"):
        load_wing_config(top)
    unknown = tmp_path / "unknown.yaml"
    unknown.write_text(yaml.safe_dump({"wings": {}}))
    with pytest.raises(InputError) as err:
        load_wing_config(unknown)
    assert err.value.field == "wings"
