"""core.samples: a block of samples equals the samples evaluated one by one (the closed form's
one-instant path, Eq. 61–62, the hinge wrench), and the Lookahead's block sizes and lookups."""
import numpy as np
import pytest

from efw_ros.core.errors import InputError
from efw_ros.core.hinge import HingeLoads
from efw_ros.core.kinematics import deformed_wing, wrench_mirror
from efw_ros.core.samples import Lookahead, WingSampler
from efw_ros.core.servo import FlapCommand, Servo
from efw_ros.core.timeline import Timeline

F32 = 2.0 ** -23


@pytest.fixture(scope="module")
def timeline(model):
    tl = Timeline.from_model(model, Servo(0.5, 2 * np.pi * 6.0))
    tl.replace(100_000_000, FlapCommand.sine(0.4, 3.0))
    tl.replace(700_000_000, FlapCommand.hold(0.2))
    return tl


@pytest.mark.parametrize("side", ["right", "left"])
def test_a_block_equals_its_samples_one_by_one(model, timeline, side):
    """Stamps across two segment starts: every row equals Timeline.state at that stamp (the
    one-instant path), the cloud deformed_wing of it in float32, the wrench HingeLoads.wrench
    times the side's mirror, and the peak |w| that of the sample."""
    loads = HingeLoads.from_model(model)
    sampler = WingSampler(model.nodes, model.shapes, side, loads)
    ts = np.arange(40, dtype=np.int64) * 20_000_000 + 5_000_000          # 5 ms … 785 ms
    b = sampler.block(ts, timeline.evaluate(ts)[0])
    assert len(b) == 40 and b.cloud.shape == (40, model.n_nodes, 4) and b.cloud.dtype == np.dtype("<f4")
    moved = 0
    for j, t in enumerate(ts.tolist()):
        st = timeline.state(t)
        assert (b.gamma[j], b.gamma_dot[j], b.gamma_ddot[j]) == pytest.approx(
            (st.gamma, st.gamma_dot, st.gamma_ddot), rel=1e-12, abs=1e-15)
        np.testing.assert_allclose(b.eta[:, j], st.eta, rtol=1e-11, atol=1e-17)
        xyz, w = deformed_wing(model.nodes, model.shapes, st.eta, st.gamma, side=side)
        ref = np.column_stack([xyz, w])
        assert np.all(np.abs(b.cloud[j] - ref) <= F32 * np.abs(ref) + 1e-12)
        np.testing.assert_allclose(b.w[j], w, rtol=1e-10, atol=1e-15)
        wr = loads.wrench(st.gamma, st.gamma_dot, st.gamma_ddot, st.eta, st.eta_dot) * wrench_mirror(side)
        np.testing.assert_allclose(b.wrench[j], wr, rtol=1e-10, atol=1e-12 * np.abs(wr).max())
        assert b.peak_abs_w[j] == pytest.approx(np.abs(w).max(), rel=1e-10)
        moved += np.abs(w).max() > 1e-4
    assert moved > 20                                                   # the wing really bends


def test_a_block_without_loads_has_no_wrench(model, timeline):
    b = WingSampler(model.nodes, model.shapes).block(np.array([10, 20], dtype=np.int64),
                                                    timeline.evaluate(np.array([10, 20]))[0])
    assert b.wrench is None and len(b.peak_abs_w) == 2


def test_block_rows_of_the_wrong_shape_are_refused(model, timeline):
    sampler = WingSampler(model.nodes, model.shapes)
    with pytest.raises(InputError, match="rows"):
        sampler.block(np.array([10, 20], dtype=np.int64), timeline.evaluate(np.array([10]))[0])
    with pytest.raises(InputError, match="shapes"):
        WingSampler(model.nodes, model.shapes[:, :5])


def test_lookahead_grows_after_a_change_and_finds_the_stamps():
    la = Lookahead(period_ns=10, max_block=8)
    sizes, t = [], 1000
    for _ in range(12):                       # a steady timeline: two stamps alone, then blocks of 2, 4, 8
        j = la.index(t)
        if j < 0:
            ts = la.stamps_from(t)
            sizes.append(0 if ts is None else len(ts))
            if ts is not None:
                assert ts.tolist() == [t + 10 * k for k in range(len(ts))]
                la.set(_Block(ts))
        la.served()
        t += 10
    assert sizes == [0, 0, 2, 4, 8]
    la.set(_Block(np.array([2000, 2010, 2020], dtype=np.int64)))
    assert [la.index(t) for t in (2000, 2010, 2020, 2030, 1990, 2005)] == [0, 1, 2, -1, -1, -1]
    la.changed()                              # a new segment: no block, the next samples alone
    assert la.index(2010) == -1 and la.stamps_from(2010) is None


class _Block:
    def __init__(self, ts):
        self.t_ns = ts

    def __len__(self):
        return len(self.t_ns)
