"""The graph's wiring, described once: which node publishes and subscribes to which topic.

The launcher (``rov_bringup``) waits for exactly these endpoints before it starts the simulator,
the simulator's start-up wait counts them, and the tests compare the live graph against them.
Which optional subscriptions exist depends on a few switches of the control configuration
(:class:`WiringOptions`; ``rov_control.controller_params.wiring_options`` derives them from the
``control`` section), never on a second hand-written count.

Every node has one name, used for its module (``<name>_node``), its ROS node name, its
executable and its key in the launcher.
"""

from __future__ import annotations

from dataclasses import dataclass

from . import topics as t

__all__ = [
    "CONTROL_NODES",
    "GRAPH_NODES",
    "NODE_MODULES",
    "WiringOptions",
    "endpoint_counts",
    "endpoints",
    "startup_entries",
]

# Start order: the simulator comes last, so that nothing it publishes is lost.
NODE_MODULES: dict[str, str] = {
    "recorder": "rov_msgs_py.recorder_node",
    "sensors": "rov_sim.sensors_node",
    "reference_source": "rov_control.reference_source_node",
    "disturbance_observer": "rov_control.disturbance_observer_node",
    "nominal_controller": "rov_control.nominal_controller_node",
    "cbf_safety_filter": "rov_control.cbf_safety_filter_node",
    "simulator": "rov_sim.simulator_node",
}
GRAPH_NODES: tuple[str, ...] = tuple(NODE_MODULES)
CONTROL_NODES: tuple[str, ...] = (
    "reference_source",
    "disturbance_observer",
    "nominal_controller",
    "cbf_safety_filter",
)


@dataclass(frozen=True)
class WiringOptions:
    """The switches of the control configuration that add or remove a subscription."""

    observer_input: str = "applied"  # the observer listens to /rov/wrench or /rov/wrench_nominal
    disturbance_feedforward: bool = True  # the controller listens to the estimate
    filter_uses_estimate: bool = False  # the filter listens to the estimate
    recorder: bool = True


def endpoints(options: WiringOptions) -> dict[str, tuple[tuple[str, ...], tuple[str, ...]]]:
    """topic -> (publishing nodes, subscribing nodes) of the whole graph (``/clock`` aside:
    every sim-time node listens to it, and it is no data path)."""
    rec = ("recorder",) if options.recorder else ()
    estimate_subs = (
        *(("nominal_controller",) if options.disturbance_feedforward else ()),
        *(("cbf_safety_filter",) if options.filter_uses_estimate else ()),
    )
    observer_on = {
        "applied": t.ROV_WRENCH,
        "modelled_thrust": t.ROV_WRENCH,  # the applied wrench through the thrust model
        "nominal": t.ROV_WRENCH_NOMINAL,
    }[options.observer_input]
    wiring: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
        t.SIM_GROUND_TRUTH: (("simulator",), ("sensors", *rec)),
        t.SIM_GROUND_TRUTH_ACCEL: (("simulator",), ("sensors", *rec)),
        **{topic: (("simulator",), rec) for topic in t.SIM_DISTURBANCE.values()},
        t.SIM_STATUS: (("simulator",), rec),
        t.SIM_WRENCH_ACHIEVED: (("simulator",), rec),
        t.SIM_SCENE: (("simulator",), rec),
        t.SIM_CLEARANCE: (("simulator",), rec),
        t.ROV_ODOMETRY: (("sensors",), (*CONTROL_NODES, *rec)),
        t.ROV_IMU: (("sensors",), ("disturbance_observer", *rec)),
        t.ROV_REFERENCE: (("reference_source",), ("nominal_controller", *rec)),
        t.ROV_DISTURBANCE_ESTIMATE: (("disturbance_observer",), (*estimate_subs, *rec)),
        t.ROV_WRENCH_NOMINAL: (("nominal_controller",), ("cbf_safety_filter", *rec)),
        t.ROV_WRENCH: (("cbf_safety_filter",), ("simulator", *rec)),
        t.ROV_CBF_STATE: (("cbf_safety_filter",), rec),
    }
    pubs, subs = wiring[observer_on]
    wiring[observer_on] = (pubs, (*subs, "disturbance_observer"))
    return wiring


def endpoint_counts(
    options: WiringOptions, without: tuple[str, ...] = ()
) -> dict[str, tuple[int, int]]:
    """topic -> (publishers, subscribers), leaving out the endpoints of the nodes in ``without``
    (the launcher waits for the graph before the simulator exists)."""
    out: dict[str, tuple[int, int]] = {}
    for topic, (pubs, subs) in endpoints(options).items():
        p = sum(1 for n in pubs if n not in without)
        s = sum(1 for n in subs if n not in without)
        if p or s:
            out[topic] = (p, s)
    return out


def startup_entries(options: WiringOptions) -> list[str]:
    """``topic:P:S`` entries of the whole graph, as the simulator's start-up wait reads them."""
    return [f"{topic}:{p}:{s}" for topic, (p, s) in endpoint_counts(options).items()]
