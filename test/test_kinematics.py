"""Eq. 58–62: elastic displacement and inertial positions, by hand and by the paper's matrix."""
import math

import numpy as np
import pytest

from efw_ros.core.errors import InputError
from efw_ros.core.kinematics import deformed_positions, elastic_displacement


def test_elastic_displacement_hand_values():
    shapes = np.array([[1.0, 2.0, 3.0], [0.0, 1.0, -1.0]])
    assert np.array_equal(elastic_displacement(shapes, [2.0, 3.0]), [2.0, 7.0, 3.0])
    eta = np.array([[2.0, 0.0], [3.0, 1.0]])          # (n_modes, n_t)
    assert np.array_equal(elastic_displacement(shapes, eta), [[2.0, 7.0, 3.0], [0.0, 1.0, -1.0]])


def test_flat_wing_at_zero_angle():
    nodes = np.array([[0.0, 0.0], [0.3, 0.0], [0.1, 0.5]])
    p = deformed_positions(nodes, np.zeros(3), 0.0, frame="paper")
    assert np.array_equal(p, [[-0.0, 0.0, -0.0], [-0.3, 0.0, -0.0], [-0.1, 0.5, -0.0]])
    r = deformed_positions(nodes, np.zeros(3), 0.0)
    assert np.allclose(r, [[0, 0, 0], [-0.3, 0, 0], [-0.1, -0.5, 0]], atol=0)


def test_positive_angle_moves_the_right_tip_down():
    """Downstroke: ICS z (down) grows, REP 103 z (up) falls; w up lifts the point at γ = 0."""
    tip = np.array([[0.0, 0.5]])
    g = math.radians(30)
    p = deformed_positions(tip, [0.0], g, frame="paper")[0]
    assert p == pytest.approx([0.0, 0.5 * math.cos(g), 0.5 * math.sin(g)], abs=1e-15)
    r = deformed_positions(tip, [0.0], g, frame="rep103")[0]
    assert r[2] == pytest.approx(-0.25, abs=1e-15) and r[1] == pytest.approx(-0.5 * math.cos(g), abs=1e-15)
    up = deformed_positions(tip, [0.01], 0.0, frame="rep103")[0]
    assert up == pytest.approx([0.0, -0.5, 0.01], abs=1e-15)
    # γ = 90°: the wing hangs straight down, its upper side (w > 0) faces outboard (ICS +y)
    down = deformed_positions(tip, [0.01], math.pi / 2, frame="paper")[0]
    assert down == pytest.approx([0.0, 0.01, 0.5], abs=1e-15)


def test_matches_the_paper_matrix_eq58():
    """[T]^{IR} of Eq. 58 applied to (x^R, y^R, z^R) = (−x, y, −(z + w))."""
    rng = np.random.default_rng(3)
    nodes = np.column_stack([rng.uniform(0, 0.3, 20), rng.uniform(0, 0.5, 20), rng.normal(0, 1e-3, 20)])
    w = rng.normal(0, 0.01, 20)
    for g in (-0.7, 0.0, 0.3, 2.5):
        T = np.array([[1, 0, 0], [0, math.cos(-g), math.sin(-g)], [0, -math.sin(-g), math.cos(-g)]])
        body = np.column_stack([-nodes[:, 0], nodes[:, 1], -(nodes[:, 2] + w)])
        assert np.allclose(deformed_positions(nodes, w, g, frame="paper"), body @ T.T, rtol=0, atol=1e-15)


def test_rotation_preserves_distances_and_frame_relation():
    rng = np.random.default_rng(5)
    nodes = np.column_stack([rng.uniform(0, 0.3, 30), rng.uniform(0, 0.5, 30)])
    w = rng.normal(0, 0.02, 30)
    body = np.column_stack([nodes, w])
    d0 = np.linalg.norm(body[:, None] - body[None], axis=-1)
    for g in rng.uniform(-1.5, 1.5, 5):
        for frame in ("paper", "rep103"):
            p = deformed_positions(nodes, w, g, frame=frame)
            assert np.allclose(np.linalg.norm(p[:, None] - p[None], axis=-1), d0, rtol=0, atol=1e-15)
        assert np.array_equal(deformed_positions(nodes, w, g, "rep103"),
                              deformed_positions(nodes, w, g, "paper") * np.array([1.0, -1.0, -1.0]))


def test_vectorised_over_time():
    rng = np.random.default_rng(9)
    nodes = np.column_stack([rng.uniform(0, 0.3, 12), rng.uniform(0, 0.5, 12)])
    w = rng.normal(0, 0.01, (4, 12))
    g = np.array([0.0, 0.1, -0.4, 1.0])
    p = deformed_positions(nodes, w, g)
    assert p.shape == (4, 12, 3)
    for k in range(4):
        assert np.array_equal(p[k], deformed_positions(nodes, w[k], g[k]))


@pytest.mark.parametrize("args, field", [
    ((np.zeros((3, 4)), np.zeros(3), 0.0), "nodes"),
    ((np.zeros((3, 2)), np.zeros(4), 0.0), "w"),
    ((np.zeros((3, 2)), np.zeros((2, 3)), np.zeros(5)), "gamma"),
])
def test_bad_input(args, field):
    with pytest.raises(InputError) as exc:
        deformed_positions(*args)
    assert exc.value.field == field


def test_bad_frame_and_shapes():
    with pytest.raises(InputError) as exc:
        deformed_positions(np.zeros((3, 2)), np.zeros(3), 0.0, frame="ned")
    assert exc.value.field == "frame"
    with pytest.raises(InputError) as exc:
        elastic_displacement(np.zeros((2, 5)), np.zeros(3))
    assert exc.value.field == "eta"


def test_deformed_wing_by_hand():
    """Eq. 61 then 62 in one call: node (x=0.1, y=0.4), z_E = 2·0.01 + (−1)·0.005 = 0.015 m up; at
    γ = 0.3 rad, REP 103: (−0.1, −0.4 cos γ − 0.015 sin γ, −0.4 sin γ + 0.015 cos γ)."""
    import math

    from efw_ros.core.kinematics import deformed_wing
    xyz, w = deformed_wing([[0.1, 0.4]], [[2.0], [-1.0]], [0.01, 0.005], 0.3)
    assert w[0] == pytest.approx(0.015, abs=1e-15)
    g = 0.3
    np.testing.assert_allclose(xyz[0], [-0.1, -0.4 * math.cos(g) - 0.015 * math.sin(g),
                                        -0.4 * math.sin(g) + 0.015 * math.cos(g)], atol=1e-15)


# -- two wings: the left is the mirror image y → −y -------------------------------------------------
def test_left_wing_positive_angle_is_the_downstroke_along_plus_y():
    """The left tip lies along +y of REP 103 and goes down for γ > 0, like the right one; w up
    lifts it at γ = 0; written out by hand."""
    tip = np.array([[0.1, 0.5]])
    g = math.radians(30)
    r = deformed_positions(tip, [0.0], g, side="left")[0]
    assert r == pytest.approx([-0.1, 0.5 * math.cos(g), -0.25], abs=1e-15)
    assert deformed_positions(tip, [0.01], 0.0, side="left")[0] == pytest.approx([-0.1, 0.5, 0.01], abs=1e-15)
    # the paper's ICS (y right, z down): the left wing along −y, its tip down (+z) for γ > 0
    p = deformed_positions(tip, [0.0], g, frame="paper", side="left")[0]
    assert p == pytest.approx([-0.1, -0.5 * math.cos(g), 0.25], abs=1e-15)


def test_left_wing_is_the_mirror_of_the_right_point_by_point():
    rng = np.random.default_rng(11)
    nodes = np.column_stack([rng.uniform(0, 0.3, 25), rng.uniform(0, 0.5, 25)])
    w = rng.normal(0, 0.02, (3, 25))
    g = np.array([-0.6, 0.2, 1.1])
    for frame in ("rep103", "paper"):
        right = deformed_positions(nodes, w, g, frame=frame)
        left = deformed_positions(nodes, w, g, frame=frame, side="left")
        assert np.array_equal(left, right * np.array([1.0, -1.0, 1.0]))
    with pytest.raises(InputError) as exc:
        deformed_positions(nodes, w[0], 0.0, side="centre")
    assert exc.value.field == "side"


def test_wrench_mirror_flips_the_vector_y_and_the_pseudovector_x_z():
    from efw_ros.core.kinematics import wrench_mirror
    assert list(wrench_mirror("right")) == [1, 1, 1, 1, 1, 1]
    # a mirror M = diag(1, −1, 1) maps a force f to M f and a moment r × f to det(M) M (r × f)
    rng = np.random.default_rng(2)
    r, f = rng.normal(size=3), rng.normal(size=3)
    m = np.diag([1.0, -1.0, 1.0])
    mirrored = np.concatenate([m @ f, np.cross(m @ r, m @ f)])
    np.testing.assert_allclose(mirrored, np.concatenate([f, np.cross(r, f)]) * wrench_mirror("left"), atol=1e-15)


@pytest.mark.parametrize("side", ["right", "left"])
def test_prepared_kinematics_equals_deformed_wing(side):
    """WingKinematics (the node's per-sample path) gives the float32 cloud of deformed_wing, bit for
    bit, and w in float64; successive updates do not leak into each other."""
    from efw_ros.core.kinematics import WingKinematics, deformed_wing
    rng = np.random.default_rng(4)
    nodes = np.column_stack([rng.uniform(0, 0.3, 40), rng.uniform(0, 0.5, 40)])
    shapes = rng.normal(0, 1.0, (5, 40))
    kin = WingKinematics(nodes, shapes, side)
    for g in (0.0, 0.4, -1.2, 2.9, *rng.uniform(-3.2, 3.2, 200)):
        eta = rng.normal(0, 0.01, 5)
        cloud = kin.update(eta, float(g))
        xyz, w = deformed_wing(nodes, shapes, eta, g, side=side)
        ref = np.column_stack([xyz, w]).astype("<f4")
        assert cloud.dtype == np.dtype("<f4") and cloud.shape == (40, 4)
        assert np.array_equal(cloud, ref)
        assert np.array_equal(kin.w, w)
    with pytest.raises(InputError):
        WingKinematics(nodes, shapes[:, :10])
