"""Lumped-mass tether between a fixed topside point and the vehicle (paper Section II-B, eq. 3).

The paper models the tether "using the lumped mass method, similar to [26], [27]" with the
constants of Tab. II and lets waves and current act on it. Here the standard lumped-mass cable
solver MoorDyn v2 (MoorDyn-C, Hall & Goupee 2015) does the work (DESIGN.md 6.13):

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
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import cmoordyn
import moordyn
import numpy as np

from rov_sim.scenario import reject_unknown_fields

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
    """What the tether needs from ``rov_sim.scenario.EnvironmentParams``."""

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


_FLOAT_LIMITS: dict[str, tuple[float, float, bool]] = {
    # name: (lower, upper, lower_inclusive)
    "length_m": (0.0, math.inf, False),
    "diameter_m": (0.0, 1.0, False),
    "submerged_mass_per_m_kg": (-math.inf, math.inf, True),
    "youngs_modulus_pa": (0.0, math.inf, False),
    "normal_drag_coefficient": (0.0, 10.0, True),
    "tangential_drag_coefficient": (0.0, 10.0, True),
    "damping_n_s_m": (0.0, math.inf, True),
    "normal_added_mass_coefficient": (0.0, 10.0, True),
    "tangential_added_mass_coefficient": (0.0, 10.0, True),
    "moordyn_step_s": (0.0, 0.1, False),
    "cfl": (0.0, 10.0, False),
    "ea_scale": (0.0, 1.0, False),
    "ic_max_time_s": (0.0, 3600.0, False),
    "ic_threshold": (0.0, 1.0, False),
    "spinup_s": (0.0, 3600.0, True),
    "water_kinematics_period_s": (0.0, 1.0, True),
}


@dataclass(frozen=True)
class TetherParams:
    """Tether section of a scenario: Tab. II constants plus the solver's fidelity settings.

    Fidelity defaults come from ``scripts/tether_convergence.py`` (table in docs/model_tether.md).
    """

    enabled: bool = True
    length_m: float = 35.0  # Tab. II
    diameter_m: float = 0.033  # Tab. II, d_tet
    # Tab. II m_tet read as SUBMERGED mass per metre (DESIGN.md 6.13): a 0.033 m cable of
    # 0.043 kg/m dry mass would be ~20x lighter than the water it displaces.
    submerged_mass_per_m_kg: float = 0.043
    youngs_modulus_pa: float = 6.4e10  # Tab. II, E_tet
    normal_drag_coefficient: float = 1.2  # Tab. II, C_dn (MoorDyn Cd, on d*l)
    tangential_drag_coefficient: float = 0.01  # Tab. II, C_dt (MoorDyn CdAx, on pi*d*l)
    damping_n_s_m: float = 100.0  # Tab. II, C_tet: per-segment axial damper, BA = C_tet * l_seg
    # Not in the paper: potential-flow value of a circular cylinder moving normal to its axis
    # (DNV-RP-C205 Tab. D-1, Ca = 1.0); axial added mass of a smooth slender cable is negligible.
    normal_added_mass_coefficient: float = 1.0
    tangential_added_mass_coefficient: float = 0.0
    topside_ned_m: tuple[float, float, float] = (-20.0, 0.0, 0.0)  # DESIGN.md 6.13, at the surface
    # Fidelity settings (not in the paper), see docs/model_tether.md.
    n_segments: int = 20
    moordyn_step_s: float = 2.0e-3  # MoorDyn dtM upper bound
    # Cap on dtM / (shortest axial natural period); the smaller step is used. Measured with RK2:
    # full EA is accurate at 0.035 and wrong at 0.05-0.07 (docs/model_tether.md).
    cfl: float = 0.03
    ea_scale: float = 1.0e-3  # axial softening factor on EA (1 = Tab. II stiffness)
    time_scheme: str = "RK2"
    ic_max_time_s: float = 60.0  # MoorDyn TmaxIC for the dynamic-relaxation initial condition
    ic_threshold: float = 1.0e-3  # MoorDyn threshIC (relative tension change)
    spinup_s: float = 20.0  # vehicle held, water kinematics frozen at t0, before the first step
    # How often the wave + current kinematics at the nodes are re-evaluated (held in between; 0 =
    # every step). The shortest wave period in the spectrum band is ~1.7 s, so 1/15 s still
    # samples it 25 times, and the node query is the plant's largest single cost
    # (docs/model_tether.md, scripts/bench_plant.py).
    water_kinematics_period_s: float = 1.0 / 15.0

    def __post_init__(self) -> None:
        if not isinstance(self.enabled, bool):
            raise ValueError(f"tether.enabled = {self.enabled!r}: must be true or false")
        for name, (lo, hi, lo_incl) in _FLOAT_LIMITS.items():
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ValueError(f"tether.{name} = {value!r}: must be a real number")
            ok_lo = value >= lo if lo_incl else value > lo
            if not (math.isfinite(value) and ok_lo and value <= hi):
                bracket = "[" if lo_incl else "("
                raise ValueError(f"tether.{name} = {value!r}: must be in {bracket}{lo}, {hi}]")
        if (
            isinstance(self.n_segments, bool)
            or not isinstance(self.n_segments, int)
            or not 1 <= self.n_segments <= 500
        ):
            raise ValueError(
                f"tether.n_segments = {self.n_segments!r}: must be an integer in [1, 500]"
            )
        if self.time_scheme not in TIME_SCHEMES:
            raise ValueError(
                f"tether.time_scheme = {self.time_scheme!r}: "
                f"must be one of {', '.join(TIME_SCHEMES)}"
            )
        top = self.topside_ned_m
        if len(top) != 3 or not all(
            isinstance(c, int | float) and not isinstance(c, bool) and math.isfinite(c) for c in top
        ):
            raise ValueError(f"tether.topside_ned_m = {top!r}: must be 3 finite numbers [N, E, D]")
        if top[2] < 0.0:
            raise ValueError(
                f"tether.topside_ned_m = {top!r}: D must be >= 0 (at or below the surface)"
            )

    @classmethod
    def from_dict(cls, d: Mapping[str, Any] | None) -> TetherParams:
        """Build from the ``tether`` section of a scenario; unknown keys are an error."""
        if d is None:
            return cls()
        reject_unknown_fields("tether", d, cls)
        kw: dict[str, Any] = {}
        for k, v in d.items():
            if k == "topside_ned_m":
                try:
                    v = tuple(float(c) for c in v)
                except (TypeError, ValueError) as exc:
                    raise ValueError(f"tether.topside_ned_m = {v!r}: must be 3 numbers") from exc
            elif k == "n_segments" and isinstance(v, float) and v.is_integer():
                v = int(v)
            elif k in _FLOAT_LIMITS and isinstance(v, int) and not isinstance(v, bool):
                v = float(v)
            elif k in _FLOAT_LIMITS and isinstance(v, str):
                # PyYAML (YAML 1.1) reads "6.4e10" (no exponent sign) as a string.
                with contextlib.suppress(ValueError):
                    v = float(v)
            kw[k] = v
        return cls(**kw)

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
        coords_md = np.asarray(cmoordyn.ext_wave_coords(self._system), dtype=float).reshape(-1, 3)
        vel_ned, acc_ned = kin(moordyn_to_ned(coords_md), t_s)
        vel_md = ned_to_moordyn(np.asarray(vel_ned, dtype=float).reshape(coords_md.shape))
        acc_md = ned_to_moordyn(np.asarray(acc_ned, dtype=float).reshape(coords_md.shape))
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
        x_md = ned_to_moordyn(np.asarray(attachment_pos_ned, dtype=float).reshape(3))
        v_md = ned_to_moordyn(np.asarray(attachment_vel_ned, dtype=float).reshape(3))
        period = self.params.water_kinematics_period_s
        if self._kin_t_s is None or t_s - self._kin_t_s >= period - 1e-9:
            self._set_kinematics(float(t_s), self._kin)
            self._kin_t_s = float(t_s)
        raw = cmoordyn.step(self._system, x_md.tolist(), v_md.tolist(), float(t_s), float(dt_s))
        force = moordyn_to_ned(np.asarray(raw, dtype=float))
        if not np.all(np.isfinite(force)):
            raise FloatingPointError(
                f"MoorDyn returned a non-finite tether force at t = {t_s} s: reduce "
                "tether.moordyn_step_s or tether.cfl"
            )
        self._force_ned = force
        return force.copy()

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
