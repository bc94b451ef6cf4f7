"""The diagnostics rules (efw_ros.interfaces.health): levels and messages on either side of each
threshold, the per-period counts and their reset."""
import pytest

from efw_ros.interfaces.health import ERROR, LIMITS, OK, WARN, ServoHealth, WingHealth, servo_level, wing_level

GOOD = dict(started=True, samples=100, late=0, unpublished=0, resynchronised=0, centrifugal=0.0, deflection=0.0)


def test_thresholds_are_the_documented_ones():
    assert (LIMITS.centrifugal, LIMITS.deflection, LIMITS.late_fraction) == (0.05, 0.25, 0.10)
    # the paper's scenario (γ̇²/ω₁² = 3.8 %, |w| = 12.5 % of the span) is within both
    assert wing_level(**dict(GOOD, centrifugal=0.038, deflection=0.125)) == (OK, "OK")


@pytest.mark.parametrize("change, level, text", [
    ({}, OK, "OK"),
    ({"started": False}, WARN, "waiting"),
    ({"centrifugal": 0.0500}, OK, "OK"),
    ({"centrifugal": 0.0501}, WARN, "gamma_dot^2/omega_1^2 = 0.0501 > 0.05"),
    ({"deflection": 0.25}, OK, "OK"),
    ({"deflection": 0.2501}, WARN, "|w|/span = 0.25 > 0.25"),
    ({"late": 10}, OK, "OK"),
    ({"late": 11}, WARN, "11 of 100 samples"),
    ({"resynchronised": 1}, WARN, "1 segment(s) missed"),
    ({"unpublished": 1}, ERROR, "1 sample(s) not published"),
    ({"rejected": 3}, WARN, "3 joint_states sample(s) rejected"),
    ({"restarts": 1}, WARN, "modes restarted at rest 1 time(s)"),
    ({"started": False, "waiting": "joint_states samples"}, WARN, "waiting for joint_states samples"),
    ({"unpublished": 2, "centrifugal": 0.2}, ERROR, "2 sample(s) not published (older than the kept history); gamma"),
])
def test_wing_level(change, level, text):
    lv, msg = wing_level(**dict(GOOD, **change))
    assert lv == level and msg.startswith(text), msg


@pytest.mark.parametrize("kw, level, text", [
    (dict(rejected=0, overflows=0, unpublished=0), OK, "OK"),
    (dict(rejected=2, overflows=0, unpublished=0), WARN, "2 command(s) rejected"),
    (dict(rejected=0, overflows=3, unpublished=0), ERROR, "3 command(s) lost"),
    (dict(rejected=1, overflows=0, unpublished=1), ERROR, "1 sample(s) not published (older than the kept history); 1 command"),
])
def test_servo_level(kw, level, text):
    lv, msg = servo_level(**kw)
    assert lv == level and msg.startswith(text), msg


def test_wing_health_counts_one_period_then_resets():
    h = WingHealth(period_ns=10_000_000, omega_1=10.0, span=0.5)
    assert h.report().level == WARN                                  # no segment yet
    h.segment(False)
    for k in range(10):
        h.sample(lag_ns=2_000_000 if k else 12_000_000, gamma_dot=1.0 + k * 0.1, peak_abs_w=0.01 * k)
    h.segment(True)
    r = h.report()
    v = dict(r.values)
    assert r.level == WARN and "1 segment(s) missed" in r.message   # 1 late of 10 is within 10 %
    assert v["samples published (last period)"] == "10" and v["samples late (last period)"] == "1"
    assert v["publication lag max [ms]"] == "12.000" and v["publication lag mean [ms]"] == "3.000"
    assert float(v["peak gamma_dot^2/omega_1^2"]) == pytest.approx(1.9 ** 2 / 100, rel=1e-3)
    assert float(v["peak |w|/span"]) == pytest.approx(0.09 / 0.5, rel=1e-3)
    assert v["segments chained"] == "2" and v["segments re-synchronised"] == "1"
    h.sample(lag_ns=0, gamma_dot=3.0, peak_abs_w=0.2)                 # γ̇² = 0.09 ω₁², |w| = 0.4 span
    r = h.report()
    assert r.level == WARN and "gamma_dot" in r.message and "|w|/span" in r.message
    assert dict(r.values)["samples published"] == "11"
    h.unpublished()
    r = h.report()
    assert r.level == ERROR and dict(r.values)["samples not published"] == "1"
    r = h.report()                                                    # a quiet period
    assert (r.level, r.message) == (OK, "OK") and dict(r.values)["samples published (last period)"] == "0"


def test_wing_health_late_counts_from_when_a_sample_was_due():
    """With publish_delay_ms a sample is due its delay after its stamp: late = lag from the stamp
    at least one period beyond that."""
    h = WingHealth(period_ns=10_000_000, omega_1=10.0, span=0.5, due_after_ns=5_000_000)
    h.segment(False)
    for lag in (5_000_000, 14_999_999, 15_000_000, 30_000_000):
        h.sample(lag_ns=lag, gamma_dot=0.0, peak_abs_w=0.0)
    v = dict(h.report().values)
    assert v["samples late (last period)"] == "2" and v["publication lag max [ms]"] == "30.000"


def test_wing_health_of_joint_state_input_counts_samples_rejections_restarts():
    h = WingHealth(period_ns=10_000_000, omega_1=10.0, span=0.5, input="joint_states")
    r = h.report()
    assert r.level == WARN and r.message.startswith("waiting for joint_states samples")
    for _ in range(5):
        h.sample_taken()
    h.rejected_sample()
    h.rejected_sample()
    h.restarted()
    r = h.report()
    v = dict(r.values)
    assert r.level == WARN and "2 joint_states sample(s) rejected" in r.message and "restarted" in r.message
    assert (v["joint_states samples taken"], v["joint_states samples rejected"], v["modes restarted at rest"]) == \
        ("5", "2", "1")
    assert "segments chained" not in v
    r = h.report()                                                    # a quiet period: totals stay
    assert r.level == OK and dict(r.values)["joint_states samples rejected (last period)"] == "0"
    assert dict(r.values)["joint_states samples rejected"] == "2"


def test_servo_health():
    h = ServoHealth()
    h.accept("sine 0.3 rad at 2 Hz")
    h.segments += 2
    h.reject()
    r = h.report()
    v = dict(r.values)
    assert r.level == WARN and v["commands accepted"] == "1" and v["commands rejected"] == "1"
    assert v["current command"] == "sine 0.3 rad at 2 Hz" and v["segments published"] == "2"
    assert v["command-queue overflows"] == "0"
    assert h.report().level == OK                                     # the rejection was last period's
    h.overflow(4)
    r = h.report()
    assert r.level == ERROR and dict(r.values)["command-queue overflows"] == "4"


def test_command_text_names_holds_sines_and_trajectory_pieces():
    from efw_ros.core.servo import FlapCommand
    from efw_ros.interfaces.health import command_text
    assert command_text(FlapCommand.hold(0.1)) == "hold 0.1 rad"
    assert command_text(FlapCommand.sine(0.3, 2.0, phase=0.5)) == "sine 0.3 rad at 2 Hz, offset 0 rad, phase 0.5 rad"
    assert command_text(FlapCommand.polynomial([0.25, 1.0, 0.0, -2.0])) == "polynomial of degree 3 from 0.25 rad"
