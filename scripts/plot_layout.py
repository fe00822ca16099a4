#!/usr/bin/env python3
"""Draw the panels of the Foxglove layout (share/rov_bringup/foxglove/rov_layout.json) from a
run's bag with matplotlib: the same topics and fields the layout's panels read
(rov_bringup.foxglove_layout), for a document where a screenshot of Foxglove cannot be taken.

    plot_layout.py RUN_DIR_OR_BAG [--out FILE.png]

Panels: the 3D scene (the last /sim/scene, seen from the side and from above, in map: ENU), x1
with the band and the face, clearance, u_nom against u_safe with the bounds, gamma, depth, and
the flags over time. Exit 2 with one line on a user error (no bag, no such topics).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np
from rov_bringup import cli, foxglove_layout
from rov_msgs_py import mcap_io, topics


def _field(msg: Any, path: str) -> float:
    """A message field by a Foxglove-style path below the topic ('a.b[0].c')."""
    value = msg
    for part in path.split("."):
        name, _, index = part.partition("[")
        value = getattr(value, name)
        if index:
            value = value[int(index.rstrip("]"))]
    return float(value)


def _stamp_s(msg: Any) -> float:
    h = msg.header.stamp
    return h.sec + h.nanosec * 1e-9


def load(bag: Path) -> tuple[dict[str, tuple[np.ndarray, dict[str, np.ndarray]]], Any]:
    """topic -> (t [s], {field path: values}) for every path the layout plots; the last scene."""
    wanted: dict[str, set[str]] = {}
    for _title, _y, series in foxglove_layout.PLOTS:
        for path, *_ in series:
            topic, _, field = path.partition(".")
            wanted.setdefault(topic, set()).add(field)
    for path, _label in foxglove_layout.STATE_FLAGS:
        topic, _, field = path.partition(".")
        wanted.setdefault(topic, set()).add(field)
    rows: dict[str, list[tuple[float, dict[str, float]]]] = {t: [] for t in wanted}
    scene = None
    for m in mcap_io.read_bag(bag, [*wanted, topics.SIM_SCENE]):
        if m.topic == topics.SIM_SCENE:
            scene = m.msg
            continue
        rows[m.topic].append((_stamp_s(m.msg), {f: _field(m.msg, f) for f in wanted[m.topic]}))
    out = {}
    for topic, entries in rows.items():
        entries.sort(key=lambda e: e[0])
        t = np.array([e[0] for e in entries])
        out[topic] = (t, {f: np.array([e[1][f] for e in entries]) for f in wanted[topic]})
    return out, scene


def _draw_scene(ax: Any, scene: Any, top: bool) -> None:
    """A side view (North-Up) or a top view (North-East) of the markers, in metres of map."""
    from matplotlib.patches import Circle, Polygon, Rectangle

    for mk in scene.markers:
        p = mk.pose.position
        c = (mk.color.r, mk.color.g, mk.color.b, max(mk.color.a, 0.25))
        if mk.ns == "structure":
            if top:
                ax.add_patch(Circle((p.y, p.x), mk.scale.x / 2, color=c))
            else:
                ax.add_patch(
                    Rectangle(
                        (p.y - mk.scale.x / 2, p.z - mk.scale.z / 2),
                        mk.scale.x,
                        mk.scale.z,
                        color=c,
                    )
                )
        elif mk.ns == "band":
            if top:
                ax.plot([p.y, p.y], [p.x - mk.scale.x / 2, p.x + mk.scale.x / 2], color=c, lw=1.5)
            else:
                ax.plot([p.y, p.y], [p.z - mk.scale.z / 2, p.z + mk.scale.z / 2], color=c, lw=1.5)
        elif mk.ns == "hull":
            q = mk.pose.orientation
            x, y, z, w = q.x, q.y, q.z, q.w
            r = np.array(
                [
                    [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                    [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                    [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
                ]
            )
            half = np.array([mk.scale.x, mk.scale.y, mk.scale.z]) / 2
            corners = (
                np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
                * half
            )
            world = corners @ r.T + np.array([p.x, p.y, p.z])
            pts = world[:, [1, 0]] if top else world[:, [1, 2]]  # (N, E) or (N, Up)
            from scipy.spatial import ConvexHull

            hull = pts[ConvexHull(pts).vertices]
            ax.add_patch(Polygon(hull, closed=True, color=c, ec="k", lw=0.5))
        elif mk.ns == "tether" and mk.id == 0:
            pts = np.array([[q.x, q.y, q.z] for q in mk.points])
            ax.plot(pts[:, 1], pts[:, 0] if top else pts[:, 2], color=c, lw=1.2, marker=".")


def draw(bag: Path, out: Path, what: str | None = None) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data, scene = load(bag)
    if scene is None or not len(data.get("/sim/clearance", (np.zeros(0),))[0]):
        raise ValueError(
            f"{bag}: no /sim/scene or /sim/clearance messages (a run of this version?)"
        )
    t0 = min(float(t[0]) for t, _ in data.values() if t.size)
    fig = plt.figure(figsize=(15, 10), layout="constrained")
    grid = fig.add_gridspec(5, 3, width_ratios=[1.0, 1.0, 1.6])
    side = fig.add_subplot(grid[0:3, 0])
    top = fig.add_subplot(grid[0:3, 1])
    hull = next(mk for mk in scene.markers if mk.ns == "hull").pose.position
    for ax, is_top in ((side, False), (top, True)):
        _draw_scene(ax, scene, is_top)
        ax.set_aspect("equal")
        ax.set_xlabel("North [m] (map y)")
    side.set_xlim(hull.y - 1.5, hull.y + 4.0)
    side.set_ylim(hull.z - 3.0, hull.z + 3.0)
    side.set_ylabel("Up [m] (map z)")
    side.set_title("3D: /sim/scene, side (last message)")
    top.set_xlim(hull.y - 0.6, hull.y + 0.8)
    top.set_ylim(hull.x - 0.7, hull.x + 0.7)
    top.set_ylabel("East [m] (map x)")
    top.set_title("3D: /sim/scene, from above")
    flags = fig.add_subplot(grid[3:5, 0:2])
    for i, (path, _label) in enumerate(foxglove_layout.STATE_FLAGS):
        topic, _, field = path.partition(".")
        t, values = data[topic]
        on = values[field] > 0.5
        flags.fill_between(t - t0, i - 0.4, i + 0.4, where=on, step="post", color="tab:red")
        flags.fill_between(t - t0, i - 0.4, i + 0.4, where=~on, step="post", color="0.85")
    flags.set_yticks(range(len(foxglove_layout.STATE_FLAGS)))
    flags.set_yticklabels([label for _p, label in foxglove_layout.STATE_FLAGS], fontsize=8)
    flags.set_title("flags and alarms (red = set)")
    flags.set_xlabel("t [s]")
    for row, (title, ylabel, series) in enumerate(foxglove_layout.PLOTS):
        ax = fig.add_subplot(grid[row, 2])
        for path, label, color, dashed in series:
            topic, _, field = path.partition(".")
            t, values = data[topic]
            ax.plot(
                t - t0, values[field], color=color, ls="--" if dashed else "-", lw=1, label=label
            )
        ax.set_title(title, fontsize=10)
        ax.set_ylabel(ylabel, fontsize=8)
        ax.legend(fontsize=7, loc="upper right", ncol=3)
        if title.startswith("x1"):
            lo = float(np.nanmin(data["/sim/clearance"][1]["delta_2_m"])) - 0.1
            ax.set_ylim(lo, float(np.nanmax(data["/sim/clearance"][1]["face_x1_m"])) + 0.03)
    fig.suptitle(
        f"The panels of foxglove/rov_layout.json drawn from {what or bag} with matplotlib"
        " (not a Foxglove screenshot)",
        fontsize=10,
    )
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out


def main(argv: list[str] | None = None) -> int:
    p = cli.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("run", type=Path, help="a run directory (RUN/bag) or a bag directory")
    p.add_argument("--out", type=Path, default=None, help="PNG (default RUN/foxglove_layout.png)")
    p.add_argument("--title", default=None, help="what the data is, for the figure's title")
    args = p.parse_args(argv)
    bag = args.run / "bag" if (args.run / "bag").is_dir() else args.run
    out = args.out or (args.run / "foxglove_layout.png")
    print(f"wrote {draw(bag, out, args.title)}")
    return 0


if __name__ == "__main__":
    sys.exit(cli.run(main))
