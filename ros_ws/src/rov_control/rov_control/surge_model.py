"""Control design model of the surge motion, paper eq. (5)-(6).

    x = [x1, x2] = [eta_1, nu_1]      (structure-relative surge position, surge velocity)
    x_dot = f(x) + g(x) (u + tau_dis)
    f(x) = [x2, -d(x2) x2 / m],  g(x) = [0, 1/m],  m = m_RB + m_a,x

The paper prints f and g as matrices; read as vector fields they are the above (eq. 6 with the
drag term of Tab. IV). d(x2) x2 = (d_lin + d_quad |x2|) x2 is the surge row of D(nu) nu with the
absolute values restored (docs/decisions.md D1; Fossen 2021 section 6.4, linear plus quadratic
damping).
The model assumes the vehicle faces the structure (psi = 0), so body surge = NED North = x1.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray
from rov_msgs_py.param_schema import Section, param

SECTION = "control.surge_model"


@dataclass(frozen=True)
class SurgeModelParams(Section):
    """m + m_a,x and the Tab. IV surge drag coefficients (paper Tab. III / IV): the controller's
    own model, configured apart from the plant's so that a study can mismatch them."""

    SECTION: ClassVar[str] = "control.surge_model"
    mass_kg: float = param(
        257.36, "surge mass m + m_a,x = 133.94 + 123.42 kg (Tab. III)", "kg", gt=0
    )
    drag_linear_n_s_m: float = param(31.17, "linear surge drag (Tab. IV)", "N s/m", ge=0)
    drag_quadratic_n_s2_m2: float = param(
        189.5, "quadratic surge drag (Tab. IV)", "N s^2/m^2", ge=0
    )


def drag_coefficient(params: SurgeModelParams, x2: ArrayLike) -> NDArray[np.float64] | float:
    """d(x2) = d_lin + d_quad |x2| [N s/m], so that the force is d(x2) x2 (docs/decisions.md D1)."""
    return params.drag_linear_n_s_m + params.drag_quadratic_n_s2_m2 * np.abs(x2)


def drag_force(params: SurgeModelParams, x2: ArrayLike) -> NDArray[np.float64] | float:
    """d(x2) x2 [N]: the drag force opposing the motion (Tab. IV surge row, sign restored)."""
    if type(x2) is float:
        # The same operations on a float (a few per sample in every controller): no arrays.
        return (params.drag_linear_n_s_m + params.drag_quadratic_n_s2_m2 * abs(x2)) * x2
    return drag_coefficient(params, x2) * np.asarray(x2, dtype=float)


def drag_force_derivative(params: SurgeModelParams, x2: ArrayLike) -> NDArray[np.float64] | float:
    """d/dx2 [d(x2) x2] = d_lin + 2 d_quad |x2|, needed by the Lie derivatives of the CBFs."""
    return params.drag_linear_n_s_m + 2.0 * params.drag_quadratic_n_s2_m2 * np.abs(x2)


def drift(params: SurgeModelParams, x: ArrayLike) -> NDArray[np.float64]:
    """f(x) of eq. (6): [x2, -d(x2) x2 / m]."""
    x = np.asarray(x, dtype=float)
    return np.array([x[1], -drag_force(params, x[1]) / params.mass_kg])


def input_vector(params: SurgeModelParams) -> NDArray[np.float64]:
    """g(x) of eq. (6): [0, 1/m] (state independent)."""
    return np.array([0.0, 1.0 / params.mass_kg])


def dynamics(
    params: SurgeModelParams, x: ArrayLike, u_n: float, tau_dis_n: float = 0.0
) -> NDArray[np.float64]:
    """x_dot of eq. (5) for a surge force u and disturbance tau_dis."""
    return drift(params, x) + input_vector(params) * (u_n + tau_dis_n)
