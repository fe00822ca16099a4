"""The in-process closed loop reproduces a recorded run bit for bit (the speed work of issue 20).

The performance changes to the plant, the sensors, the control chain and the runner's bookkeeping
must not change a single bit of a run: the tether's snaps make the loop chaotic, so a difference
of one rounding anywhere grows to millimetres within seconds and would show here at once. The
recording (``tests/data/closed_loop_identity.json``) holds, for a 60 s run of the paper's case
(``formulation: paper``) and of ``paper_actuated`` with the sampled-data filter, a SHA-256 digest
of every series per simulated second (so a failure names the first second that differs) and the
first samples in full.

Re-recording (``python tests/test_closed_loop_identity.py --record``) is only right on the commit
*before* a change that must keep the results, or after a deliberate model change; a performance
change is then checked against it. The recording is main's c602900 (the code issue 20's speed work
was merged onto). A later model change on main re-records it from that change's commit.

Bits are only comparable on the kind of CPU the recording was made on: numpy's SIMD kernels, the
BLAS kernel and the compiled code differ between instruction sets (tests/test_actuation.py
measured 8e-12 m after one sample between an AMD and an Intel machine). The recording carries a
fingerprint of those kernels and of the plant's first sample; on a machine with another
fingerprint only the first samples are compared, at the rounding level.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rov_bringup.closed_loop import run_closed_loop
from rov_bringup.scenario import Scenario, scenario_from_dict
from rov_msgs_py.scenario_file import read_scenario_dict
from rov_sim.plant import Plant
from rov_sim.waves import WaveField

HERE = Path(__file__).resolve().parent
SCENARIOS = HERE.parent / "scenarios"
RECORDING = HERE / "data" / "closed_loop_identity.json"
DURATION_S = 60.0
FIRST_SAMPLES = 3
# Measured wall-clock time, not a result of the run.
NOT_COMPARED = ("solve_time_us",)
CASES: dict[str, tuple[str, str]] = {
    "paper": ("paper", "paper"),
    "paper_actuated_sampled": ("paper_actuated", "sampled"),
}


def case_scenario(case: str, duration_s: float = DURATION_S) -> Scenario:
    name, formulation = CASES[case]
    raw = copy.deepcopy(dict(read_scenario_dict(SCENARIOS / f"{name}.yaml")))
    raw["duration_s"] = duration_s
    raw.setdefault("control", {}).setdefault("cbf", {})["formulation"] = formulation
    return scenario_from_dict(raw)


def _digest(a: np.ndarray) -> str:
    a = np.ascontiguousarray(a)
    return hashlib.sha256(a.dtype.str.encode() + str(a.shape).encode() + a.tobytes()).hexdigest()


def machine_fingerprint() -> str:
    """Digest of the kernels whose rounding depends on the CPU: numpy's float32 and float64
    transcendental loops and BLAS products (the sea's node query is all of them) and the plant's
    first sample after MoorDyn's initial-condition solve."""
    rng = np.random.default_rng(20)
    x64 = rng.uniform(-40.0, 40.0, 4096)
    x32 = x64.astype(np.float32)
    parts = [np.sin(x64), np.cos(x64), np.exp(x64 / 8.0), np.sin(x32), np.cos(x32), np.exp(x32)]
    a, b = rng.normal(size=(6, 6)), rng.normal(size=6)
    parts += [a @ b, a.T @ b, rng.normal(size=(9, 2)) @ rng.normal(size=(2, 360))]
    parts.append(rng.normal(size=(9, 1440)).astype(np.float32) @ rng.normal(size=(1440, 6)))
    sc = case_scenario("paper", 1.0)
    sea = WaveField(sc.waves, sc.environment.water_depth_m, sc.environment.gravity_m_s2, 7)
    vel, acc = sea.kinematics(rng.uniform(-20.0, 20.0, (9, 3)) + np.array([0.0, 0.0, 20.0]), 12.3)
    parts += [vel, acc, sea.point_kinematics(np.array([-0.2, 0.0, 20.0]), np.array([0.5]))[1]]
    with Plant(sc) as plant:
        first = plant.step(np.zeros(6), 1.0 / 15.0)
    parts += [first.eta, first.nu, first.tether_force_ned]
    return hashlib.sha256(b"".join(_digest(np.asarray(p)).encode() for p in parts)).hexdigest()


def series_record(series: dict[str, np.ndarray], rate_hz: float) -> dict[str, Any]:
    """Per key: the digest of each simulated second and the first samples in full."""
    per_s = round(rate_hz)
    out: dict[str, Any] = {"digests": {}, "first": {}}
    for key in sorted(series):
        if key in NOT_COMPARED:
            continue
        value = np.asarray(series[key], dtype=float)
        out["digests"][key] = [
            _digest(value[i : i + per_s])[:16] for i in range(0, value.shape[0], per_s)
        ]
        out["first"][key] = value[:FIRST_SAMPLES].tolist()
    return out


def record() -> dict[str, Any]:
    runs = {}
    for case in CASES:
        sc = case_scenario(case)
        runs[case] = series_record(run_closed_loop(sc).series, sc.timing.sample_rate_hz)
    return {
        "fingerprint": machine_fingerprint(),
        "duration_s": DURATION_S,
        "versions": {"numpy": np.__version__, "python": sys.version.split()[0]},
        "runs": runs,
    }


@pytest.fixture(scope="module")
def recording() -> dict[str, Any]:
    with open(RECORDING, encoding="utf-8") as fh:
        return json.load(fh)


@pytest.fixture(scope="module")
def same_machine(recording: dict[str, Any]) -> bool:
    return machine_fingerprint() == recording["fingerprint"]


@pytest.mark.parametrize("case", sorted(CASES))
def test_closed_loop_series_equal_the_recording(
    case: str, recording: dict[str, Any], same_machine: bool
) -> None:
    sc = case_scenario(case)
    got = series_record(run_closed_loop(sc).series, sc.timing.sample_rate_hz)
    ref = recording["runs"][case]
    assert sorted(got["digests"]) == sorted(ref["digests"])
    for key, first in ref["first"].items():
        expected = np.array(first, dtype=float)
        actual = np.array(got["first"][key], dtype=float)
        if same_machine:
            np.testing.assert_array_equal(actual, expected, err_msg=key)
        else:
            np.testing.assert_allclose(actual, expected, rtol=1e-9, atol=1e-6, err_msg=key)
    if not same_machine:
        pytest.skip("another CPU than the recording's: only the first samples compared")
    differing = {}
    for key, digests in ref["digests"].items():
        pairs = zip(got["digests"][key], digests, strict=False)
        mismatch = [i for i, (a, b) in enumerate(pairs) if a != b]
        if mismatch or len(got["digests"][key]) != len(digests):
            differing[key] = mismatch[0] if mismatch else "length"
    # key -> first simulated second whose samples differ
    assert not differing, f"series differ from the recording (first second): {differing}"
    assert len(ref["digests"]["t_s"]) == math.ceil(DURATION_S)


if __name__ == "__main__":
    if sys.argv[1:] != ["--record"]:
        sys.exit("usage: python tests/test_closed_loop_identity.py --record")
    RECORDING.write_text(json.dumps(record(), indent=1) + "\n", encoding="utf-8")
    print(f"wrote {RECORDING}")


def test_shared_gate_verdicts_equal_three_gates_of_their_own(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """run_closed_loop lets the observer's odometry gate judge for the nominal and filter stages
    (rov_bringup.closed_loop._FollowingGate). With outliers in the measurements (a 5 m position
    jump, a velocity spike, a NaN, a repeated stamp) every series equals the run in which each
    stage judges with a gate of its own."""
    from rov_bringup import closed_loop
    from rov_control.input_gate import OdometryGate
    from rov_sim.sensors import SensorModel

    original = SensorModel.sample

    def faulty(self, t_s, eta, nu, nu_dot):  # type: ignore[no-untyped-def]
        meas = original(self, t_s, eta, nu, nu_dot)
        k = round(t_s * 15.0)
        if meas is not None and k in (40, 41, 90, 130, 170):
            bad_eta, bad_nu = meas.eta.copy(), meas.nu.copy()
            if k in (40, 41):
                bad_eta[0] += 5.0
            elif k == 90:
                bad_nu[2] += 3.0
            else:
                bad_eta[1] = math.nan if k == 130 else bad_eta[1] + 0.5
            meas = type(meas).of_fields(**{**meas.__dict__, "eta": bad_eta, "nu": bad_nu})
        return meas

    monkeypatch.setattr(SensorModel, "sample", faulty)
    sc = case_scenario("paper_actuated_sampled", duration_s=15.0)
    shared = run_closed_loop(sc).series
    monkeypatch.setattr(closed_loop, "_RecordingGate", OdometryGate)
    monkeypatch.setattr(
        closed_loop, "_FollowingGate", lambda lead: OdometryGate(lead.params, lead.sample_period_s)
    )
    own = run_closed_loop(sc).series
    for key in shared:
        if key not in NOT_COMPARED:
            np.testing.assert_array_equal(shared[key], own[key], err_msg=key)
    # the outliers were rejected: the filter stage retreated instead of stepping on them
    assert np.isnan(shared["u_min"][[40, 41, 90, 130]]).all()
