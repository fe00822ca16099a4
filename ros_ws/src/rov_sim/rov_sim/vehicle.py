"""ACOMAR rigid-body + hydrodynamic model (paper eq. (2), Tab. III/IV; Fossen 2021 ch. 3, 4, 6, 10).

The model is Fossen's relative-velocity form for a vehicle in a moving, accelerating fluid
(Fossen 2021, Sec. 10.3; DNV-RP-C205 Sec. 6.2, Morison's equation for a body small against the
wavelength, paper Assumption 5):

    M_RB nu_dot + C_RB(nu) nu + M_A nu_r_dot + C_A(nu_r) nu_r + D(nu_r) nu_r + g(eta)
        = tau + tau_FK,

    nu_r = nu - [R^T v_w; 0],
    nu_r_dot = nu_dot - [R^T a_w - S(omega) R^T v_w; 0]   (d/dt of R^T v_w seen in the body),
    tau_FK = [rho V R^T a_w; 0]                            (Froude-Krylov / pressure gradient),

with v_w, a_w the water velocity and acceleration (current + wave particle motion) in map_ned at
the body origin. Rearranged, M nu_dot = tau + F_hydro(eta, nu, v_w, a_w), where
`generalized_hydrodynamic_force` returns F_hydro. The added-mass term on the fluid acceleration plus
the Froude-Krylov term are Morison's inertia term (C_M = 1 + C_A); drag acts on the relative
velocity through D(nu_r) only, so the drag of the waves is not counted twice (docs/decisions.md
D11).

Modelling choices (docs/model_vehicle.md):
- Body origin at the centre of mass (Assumption 3): M_RB = diag(m, m, m, I_x, I_y, I_z).
- M_A diagonal (Assumption 2), Tab. III; the added inertia "133.94 kg" is read as kg m^2
  (docs/decisions.md D2).
- Drag per DOF f_i = (lin_i + quad_i |v_i| + cubic_i v_i^2) v_i on nu_r (Tab. IV). Every row of
  Tab. IV is quadratic plus linear; heave is 900.1 w|w| + 371.3 w (the cubic coefficient is kept
  for studies and is zero by default; docs/model_vehicle.md says why heave is not cubic).
- The wave field's rotational components (vorticity-free but spatially varying flow, i.e.
  the gradient over the hull) are neglected: the flow is evaluated at the origin only, so it
  produces no moment through Morison's inertia term; rotational relative velocity is omega.
- The water acceleration is the local particle acceleration the wave model returns; the convective
  term (nu . grad) v_w along the vehicle path is neglected (small for slow vehicles).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from rov_msgs_py.kinematics import cross, rotation_body_to_ned, skew
from rov_msgs_py.param_schema import Section, param

from rov_sim import vehicle_jit
from rov_sim.environment import EnvironmentParams

__all__ = ["InitialState", "VehicleModel", "VehicleParams"]


@dataclass(frozen=True)
class VehicleParams(Section):
    """The `vehicle` section: ACOMAR, Tab. III/IV (body origin at the COM, FSD axes)."""

    SECTION: ClassVar[str] = "vehicle"
    mass_kg: float = param(133.94, "rigid-body mass m (Tab. III)", "kg", gt=0)
    added_mass_kg: tuple[float, float, float] = param(
        (123.42, 123.42, 311.80), "added mass m_a in surge, sway, heave (Tab. III)", "kg",
        ge=0, length=3,
    )  # fmt: skip
    inertia_kg_m2: tuple[float, float, float] = param(
        (19.97, 20.53, 30.08), "moments of inertia I_xx, I_yy, I_zz (Tab. III)", "kg m^2",
        gt=0, length=3,
    )  # fmt: skip
    # Tab. III prints "133.94 kg": a copy of m; kept as kg m^2 and flagged (docs/decisions.md).
    added_inertia_kg_m2: tuple[float, float, float] = param(
        (133.94, 133.94, 133.94), "added inertia (Tab. III value, read as kg m^2)", "kg m^2",
        ge=0, length=3,
    )  # fmt: skip
    volume_m3: float = param(0.134, "displaced volume V (Tab. III)", "m^3", gt=0)
    cob_above_com_m: float = param(
        0.012, "centre of buoyancy above the centre of mass (Tab. III)", "m", ge=0
    )
    dimensions_m: tuple[float, float, float] = param(
        (0.46, 0.58, 0.38), "length, width, height L, W, H (Tab. III)", "m", gt=0, length=3
    )
    # Tab. IV (docs/decisions.md, drag): f_i = (lin_i + quad_i |v_i| + cubic_i v_i^2) v_i;
    # heave is 900.1 w|w| + 371.3 w, quadratic plus linear like every other row.
    damping_linear: tuple[float, ...] = param(
        (31.17, 31.17, 371.3, 0.0, 0.0, 0.0), "linear damping per DOF (Tab. IV)", "N s/m, N m s",
        ge=0, length=6,
    )  # fmt: skip
    damping_quadratic: tuple[float, ...] = param(
        (189.5, 189.5, 900.1, 237.9, 237.9, 237.9), "quadratic damping per DOF (Tab. IV)",
        "N s^2/m^2, N m s^2", ge=0, length=6,
    )  # fmt: skip
    damping_cubic: tuple[float, ...] = param(
        (0.0, 0.0, 0.0, 0.0, 0.0, 0.0), "cubic damping per DOF (zero: Tab. IV has none)",
        "N s^3/m^3",
        ge=0, length=6,
    )  # fmt: skip
    tether_attachment_body_m: tuple[float, float, float] = param(
        (-0.23, 0.0, -0.19), "tether attachment point in the body frame (rear top)", "m", length=3
    )


@dataclass(frozen=True)
class InitialState(Section):
    """The `initial` section: eta(0), nu(0) (paper Section V)."""

    SECTION: ClassVar[str] = "initial"
    eta: tuple[float, ...] = param(
        (-0.2, 0.0, 20.0, 0.0, 0.0, 0.0), "initial pose [N, E, D, phi, theta, psi]", "m, rad",
        length=6,
    )  # fmt: skip
    nu: tuple[float, ...] = param(
        (0.0, 0.0, 0.0, 0.0, 0.0, 0.0), "initial body velocity [u, v, w, p, q, r]", "m/s, rad/s",
        length=6,
    )  # fmt: skip

    def check(self) -> None:
        if not abs(self.eta[4]) < 0.5 * math.pi:
            raise ValueError(
                f"initial.eta = {list(self.eta)}: must have |theta| < pi/2 "
                "(Euler-angle singularity)"
            )


class VehicleModel:
    """M, C, D, g of paper eq. (2) and the hydrodynamic force in moving water.

    The public methods are the readable numpy form; `state_derivative` is the same model in scalar
    arithmetic for the integrator (a numpy call on a 3-vector costs about 1 us, the scalar
    expression a few tens of ns), and the tests hold the two equal to rounding.
    """

    def __init__(self, params: VehicleParams, env: EnvironmentParams) -> None:
        self.params = params
        self.env = env
        p = params
        m = p.mass_kg
        self.m_rb = np.diag([m, m, m, *p.inertia_kg_m2])  # origin at COM (Assumption 3)
        self.m_a = np.diag([*p.added_mass_kg, *p.added_inertia_kg_m2])  # Tab. III, diagonal
        self.M = self.m_rb + self.m_a
        self.M_inv = np.diag(1.0 / np.diag(self.M))
        self.weight_n = m * env.gravity_m_s2  # W = m g
        self.buoyancy_n = env.rho_kg_m3 * env.gravity_m_s2 * p.volume_m3  # B = rho g V
        self.r_b = np.array([0.0, 0.0, -p.cob_above_com_m])  # FSD: "above" is -z
        self._d_lin = np.array(p.damping_linear)
        self._d_quad = np.array(p.damping_quadratic)
        self._d_cub = np.array(p.damping_cubic)
        self._jit_params: np.ndarray | None = None
        # scalar copies for state_derivative
        self._m = m
        self._ix, self._iy, self._iz = p.inertia_kg_m2
        self._xu, self._yv, self._zw = p.added_mass_kg
        self._kp, self._mq, self._nr = p.added_inertia_kg_m2
        self._minv = tuple(1.0 / x for x in np.diag(self.M))
        self._dl = tuple(p.damping_linear)
        self._dq = tuple(p.damping_quadratic)
        self._dc = tuple(p.damping_cubic)
        self._rho_v = env.rho_kg_m3 * p.volume_m3
        self._zb_b = self.r_b[2] * self.buoyancy_n  # z_b B (z_g = 0: origin at COM)

    # ---------------------------------------------------------------- readable numpy form
    def coriolis_rigid_body(self, nu: np.ndarray) -> np.ndarray:
        """C_RB(nu), (6,6), at the COM: [[m S(w), 0], [0, -S(I_g w)]].

        Fossen 2021 Sec. 3.3, the parametrisation independent of the linear velocity (so that it
        also holds with nu_r for an irrotational current); skew-symmetric.
        """
        omega = nu[3:6]
        c = np.zeros((6, 6))
        c[:3, :3] = self.params.mass_kg * skew(omega)
        c[3:, 3:] = -skew(np.array(self.params.inertia_kg_m2) * omega)
        return c

    def coriolis_added_mass(self, nu_r: np.ndarray) -> np.ndarray:
        """C_A(nu_r), (6,6), diagonal M_A: [[0, -S(A11 v_r)], [-S(A11 v_r), -S(A22 w)]].

        Fossen 2021 Sec. 6.3 (C_A of a diagonal added-mass matrix); skew-symmetric, includes the
        Munk moment v_r x (A11 v_r).
        """
        a1 = np.array(self.params.added_mass_kg) * nu_r[:3]
        a2 = np.array(self.params.added_inertia_kg_m2) * nu_r[3:6]
        c = np.zeros((6, 6))
        c[:3, 3:] = -skew(a1)
        c[3:, :3] = -skew(a1)
        c[3:, 3:] = -skew(a2)
        return c

    def damping_force(self, nu_r: np.ndarray) -> np.ndarray:
        """D(nu_r) nu_r, (6,): f_i = (lin_i + quad_i |v_i| + cubic_i v_i^2) v_i (Tab. IV)"""
        return (self._d_lin + self._d_quad * np.abs(nu_r) + self._d_cub * nu_r**2) * nu_r

    def restoring_force(self, eta: np.ndarray) -> np.ndarray:
        """g(eta), (6,): W = m g, B = rho g V, r_g = 0, r_b = [0, 0, z_b] (Fossen 2021 eq. 4.6)."""
        phi, theta = float(eta[3]), float(eta[4])
        w_b = self.weight_n - self.buoyancy_n
        zb_b = self._zb_b
        sphi, cphi, sth, cth = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
        return np.array(
            [w_b * sth, -w_b * cth * sphi, -w_b * cth * cphi, -zb_b * cth * sphi, -zb_b * sth, 0.0]
        )

    def generalized_hydrodynamic_force(
        self,
        eta: np.ndarray,
        nu: np.ndarray,
        v_water_ned: np.ndarray,
        a_water_ned: np.ndarray,
    ) -> np.ndarray:
        """F_hydro, (6,): M nu_dot = tau_thrust + tau_tether + tau_jet + F_hydro (module doc)."""
        eta = np.asarray(eta, dtype=float)
        nu = np.asarray(nu, dtype=float)
        rt = rotation_body_to_ned(eta[3], eta[4], eta[5]).T
        vb = rt @ np.asarray(v_water_ned, dtype=float)
        ab = rt @ np.asarray(a_water_ned, dtype=float)
        nu_r = nu.copy()
        nu_r[:3] -= vb
        omega = nu[3:6]
        # d/dt (R^T v_w) in the rotating body frame (Fossen 2021 Sec. 10.3): R^T a_w - w x R^T v_w
        c_dot = np.zeros(6)
        c_dot[:3] = ab - cross(omega, vb)
        tau_fk = np.zeros(6)
        tau_fk[:3] = self._rho_v * ab  # Froude-Krylov (DNV-RP-C205 Sec. 6.2.3), no moment at origin
        return (
            -self.coriolis_rigid_body(nu) @ nu
            - self.coriolis_added_mass(nu_r) @ nu_r
            - self.damping_force(nu_r)
            - self.restoring_force(eta)
            + tau_fk
            + self.m_a @ c_dot
        )

    # ---------------------------------------------------------------- fast scalar form
    def state_derivative(
        self,
        x: list[float],
        vw: tuple[float, float, float],
        aw: tuple[float, float, float],
        tau: list[float],
    ) -> list[float]:
        """[eta_dot; nu_dot] for state x = [eta; nu], water velocity/acceleration vw/aw in NED
        and the total external body wrench tau (thrust + tether + jet).

        Identical model to J(eta) nu (eq. (1)) and M^-1 (tau + F_hydro) (eq. (2)); the one
        implementation is the scalar form in ``rov_sim.vehicle_jit`` (compiled with numba when it
        imports, the same arithmetic in Python otherwise).
        """
        if self._jit_params is None:
            self._jit_params = vehicle_jit.pack_params(self)
        out = vehicle_jit.state_derivative(
            np.asarray(x, dtype=np.float64),
            np.asarray(vw, dtype=np.float64),
            np.asarray(aw, dtype=np.float64),
            np.asarray(tau, dtype=np.float64),
            self._jit_params,
        )
        return [float(v) for v in out]
