"""Scenario YAML: the paper's Table 3 file, units, validation naming the key, and the timeline."""
import math
from pathlib import Path

import numpy as np
import pytest

from efw_ros.core.errors import InputError
from efw_ros.core.modal_model import ModalModel
from efw_ros.core.scenario import Scenario, load_scenario, scenario_from_dict
from efw_ros.core.servo import FlapCommand, Servo

ROOT = Path(__file__).resolve().parents[1]


def test_paper_scenario_is_table3():
    s = load_scenario(ROOT / "config" / "scenario_paper.yaml")
    assert s.servo == Servo(0.5, 6.0) and s.initial_angle == 0.0 and s.modal_damping == 0.07
    (t1, c1), (t2, c2) = s.commands
    assert t1 == 0.0 and c1 == FlapCommand.sine(math.radians(30), 1.0)
    assert c1.omega == pytest.approx(2 * math.pi)
    assert t2 == 4.2 and c2 == FlapCommand.hold(math.radians(5))
    assert s.t_end == 10.0


def test_radian_and_degree_keys_agree():
    deg = scenario_from_dict({"servo": {"zeta_c": 0.5, "omega_c": 6.0}, "initial_angle_deg": 10,
                              "commands": [{"t": 0, "sine": {"amplitude_deg": 20, "frequency_hz": 2,
                                                             "offset_deg": 5, "phase_deg": 90}},
                                           {"t": 1.5, "hold": {"angle_deg": -3}}]})
    rad = scenario_from_dict({"servo": {"zeta_c": 0.5, "omega_c": 6.0}, "initial_angle": math.radians(10),
                              "commands": [{"t": 0, "sine": {"amplitude": math.radians(20), "frequency_hz": 2,
                                                             "offset": math.radians(5), "phase": math.pi / 2}},
                                           {"t": 1.5, "hold": {"angle": math.radians(-3)}}]})
    assert deg == rad
    assert deg.commands[0][1].phase == pytest.approx(math.pi / 2)


def test_timeline_from_scenario():
    model = ModalModel(omega=2 * math.pi * np.array([2.56, 6.81]), gim=[0.1837, -0.0334], zeta=0.02)
    s = Scenario(Servo(0.5, 6.0), 0.1, ((0.5, FlapCommand.sine(0.3, 1.0)), (2.0, FlapCommand.hold(0.0))),
                 modal_damping=0.07)
    tl = s.timeline(model)
    assert [g.t0_ns for g in tl.segments] == [0, 500_000_000, 2_000_000_000]
    assert np.array_equal(tl.segments[0].response.zeta, [0.07, 0.07])
    st = tl.state(np.array([0, 400_000_000]))
    assert np.array_equal(st.gamma, [0.1, 0.1]) and np.all(st.eta == 0)   # at rest on the initial angle
    # the first command at t = 0 replaces the initial hold
    tl0 = Scenario(Servo(0.5, 6.0), 0.0, ((0.0, FlapCommand.sine(0.3, 1.0)),)).timeline(model, t0_ns=7)
    assert len(tl0.segments) == 1 and tl0.segments[0].command.amplitude == 0.3 and tl0.segments[0].t0_ns == 7


BASE = {"servo": {"zeta_c": 0.5, "omega_c": 6.0}, "commands": [{"t": 0.0, "hold": {"angle_deg": 5}}]}


@pytest.mark.parametrize("patch, field", [
    ({"servo": {"zeta_c": 0.5}}, "servo.omega_c"),
    ({"servo": {"zeta_c": -1, "omega_c": 6}}, "servo.zeta_c"),
    ({"servo": {"zeta_c": 0.5, "omega_c": float("nan")}}, "servo.omega_c"),
    ({"servo": {"zeta_c": 0.5, "omega_c": 6, "kp": 1}}, "servo.kp"),
    ({"initial_angle_deg": float("inf")}, "scenario.initial_angle_deg"),
    ({"initial_angle_deg": 1, "initial_angle": 0.1}, "scenario.initial_angle"),
    ({"colour": "red"}, "scenario.colour"),
    ({"commands": []}, "commands"),
    ({"commands": [{"t": 1.0, "hold": {"angle_deg": 5}}, {"t": 0.5, "hold": {"angle_deg": 1}}]}, "commands[1].t"),
    ({"commands": [{"t": 1.0, "hold": {"angle_deg": 5}}, {"t": 1.0, "hold": {"angle_deg": 1}}]}, "commands[1].t"),
    ({"commands": [{"t": -1.0, "hold": {"angle_deg": 5}}]}, "commands[0].t"),
    ({"commands": [{"t": float("nan"), "hold": {"angle_deg": 5}}]}, "commands[0].t"),
    ({"commands": [{"hold": {"angle_deg": 5}}]}, "commands[0].t"),
    ({"commands": [{"t": 0, "hold": {"angle_deg": 5}, "sine": {}}]}, "commands[0]"),
    ({"commands": [{"t": 0, "hold": {}}]}, "commands[0].hold.angle_deg"),
    ({"commands": [{"t": 0, "hold": {"angle_deg": "five"}}]}, "commands[0].hold.angle_deg"),
    ({"commands": [{"t": 0, "sine": {"amplitude_deg": 30, "frequency_hz": -1}}]}, "commands[0].sine.frequency_hz"),
    ({"commands": [{"t": 0, "sine": {"amplitude_deg": -30, "frequency_hz": 1}}]}, "commands[0].sine.amplitude_deg"),
    ({"commands": [{"t": 0, "sine": {"amplitude_deg": 30}}]}, "commands[0].sine.frequency_hz"),
    ({"commands": [{"t": 0, "sine": {"amplitude_deg": 30, "frequency_hz": 1, "phase_deg": float("inf")}}]},
     "commands[0].sine.phase_deg"),
    ({"commands": [{"t": 0, "sine": {"amplitude_deg": 30, "frequency_hz": 1, "freq": 2}}]}, "commands[0].sine.freq"),
    ({"modal_damping": 1.5}, "modal_damping"),
    ({"t_end": -1}, "t_end"),
    ({"commands": [{"t": 0, "trajectory": {"positions_deg": [1, 2]}}]}, "commands[0].trajectory.time_from_start"),
    ({"commands": [{"t": 0, "trajectory": {"time_from_start": [0.1, 0.2]}}]}, "commands[0].trajectory.positions_deg"),
    ({"commands": [{"t": 0, "trajectory": {"time_from_start": [0.1, 0.2], "positions": [0.1, 0.2],
                                           "positions_deg": [1, 2]}}]}, "commands[0].trajectory.positions"),
    ({"commands": [{"t": 0, "trajectory": {"time_from_start": [0.2, 0.1], "positions": [0.1, 0.2]}}]},
     "commands[0].trajectory.time_from_start[1]"),
    ({"commands": [{"t": 0, "trajectory": {"time_from_start": [0.1, 0.2], "positions": [0.1]}}]},
     "commands[0].trajectory.positions"),
    ({"commands": [{"t": 0, "trajectory": {"time_from_start": [0.1, 0.2], "positions_deg": [1, "x"]}}]},
     "commands[0].trajectory.positions_deg[1]"),
    ({"commands": [{"t": 0, "trajectory": {"time_from_start": [0.1], "positions": [0.1],
                                           "accelerations": [0.0]}}]}, "commands[0].trajectory.accelerations"),
    ({"commands": [{"t": 0, "trajectory": {"time_from_start": [0.1], "positions": [0.1], "jerks": [0]}}]},
     "commands[0].trajectory.jerks"),
])
def test_bad_scenarios_name_the_key(patch, field):
    data = dict(BASE)
    data.update(patch)
    with pytest.raises(InputError) as exc:
        scenario_from_dict(data)
    assert exc.value.field == field


def test_bad_files(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_text("servo: [unclosed\n")
    with pytest.raises(InputError) as exc:
        load_scenario(p)
    assert exc.value.field == "scenario"
    p.write_text("- just a list\n")
    with pytest.raises(InputError) as exc:
        load_scenario(p)
    assert exc.value.field == "scenario"
    with pytest.raises(InputError):
        load_scenario(tmp_path / "missing.yaml")
    with pytest.raises(InputError) as exc:
        Scenario(Servo(0.5, 6.0), 0.0, ((1.0, FlapCommand.hold(0)), (0.5, FlapCommand.hold(0))))
    assert exc.value.field == "commands[1].t"


def test_trajectory_steps_are_read_in_radians_or_degrees_and_expanded_into_pieces():
    """A trajectory step (positions_deg, velocities_deg) equals the radian one; its pieces start at
    t + time_from_start (integer ns), the first at t from the sine's value there, and a later hold
    replaces the rest (pieces after it dropped)."""
    import math

    from efw_ros.core.trajectory import Trajectory
    deg = dict(BASE, commands=[{"t": 0.0, "sine": {"amplitude_deg": 10, "frequency_hz": 1.0}},
                               {"t": 0.25, "trajectory": {"time_from_start": [0.1, 0.3, 0.6],
                                                          "positions_deg": [5, -5, 0], "velocities_deg": [0, 0, 0]}},
                               {"t": 0.7, "hold": {"angle_deg": 1}}])
    rad = dict(deg, commands=[deg["commands"][0], {"t": 0.25, "trajectory": {
        "time_from_start": [0.1, 0.3, 0.6], "positions": [math.radians(5), math.radians(-5), 0.0],
        "velocities": [0.0, 0.0, 0.0]}}, deg["commands"][2]])
    a, b = scenario_from_dict(deg), scenario_from_dict(rad)
    assert a == b and isinstance(a.commands[1][1], Trajectory) and a.commands[1][1].velocities == (0.0, 0.0, 0.0)
    pieces = a.pieces()
    assert [t for t, _ in pieces] == [0, 250_000_000, 350_000_000, 550_000_000, 700_000_000]
    first = pieces[1][1]
    assert first.degree == 3 and abs(first.offset - math.radians(10)) <= 1e-15   # sin(2π·0.25) = 1
    assert abs(float(first.rate(0.0))) <= 1e-12                                  # the sine's rate there: 0
    assert pieces[-1][1].constant_value == math.radians(1)
