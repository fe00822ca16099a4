#!/usr/bin/env python3
"""Convergence and cost study of the MoorDyn tether (rov_sim.tether), docs/model_tether.md.

The attachment point climbs from 19.81 m to 4.81 m depth at 0.06 m/s (the paper's 20 m -> 5 m
climb of the vehicle origin, plus the attachment offset of scenarios/paper.yaml) for 250 s, in a
0.2 m/s current toward the South-East plus a regular finite-depth Airy wave of H = 1.8 m,
T = 6.75 s (the paper's Hs and Tp; a regular wave keeps the study independent of rov_sim.waves).
For each fidelity setting it prints statistics of the vehicle-end force and the wall time, and
the relative RMS deviation of the force history from the finest setting (the first row).

Each setting runs in its own subprocess: MoorDyn aborts the whole process (uncaught C++
exception) when an explicit step is unstable, and the study must survive that.

    python scripts/tether_convergence.py            # full table (about ten minutes)
    python scripts/tether_convergence.py --quick    # 60 s climb, same rows
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time

import numpy as np
from rov_bringup import cli
from scipy.optimize import brentq

G = 9.82  # Tab. III
DEPTH = 50.0  # Tab. II
START = np.array([-0.43, 0.0, 19.81])  # eta(0) + tether_attachment_body_m (paper.yaml)
CLIMB_M_S = 0.06  # Section V
DT = 1.0 / 60.0  # plant physics step (timing.physics_step_s)

# (label, n_segments, ea_scale, moordyn_step_s, time_scheme); first row = reference. All rows at
# the paper's EA (Tab. II) except the last, the former softened default, for comparison. Steps of
# the RK4 rows are about 0.18 of the segment's axial period 2 pi l sqrt(m / EA) = 28.2 ms / n_seg
# (RK4's stability limit with this damping is about 0.28, measured: 5 segments at 1.6e-3 s already
# inflates the peaks, 2e-3 s blows them up to kN).
SETTINGS: list[tuple[str, int, float, float, str]] = [
    ("reference", 40, 1.0, 5.0e-5, "RK4"),
    ("full EA", 40, 1.0, 1.0e-4, "RK4"),
    ("full EA", 20, 1.0, 2.0e-4, "RK4"),
    ("full EA", 20, 1.0, 5.0e-5, "RK2"),
    ("full EA", 10, 1.0, 5.0e-4, "RK4"),
    ("full EA (default, 6.34e-4 s)", 8, 1.0, 6.0e-4, "RK4"),
    ("full EA", 6, 1.0, 8.0e-4, "RK4"),
    ("full EA", 5, 1.0, 5.0e-4, "RK4"),
    ("full EA", 5, 1.0, 1.0e-3, "RK4"),
    ("full EA", 5, 1.0, 2.0e-4, "RK2"),
    ("full EA", 4, 1.0, 1.25e-3, "RK4"),
    ("full EA", 3, 1.0, 1.6e-3, "RK4"),
    ("EA/1000 (old default)", 20, 1.0e-3, 1.34e-3, "RK2"),
]


def wave_number(omega: float, depth: float, g: float) -> float:
    """Finite-depth dispersion omega^2 = g k tanh(k h) (DNV-RP-C205 eq. 3.2.4), solved by brentq."""
    return brentq(lambda k: g * k * math.tanh(k * depth) - omega**2, 1e-9, 10.0 * omega**2 / g)


def make_kinematics():
    """Current (0.2 m/s toward the South-East, eq. 4) plus a linear Airy wave (DNV-RP-C205 3.2)."""
    amp, omega, beta = 0.9, 2.0 * math.pi / 6.75, -0.7854
    k = wave_number(omega, DEPTH, G)
    cur = 0.2 * np.array([math.cos(-0.7854 + math.pi), math.sin(-0.7854 + math.pi), 0.0])
    kdir = np.array([math.cos(beta), math.sin(beta)])

    def kin(points_ned: np.ndarray, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        d = np.clip(points_ned[:, 2], 0.0, DEPTH)  # no stretching above the mean surface
        theta = k * (points_ned[:, :2] @ kdir) - omega * t_s
        ch = np.cosh(k * (DEPTH - d)) / math.sinh(k * DEPTH)
        sh = np.sinh(k * (DEPTH - d)) / math.sinh(k * DEPTH)
        u_h = amp * omega * ch * np.cos(theta)
        w_up = amp * omega * sh * np.sin(theta)
        a_h = amp * omega**2 * ch * np.sin(theta)
        a_up = -amp * omega**2 * sh * np.cos(theta)
        vel = np.column_stack([u_h * kdir[0], u_h * kdir[1], -w_up]) + cur
        acc = np.column_stack([a_h * kdir[0], a_h * kdir[1], -a_up])
        return vel, acc

    return kin


def run_one(n_segments: int, ea_scale: float, step_s: float, scheme: str, duration_s: float):
    from rov_sim.tether import Tether, TetherParams

    params = TetherParams(
        n_segments=n_segments,
        ea_scale=ea_scale,
        moordyn_step_s=step_s,
        cfl=10.0,  # the study sets the step itself
        time_scheme=scheme,
    )
    kin = make_kinematics()
    vel = np.array([0.0, 0.0, -CLIMB_M_S])
    t_build = time.perf_counter()
    with Tether(params, None, START, kin) as tether:
        build_s = time.perf_counter() - t_build
        n = round(duration_s / DT)
        forces = np.empty((n, 3))
        t0 = time.perf_counter()
        for i in range(n):
            forces[i] = tether.step(START + vel * (i * DT), vel, i * DT, DT)
        wall = time.perf_counter() - t0
    return {"forces": forces.tolist(), "wall_s": wall, "build_s": build_s}


def main() -> None:
    ap = cli.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="60 s climb instead of 250 s")
    ap.add_argument("--worker", nargs=5, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        n, ea, dt, scheme, dur = args.worker
        print(json.dumps(run_one(int(n), float(ea), float(dt), scheme, float(dur))))
        return
    duration = 60.0 if args.quick else (20.0 - 5.0) / CLIMB_M_S
    settings = SETTINGS
    ref = None
    print(f"climb {duration:.0f} s, coupling step {DT:.4f} s; |F| = vehicle-end force magnitude")
    print(
        "| setting | n_seg | ea_scale | dtM (s) | scheme | mean F_N | mean F_D | mean abs F "
        "| mean F err | std abs F | p99 abs F | max abs F | max / ref | rel. RMS dev. | wall (s) "
        "| sim s / wall s |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for label, n, ea, dt, scheme in settings:
        cmd = [
            sys.executable,
            __file__,
            "--worker",
            str(n),
            str(ea),
            str(dt),
            scheme,
            str(duration),
        ]
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if proc.returncode != 0:
            print(
                f"| {label} | {n} | {ea:g} | {dt:g} | {scheme} | unstable (rc {proc.returncode}) |"
            )
            continue
        res = json.loads(proc.stdout.strip().splitlines()[-1])
        f = np.asarray(res["forces"])
        mag = np.linalg.norm(f, axis=1)
        if ref is None:
            ref = f
        ref_mean, ref_max = ref.mean(axis=0), np.linalg.norm(ref, axis=1).max()
        # Mean vehicle-end force vector: deviation from the reference's, relative to its norm.
        mean_err = np.linalg.norm(f.mean(axis=0) - ref_mean) / np.linalg.norm(ref_mean)
        dev = np.sqrt(np.mean(np.sum((f - ref) ** 2, axis=1))) / np.sqrt(
            np.mean(np.sum(ref**2, axis=1))
        )
        print(
            f"| {label} | {n} | {ea:g} | {dt:g} | {scheme} | {f[:, 0].mean():.3f} | "
            f"{f[:, 2].mean():.3f} | {mag.mean():.3f} | {mean_err:.3f} | {mag.std():.3f} | "
            f"{np.percentile(mag, 99):.2f} | {mag.max():.1f} | {mag.max() / ref_max:.2f} | "
            f"{dev:.4f} | {res['wall_s']:.1f} | {duration / res['wall_s']:.0f} |",
            flush=True,
        )


if __name__ == "__main__":
    sys.exit(cli.run(main))
