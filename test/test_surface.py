"""wing/mesh's surface (efw_ros.core.surface): every element as two triangles covering its quad,
facing up on both wings, vertices at the cloud's positions, and the cool-warm colours against
Moreland's control points and matplotlib's ``coolwarm``."""
import numpy as np
import pytest

from efw_ros.core.errors import InputError
from efw_ros.core.kinematics import WingKinematics, deformed_positions
from efw_ros.core.model_sources import wing_modal_model
from efw_ros.core.surface import SurfaceMesh, default_color_range, diverging_colors, quad_elements, triangle_indices, wing_span


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    return wing_modal_model(cache_dir=str(tmp_path_factory.mktemp("surface_cache")))


def _area2(p):
    """Twice the signed area of triangles p (..., 3, 2) (counter-clockwise positive)."""
    a, b, c = p[..., 0, :], p[..., 1, :], p[..., 2, :]
    return (b[..., 0] - a[..., 0]) * (c[..., 1] - a[..., 1]) - (b[..., 1] - a[..., 1]) * (c[..., 0] - a[..., 0])


def test_grid_elements_equal_the_fem_elements(model):
    assert model.grid == (25, 15) and model.elements.shape == (375, 4)
    grid_only = type(model)(**{**{f: getattr(model, f) for f in model.__dataclass_fields__}, "elements": None})
    assert np.array_equal(quad_elements(grid_only), model.elements)
    none = type(model)(**{**{f: getattr(model, f) for f in model.__dataclass_fields__}, "elements": None,
                          "grid": None})
    with pytest.raises(InputError, match="elements"):
        quad_elements(none)


@pytest.mark.parametrize("side", ["right", "left"])
def test_two_triangles_per_element_cover_its_quad_and_face_up(model, side):
    e = quad_elements(model)
    tri = triangle_indices(e, side)
    assert tri.shape == (2 * 375, 3)
    xy = model.nodes
    quad_area = 0.5 * np.abs(_area2(xy[e[:, [0, 1, 2]]]) + _area2(xy[e[:, [0, 2, 3]]]))
    for k in range(e.shape[0]):
        t1, t2 = tri[2 * k], tri[2 * k + 1]
        assert set(t1) | set(t2) == set(e[k])                         # the quad's four nodes
        assert len(set(t1) & set(t2)) == 2                            # sharing a diagonal
    areas = 0.5 * np.abs(_area2(xy[tri]))
    np.testing.assert_allclose(areas.reshape(-1, 2).sum(axis=1), quad_area, rtol=1e-12)
    assert areas.sum() == pytest.approx(0.3 * 0.5, rel=1e-12)          # the whole plate, no overlap
    # in REP 103 at γ = 0 the normals (b − a) × (c − a) point up (+z) on both wings
    p = deformed_positions(model.nodes, np.zeros(model.n_nodes), 0.0, side=side)[tri]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    assert np.all(n[:, 2] > 0) and np.allclose(n[:, :2], 0.0, atol=1e-15)


@pytest.mark.parametrize("side", ["right", "left"])
def test_mesh_vertices_are_the_cloud_points(model, side):
    kin = WingKinematics(model.nodes, model.shapes, side)
    rng = np.random.default_rng(1)
    cloud = kin.update(rng.normal(0, 0.02, model.n_modes), 0.35)
    mesh = SurfaceMesh(quad_elements(model), side, 0.05)
    assert mesh.n_vertices == 2250
    v = mesh.vertices(cloud)
    ref = deformed_positions(model.nodes, kin.w, 0.35, side=side)[mesh.vertex_nodes]
    np.testing.assert_allclose(v, ref, rtol=2 ** -23, atol=1e-9)       # float32 of the same positions
    assert np.array_equal(v[:, 2], cloud[mesh.vertex_nodes, 2])       # z: the cloud's, exactly
    c = mesh.colors(kin.w)
    assert c.shape == (2250, 4) and c.dtype == np.float32
    assert np.array_equal(c, diverging_colors(kin.w, 0.05)[mesh.vertex_nodes])


def test_colors_at_the_ends_and_the_middle():
    r = 0.04
    c = diverging_colors([-r, 0.0, r, -10 * r, 10 * r, -r / 2], r)
    np.testing.assert_allclose(c[0], [59 / 255, 76 / 255, 192 / 255, 1.0], atol=1e-7)   # blue: down
    np.testing.assert_allclose(c[1], [221 / 255, 221 / 255, 221 / 255, 1.0], atol=1e-7)  # grey: flat
    np.testing.assert_allclose(c[2], [180 / 255, 4 / 255, 38 / 255, 1.0], atol=1e-7)    # red: up
    assert np.array_equal(c[3], c[0]) and np.array_equal(c[4], c[2])                      # clipped
    np.testing.assert_allclose(c[5, :3], np.array([141, 176, 254]) / 255, atol=1e-7)     # s = 1/4: a control point
    with pytest.raises(InputError, match="value_range"):
        diverging_colors([0.0], 0.0)
    with pytest.raises(InputError, match="value_range"):
        diverging_colors([0.0], float("nan"))


def test_colors_follow_matplotlib_coolwarm():
    """Independent reference: matplotlib's coolwarm (Moreland's float table), resampled to a
    fine look-up table so that its steps do not count."""
    from matplotlib import colormaps
    s = np.linspace(0.0, 1.0, 1001)
    ours = diverging_colors(2.0 * s - 1.0, 1.0)
    ref = colormaps["coolwarm"].resampled(1 << 16)(s)
    # the 8-bit control points round the float table: ≤ 0.5/255
    assert np.abs(ours[:, :3] - ref[:, :3]).max() < 0.55 / 255


def test_default_color_range_is_a_tenth_of_the_span(model):
    assert wing_span(model.nodes) == pytest.approx(0.5, abs=1e-12)
    assert default_color_range(model) == pytest.approx(0.05, abs=1e-12)
