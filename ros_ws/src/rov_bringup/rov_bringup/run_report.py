"""After a graph run: close / recover the bag, then summary.json (+ timeseries, figures) from it.

Shared by ``scripts/run_scenario.py`` and ``scripts/fault_campaign.py``: a summary is always
written, from the recovered bag when the recorder was killed, and with the graph's own facts
only (``postprocessing_error``) when no bag can be read at all.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

from rov_msgs_py import mcap_io

from rov_bringup.cli import one_line
from rov_bringup.graph_run import GraphRunResult


def graph_facts(result: GraphRunResult) -> dict[str, Any]:
    return {
        "graph_ok": result.ok,
        "graph_failures": result.failures,
        "node_failures": result.node_failures,
        "graph_warnings": result.warnings,
        "interrupted_by": result.interrupted_by,
        "node_exit_codes": result.exit_codes,
        "node_cpu_s": {n: round(c["total_s"], 3) for n, c in result.cpu.items()},
        "ros_domain_id": result.domain_id,
        "bag_recovered": None,
    }


def write_run_outputs(
    result: GraphRunResult, out: Path, *, runner: str, figures: bool = True
) -> tuple[dict[str, Any], bool]:
    """(summary, post-processing ok). Prints one line per problem on stderr."""
    from rov_bringup.bag_series import write_outputs

    extra = graph_facts(result)
    try:
        report = mcap_io.ensure_bag_closed(result.bag_dir)
    except (OSError, ValueError) as exc:
        report = None
        extra["bag_error"] = one_line(exc)
        print(f"bag: {one_line(exc)}", file=sys.stderr)
    if report is not None:
        extra["bag_recovered"] = report.line()
        print(f"bag recovered: {report.line()}", file=sys.stderr)
    try:
        summary = write_outputs(
            result.bag_dir, result.scenario_file, out, runner=runner, extra=extra, figures=figures
        )
        return summary, True
    except (OSError, ValueError) as exc:  # no usable bag: still a summary of the graph run
        extra["postprocessing_error"] = one_line(exc)
        extra["runner"] = runner
        (out / "summary.json").write_text(json.dumps(extra, indent=1, default=str) + "\n")
        print(f"post-processing failed: {one_line(exc)}", file=sys.stderr)
        print(f"wrote {out / 'summary.json'} (graph only)", file=sys.stderr)
        return extra, False
