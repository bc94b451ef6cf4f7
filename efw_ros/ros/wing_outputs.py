"""wing_node's outputs, built for the per-sample path (docs/nodes.md).

For each due sample t the node evaluates the closed form and the kinematics once, in one of two
ways, and every output publishes from that one ``WingSample``:

- ``WingOutputs.publish(t, rows)``: the rows γ, γ̇, γ̈, η, η̇ of ``Timeline.rows_at(t)``, the
  kinematics by ``core.kinematics.WingKinematics`` (x, y, z, w of every node into the cloud's
  float32 buffer, the ``side``'s mirror included) and the wrench by
  ``core.hinge.HingeLoads.wrench_of_state``;
- ``WingOutputs.publish_block(block, j)``: row j of a ``core.samples.SampleBlock``, the samples
  at the next stamps of the grid evaluated together while the timeline does not change
  (``core.samples.Lookahead`` decides; wing_node's segments input).

The outputs:

- ``CloudOutput``: ``wing/points`` (the single-sample kinematics write straight into its
  pre-serialised PointCloud2, a block's row is copied in);
- ``ModalStateOutput``: ``wing/modal_state`` (η, η̇);
- ``WrenchOutput``: ``wing/hinge_wrench``, the hinge's wrench on the wing about the hinge point
  (``core.hinge``) times the side's mirror factors;
- ``MeshOutput``: ``wing/mesh`` every k-th sample of the publication grid (k = round(cloud rate /
  ``mesh_rate_hz``); the samples with ⌊t / period⌋ a multiple of k, so any grid anchor gives
  every k-th stamp, and wings on one clock publish the same ones): the cloud's x, y, z at the
  triangles' vertices and the cool-warm colours of w (``core.surface``).

Every message is published from a pre-serialised template (``ros.serialized``): per sample only
the stamp and the changing arrays are written into the CDR bytes. All share the cloud's stamp
(split into sec, nanosec once per sample) and ``frame_id``. The per-sample path allocates only
the bytes each publication hands to rclpy (and a block's arrays once per block); the mesh's due
test is one integer expression (docs/nodes.md "Performance").
"""
from __future__ import annotations

from typing import List, Optional

import numpy as np
from geometry_msgs.msg import WrenchStamped
from sensor_msgs.msg import JointState, PointCloud2
from visualization_msgs.msg import Marker

from ..core.hinge import COMPONENTS, HingeLoads
from ..core.kinematics import WingKinematics
from ..core.samples import Lookahead, SampleBlock, WingSampler
from ..core.scenario import NS_PER_S
from ..core.surface import SurfaceMesh
from ..interfaces import topics
from .qos import create_output_publisher
from .serialized import joint_state_template, marker_template, point_cloud_template, wrench_template


class WingSample:
    """One sample, shared by the outputs: the stamp, the closed-form state (γ, γ̇, γ̈ floats; η,
    η̇), the kinematics (``cloud`` (n, 4) float32 x, y, z, w; ``w`` float64) and the hinge
    ``wrench`` (6,) on the side's wing (None without the hinge constants): the WingKinematics
    buffers or a row of a ``core.samples.SampleBlock``."""

    __slots__ = ("t_ns", "sec", "nanosec", "gamma", "gamma_dot", "gamma_ddot", "eta", "eta_dot", "cloud", "w",
                 "wrench", "peak_abs_w")

    def __init__(self):
        self.t_ns = self.sec = self.nanosec = 0
        self.gamma = self.gamma_dot = self.gamma_ddot = self.peak_abs_w = 0.0
        self.eta = self.eta_dot = self.cloud = self.w = self.wrench = None


class CloudOutput:
    """``wing/points``; ``data`` is the template's (n, 4) float32 field, which the single-sample
    kinematics fill in place (``WingKinematics(cloud=data)``: no copy); a block's row is copied."""

    def __init__(self, node, frame_id: str, n_nodes: int, qos):
        self._tpl = point_cloud_template(frame_id, n_nodes)
        self.data = self._tpl.fields["points"]
        self._pub = create_output_publisher(node, PointCloud2, topics.POINTS, qos)

    def publish(self, s: WingSample) -> None:
        self._tpl.stamp_parts(s.sec, s.nanosec)
        if s.cloud is not self.data:
            self.data[...] = s.cloud
        self._pub.publish(self._tpl.bytes())


class ModalStateOutput:
    """``wing/modal_state``: names mode_1..mode_n, position η, velocity η̇."""

    def __init__(self, node, frame_id: str, n_modes: int, qos):
        self._tpl = joint_state_template([f"mode_{r + 1}" for r in range(n_modes)], frame_id)
        self._pos, self._vel = self._tpl.fields["position"], self._tpl.fields["velocity"]
        self._pub = create_output_publisher(node, JointState, topics.MODAL_STATE, qos)

    def publish(self, s: WingSample) -> None:
        self._tpl.stamp_parts(s.sec, s.nanosec)
        self._pos[...] = s.eta
        self._vel[...] = s.eta_dot
        self._pub.publish(self._tpl.bytes())


class WrenchOutput:
    """``wing/hinge_wrench``: [F; M] the hinge applies on the wing, in the cloud's frame (the
    sample's ``wrench``)."""

    def __init__(self, node, frame_id: str, qos):
        self._tpl = wrench_template(frame_id)
        self._wrench = self._tpl.fields["wrench"]
        self._pub = create_output_publisher(node, WrenchStamped, topics.HINGE_WRENCH, qos)

    def publish(self, s: WingSample) -> None:
        self._tpl.stamp_parts(s.sec, s.nanosec)
        self._wrench[...] = s.wrench
        self._pub.publish(self._tpl.bytes())


class MeshOutput:
    """``wing/mesh`` on every ``every``-th stamp of a publication grid of period ``period_ns``."""

    def __init__(self, node, frame_id: str, mesh: SurfaceMesh, period_ns: int, every: int, qos):
        self._mesh = mesh
        self.period_ns = int(period_ns)
        self.every = max(1, int(every))
        self._tpl = marker_template(frame_id, mesh.n_vertices)
        self._points, self._colors = self._tpl.fields["points"], self._tpl.fields["colors"]
        self._pub = create_output_publisher(node, Marker, topics.MESH, qos)

    def due(self, t_ns: int) -> bool:
        return t_ns // self.period_ns % self.every == 0

    def publish(self, s: WingSample) -> None:
        if self.due(s.t_ns):
            self.send(s)

    def send(self, s: WingSample) -> None:
        """Publish ``s`` (due or not)."""
        self._tpl.stamp_parts(s.sec, s.nanosec)
        self._mesh.write_vertices(s.cloud, self._points)
        self._mesh.write_colors(s.w, self._colors)
        self._pub.publish(self._tpl.bytes())


class WingOutputs:
    """The kinematics and the outputs of one wing. Per due sample: ``publish(t_ns, rows)`` (the
    single-sample path, ``core.kinematics.WingKinematics``) or ``publish_block(block, j)`` (row j
    of a ``core.samples.SampleBlock`` from ``sampler``); ``lookahead`` says which (wing_node)."""

    def __init__(self, kinematics: WingKinematics, sampler: WingSampler, outputs: List[object], max_block: int = 1,
                 period_ns: int = 1):
        self.kinematics = kinematics
        self.sampler = sampler
        self._n_modes = kinematics.n_modes
        self._loads, self._mirror = sampler.loads, sampler.mirror
        self.lookahead = Lookahead(period_ns, max_block)
        self.outputs = list(outputs)
        self.sample = WingSample()
        self._wrench = np.zeros(6)
        meshes = [o for o in self.outputs if isinstance(o, MeshOutput)]
        self._mesh = meshes[0] if meshes else None
        self._every_sample = tuple(o.publish for o in self.outputs if not isinstance(o, MeshOutput))

    @classmethod
    def for_model(cls, node, model, *, frame_id: str, side: str, points_qos, state_qos, mesh_qos,
                  period_ns: int, mesh_every: int = 0, color_range: float = 0.0,
                  elements: Optional[np.ndarray] = None, max_block: int = 1, log=None) -> "WingOutputs":
        """The outputs of ``model``'s wing: cloud and modal state always; the hinge wrench when the
        model has every constant it needs (else ``log`` says which is missing); the mesh every
        ``mesh_every``-th sample when ``mesh_every`` > 0 and ``elements`` are given. Blocks of up
        to ``max_block`` samples (``core.samples.Lookahead``)."""
        cloud = CloudOutput(node, frame_id, model.n_nodes, points_qos)
        kin = WingKinematics(model.nodes, model.shapes, side, cloud=cloud.data)
        outs: List[object] = [cloud, ModalStateOutput(node, frame_id, model.n_modes, state_qos)]
        loads = HingeLoads.from_model(model)
        if loads.available == COMPONENTS:
            outs.append(WrenchOutput(node, frame_id, state_qos))
        else:
            if log is not None:
                missing = sorted(set(COMPONENTS) - set(loads.available))
                log(f"{topics.HINGE_WRENCH} not published: the modal model lacks the constants of {missing} "
                    "(docs/dynamics.md §12.3)")
            loads = None
        if mesh_every > 0 and elements is not None:
            outs.append(MeshOutput(node, frame_id, SurfaceMesh(elements, side, color_range), period_ns, mesh_every,
                                   mesh_qos))
        return cls(kin, WingSampler(model.nodes, model.shapes, side, loads), outs, max_block, period_ns)

    def publish(self, t_ns: int, rows: np.ndarray) -> WingSample:
        """Evaluate the kinematics (and the wrench) of ``rows`` (γ, γ̇, γ̈, η, η̇ at ``t_ns``:
        ``Timeline.rows_at``) once and publish every output; returns the sample (for the
        diagnostics)."""
        s = self.sample
        s.gamma, s.gamma_dot, s.gamma_ddot = rows[:3].tolist()
        n = self._n_modes
        s.eta, s.eta_dot = rows[3:3 + n], rows[3 + n:]
        s.cloud = self.kinematics.update(s.eta, s.gamma)
        w = s.w = self.kinematics.w
        s.peak_abs_w = max(float(w.max()), -float(w.min()))
        if self._loads is not None:
            s.wrench = np.multiply(self._loads.wrench_of_state(s.gamma, s.gamma_dot, s.gamma_ddot, rows[3:]),
                                   self._mirror, out=self._wrench)
        return self._send(t_ns, s)

    def publish_block(self, block: SampleBlock, j: int) -> WingSample:
        """Publish row ``j`` of ``block`` (its stamp ``block.t_ns[j]``)."""
        s = self.sample
        s.gamma, s.gamma_dot, s.gamma_ddot = block.gamma[j], block.gamma_dot[j], block.gamma_ddot[j]
        s.eta, s.eta_dot = block.eta[:, j], block.eta_dot[:, j]
        s.cloud, s.w, s.peak_abs_w = block.cloud[j], block.w[j], block.peak_abs_w[j]
        if block.wrench is not None:
            s.wrench = block.wrench[j]
        return self._send(int(block.t_ns[j]), s)

    def _send(self, t_ns: int, s: WingSample) -> WingSample:
        s.t_ns = t_ns
        s.sec, s.nanosec = divmod(t_ns, NS_PER_S)
        for publish in self._every_sample:
            publish(s)
        mesh = self._mesh
        if mesh is not None and t_ns // mesh.period_ns % mesh.every == 0:
            mesh.send(s)
        return s
