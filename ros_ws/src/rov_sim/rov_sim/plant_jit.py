"""The plant's physics steps between two tether water updates as one compiled call (numba).

``rov_sim.plant.Plant._physics_step`` is about twenty Python operations around three compiled
calls and MoorDyn's step, four times per 15 Hz sample: the tether's rigid-body coupling
(``vehicle_jit.attachment_coupling``), MoorDyn advanced over the step (``MoorDyn_Step``, through
the ``cmoordyn`` wrapper), the jet and the vehicle's RK4 step in the sea
(``vehicle_jit.rk4_step_in_sea``). :func:`advance` runs those steps as one compiled loop: the
same compiled functions on the same numbers in the same order, and MoorDyn's own C function
``MoorDyn_Step`` of the library ``cmoordyn`` has loaded, called with the same doubles the
wrapper would pass (its arguments are converted from Python floats the same way). So a run
through :func:`advance` equals the per-step Python path bit for bit
(tests/test_plant_dynamics.py); what it saves is the Python around them (about a tenth of the
closed loop's time).

The tether's node water kinematics stay in Python (numpy's float32 kernels, whose rounding a
compiled loop would not reproduce): the plant updates them between calls, so one call covers
the steps up to the next update (four steps per sample with the paper's 15 Hz update).

numba is a pinned requirement; without it, or when MoorDyn's library cannot be found in the
process, the plant keeps its per-step path (:data:`AVAILABLE`, :func:`moordyn_step_address`).
"""

from __future__ import annotations

import ctypes
import glob
import math
import os
from functools import cache
from typing import Any

import numpy as np
from rov_msgs_py.jit import AVAILABLE, njit

from rov_sim import vehicle_jit

__all__ = [
    "AVAILABLE",
    "ERR_MOORDYN",
    "ERR_STATE",
    "ERR_TETHER_FORCE",
    "OK",
    "advance",
    "moordyn_step_address",
    "moordyn_system_address",
    "output_wrenches",
]

OK, ERR_STATE, ERR_MOORDYN, ERR_TETHER_FORCE = 0, 1, 2, 3

if AVAILABLE:  # pragma: no cover - whichever environment runs the tests
    from llvmlite import ir
    from numba.core import types
    from numba.extending import intrinsic

    @intrinsic
    def _moordyn_step(
        typingctx: Any,
        fn: Any,
        system: Any,
        x: Any,
        xd: Any,
        f: Any,
        t: Any,
        dt: Any,
    ) -> Any:
        """int MoorDyn_Step(MoorDyn system, const double* x, const double* xd, double* f,
        double* t, double* dt) (MoorDyn2.h), called through its address ``fn``; every
        argument is an address (an integer), so the compiled code holds no pointer of this
        process and numba can cache it."""
        args = (fn, system, x, xd, f, t, dt)
        if not all(isinstance(a, types.Integer) for a in args):
            return None
        sig = types.int32(*args)

        def codegen(context: Any, builder: Any, signature: Any, llargs: Any) -> Any:
            i8p = ir.IntType(8).as_pointer()
            dp = ir.DoubleType().as_pointer()
            fnty = ir.FunctionType(ir.IntType(32), [i8p, dp, dp, dp, dp, dp])
            callee = builder.inttoptr(llargs[0], fnty.as_pointer())
            ptrs = [builder.inttoptr(llargs[1], i8p)]
            ptrs += [builder.inttoptr(a, dp) for a in llargs[2:]]
            return builder.call(callee, ptrs)

        return sig, codegen

else:  # pragma: no cover

    def _moordyn_step(*_a: Any) -> int:
        raise RuntimeError("rov_sim.plant_jit.advance needs numba")


@cache
def moordyn_step_address() -> int | None:
    """The address of ``MoorDyn_Step`` in the MoorDyn library the ``cmoordyn`` extension has
    loaded (the same instance, so the same code and state), or None if it is not found."""
    try:
        import cmoordyn

        here = os.path.dirname(cmoordyn.__file__)
        for path in sorted(glob.glob(os.path.join(here, "moordyn.libs", "libmoordyn*"))):
            lib = ctypes.CDLL(path, mode=os.RTLD_NOLOAD | os.RTLD_NOW)
            return int(ctypes.cast(lib.MoorDyn_Step, ctypes.c_void_p).value or 0) or None
    except (ImportError, OSError, AttributeError):
        return None
    return None


def moordyn_system_address(capsule: Any) -> int:
    """The ``MoorDyn`` handle inside a ``moordyn.Create`` capsule."""
    get = ctypes.pythonapi.PyCapsule_GetPointer
    get.restype = ctypes.c_void_p
    get.argtypes = [ctypes.py_object, ctypes.c_char_p]
    return int(get(capsule, b"MoorDyn"))


@njit(cache=True)
def _jet_force(jet: np.ndarray, t: float) -> float:  # pragma: no cover - compiled
    """``rov_sim.jet.jet_force_n`` with jet = [enabled, force_n, on_time_s, ramp_s]."""
    if jet[0] == 0.0:
        return 0.0
    dt = t - jet[2]
    if dt < -1e-9:  # rov_sim.jet._SWITCH_TOLERANCE_S
        return 0.0
    if jet[3] > 0.0 and dt < jet[3]:
        return jet[1] * max(dt, 0.0) / jet[3]
    return jet[1]


@njit(cache=True)
def advance(
    x: np.ndarray,
    n_steps: int,
    n0: int,
    h: float,
    stage_tau: np.ndarray,
    tether_on: bool,
    r_att: np.ndarray,
    force_ned: np.ndarray,
    moordyn: np.ndarray,
    md_buffers: np.ndarray,
    jet: np.ndarray,
    water_start: np.ndarray,
    current_6: np.ndarray,
    sea: tuple,
    prm: np.ndarray,
    failed_step: np.ndarray,
) -> int:  # pragma: no cover - compiled
    """``n_steps`` physics steps of ``Plant._physics_step`` from physics step ``n0`` (t = n h).

    x (12,) and force_ned (3,) (the tether's force on the vehicle, NED, at the step's start)
    are advanced in place. stage_tau (n_steps, 3, 6): the body thrust at t, t + h/2, t + h of
    each step (the command, or the thruster model's response). moordyn (2,) int64: the
    addresses of MoorDyn_Step and of the system; md_buffers (11,): scratch for its x, xd, f,
    t, dt. jet: [enabled, force_n, on_time_s, ramp_s]. water_start (6,): the water at the first
    step's start if known, NaN otherwise (then every step evaluates it, as the Python path).
    Returns OK, or an error code with the failing step's index in failed_step[0]: ERR_STATE (x
    non-finite after it), ERR_MOORDYN (MoorDyn_Step's error), ERR_TETHER_FORCE (a non-finite
    force; x and force_ned are then those before that step).
    """
    hh = 0.5 * h
    tau = np.empty((3, 6))
    no_water = np.full(6, np.nan)
    fn, system = moordyn[0], moordyn[1]
    for i in range(n_steps):
        t = (n0 + i) * h
        for r in range(3):
            for c in range(6):
                tau[r, c] = stage_tau[i, r, c]
        if tether_on:
            # Explicit co-simulation (rov_sim.plant): the force at t_n, held over the step.
            coupling = vehicle_jit.attachment_coupling(x, r_att, force_ned)
            for r in range(3):
                for c in range(6):
                    tau[r, c] += coupling[c]
            # Tether.step: x = N, y = -E, z = -D for MoorDyn; its force back the same way.
            md_buffers[0], md_buffers[1], md_buffers[2] = coupling[6], -coupling[7], -coupling[8]
            md_buffers[3], md_buffers[4], md_buffers[5] = coupling[9], -coupling[10], -coupling[11]
            md_buffers[9], md_buffers[10] = t, h
            base = np.int64(md_buffers.ctypes.data)
            err = _moordyn_step(fn, system, base, base + 24, base + 48, base + 72, base + 80)
            if err != 0:
                failed_step[0] = i
                return ERR_MOORDYN
            fx, fy, fz = md_buffers[6], md_buffers[7], md_buffers[8]
            if not (math.isfinite(fx) and math.isfinite(fy) and math.isfinite(fz)):
                failed_step[0] = i
                return ERR_TETHER_FORCE
            force_ned[0], force_ned[1], force_ned[2] = fx, -fy, -fz
        if jet[0] != 0.0:
            tau[0, 0] -= _jet_force(jet, t)
            tau[1, 0] -= _jet_force(jet, t + hh)
            tau[2, 0] -= _jet_force(jet, t + h)
        start = water_start if i == 0 else no_water
        new = vehicle_jit.rk4_step_in_sea(x, start, t, h, current_6, sea, tau.ravel(), prm)
        total = 0.0
        for k in range(12):
            x[k] = new[k]
            total += new[k]
        if not math.isfinite(total):
            failed_step[0] = i
            return ERR_STATE
    return OK


@njit(cache=True)
def output_wrenches(
    x: np.ndarray,
    water: np.ndarray,
    current_ned: np.ndarray,
    m_diag: np.ndarray,
    prm: np.ndarray,
    tau: np.ndarray,
    tether_on: bool,
    r_att: np.ndarray,
    force_ned: np.ndarray,
    jet: np.ndarray,
    t: float,
) -> np.ndarray:  # pragma: no cover - compiled
    """``Plant.output``'s arithmetic in one call: rows nu_dot, and the disturbances total, waves,
    tether, current, jet (6, 6), the same operations in the same order as there."""
    forces = vehicle_jit.hydrodynamic_forces(x, water, current_ned, m_diag, prm)
    out = np.zeros((6, 6))
    if tether_on:
        coupling = vehicle_jit.attachment_coupling(x, r_att, force_ned)
        for i in range(6):
            out[3, i] = coupling[i]
    out[5, 0] = -_jet_force(jet, t)  # rov_sim.jet.jet_wrench_body
    for i in range(6):
        f_full, f_cur, f_calm = forces[0, i], forces[1, i], forces[2, i]
        nu_dot = (tau[i] + f_full + out[3, i] + out[5, i]) / m_diag[i]
        out[0, i] = nu_dot
        out[1, i] = m_diag[i] * nu_dot - f_calm - tau[i]
        out[2, i] = f_full - f_cur
        out[4, i] = f_cur - f_calm
    return out
