"""Lumped-mass tether between a fixed topside point and the vehicle (paper Section II-B, eq. 3).

The paper models the tether "using the lumped mass method, similar to [26], [27]" with the
constants of Tab. II and lets waves and current act on it. Here the standard lumped-mass cable
solver MoorDyn v2 (MoorDyn-C, Hall & Goupee 2015) does the work (docs/decisions.md D13):

* one MoorDyn line from a FIXED point at ``topside_ned_m`` (end A, at the surface) to a COUPLED
  point at the vehicle's attachment (end B); the plant moves end B, MoorDyn returns the force of the
  line on it;
* water kinematics (current + waves) are supplied by the plant through a callable and pushed to
  every node each step through MoorDyn's external wave kinematics (``WaveKin = 1``);
* Morison loads on each segment (MoorDyn theory; DNV-RP-C205 section 6): normal drag
  ``Cd`` on the frontal area ``d l``, tangential drag ``CdAx`` on the surface area ``pi d l``,
  added mass ``Ca`` / ``CaAx`` on the displaced volume, Froude-Krylov from the water acceleration.

Frames: MoorDyn is z-up with z = 0 at the still-water surface. The right-handed map used here is
``x = N, y = -E, z = -D`` (a rotation by pi about the North axis), so a vector maps the same way
as a position and the map is its own inverse.

No ROS imports (numpy in, numpy out). The MoorDyn input file lives in a per-instance temporary
directory (with MoorDyn's ``.out`` file) that ``close()`` removes.
"""

from __future__ import annotations

import contextlib
import math
import os
import shutil
import sys
import tempfile
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any, ClassVar, Protocol

import cmoordyn
import moordyn
import numpy as np
from rov_msgs_py.param_schema import Section, param

from rov_sim import plant_jit

__all__ = [
    "TIME_SCHEMES",
    "EnvironmentLike",
    "Tether",
    "TetherParams",
    "WaterKinematics",
    "moordyn_to_ned",
    "ned_to_moordyn",
    "still_water",
]

# MoorDyn-C integrators usable for this explicit, non-stiff-solver set-up (MoorDyn docs,
# "time schemes"); implicit ones are excluded because they iterate and cost more per step here.
TIME_SCHEMES: tuple[str, ...] = ("Euler", "Heun", "RK2", "RK4", "AB2", "AB3", "AB4")

# (points_ned (n,3), t_s) -> (velocity_ned (n,3), acceleration_ned (n,3)): current + waves.
WaterKinematics = Callable[[np.ndarray, float], tuple[np.ndarray, np.ndarray]]

# x = N, y = -E, z = -D: diagonal, orthogonal, det = +1, and its own inverse.
_NED_TO_MD = np.array([1.0, -1.0, -1.0])


class EnvironmentLike(Protocol):
    """What the tether needs from ``rov_sim.environment.EnvironmentParams``."""

    gravity_m_s2: float
    rho_kg_m3: float
    water_depth_m: float


@dataclass(frozen=True)
class _DefaultEnvironment:
    gravity_m_s2: float = 9.82  # Tab. III
    rho_kg_m3: float = 1000.0  # Tab. III
    water_depth_m: float = 50.0  # Tab. II


def ned_to_moordyn(v_ned: np.ndarray) -> np.ndarray:
    """Position or vector(s) (..., 3) from map_ned to MoorDyn's z-up frame (x=N, y=-E, z=-D)."""
    return np.asarray(v_ned, dtype=float) * _NED_TO_MD


def moordyn_to_ned(v_md: np.ndarray) -> np.ndarray:
    """Inverse of :func:`ned_to_moordyn` (the map is an involution)."""
    return np.asarray(v_md, dtype=float) * _NED_TO_MD


def still_water(points_ned: np.ndarray, t_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Water kinematics of a calm, current-free sea (zero velocity and acceleration)."""
    del t_s
    z = np.zeros_like(np.asarray(points_ned, dtype=float))
    return z, z.copy()


@dataclass(frozen=True)
class TetherParams(Section):
    """Tether section of a scenario: Tab. II constants plus the solver's fidelity settings.

    Fidelity defaults come from ``scripts/tether_convergence.py`` (table in docs/model_tether.md).
    """

    SECTION: ClassVar[str] = "tether"
    enabled: bool = param(True, "tether on/off")
    length_m: float = param(35.0, "unstretched length (Tab. II)", "m", gt=0)
    diameter_m: float = param(0.033, "diameter d_tet (Tab. II)", "m", gt=0, le=1)
    # Tab. II m_tet read as SUBMERGED mass per metre (docs/decisions.md, tether): a 0.033 m
    # cable of 0.043 kg/m dry mass would be ~20x lighter than the water it displaces.
    submerged_mass_per_m_kg: float = param(
        0.043, "submerged mass per metre m_tet (Tab. II, read as submerged)", "kg/m"
    )
    youngs_modulus_pa: float = param(6.4e10, "Young's modulus E_tet (Tab. II)", "Pa", gt=0)
    normal_drag_coefficient: float = param(
        1.2, "normal drag coefficient C_dn (Tab. II; MoorDyn Cd on d l)", ge=0, le=10
    )
    tangential_drag_coefficient: float = param(
        0.01, "tangential drag coefficient C_dt (Tab. II; MoorDyn CdAx on pi d l)", ge=0, le=10
    )
    damping_n_s_m: float = param(
        100.0, "internal damping C_tet (Tab. II); per-segment BA = C_tet l_seg", "N s/m", ge=0
    )
    # Not in the paper: potential-flow value of a circular cylinder moving normal to its axis
    # (DNV-RP-C205 Tab. D-1, Ca = 1.0); axial added mass of a smooth slender cable is negligible.
    normal_added_mass_coefficient: float = param(
        1.0, "normal added-mass coefficient (DNV-RP-C205 Tab. D-1)", ge=0, le=10
    )
    tangential_added_mass_coefficient: float = param(
        0.0, "tangential added-mass coefficient", ge=0, le=10
    )
    topside_ned_m: tuple[float, float, float] = param(
        (-20.0, 0.0, 0.0), "fixed topside end [N, E, D] (at the surface)", "m", length=3
    )
    # Fidelity settings (not in the paper), see docs/model_tether.md.
    n_segments: int = param(8, "number of lumped-mass segments", ge=1, le=500)
    moordyn_step_s: float = param(1.0e-3, "upper bound of MoorDyn's step dtM", "s", gt=0, le=0.1)
    # Cap on dtM / (shortest axial natural period); the smaller step is used. Measured at full
    # EA: RK4 is accurate up to about 0.25 and inflates the snap peaks from 0.28 on; RK2 (no
    # stability on the imaginary axis, only the weak axial damper) needs <= 0.035
    # (docs/model_tether.md). The default 0.18 is for RK4: lower it with RK2.
    cfl: float = param(0.18, "cap on dtM / shortest axial natural period", gt=0, le=10)
    ea_scale: float = param(1.0, "axial softening factor on EA (1 = Tab. II stiffness)", gt=0, le=1)
    time_scheme: str = param("RK4", "MoorDyn time scheme", choices=TIME_SCHEMES)
    ic_max_time_s: float = param(
        60.0, "MoorDyn TmaxIC of the dynamic-relaxation initial condition", "s", gt=0, le=3600
    )
    ic_threshold: float = param(1.0e-3, "MoorDyn threshIC (relative tension change)", gt=0, le=1)
    spinup_s: float = param(
        20.0, "vehicle held, water frozen at t0, before the first step", "s", ge=0, le=3600
    )
    # How often the wave + current kinematics at the nodes are re-evaluated (held in between; 0 =
    # every step). The shortest wave period in the spectrum band is ~1.7 s, so 1/15 s still
    # samples it 25 times, and the node query is the plant's largest single cost
    # (docs/model_tether.md, scripts/bench_plant.py).
    water_kinematics_period_s: float = param(
        1.0 / 15.0, "period of the node water-kinematics update (0 = every step)", "s", ge=0, le=1
    )

    def check(self) -> None:
        if self.topside_ned_m[2] < 0.0:
            raise ValueError(
                f"tether.topside_ned_m = {list(self.topside_ned_m)}: D must be >= 0 "
                "(at or below the surface)"
            )

    # Derived line properties (MoorDyn LINE TYPES columns).
    def area_m2(self) -> float:
        return math.pi * self.diameter_m**2 / 4.0

    def dry_mass_per_m_kg(self, rho_kg_m3: float) -> float:
        """MoorDyn's Mass/m is the dry mass: submerged mass plus displaced water (Archimedes)."""
        return self.submerged_mass_per_m_kg + rho_kg_m3 * self.area_m2()

    def axial_stiffness_n(self) -> float:
        """EA used in MoorDyn: E_tet * pi d^2 / 4 (Tab. II), times the fidelity factor ea_scale."""
        return self.youngs_modulus_pa * self.area_m2() * self.ea_scale

    def segment_length_m(self) -> float:
        return self.length_m / self.n_segments

    def axial_period_s(self, rho_kg_m3: float) -> float:
        """Axial natural period of one segment, 2 pi l sqrt(m / EA) with m the dry mass per metre:
        the period MoorDyn-C uses for its CFL number (checked against its log output)."""
        m = self.dry_mass_per_m_kg(rho_kg_m3)
        return 2.0 * math.pi * self.segment_length_m() * math.sqrt(m / self.axial_stiffness_n())

    def integration_step_s(self, rho_kg_m3: float) -> float:
        """MoorDyn step actually used: dtM capped by the CFL limit (MoorDyn-C 2.7.2 itself only
        reports the CFL of a given dtM, it does not cap it)."""
        return min(self.moordyn_step_s, self.cfl * self.axial_period_s(rho_kg_m3))

    def internal_damping_n_s(self) -> float:
        """MoorDyn BA (N s): its damping force is BA * strain rate = (BA / l_seg) * d(l_seg)/dt,
        so BA = C_tet * l_seg makes every segment a dashpot of C_tet N s/m, as in [26]."""
        return self.damping_n_s_m * self.segment_length_m()


@contextlib.contextmanager
def _silenced_stdio() -> Iterator[None]:
    """MoorDyn prints its banner from Create() before any verbosity can be set: drop C-level
    stdout/stderr for the duration (file-descriptor redirect, so it also catches printf)."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        yield
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, devnull):
            os.close(fd)


def _f(x: float) -> str:
    """Shortest round-trip text of a float (numpy scalars' repr is not a number in numpy 2)."""
    return repr(float(x))


def _input_file_text(p: TetherParams, env: EnvironmentLike, attachment_md: np.ndarray) -> str:
    top = ned_to_moordyn(np.asarray(p.topside_ned_m, dtype=float))
    rho = env.rho_kg_m3
    return "\n".join(
        [
            "--------------------- MoorDyn Input File ------------------------------------",
            "ROV tether generated by rov_sim.tether (x = N, y = -E, z = -D)",
            "---------------------- LINE TYPES ------------------------------------------",
            "TypeName Diam Mass/m EA BA/-zeta EI Cd Ca CdAx CaAx",
            "(name) (m) (kg/m) (N) (N-s/-) (N-m^2) (-) (-) (-) (-)",
            f"tether {_f(p.diameter_m)} {_f(p.dry_mass_per_m_kg(rho))} {_f(p.axial_stiffness_n())} "
            f"{_f(p.internal_damping_n_s())} 0.0 {_f(p.normal_drag_coefficient)} "
            f"{_f(p.normal_added_mass_coefficient)} {_f(p.tangential_drag_coefficient)} "
            f"{_f(p.tangential_added_mass_coefficient)}",
            "---------------------- POINTS ----------------------------------------------",
            "ID Attachment X Y Z Mass Volume CdA Ca",
            "(#) (word/ID) (m) (m) (m) (kg) (m^3) (m^2) (-)",
            f"1 Fixed {_f(top[0])} {_f(top[1])} {_f(top[2])} 0 0 0 0",
            f"2 Coupled {' '.join(_f(c) for c in attachment_md)} 0 0 0 0",
            "---------------------- LINES -----------------------------------------------",
            "ID LineType AttachA AttachB UnstrLen NumSegs LineOutputs",
            "(#) (name) (ID) (ID) (m) (-) (-)",
            f"1 tether 1 2 {_f(p.length_m)} {p.n_segments:d} -",
            "---------------------- OPTIONS ---------------------------------------------",
            "0 writeLog",
            f"{_f(p.integration_step_s(rho))} dtM",
            f"{p.time_scheme} tScheme",
            f"{_f(env.gravity_m_s2)} g",
            f"{_f(rho)} rho",
            f"{_f(env.water_depth_m)} WtrDpth",
            "1 WaveKin",
            "0 Currents",
            # The stationary IC solver of MoorDyn-C stops at a slack, partly compressed guess for
            # this hanging tether (measured); dynamic relaxation converges to the catenary.
            "1 ICgenDynamic",
            f"{_f(p.ic_max_time_s)} TmaxIC",
            f"{_f(p.ic_threshold)} threshIC",
            "1 disableOutput",
            "1 disableOutTime",
            "---------------------- OUTPUTS ---------------------------------------------",
            "---------------------- need this line --------------------------------------",
            "",
        ]
    )


class Tether:
    """MoorDyn tether whose vehicle end follows the plant; returns the force on the vehicle."""

    def __init__(
        self,
        params: TetherParams,
        env: EnvironmentLike | None,
        attachment_ned_m: np.ndarray,
        water_kinematics: WaterKinematics | None = None,
        *,
        t0_s: float = 0.0,
    ) -> None:
        self.params = params
        self.env: EnvironmentLike = env if env is not None else _DefaultEnvironment()
        self._kin: WaterKinematics = (
            water_kinematics if water_kinematics is not None else still_water
        )
        self._system: Any = None
        self._kin_t_s: float | None = None  # time of the last node-kinematics evaluation
        self._dir = tempfile.mkdtemp(prefix="rov_tether_")
        try:
            self._open(np.asarray(attachment_ned_m, dtype=float).reshape(3), float(t0_s))
        except BaseException:
            self.close()
            raise

    def _open(self, attachment_ned: np.ndarray, t0_s: float) -> None:
        if not np.all(np.isfinite(attachment_ned)):
            raise ValueError(f"attachment_ned_m = {attachment_ned!r}: must be finite")
        path = os.path.join(self._dir, "tether.txt")
        x_md = ned_to_moordyn(attachment_ned)
        with open(path, "w", encoding="ascii") as fh:
            fh.write(_input_file_text(self.params, self.env, x_md))
        zero = [0.0, 0.0, 0.0]
        with _silenced_stdio():
            self._system = moordyn.Create(path)
            moordyn.SetVerbosity(self._system, moordyn.LEVEL_NONE)
            _check(moordyn.Init(self._system, x_md.tolist(), zero), "Init")
            _check(moordyn.ExternalWaveKinInit(self._system), "ExternalWaveKinInit")
        self._line = moordyn.GetLine(self._system, 1)
        self._n_nodes = self.params.n_segments + 1
        self._force_ned = np.zeros(3)
        # Spin-up: the IC is a still-water equilibrium; let current (and the wave state at t0)
        # load the line before the plant starts, vehicle end held at its initial position.
        n_spin = math.ceil(self.params.spinup_s / 0.05 - 1e-9)
        if n_spin > 0:
            frozen = self._kin

            def held(pts: np.ndarray, _t: float) -> tuple[np.ndarray, np.ndarray]:
                return frozen(pts, t0_s)

            for k in range(n_spin):
                t_k = t0_s - (n_spin - k) * 0.05
                self._set_kinematics(t_k, held)
                raw = cmoordyn.step(self._system, x_md.tolist(), zero, t_k, 0.05)
            self._force_ned = moordyn_to_ned(np.asarray(raw, dtype=float))
        else:
            self._force_ned = moordyn_to_ned(
                np.asarray(moordyn.GetPointForce(moordyn.GetPoint(self._system, 2)), dtype=float)
            )

    # -- stepping ------------------------------------------------------------------------------
    def _set_kinematics(self, t_s: float, kin: WaterKinematics) -> None:
        # Once per water update (15 Hz): the frame maps as one product each on the array
        # (moordyn_to_ned / ned_to_moordyn's products, without their asarray calls).
        coords = np.array(cmoordyn.ext_wave_coords(self._system), dtype=float).reshape(-1, 3)
        coords *= _NED_TO_MD  # moordyn_to_ned
        vel_ned, acc_ned = kin(coords, t_s)
        shape = coords.shape
        vel_md = np.multiply(np.asarray(vel_ned, dtype=float).reshape(shape), _NED_TO_MD)
        acc_md = np.multiply(np.asarray(acc_ned, dtype=float).reshape(shape), _NED_TO_MD)
        _check(
            cmoordyn.ext_wave_set(
                self._system, vel_md.ravel().tolist(), acc_md.ravel().tolist(), t_s
            ),
            "ExternalWaveKinSet",
        )

    def step(
        self,
        attachment_pos_ned: np.ndarray,
        attachment_vel_ned: np.ndarray,
        t_s: float,
        dt_s: float,
    ) -> np.ndarray:
        """Advance the tether over [t_s, t_s + dt_s] and return the force ON the vehicle (N, NED).

        MoorDyn moves the coupled end from ``attachment_pos_ned`` at constant
        ``attachment_vel_ned`` over the interval; the water kinematics are evaluated once at the
        node positions at t_s and held (zero-order hold), re-evaluated only once
        ``water_kinematics_period_s`` has passed. The returned force is the one at t_s + dt_s.
        """
        if self._system is None:
            raise RuntimeError("Tether.step() after close()")
        if not dt_s > 0.0:
            raise ValueError(f"dt_s = {dt_s!r}: must be > 0")
        # x = N, y = -E, z = -D on plain floats (the same products as ned_to_moordyn).
        pn, pe, pd = np.asarray(attachment_pos_ned, dtype=float).reshape(3).tolist()
        vn, ve, vd = np.asarray(attachment_vel_ned, dtype=float).reshape(3).tolist()
        self.refresh_kinematics(t_s)
        fx, fy, fz = cmoordyn.step(
            self._system, [pn, -pe, -pd], [vn, -ve, -vd], float(t_s), float(dt_s)
        )
        force = np.array((fx, -fy, -fz))
        if not (math.isfinite(fx) and math.isfinite(fy) and math.isfinite(fz)):
            raise FloatingPointError(
                f"MoorDyn returned a non-finite tether force at t = {t_s} s: reduce "
                "tether.moordyn_step_s or tether.cfl"
            )
        self._force_ned = force
        return force.copy()

    def kinematics_due(self, t_s: float) -> bool:
        """Whether a step starting at t_s re-evaluates the node water kinematics first (once
        ``water_kinematics_period_s`` has passed since the last evaluation)."""
        period = self.params.water_kinematics_period_s
        return self._kin_t_s is None or t_s - self._kin_t_s >= period - 1e-9

    def refresh_kinematics(self, t_s: float) -> None:
        """What :meth:`step` does first: the node water kinematics at t_s, if due."""
        if self.kinematics_due(t_s):
            self._set_kinematics(float(t_s), self._kin)
            self._kin_t_s = float(t_s)

    # -- stepping outside step() (rov_sim.plant_jit) -------------------------------------------
    def moordyn_addresses(self) -> np.ndarray | None:
        """[address of MoorDyn_Step, the system's handle] (int64) for a compiled caller that
        steps this tether itself (rov_sim.plant_jit.advance), or None where that is not
        possible; the caller then reports the new force through :meth:`stepped_outside`."""
        if self._system is None:
            return None
        fn = plant_jit.moordyn_step_address()
        if fn is None:
            return None
        return np.array([fn, plant_jit.moordyn_system_address(self._system)], dtype=np.int64)

    def stepped_outside(self, force_ned: np.ndarray) -> None:
        """MoorDyn was advanced by a compiled caller (after :meth:`refresh_kinematics`, as
        :meth:`step` does it); ``force_ned`` is its last force on the vehicle."""
        self._force_ned = np.array(force_ned, dtype=float)

    # -- outputs -------------------------------------------------------------------------------
    @property
    def force_on_vehicle_ned(self) -> np.ndarray:
        """Last force of the tether on the vehicle (N, NED)."""
        return self._force_ned.copy()

    def node_positions_ned(self) -> np.ndarray:
        """(n_segments + 1, 3) node positions, topside end first, vehicle end last."""
        if self._system is None:
            raise RuntimeError("Tether.node_positions_ned() after close()")
        pos = [cmoordyn.line_get_node_pos(self._line, i) for i in range(self._n_nodes)]
        return moordyn_to_ned(np.asarray(pos, dtype=float))

    def vehicle_end_tension_n(self) -> float:
        """Axial tension of the last segment at the vehicle end (N); excludes the end node's own
        weight and drag, which are part of ``force_on_vehicle_ned``."""
        if self._system is None:
            raise RuntimeError("Tether.vehicle_end_tension_n() after close()")
        return float(cmoordyn.line_get_fairlead_tension(self._line))

    @property
    def moordyn_step_s(self) -> float:
        """Internal MoorDyn step actually used (min of dtM and the CFL-limited step)."""
        return float(cmoordyn.get_dt(self._system))

    # -- lifetime ------------------------------------------------------------------------------
    def close(self) -> None:
        if self._system is not None:
            with _silenced_stdio():
                moordyn.Close(self._system)
            self._system = None
        if self._dir is not None:
            shutil.rmtree(self._dir, ignore_errors=True)
            self._dir = None

    def __enter__(self) -> Tether:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        with contextlib.suppress(Exception):
            self.close()


def _check(code: int, what: str) -> None:
    if code != moordyn.ERRCODE_SUCCESS:
        raise RuntimeError(f"MoorDyn {what} failed with error code {code}")
