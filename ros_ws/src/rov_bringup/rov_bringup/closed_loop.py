"""In-process closed loop: plant, 15 Hz sensors and the control chain in one Python process.

This runner is what batch studies use; the ROS graph in lockstep mode (docs/decisions.md, time) must
reproduce it sample for sample, so both use :func:`sample_time_ns` for the sample instants and the
stages of ``rov_control.control_chain`` for the control computation, in this order per sample k:

1. the plant's true state at t_k (acceleration under the thrust held over (t_{k-1}, t_k]);
2. the sensor sample stamped t_k (the controllers never see the truth);
3. observer (eq. 7) with the surge commands of sample k-1;
4. reference at t_k (time origin: the first sensor stamp, as the reference node), nominal
   wrench (eq. 15/17 + sliding mode);
5. safety filter (eq. 18-25) and thrust limits: the applied wrench;
6. the plant integrates [t_k, t_{k+1}) with that wrench held (zero-order hold).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from rov_control.cbf_filter import CbfDiagnostics
from rov_control.cbf_sampled import SampledDiagnostics
from rov_control.control_chain import FilterStage, NominalStage, ObserverStage
from rov_control.controller_params import ControlParams
from rov_control.input_gate import GateResult, OdometryGate
from rov_control.reference import ReferenceClock, reference_at
from rov_msgs_py.enu_ned import euler_round_trip
from rov_msgs_py.stamps import sample_count, sample_time_ns
from rov_msgs_py.topics import DISTURBANCE_COMPONENTS as DISTURBANCE_KEYS
from rov_sim.plant import Plant
from rov_sim.sensors import SensorModel, sensor_seed

from rov_bringup.metrics import compute_metrics, write_summary
from rov_bringup.scenario import Scenario, load_scenario

# The sampled filter's diagnostics extend the paper filter's; a key a filter does not report
# stays NaN.
DIAGNOSTIC_KEYS = SampledDiagnostics.labels()
# The paper filter's keys are the sampled filter's first ones (run_closed_loop writes a
# filter's values as a prefix of a row).
assert CbfDiagnostics.labels() == DIAGNOSTIC_KEYS[: len(CbfDiagnostics.labels())]


def as_published(eta: np.ndarray) -> np.ndarray:
    """eta as a subscriber reads it from nav_msgs/Odometry or the reference message.

    The messages carry the attitude as a quaternion, and zyx Euler angles -> quaternion -> Euler
    angles is exact only to ~1e-16 rad. The graph's nodes see that round trip, so the in-process
    runner applies the same conversion wherever a node would read a message; otherwise the two
    runners drift apart from round-off through the chaotic tether snap dynamics.
    """
    out = np.array(eta, dtype=float)
    out[3:6] = euler_round_trip(*out[3:6].tolist())
    return out


class _PublishedReference:
    """:func:`as_published` for the reference, whose attitude rarely changes (the paper's is
    constant): the round trip of the last attitude is kept and reused while the attitude is the
    same to the bit (its bytes are the key, so -0.0 and NaN payloads are told apart), which is
    what computing it again would give."""

    def __init__(self) -> None:
        self._key: bytes | None = None
        self._value: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __call__(self, eta: np.ndarray) -> np.ndarray:
        out = np.array(eta, dtype=float)
        key = out[3:6].tobytes()
        if key != self._key:
            self._value = euler_round_trip(*out[3:6].tolist())
            self._key = key
        out[3:6] = self._value
        return out


class _RecordingGate(OdometryGate):
    """An odometry gate that keeps its last call (inputs and verdict) for _FollowingGate."""

    last_call: tuple[float, Any, Any, GateResult] | None = None

    def check(self, t_s: float, eta: Any, nu: Any) -> GateResult:
        result = super().check(t_s, eta, nu)
        self.last_call = (t_s, eta, nu, result)
        return result


class _FollowingGate(OdometryGate):
    """A gate that, for the very inputs its leader just judged (the same objects), takes the
    leader's verdict and state instead of judging again; for any other input it judges itself,
    from that state. Identical inputs and identical states give identical verdicts, so this is
    what a gate of its own would do."""

    def __init__(self, leader: _RecordingGate) -> None:
        super().__init__(leader.params, leader.sample_period_s)
        self._leader = leader

    def check(self, t_s: float, eta: Any, nu: Any) -> GateResult:
        call = self._leader.last_call
        if call is not None and call[0] == t_s and call[1] is eta and call[2] is nu:
            lead = self._leader
            self._last = lead._last
            self.rejections_in_a_row = lead.rejections_in_a_row
            self.rejected_total = lead.rejected_total
            return call[3]
        return super().check(t_s, eta, nu)


def control_params(scenario: Scenario) -> ControlParams:
    return scenario.control


@dataclass
class RunResult:
    series: dict[str, np.ndarray]
    summary: dict[str, Any]
    wall_time_s: float


def observer_step_for(scenario: Scenario) -> tuple[float | None, float | None, float | None]:
    """(step time, step size, window) for the observer settling metric (docs/metrics.md).

    The jet switch-on is the step when the jet is on; otherwise the zero initial estimate against
    the disturbance at t = 0 is (Fig. 2b). The window bounds the horizon in which "stays within"
    is judged, since wave forces keep moving the target.
    """
    jet = scenario.jet
    if jet.enabled and jet.on_time_s < scenario.duration_s:
        return jet.on_time_s, jet.force_n, 2.0
    return 0.0, None, 2.0


def run_closed_loop(
    scenario: Scenario,
    progress: Callable[[float, float], None] | None = None,
) -> RunResult:
    """Run ``scenario`` to its duration and return the Series (docs/CONTRACTS.md) and metrics."""
    rate = scenario.timing.sample_rate_hz
    period = 1.0 / rate
    params = control_params(scenario)
    plant = Plant(scenario)
    g = scenario.environment.gravity_m_s2
    sensors = SensorModel(
        scenario.sensors, g, sensor_seed(scenario.seed), scenario.actuation.measurement_delay_s
    )
    observer = ObserverStage(params, period)
    nominal = NominalStage(params, period)
    safety = FilterStage(params, period)
    # The three stages check the same samples against the same thresholds (their gates decide
    # alike, rov_control.input_gate): here the observer's gate judges and the others take its
    # verdict and state (what their own checks would give, without computing it twice more).
    observer.gate = _RecordingGate(params.input_gate, period)
    nominal.gate = _FollowingGate(observer.gate)
    safety.gate = _FollowingGate(observer.gate)

    n = sample_count(scenario.duration_s, rate)
    series: dict[str, np.ndarray] = {
        "t_s": np.zeros(n),
        "eta_true": np.zeros((n, 6)),
        "nu_true": np.zeros((n, 6)),
        "eta_meas": np.zeros((n, 6)),
        "nu_meas": np.zeros((n, 6)),
        "eta_ref": np.zeros((n, 6)),
        "tau_nominal": np.zeros((n, 6)),
        "tau_applied": np.zeros((n, 6)),
        "tau_thrust": np.zeros((n, 6)),
        "tau_hat_surge_n": np.zeros(n),
    }
    for key in DISTURBANCE_KEYS:
        series[f"dist_{key}"] = np.zeros((n, 6))
    # The filter's diagnostics, one row a sample (one write instead of one per key); split into
    # the series below. A filter reports a prefix of DIAGNOSTIC_KEYS (the paper's CbfDiagnostics
    # fields, or the sampled filter's, which extend them); the rest stay NaN.
    diagnostics = np.full((n, len(DIAGNOSTIC_KEYS)), np.nan)
    no_filter_columns = [DIAGNOSTIC_KEYS.index(key) for key in ("u_nom", "u_safe", "stamp_s")]
    # Per-sample row views, looked up once (the loop writes rows, not keys).
    t_col, hat_col = series["t_s"], series["tau_hat_surge_n"]
    eta_true, nu_true, tau_thrust = series["eta_true"], series["nu_true"], series["tau_thrust"]
    eta_meas_rows, nu_meas_rows, eta_ref_rows = (
        series["eta_meas"],
        series["nu_meas"],
        series["eta_ref"],
    )
    tau_nominal_rows, tau_applied_rows = series["tau_nominal"], series["tau_applied"]
    dist_rows = [(key, series[f"dist_{key}"]) for key in DISTURBANCE_KEYS]

    prev_applied_surge = 0.0
    prev_nominal_surge = 0.0
    zero_wrench = np.zeros(6)
    reference_clock = ReferenceClock()
    published_reference = _PublishedReference()
    wall0 = time.perf_counter()
    try:
        # The plant's state at t_0; afterwards the output Plant.step returns (the state at the
        # end of the interval it integrated, the same as calling Plant.output() again).
        truth = plant.output()
        t_ns = sample_time_ns(0, rate)
        for k in range(n):
            t_next_ns = sample_time_ns(k + 1, rate)
            dt = (t_next_ns - t_ns) * 1e-9
            t = t_ns * 1e-9
            # Each input below is what the corresponding node reads from its message.
            meas = sensors.sample(t, as_published(truth.eta), truth.nu, truth.nu_dot)
            t_col[k] = t
            eta_true[k] = truth.eta
            nu_true[k] = truth.nu
            tau_thrust[k] = truth.tau_thrust
            disturbance = truth.disturbance
            for key, rows in dist_rows:
                rows[k] = disturbance[key]
            if meas is None:
                # Measurement latency: nothing has reached the controller yet; zero thrust, as
                # the simulator node holds it.
                eta_meas_rows[k] = np.nan
                nu_meas_rows[k] = np.nan
                eta_ref_rows[k] = np.nan
                truth = plant.step(zero_wrench, dt)
                t_ns = t_next_ns
                continue
            # The controller runs on the measurement's own time (its stamp), t_{k-n}.
            t = meas.t_s
            meas_eta = as_published(meas.eta)
            tau_hat = observer.update(
                t,
                meas_eta,
                meas.nu,
                meas.specific_force_body,
                meas.angular_rate_body,
                prev_applied_surge,
                prev_nominal_surge,
            )
            # The stamp the sensors node publishes (round(t_s * 1e9)), on the reference node's
            # clock: seconds since the first sensor stamp.
            t_ref = reference_clock.time_s(round(meas.t_s * 1e9))
            eta_ref, eta_ref_dot, eta_ref_ddot = reference_at(scenario.reference, t_ref)
            eta_ref = published_reference(eta_ref)
            tau_nom = nominal.compute(
                meas_eta, meas.nu, eta_ref, eta_ref_dot, eta_ref_ddot, tau_hat, t
            )
            out = safety.step(t, meas_eta, meas.nu, tau_nom, tau_hat)

            eta_meas_rows[k] = meas_eta
            nu_meas_rows[k] = meas.nu
            eta_ref_rows[k] = eta_ref
            tau_nominal_rows[k] = tau_nom
            tau_applied_rows[k] = out.tau_applied
            hat_col[k] = tau_hat
            if out.diagnostics is not None:
                values = out.diagnostics.values()
                diagnostics[k, : len(values)] = values
            else:
                diagnostics[k, no_filter_columns] = (tau_nom[0], out.tau_applied[0], t)

            prev_applied_surge = float(out.tau_applied[0])
            prev_nominal_surge = float(tau_nom[0])
            truth = plant.step(out.tau_applied, dt)
            t_ns = t_next_ns
            if progress is not None and (k % 15 == 0 or k == n - 1):
                progress(t, scenario.duration_s)
    finally:
        plant.close()
    wall = time.perf_counter() - wall0
    for j, key in enumerate(DIAGNOSTIC_KEYS):
        series[key] = np.ascontiguousarray(diagnostics[:, j])

    cbf = params.cbf
    step_t, step_n, window = observer_step_for(scenario)
    if step_n is None and n > 0:
        # Fig. 2b: the "step" is the true disturbance against the zero initial estimate.
        step_n = float(series["dist_total"][0, 0] - params.observer.initial_estimate_n)
    metrics = compute_metrics(
        series,
        cbf.delta_2_m,
        cbf.delta_1_m,
        observer_step_time_s=step_t,
        observer_step_n=step_n,
        settling_window_s=window,
        wall_time_s=wall,
        missed_deadlines=0,
        structure=scenario.structure,
        hull_m=scenario.vehicle.dimensions_m,
    )
    return RunResult(series, metrics, wall)


def write_run(result: RunResult, scenario: Scenario, out_dir: Path, figures: bool = True) -> None:
    """timeseries.npz, summary.json and (optionally) the Fig. 2/3/4-style PNGs into ``out_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(out_dir / "timeseries.npz", **result.series)
    params = control_params(scenario)
    write_summary(
        out_dir / "summary.json",
        result.summary,
        {
            "scenario": scenario.name,
            "seed": scenario.seed,
            "runner": "in_process",
            "scenario_duration_s": scenario.duration_s,
            "sample_rate_hz": scenario.timing.sample_rate_hz,
            "control_mode": params.mode,
        },
    )
    # The exact scenario the run used, beside its results (plot_run reads the band from it).
    with open(out_dir / "scenario.yaml", "w", encoding="utf-8") as fh:
        yaml.safe_dump(json.loads(json.dumps(dict(scenario.raw), default=str)), fh, sort_keys=False)
    if figures:
        from rov_bringup.figures import write_all_figures

        write_all_figures(result.series, params.cbf.delta_2_m, params.cbf.delta_1_m, out_dir)


def run_scenario_file(path: str | Path, out_dir: str | Path, figures: bool = True) -> RunResult:
    scenario = load_scenario(path)
    result = run_closed_loop(scenario)
    write_run(result, scenario, Path(out_dir), figures=figures)
    return result
