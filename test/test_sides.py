"""The left wing (side 'left'), core level: its wrench is the momentum rate of its own mirrored
point cloud (an independent check of wrench_mirror), and its surface is the right one's mirror."""
import numpy as np
import pytest
from test_hinge import _lumped_masses

from efw_ros.core.fem import solve_modes
from efw_ros.core.hinge import HingeLoads
from efw_ros.core.kinematics import deformed_wing, wrench_mirror
from efw_ros.core.scenario import load_scenario
from efw_ros.core.surface import SurfaceMesh, quad_elements
from efw_ros.core.wing_config import load_wing_config


@pytest.fixture(scope="module")
def cfg(config_dir):
    return load_wing_config(config_dir / "rrs_wing.yaml")


@pytest.fixture(scope="module")
def model(cfg):
    return solve_modes(cfg)


def test_left_wrench_is_the_momentum_rate_of_the_left_cloud(cfg, model, config_dir):
    """F = Σ m p̈, M = Σ m p × p̈ of the left wing's node positions (deformed_wing, side 'left'),
    5-point differences over the paper scenario, against HingeLoads.wrench × wrench_mirror('left').
    Tolerances as for the right wing in test_hinge (the quadratic terms the wrench leaves out)."""
    m = _lumped_masses(cfg, model)
    tl = load_scenario(config_dir / "scenario_paper.yaml").timeline(model)
    h = 1_000_000
    ts = np.arange(50, 10000, 53, dtype=np.int64) * 1_000_000
    ts = ts[np.abs(ts - 4_200_000_000) > 3 * h]
    st = tl.state((ts[:, None] + np.array([-2, -1, 0, 1, 2])[None, :] * h).ravel())
    p, _ = deformed_wing(model.nodes, model.shapes, st.eta, st.gamma, side="left")
    p = p.reshape(len(ts), 5, -1, 3)
    pdd = (-p[:, 4] + 16 * p[:, 3] - 30 * p[:, 2] + 16 * p[:, 1] - p[:, 0]) / (12 * 1e-6)
    ref = np.vstack([np.einsum("i,tij->jt", m, pdd), np.einsum("i,tij->jt", m, np.cross(p[:, 2], pdd))])
    s0 = tl.state(ts)
    got = HingeLoads.from_model(model).wrench(s0.gamma, s0.gamma_dot, s0.gamma_ddot, s0.eta, s0.eta_dot)
    got = got * wrench_mirror("left")[:, None]
    peak = np.abs(ref).max(axis=1)
    rel = np.abs(got - ref).max(axis=1)[1:] / peak[1:]
    assert np.all(rel < [1e-3, 1e-3, 1e-2, 2e-3, 1e-3]), rel
    # without the mirror the left wing's F_y, M_x and M_z would have the wrong sign
    unmirrored = np.abs(got / wrench_mirror("left")[:, None] - ref).max(axis=1)[[1, 3, 5]] / peak[[1, 3, 5]]
    assert np.all(unmirrored > 1.0), unmirrored


def test_left_mesh_is_the_mirror_of_the_right(model):
    """Vertex by vertex: the left triangle's vertices are the right one's mirrored (its winding
    reversed, so that both face up), the colours the same."""
    rng = np.random.default_rng(8)
    eta, g = rng.normal(0, 0.02, model.n_modes), 0.7
    meshes, clouds = {}, {}
    for side in ("right", "left"):
        xyz, w = deformed_wing(model.nodes, model.shapes, eta, g, side=side)
        clouds[side] = np.column_stack([xyz, w])
        meshes[side] = SurfaceMesh(quad_elements(model), side, 0.05)
    vr = meshes["right"].vertices(clouds["right"]).reshape(-1, 3, 3)
    vl = meshes["left"].vertices(clouds["left"]).reshape(-1, 3, 3)
    assert np.array_equal(vl, vr[:, [0, 2, 1]] * np.array([1.0, -1.0, 1.0]))
    cr = meshes["right"].colors(clouds["right"][:, 3]).reshape(-1, 3, 4)
    cl = meshes["left"].colors(clouds["left"][:, 3]).reshape(-1, 3, 4)
    assert np.array_equal(cl, cr[:, [0, 2, 1]])
