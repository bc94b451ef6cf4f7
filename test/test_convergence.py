"""Mode-count convergence (efw_ros.paper.convergence) against an independent integration (solve_ivp) of
the servo + the first three FEM modes over the paper's scenario."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from efw_ros.core.errors import InputError
from efw_ros.core.model_sources import modal_model_for
from efw_ros.core.wing_config import load_wing_config
from efw_ros.paper.convergence import mode_convergence, plot_mode_convergence

ZC, WC, GMAX, WF, TG, GG = 0.5, 6.0, math.radians(30), 2 * math.pi, 4.2, math.radians(5)


@pytest.fixture(scope="module")
def model(config_dir, tmp_path_factory):
    return modal_model_for(load_wing_config(config_dir / "rrs_wing.yaml"), cache_dir=tmp_path_factory.mktemp("modes"))


def integrated_eta(model, n, t):
    """η_1..η_n of the paper's scenario: sine 30° at 1 Hz from rest, hold 5° from 4.2 s."""
    wr, zr, gim = model.omega[:n], model.zeta[:n], model.gim[:n]

    def rhs(tt, y, sine):
        u = GMAX * math.sin(WF * tt) if sine else GG
        gdd = WC * WC * (u - y[0]) - 2 * ZC * WC * y[1]
        return np.concatenate([[y[1], gdd], y[2 + n:], gim * gdd - 2 * zr * wr * y[2 + n:] - wr * wr * y[2:2 + n]])

    y0, out = np.zeros(2 + 2 * n), []
    for lo, hi in ((0.0, TG), (TG, math.inf)):
        sel = (t >= lo) & (t < hi) if lo == 0.0 else t >= lo
        end = min(hi, t[-1])
        if end <= lo:
            break
        s = solve_ivp(rhs, (lo, end), y0, args=(lo == 0.0,), method="DOP853", rtol=1e-12, atol=1e-15, dense_output=True)
        out.append(s.sol(t[sel])[2:2 + n])
        y0 = s.y[:, -1]
    return np.hstack(out)


def test_three_modes_match_integration_at_the_most_displaced_node(model):
    res = mode_convergence(model, n_max=3, dt=2e-3)
    eta = integrated_eta(model, 3, res.t)
    w_all = model.shapes[:3].T @ eta                        # (n_nodes, n_t)
    assert res.node == int(np.argmax(np.abs(w_all).max(axis=1)))
    np.testing.assert_allclose(res.node_xy, model.nodes[res.node])
    z_ref = w_all[res.node]
    assert np.max(np.abs(res.z[2] - z_ref)) < 1e-9 * np.max(np.abs(z_ref))
    # one mode: φ_1 η_1 alone
    z1 = model.shapes[0, res.node] * eta[0]
    assert np.max(np.abs(res.z[0] - z1)) < 1e-9 * np.max(np.abs(z1))
    assert res.peak[2] == pytest.approx(np.max(np.abs(z_ref)), rel=1e-9)
    assert res.peak_rel_diff[-1] == 0.0 and res.history_rel_diff[-1] == 0.0


def test_given_node_and_relative_differences(model):
    res = mode_convergence(model, node=0, n_max=2, t_end=2.0)
    # node 0 is the hinge (clamped): no elastic displacement; use a mid-span node instead
    assert np.max(np.abs(res.z)) < 1e-12
    assert np.all(np.isnan(res.peak_rel_diff)) and np.all(np.isnan(res.history_rel_diff))
    mid = 13 * 16 + 8
    res = mode_convergence(model, node=mid, n_max=2, t_end=2.0)
    eta = integrated_eta(model, 2, res.t)
    z = np.cumsum(model.shapes[:2, mid][:, None] * eta, axis=0)
    peak = np.abs(z).max(axis=1)
    np.testing.assert_allclose(res.peak_rel_diff, np.abs(peak - peak[-1]) / peak[-1], rtol=1e-7, atol=1e-12)
    np.testing.assert_allclose(res.history_rel_diff, np.abs(z - z[-1]).max(axis=1) / peak[-1], rtol=1e-7, atol=1e-12)


def test_bad_input_names_the_field(model):
    with pytest.raises(InputError) as e:
        mode_convergence(model, n_max=11)
    assert e.value.field == "n_max"
    with pytest.raises(InputError) as e:
        mode_convergence(model, node=model.n_nodes)
    assert e.value.field == "node"


def test_plot_writes_a_small_png(model, tmp_path):
    res = mode_convergence(model, n_max=4, t_end=3.0, dt=5e-3)
    p = plot_mode_convergence(res, tmp_path / "conv.png")
    data = p.read_bytes()
    assert data[:4] == b"\x89PNG" and 5_000 < len(data) < 150_000
