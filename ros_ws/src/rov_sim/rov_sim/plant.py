"""The simulated plant: ACOMAR in waves, current, tether pull and jet reaction (paper eq. (1)-(4)).

State x = [eta; nu] (12), integrated with classical fixed-step RK4 at timing.physics_step_s
(Fossen 2021 Sec. B.1 / any numerical-analysis text). Thrust is a zero-order hold over each
`step(tau, duration)` call (docs/decisions.md, time, lockstep).

Coupling choices (docs/model_vehicle.md):
- Waves: the particle velocity/acceleration (WaveField.point_kinematics) is evaluated at the
  vehicle origin at the step-start position, at t and t + h; the stage-2/3 values at t + h/2
  come from the cubic Hermite interpolant (v with dv/dt = a). Over one step the vehicle moves
  millimetres against wavelengths of tens of metres.
- Current: constant, added to the wave particle velocity (eq. (4)); both enter the hydrodynamic
  force only through the relative velocity and the fluid acceleration (vehicle.py).
- Tether: explicit co-simulation. At the start of each physics step the force the tether exerts
  NOW (the last MoorDyn result, at t_n) is turned into a body wrench about the origin,
  [R^T F; r_att x R^T F], and held over the step; then MoorDyn is advanced over the same interval
  with the attachment point moving at its velocity at t_n. The tether's water kinematics are
  current + waves at its nodes.
- Jet: evaluated at each RK4 stage time (a step at on_time_s, jet.py).
- Actuation (thrusters.py, docs/model_actuation.md): `step` takes the COMMANDED wrench. With
  `actuation.model: ideal` and no command delay the command acts as it is (today's code path,
  bit for bit). Otherwise, once per physics step, the command held over the step passes the
  command delay line (whole physics steps), the allocation and the first-order thruster
  dynamics, which are solved exactly over the step; the RK4 stages see the achieved wrench
  T f(t) at their own times t_n, t_n + h/2, t_n + h. `tau_thrust` in PlantOutput is then the
  achieved wrench, `tau_commanded` the command. The measurement delay lives in sensors.py.
- Disturbance decomposition (PlantOutput): with F(v_w, a_w) the hydrodynamic force at the current
  state, total = M nu_dot + C_RB(nu) nu + C_A(nu) nu + D(nu) nu + g(eta) - tau_thrust (the residual
  of the calm-water model: what the observer estimates), waves = F(v_c + v_w, a_w) - F(v_c, 0),
  current = F(v_c, 0) - F(0, 0), tether and jet their wrenches. They sum exactly to total.

No ROS imports.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from rov_msgs_py.fast_init import FieldsWithoutInit
from rov_msgs_py.topics import DISTURBANCE_COMPONENTS

from rov_sim import plant_jit, vehicle_jit, wave_kernel
from rov_sim.current import current_velocity_ned
from rov_sim.jet import jet_force_n, jet_wrench_body
from rov_sim.plant_config import PlantConfig
from rov_sim.random_streams import stream_seed
from rov_sim.thrusters import ActuationParams, Actuator
from rov_sim.vehicle import VehicleModel

__all__ = ["DISTURBANCE_KEYS", "Plant", "PlantOutput"]

DISTURBANCE_KEYS = DISTURBANCE_COMPONENTS
_TILING_TOLERANCE_S = 1e-9


@dataclass(frozen=True)
class PlantOutput(FieldsWithoutInit):
    """The plant at one instant; all wrenches in base_link_fsd about the body origin (COM).

    nu_dot and the disturbances use the thrust held over the interval that ENDS here (the left
    limit at a sample instant), the tether force at this instant and the jet at this instant.
    tau_thrust is the wrench that acts on the vehicle (the ACHIEVED wrench; with the ideal
    actuation and no delay it is the command), tau_commanded the last command given to `step`,
    thruster_forces_n the thruster forces (None with the ideal model). disturbance["total"] is
    relative to tau_thrust, so it excludes the actuation error tau_thrust - tau_commanded.
    """

    t_s: float
    eta: np.ndarray
    nu: np.ndarray
    nu_dot: np.ndarray
    disturbance: Mapping[str, np.ndarray]
    tau_thrust: np.ndarray
    tether_force_ned: np.ndarray
    tau_commanded: np.ndarray | None = None
    thruster_forces_n: np.ndarray | None = None


Vec = tuple[float, ...]


def _hermite_midpoint(v0: Vec, a0: Vec, v1: Vec, a1: Vec, h: float) -> tuple[Vec, Vec]:
    """Water velocity and acceleration at t + h/2 from the cubic Hermite interpolant of v with
    dv/dt = a (exact at a fixed point in linear wave theory) at t and t + h.

    Saves one wave-field evaluation per step; the error is O((omega h)^4): 4e-8 of the amplitude
    for the highest component of the paper's sea (omega = 3.7 rad/s, h = 1/60 s).
    """
    rows = tuple(zip(v0, v1, a0, a1, strict=True))
    vm = tuple(0.5 * (x0 + x1) + 0.125 * h * (y0 - y1) for x0, x1, y0, y1 in rows)
    am = tuple(1.5 / h * (x1 - x0) - 0.25 * (y0 + y1) for x0, x1, y0, y1 in rows)
    return vm, am


def _is_enabled(section: Any) -> bool:
    if section is None:
        return False
    if isinstance(section, Mapping):
        return bool(section.get("enabled", True))
    return bool(section.enabled)


def _actuation_params(scenario: PlantConfig, override: ActuationParams | None) -> ActuationParams:
    if override is not None:
        if not isinstance(override, ActuationParams):
            raise TypeError(f"actuation = {override!r}: must be an ActuationParams")
        return override
    section = getattr(scenario, "actuation", None)
    if isinstance(section, ActuationParams):
        return section
    if section is None or isinstance(section, Mapping):
        return ActuationParams.from_dict(section, scenario.timing)
    raise TypeError(f"scenario.actuation = {section!r}: must be an ActuationParams or a mapping")


class Plant:
    """Fixed-step RK4 plant of docs/CONTRACTS.md; bit-identical for the same scenario and seed."""

    def __init__(
        self,
        scenario: PlantConfig,
        actuation: ActuationParams | None = None,
        *,
        use_jit: bool = True,
        use_fused: bool = True,
    ) -> None:
        """``actuation`` overrides the scenario's `actuation` section (ideal when absent);
        ``use_jit=False`` integrates with the Python state derivative (the same numbers);
        ``use_fused=False`` takes every physics step through :meth:`_physics_step` instead of
        the compiled loop of ``rov_sim.plant_jit`` (the same numbers)."""
        self.scenario = scenario
        env = scenario.environment
        self.model = VehicleModel(scenario.vehicle, env)
        self._m_diag = np.diag(self.model.M).copy()  # M is diagonal (Tab. III, Assumption 2-3)
        self._model_params = vehicle_jit.pack_params(self.model)
        self._jit_params = self._model_params if vehicle_jit.AVAILABLE and use_jit else None
        if self._jit_params is not None:
            # Compile (or load numba's on-disk cache) here rather than inside the first step.
            zero6 = np.zeros(6)
            vehicle_jit.rk4_step_water(
                np.zeros(12), zero6, zero6, np.zeros(18), 0.01, self._jit_params
            )
        vehicle_jit.attachment_coupling(np.zeros(12), np.zeros(3), np.zeros(3))
        vehicle_jit.hydrodynamic_forces(
            np.zeros(12), np.zeros(6), np.zeros(3), self._m_diag, self._model_params
        )
        self._h = float(scenario.timing.physics_step_s)
        self._n = 0  # physics steps taken; t = n h keeps sample instants exact (no drift)
        self._x: list[float] = [float(v) for v in (*scenario.initial.eta, *scenario.initial.nu)]
        self._tau: list[float] = [0.0] * 6  # acting (achieved) wrench
        self._tau_cmd: list[float] = [0.0] * 6  # last commanded wrench
        self.actuation = _actuation_params(scenario, actuation)
        # None: today's path, the command acts as it is (bit-identical to the plant before
        # actuation existed; tests/test_actuation.py holds it so).
        self._actuator: Actuator | None = (
            None if self.actuation.is_pass_through() else Actuator(self.actuation, self._h)
        )
        self._r_att = np.array(scenario.vehicle.tether_attachment_body_m, dtype=float)

        self._current_ned = current_velocity_ned(scenario.current)
        self._no_water = np.full(6, np.nan)  # "no start value": rk4_step_in_sea evaluates it
        self._current_6 = np.concatenate((self._current_ned, np.zeros(3)))  # [v_c; a = 0]
        self._jet = scenario.jet

        self._waves: Any = None
        # Water at the vehicle origin: the last single-point value is kept (output -> step).
        self._origin_cache: tuple[tuple[float, ...], np.ndarray] | None = None
        if _is_enabled(scenario.waves):
            from rov_sim.waves import WaveField

            self._waves = WaveField(
                scenario.waves,
                env.water_depth_m,
                env.gravity_m_s2,
                stream_seed(scenario.seed, "waves"),
            )

        if (
            self._jit_params is not None
            and self._waves is not None
            and self._waves.jit_sea is not None
        ):
            vehicle_jit.rk4_step_in_sea(  # compile or load the cache here, not in step one
                np.zeros(12),
                self._no_water,
                0.0,
                self._h,
                self._current_6,
                self._waves.jit_sea,
                np.zeros(18),
                self._jit_params,
            )

        self._tether: Any = None
        self._tether_force_ned = np.zeros(3)
        if _is_enabled(scenario.tether):
            from rov_sim.tether import Tether

            pos, _ = self._attachment_state()
            self._tether = Tether(scenario.tether, env, pos, self.water_kinematics, t0_s=0.0)
            self._tether_force_ned = np.asarray(self._tether.force_on_vehicle_ned, dtype=float)

        # The compiled path (rov_sim.plant_jit): the physics steps between two tether water
        # updates in one call, the same numbers as _physics_step. It needs the compiled RK4 in
        # the sea and, with a tether, MoorDyn's step function in this process.
        self._fused: dict[str, Any] | None = None
        if (
            use_fused
            and plant_jit.AVAILABLE
            and self._jit_params is not None
            and self._waves is not None
            and self._waves.jit_sea is not None
        ):
            md = np.zeros(2, dtype=np.int64)
            if self._tether is not None:
                md = self._tether.moordyn_addresses()
            if md is not None:
                jet = self._jet
                self._fused = {
                    "moordyn": md,
                    "md_buffers": np.zeros(11),
                    "jet": np.array(
                        [1.0 if jet.enabled else 0.0, jet.force_n, jet.on_time_s, jet.ramp_s]
                    ),
                    "failed": np.zeros(1, dtype=np.int64),
                    "no_force": np.zeros(3),
                }
                # Compile (or load numba's on-disk cache) here, not inside the first step.
                f = self._fused
                plant_jit.advance(
                    np.zeros(12), 0, 0, self._h, np.zeros((0, 3, 6)), self._tether is not None,
                    self._r_att, np.zeros(3), md, f["md_buffers"], f["jet"], self._no_water,
                    self._current_6, self._waves.jit_sea, self._jit_params, f["failed"],
                )  # fmt: skip
                plant_jit.output_wrenches(
                    np.zeros(12), np.zeros(6), self._current_ned, self._m_diag,
                    self._model_params, np.zeros(6), False, self._r_att, np.zeros(3), f["jet"], 0.0,
                )  # fmt: skip

    # ----------------------------------------------------------------------- state access
    @property
    def t_s(self) -> float:
        return self._n * self._h

    @property
    def eta(self) -> np.ndarray:
        return np.array(self._x[:6])

    @property
    def nu(self) -> np.ndarray:
        return np.array(self._x[6:])

    @property
    def physics_step_s(self) -> float:
        return self._h

    @property
    def tau_commanded(self) -> np.ndarray:
        """The wrench last given to `step` (6,), base_link_fsd."""
        return np.array(self._tau_cmd)

    @property
    def tau_achieved(self) -> np.ndarray:
        """The thrust wrench acting on the vehicle now (6,): T f at the end of the last physics
        step (thrusters model), the delayed command (ideal + delay) or the command (ideal)."""
        return np.array(self._tau)

    @property
    def thruster_forces_n(self) -> np.ndarray | None:
        """Thruster forces now (n,), or None with the ideal model."""
        act = self._actuator
        if act is None or act.ideal:
            return None
        return act.force_n.copy()

    def tether_node_positions_ned(self) -> np.ndarray | None:
        """(n, 3) tether node positions, or None without a tether."""
        return None if self._tether is None else self._tether.node_positions_ned()

    # ----------------------------------------------------------------------- environment
    def water_kinematics(self, points_ned: np.ndarray, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Current + wave particle velocity and acceleration (NED) at points (n, 3)."""
        pts = np.asarray(points_ned, dtype=float).reshape(-1, 3)
        if self._waves is None:
            return np.tile(self._current_ned, (pts.shape[0], 1)), np.zeros_like(pts)
        vel, acc = self._waves.kinematics(pts, t_s)
        return vel + self._current_ned, acc

    def _water_at(self, point: np.ndarray, t_s: float) -> np.ndarray:
        """Water at the vehicle origin at t_s, (6,) [current + wave velocity, acceleration] NED;
        remembered for the next physics step, which starts at the same point and time when no
        step was taken in between (output -> step)."""
        key = (t_s, *point.tolist())
        if self._origin_cache is not None and self._origin_cache[0] == key:
            return self._origin_cache[1]
        jit_sea = self._waves.jit_sea
        if jit_sea is not None:
            # WaveField.point_kinematics' compiled path without its array handling: its (1, 6)
            # row [v, a] is the concatenation below.
            row = np.empty((1, 6))
            wave_kernel.airy_point(np.array(key[1:]), np.array([t_s]), *jit_sea, row)
            value = row[0] + self._current_6
        else:
            vel, acc = self._waves.point_kinematics(point, (t_s,))
            value = np.concatenate((vel[0], acc[0])) + self._current_6
        self._origin_cache = (key, value)
        return value

    def _coupling(self) -> np.ndarray:
        """(12,): the tether's body wrench [R^T F; r x R^T F] (F the last MoorDyn force), then the
        attachment's NED position p + R r and velocity R (v + omega x r) (vehicle_jit)."""
        return vehicle_jit.attachment_coupling(
            np.array(self._x), self._r_att, self._tether_force_ned
        )

    def _attachment_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Tether attachment position and velocity in NED: p + R r, R (v + omega x r)."""
        c = self._coupling()
        return c[6:9], c[9:12]

    # ----------------------------------------------------------------------- integration
    def step(self, tau_thrust_body: np.ndarray, duration_s: float) -> PlantOutput:
        """Hold tau_thrust_body (6,) over duration_s (a multiple of the physics step)."""
        values = np.asarray(tau_thrust_body, dtype=float).reshape(-1).tolist()
        if len(values) != 6 or not all(map(math.isfinite, values)):
            raise ValueError(f"tau_thrust_body = {tau_thrust_body!r}: must be 6 finite numbers")
        n = round(duration_s / self._h)
        if n < 0 or abs(n * self._h - duration_s) > _TILING_TOLERANCE_S:
            raise ValueError(
                f"duration_s = {duration_s}: must be a non-negative multiple of "
                f"timing.physics_step_s = {self._h}"
            )
        self._tau_cmd = values
        if self._actuator is None:
            self._tau = self._tau_cmd
        if self._fused is not None:
            self._fused_steps(n)
        else:
            for _ in range(n):
                self._physics_step()
        return self.output()

    def _fused_steps(self, n: int) -> None:
        """n physics steps through ``plant_jit.advance``: per call the steps up to the next
        tether water update, which stays here (numpy, as in _physics_step); the same
        operations in the same order as n calls of _physics_step."""
        f = self._fused
        assert f is not None
        h = self._h
        tether = self._tether
        done = 0
        while done < n:
            n0 = self._n
            t0 = n0 * h
            if tether is not None:
                tether.refresh_kinematics(t0)
            m = 1
            while done + m < n and (tether is None or not tether.kinematics_due((n0 + m) * h)):
                m += 1
            stages = np.empty((m, 3, 6))
            act = self._actuator
            if act is None:
                stages[:] = self._tau
            else:
                for i in range(m):
                    stages[i, 0], stages[i, 1], stages[i, 2] = act.advance(np.array(self._tau_cmd))
                self._tau = stages[m - 1, 2].tolist()
            # The water at the first step's start when output() computed it there (as in
            # _physics_step); the later steps evaluate it.
            cache = self._origin_cache
            x = self._x
            start = self._no_water
            if cache is not None and cache[0] == (t0, *x[:3]):
                start = cache[1]
            state = np.array(x)
            force = self._tether_force_ned.copy() if tether is not None else f["no_force"]
            status = plant_jit.advance(
                state, m, n0, h, stages, tether is not None, self._r_att, force, f["moordyn"],
                f["md_buffers"], f["jet"], start, self._current_6, self._waves.jit_sea,
                self._jit_params, f["failed"],
            )  # fmt: skip
            if status != plant_jit.OK:
                self._fused_failure(status, n0 + int(f["failed"][0]), state)
            self._x = state.tolist()
            self._n = n0 + m
            if tether is not None:
                self._tether_force_ned = force
                tether.stepped_outside(force)
            done += m

    def _fused_failure(self, status: int, step: int, state: np.ndarray) -> None:
        """Raise what _physics_step (or Tether.step) raises for the failed physics step."""
        if status == plant_jit.ERR_STATE:
            self._x = state.tolist()
            self._n = step + 1
            raise FloatingPointError(f"plant state became non-finite at t = {self.t_s} s")
        if status == plant_jit.ERR_TETHER_FORCE:
            self._x = state.tolist()
            self._n = step
            raise FloatingPointError(
                f"MoorDyn returned a non-finite tether force at t = {step * self._h} s: reduce "
                "tether.moordyn_step_s or tether.cfl"
            )
        raise RuntimeError("MoorDyn reported an error integrating")

    def _physics_step(self) -> None:
        h = self._h
        hh = 0.5 * h
        t = self.t_s
        x = self._x

        # Thrust at the RK4 stage times t, t + h/2, t + h (rows), body frame.
        tau = np.empty((3, 6))
        act = self._actuator
        if act is None:
            tau[:] = self._tau
        else:
            tau[0], tau[1], tau[2] = act.advance(np.array(self._tau_cmd))
            self._tau = tau[2].tolist()  # the achieved wrench at t + h (output's left limit)
        if self._tether is not None:
            # Explicit co-simulation (module doc): the force at t_n, held over the step.
            coupling = self._coupling()
            tau += coupling[:6]
            self._tether_force_ned = self._tether.step(coupling[6:9], coupling[9:12], t, h)
        jet = self._jet
        if jet.enabled:
            tau[0, 0] -= jet_force_n(jet, t)
            tau[1, 0] -= jet_force_n(jet, t + hh)
            tau[2, 0] -= jet_force_n(jet, t + h)

        waves = self._waves
        start = None
        if waves is not None:
            # Water at the step-start origin at t and t + h (module doc). The value at t is the
            # one the last output() computed when no physics step came in between.
            cache = self._origin_cache
            if cache is not None and cache[0] == (t, *x[:3]):
                start = cache[1]
        jit = self._jit_params
        if jit is not None and waves is not None and waves.jit_sea is not None:
            # Waves, Hermite midpoint, RK4 and state derivative in one compiled call
            # (rov_sim.vehicle_jit): equal to the Python path below to the last bit
            # (tests/test_plant_dynamics.py), 15x cheaper.
            self._x = vehicle_jit.rk4_step_in_sea(
                np.array(x),
                self._no_water if start is None else start,
                t,
                h,
                self._current_6,
                waves.jit_sea,
                tau.ravel(),
                jit,
            ).tolist()
        else:
            self._x = self._rk4_step(x, start, tau)
        self._n += 1
        if not math.isfinite(sum(self._x)):
            raise FloatingPointError(f"plant state became non-finite at t = {self.t_s} s")

    def _rk4_step(self, x: list[float], start: np.ndarray | None, tau: np.ndarray) -> list[float]:
        """One RK4 step of x under the stage wrenches tau (3, 6), the water at the origin from
        ``point_kinematics`` (start: its value at t, if known): the path without the fused
        compiled call (no waves, no kernel, or ``use_jit=False``)."""
        h = self._h
        hh = 0.5 * h
        t = self.t_s
        waves = self._waves
        jit = self._jit_params
        if waves is not None:
            times = np.array((t + h,) if start is not None else (t, t + h))
            vel_w, acc_w = waves.point_kinematics(np.array(x[:3]), times)
            water1 = np.concatenate((vel_w[-1], acc_w[-1])) + self._current_6
            water0 = (
                start
                if start is not None
                else np.concatenate((vel_w[0], acc_w[0])) + self._current_6
            )
        else:
            water0 = water1 = self._current_6
        if jit is not None:
            return vehicle_jit.rk4_step_water(
                np.array(x), water0, water1, tau.ravel(), h, jit
            ).tolist()
        f = self.model.state_derivative
        vw0, aw0 = tuple(water0[:3].tolist()), tuple(water0[3:].tolist())
        vw1, aw1 = tuple(water1[:3].tolist()), tuple(water1[3:].tolist())
        vwm, awm = _hermite_midpoint(vw0, aw0, vw1, aw1, h)
        tau0, taum, tau1 = tau.tolist()
        k1 = f(x, vw0, aw0, tau0)
        k2 = f([a + hh * b for a, b in zip(x, k1, strict=True)], vwm, awm, taum)
        k3 = f([a + hh * b for a, b in zip(x, k2, strict=True)], vwm, awm, taum)
        k4 = f([a + h * b for a, b in zip(x, k3, strict=True)], vw1, aw1, tau1)
        h6 = h / 6.0
        return [
            a + h6 * (b1 + 2.0 * (b2 + b3) + b4)
            for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4, strict=True)
        ]

    # ----------------------------------------------------------------------- output
    def output(self) -> PlantOutput:
        """PlantOutput at the current instant, with the disturbance decomposition."""
        t = self.t_s
        x = self._x
        eta = np.array(x[:6])
        nu = np.array(x[6:])
        tau = np.array(self._tau)
        water = self._water_at(eta[:3], t) if self._waves is not None else self._current_6
        if self._fused is not None:
            # The arithmetic below in one compiled call (rov_sim.plant_jit.output_wrenches).
            rows = plant_jit.output_wrenches(
                np.array(x), water, self._current_ned, self._m_diag, self._model_params, tau,
                self._tether is not None, self._r_att, self._tether_force_ned, self._fused["jet"],
                t,
            )  # fmt: skip
            nu_dot, total, waves, tether, current, jet = rows
        else:
            # F_hydro(v_w, a_w) = M (nu_dot with tau = 0) for the full water, the current alone
            # and calm water: the scalar path, ~10x cheaper than the matrix form (the tests hold
            # both, and the literal calm-water residual, equal).
            m_diag = self._m_diag
            f_full, f_cur, f_calm = vehicle_jit.hydrodynamic_forces(
                np.array(x), water, self._current_ned, m_diag, self._model_params
            )
            tether = self._coupling()[:6] if self._tether is not None else np.zeros(6)
            jet = jet_wrench_body(self._jet, t)
            nu_dot = (tau + f_full + tether + jet) / m_diag
            # The residual of the calm-water model M nu_dot + C_RB(nu) nu + C_A(nu) nu + D(nu) nu
            # + g(eta) - tau_thrust, with the four model terms summed in f_calm = -(C + D + g).
            total = m_diag * nu_dot - f_calm - tau
            waves, current = f_full - f_cur, f_cur - f_calm
        return PlantOutput.of_fields(
            t_s=t,
            eta=eta,
            nu=nu,
            nu_dot=nu_dot,
            disturbance={
                "total": total,
                "waves": waves,
                "tether": tether,
                "current": current,
                "jet": jet,
            },
            tau_thrust=tau,
            tether_force_ned=self._tether_force_ned.copy(),
            tau_commanded=np.array(self._tau_cmd),
            thruster_forces_n=self.thruster_forces_n,
        )

    # ----------------------------------------------------------------------- lifetime
    def close(self) -> None:
        if self._tether is not None:
            self._tether.close()
            self._tether = None

    def __enter__(self) -> Plant:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
