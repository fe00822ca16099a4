"""What the simulator shows while it runs: ``/sim/clearance`` with every sample, the scene on
``/sim/scene`` at ``scene_rate_hz`` of simulated time, and ``/sim/status`` once per
``status_period_s`` of wall time (docs/nodes.md, simulator; docs/ros_tools.md).

Part of the simulator node (no executable of its own; ``*_node.py`` like every module of the
plant package that touches ROS, tests/test_architecture_layers.py). A thin layer between the
simulator node and the pure parts: the statistics come from
``rov_sim.run_health.RunHealth``, the markers from ``rov_msgs_py.scene``; here they only become
messages. The simulator calls :meth:`SimMonitor.on_sample` after it published a sample and
:meth:`SimMonitor.tick` from its steady timer.

Why the status runs on the wall clock and the scene on simulated time: the status is for the
operator watching the run (one line a second whatever the speed of a lockstep run), while the scene
and the clearance belong to the data: in lockstep a bag then holds the same scene messages, at the
same stamps, in every run of a seed (the live view must not change a recorded bag).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from typing import Any

import numpy as np
from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Point
from rov_interfaces.msg import Clearance
from rov_msgs_py import cdr_writers, frames, qos, scene, topics
from rov_msgs_py.node_io import lean_publisher
from rov_msgs_py.stamps import ns_to_sec_nanosec
from std_msgs.msg import ColorRGBA, String
from visualization_msgs.msg import Marker, MarkerArray

from rov_sim.plant_config import PlantConfig
from rov_sim.run_health import RunHealth

__all__ = ["SimMonitor", "marker_array"]


def marker_array(specs: list[scene.MarkerSpec], t_ns: int) -> MarkerArray:
    """The MarkerArray of ``rov_msgs_py.scene`` specifications, stamped t_ns, action ADD, no
    lifetime (each publication replaces the previous markers of the same ns and id). The
    simulator publishes the same message as bytes (``cdr_writers.marker_array``); this is the
    rclpy form they are tested against."""
    sec, nanosec = ns_to_sec_nanosec(t_ns)
    out = MarkerArray()
    for s in specs:
        m = Marker()
        m.header.stamp.sec, m.header.stamp.nanosec = sec, nanosec
        m.header.frame_id = scene.SCENE_FRAME
        m.ns, m.id, m.type, m.action = s.ns, s.id, s.type, Marker.ADD
        m.pose.position.x, m.pose.position.y, m.pose.position.z = s.position
        o = m.pose.orientation
        o.x, o.y, o.z, o.w = s.orientation
        m.scale.x, m.scale.y, m.scale.z = s.scale
        m.color = ColorRGBA(r=s.color[0], g=s.color[1], b=s.color[2], a=s.color[3])
        m.lifetime = Duration()
        m.frame_locked = False
        m.points = [Point(x=p[0], y=p[1], z=p[2]) for p in s.points]
        m.text = s.text
        out.markers.append(m)
    return out


class SimMonitor:
    """Publishers of /sim/clearance, /sim/scene and the periodic /sim/status of one simulator."""

    def __init__(
        self,
        node: Any,
        scenario: PlantConfig,
        band_m: tuple[float, float],
        scene_rate_hz: float,
        status_period_s: float,
        status_publisher: Any,
        status: Callable[[], dict[str, Any]],
        tether_nodes: Callable[[], np.ndarray | None],
    ) -> None:
        self.scenario = scenario
        self.health = RunHealth(band_m, scenario.structure, scenario.vehicle.dimensions_m)
        self._band = (self.health.delta_2_m, self.health.delta_1_m)
        self._scene_period_ns = 0 if scene_rate_hz <= 0 else round(1e9 / scene_rate_hz)
        self._status_period_s = float(status_period_s)
        self._status_pub = status_publisher
        self._status = status
        self._tether_nodes = tether_nodes
        self._clearance_pub = lean_publisher(
            node, Clearance, topics.SIM_CLEARANCE, qos.to_rclpy(qos.qos_for(topics.SIM_CLEARANCE))
        )
        self._scene_pub = (
            lean_publisher(
                node, MarkerArray, topics.SIM_SCENE, qos.to_rclpy(qos.qos_for(topics.SIM_SCENE))
            )
            if self._scene_period_ns
            else None
        )
        self._last_t_ns: int | None = None
        self._t0_ns: int | None = None
        self._next_scene_ns = 0
        self._next_status_s = -math.inf

    def on_sample(self, t_ns: int, eta: np.ndarray) -> None:
        """After the simulator published the sample stamped ``t_ns`` with the true pose ``eta``:
        count it once (a lockstep resend of the same stamp is not a new sample), publish its
        clearance, and the scene when one is due."""
        if t_ns == self._last_t_ns:
            return
        self._last_t_ns = t_ns
        if self._t0_ns is None:
            self._t0_ns = t_ns
        clearance = self.health.add(t_ns * 1e-9, eta)
        # Serialised bytes, published as they are (rov_msgs_py.cdr_writers).
        self._clearance_pub.publish(self._clearance_cdr(t_ns, clearance))
        if self._scene_pub is not None and t_ns - self._t0_ns >= self._next_scene_ns:
            # On the grid of the scene period from the first sample (sim time), so a lockstep
            # run publishes it at the same stamps every time.
            rel = t_ns - self._t0_ns
            self._next_scene_ns = (rel // self._scene_period_ns + 1) * self._scene_period_ns
            specs = scene.scene_markers(
                eta,
                band_m=self._band,
                structure=self.scenario.structure,
                dimensions_m=self.scenario.vehicle.dimensions_m,
                water_depth_m=self.scenario.environment.water_depth_m,
                tether_ned=self._tether_nodes(),
                clearance_m=clearance,
            )
            # Serialised bytes (rov_msgs_py.cdr_writers; the same message as marker_array's).
            self._scene_pub.publish(cdr_writers.marker_array(t_ns, scene.SCENE_FRAME, specs))

    def _clearance_values(self, clearance: float) -> tuple[list[float], int, bool, bool]:
        """The fields of /sim/clearance after the header: the 7 floats in message order,
        samples, in_band, contact."""
        h = self.health
        frac = h.in_band_fraction
        floats = [
            float(h.last_x1_m),
            float(h.delta_1_m),
            float(h.delta_2_m),
            float(clearance),
            float(h.last_x1_m + clearance),
            float(h.min_clearance_m) if math.isfinite(h.min_clearance_m) else math.nan,
            math.nan if frac is None else float(frac),
        ]
        return floats, min(h.samples, 2**32 - 1), bool(h.in_band), bool(clearance <= 0.0)

    def _clearance_cdr(self, t_ns: int, clearance: float) -> bytes:
        floats, samples, in_band, contact = self._clearance_values(clearance)
        return cdr_writers.clearance(
            t_ns, frames.MAP_NED, np.array(floats), samples, in_band, contact
        )

    def tick(self, now_s: float) -> None:
        """From the simulator's steady timer: the periodic /sim/status when one is due."""
        if now_s < self._next_status_s:
            return
        self._next_status_s = now_s + self._status_period_s
        self.publish_status(final=False)

    def publish_status(self, final: bool) -> dict[str, Any]:
        """Publish the simulator's status with the run's health; ``final`` marks the last one
        (the launcher and the post-processing wait for it)."""
        status = {**self._status(), **self.health.report(), "final": bool(final)}
        self._status_pub.publish(String(data=json.dumps(status)))
        return status
