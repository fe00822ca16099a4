"""The Foxglove layout shipped in share/rov_bringup/foxglove/rov_layout.json (docs/ros_tools.md),
built with the Foxglove SDK's layout types (``foxglove.layouts``), so the file follows the
layout format of the SDK version pinned in requirements.txt.

One layout for the live view and for a recorded bag: every panel reads topics by their contract
names and fields (the live view relays the same CDR bytes with the same ``ros2msg`` schemas the
bag holds). The panels, as the operator reads them:

* 3D: ``/sim/scene`` (the monopile, the hull, the band plates, the tether) in ``map`` (ENU);
* x1 with the band and the face: ``/sim/clearance`` x1_m, delta_1_m, delta_2_m, face_x1_m and the
  measured ``/rov/odometry`` x;
* clearance: ``/sim/clearance`` clearance_m and min_clearance_m;
* u_nom against u_safe with the bounds: ``/rov/cbf/state`` u_nom, u_safe, u_min, u_max [N];
* gamma [m/s^2]: ``/rov/cbf/state`` gamma;
* depth: ``/rov/odometry`` z (NED: down positive) and the reference's;
* flags and alarms: the filter's flags of ``/rov/cbf/state`` and in_band / contact of
  ``/sim/clearance`` over time; the nodes' ``/diagnostics`` (live only: not recorded by default);
  the latest ``/sim/status`` (samples, missed deadlines, faults flagged, in band so far).
"""

from __future__ import annotations

import json

__all__ = ["PLOTS", "STATE_FLAGS", "layout", "layout_json"]

CBF = "/rov/cbf/state"
CLR = "/sim/clearance"
ODOM = "/rov/odometry"
REF = "/rov/reference"
# (title, y-axis label, [(message path, label, color, dashed)])
PLOTS: list[tuple[str, str, list[tuple[str, str, str, bool]]]] = [
    (
        "x1 with the band and the face",
        "x1 [m]",
        [
            (f"{CLR}.x1_m", "x1 (true)", "#1f77b4", False),
            (f"{ODOM}.pose.pose.position.x", "x1 (odometry)", "#9ecae1", False),
            (f"{CLR}.delta_1_m", "delta_1 (forward edge)", "#d62728", True),
            (f"{CLR}.delta_2_m", "delta_2 (backward edge)", "#2ca02c", True),
            (f"{CLR}.face_x1_m", "face (x1 + clearance)", "#7f7f7f", False),
        ],
    ),
    (
        "clearance",
        "clearance [m]",
        [
            (f"{CLR}.clearance_m", "hull to pile", "#1f77b4", False),
            (f"{CLR}.min_clearance_m", "smallest so far", "#d62728", True),
        ],
    ),
    (
        "u_nom against u_safe with the bounds",
        "surge force [N]",
        [
            (f"{CBF}.u_nom", "u_nom", "#ff7f0e", False),
            (f"{CBF}.u_safe", "u_safe", "#1f77b4", False),
            (f"{CBF}.u_max", "u_max (forward bound)", "#d62728", True),
            (f"{CBF}.u_min", "u_min (backward bound)", "#2ca02c", True),
        ],
    ),
    ("gamma", "gamma [m/s^2]", [(f"{CBF}.gamma", "gamma", "#9467bd", False)]),
    (
        "depth",
        "depth [m] (NED z, down)",
        [
            (f"{ODOM}.pose.pose.position.z", "depth (odometry)", "#1f77b4", False),
            (f"{REF}.points[0].transforms[0].translation.z", "reference", "#ff7f0e", True),
        ],
    ),
]
STATE_FLAGS: list[tuple[str, str]] = [
    (f"{CLR}.in_band", "in band"),
    (f"{CLR}.contact", "contact"),
    (f"{CBF}.active", "filter active"),
    (f"{CBF}.saturated", "saturated"),
    (f"{CBF}.bounds_crossed", "bounds crossed"),
    (f"{CBF}.cbf_infeasible", "CBF infeasible"),
    (f"{CBF}.input_stale", "input stale"),
    (f"{CBF}.input_fault", "input fault"),
    (f"{CBF}.nominal_late", "nominal late"),
    (f"{CBF}.estimate_stale", "estimate stale"),
    (f"{CBF}.odometry_stale", "odometry stale (safe command)"),
    (f"{CBF}.input_rejected", "input rejected"),
]


def layout() -> object:
    """The layout as ``foxglove.layouts.Layout``."""
    import foxglove.layouts as fl

    def plot(title: str, ylabel: str, series: list[tuple[str, str, str, bool]]) -> object:
        return fl.PlotPanel(
            title=title,
            config=fl.PlotConfig(
                paths=[
                    fl.PlotSeries(
                        value=path,
                        label=label,
                        color=color,
                        line_style="dashed" if dashed else "solid",
                        enabled=True,
                    )
                    for path, label, color, dashed in series
                ],
                y_axis_label=ylabel,
                show_legend=True,
                legend_display="top",
                is_synced=True,
                x_axis_val="timestamp",
            ),
        )

    three_d = fl.ThreeDeePanel(
        title="scene (map: ENU, z up)",
        config=fl.ThreeDeeConfig(
            follow_tf="map",
            fixed_frame="map",
            topics={"/sim/scene": fl.BaseRendererRosMarkerTopicSettings(visible=True)},
            camera_state=fl.ThreeDeeCameraState(
                distance=6.0,
                perspective=True,
                phi=65.0,
                theta_offset=200.0,
                target=(0.0, 0.0, -20.0),  # the start depth of the paper's climb
            ),
        ),
    )
    flags = fl.StateTransitionsPanel(
        title="flags and alarms",
        config=fl.StateTransitionsConfig(
            paths=[fl.StateTransitionsSeries(value=p, label=label) for p, label in STATE_FLAGS],
            is_synced=True,
            show_legend=True,
        ),
    )
    diagnostics = fl.DiagnosticsSummaryPanel(
        title="node health (/diagnostics, live)",
        config=fl.DiagnosticsSummaryConfig(topic_to_render="/diagnostics", sort_by_level=True),
    )
    status = fl.RawMessagesPanel(
        title="run status (/sim/status)",
        config=fl.RawMessagesConfig(topic_path="/sim/status.data", expansion="all"),
    )
    left = fl.SplitContainer(
        direction="column",
        items=[
            fl.SplitItem(proportion=2.2, content=three_d),
            fl.SplitItem(proportion=1.6, content=flags),
            fl.SplitItem(
                proportion=1.0,
                content=fl.SplitContainer(
                    direction="row",
                    items=[
                        fl.SplitItem(proportion=1.0, content=status),
                        fl.SplitItem(proportion=1.0, content=diagnostics),
                    ],
                ),
            ),
        ],
    )
    right = fl.SplitContainer(
        direction="column",
        items=[fl.SplitItem(proportion=1.0, content=plot(*p)) for p in PLOTS],
    )
    return fl.Layout(
        content=fl.SplitContainer(
            direction="row",
            items=[
                fl.SplitItem(proportion=1.0, content=left),
                fl.SplitItem(proportion=1.2, content=right),
            ],
        )
    )


def layout_json() -> str:
    """The layout file's text: the SDK's JSON, indented for review, with a final newline."""
    return json.dumps(json.loads(layout().to_json()), indent=2) + "\n"  # type: ignore[attr-defined]
