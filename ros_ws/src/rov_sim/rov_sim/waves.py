"""Short-crested irregular sea: JONSWAP spectrum, cos^(2s) spreading, Airy finite-depth kinematics.

The paper (Assumption 5, Section II) models the waves as directional short-crested waves from a
JONSWAP spectrum with the Tab. II constants (gamma = 3.3, d = 50 m, main direction zeta =
-0.7854 rad, spreading exponent c = 2), Hs = 1.8 m and Tp = 6.75 s (Section V); docs/decisions.md
D11 fixes
the remaining choices. The sea is a finite sum of regular linear (Airy) components,

    eta_w(N, E, t) = sum_ij a_ij cos(k_i (N cos(beta_j) + E sin(beta_j)) - omega_i t + phi_ij),

with a_ij^2 / 2 the variance of the spectrum in frequency bin i and direction bin j (Fossen 2021
section 10.2; DNV-RP-C205 (2021) section 3.5), phases phi_ij uniform on [0, 2 pi) and omega_i drawn
uniformly inside its bin, both from ``numpy.random.default_rng(seed)``.

Conventions (NED world frame ``map_ned``, docs/decisions.md, frames):
- beta is the direction the waves propagate TOWARD, from North, clockwise positive (toward East).
- D is positive down; the mean free surface is D = 0 and the sea bed is D = depth_m. The vertical
  velocity/acceleration returned are the D components, i.e. minus the usual z-up Airy values.
- Points above the mean surface (D < 0) are evaluated at D = 0 (no Wheeler stretching) and points
  below the sea bed at D = depth_m: linear theory is only defined on 0 <= D <= d.

Numpy in, numpy out: no ROS imports here.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, ClassVar

import numpy as np
from rov_msgs_py.param_schema import Section, param
from scipy import integrate, special

from rov_sim import wave_kernel

__all__ = [
    "WaveField",
    "WaveParams",
    "jonswap_spectrum",
    "spreading_function",
    "wave_number",
]

_TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class WaveParams(Section):
    """The ``waves`` section of a scenario (docs/decisions.md, waves; Tab. II and Section V)."""

    SECTION: ClassVar[str] = "waves"
    enabled: bool = param(True, "waves on/off")
    hs_m: float = param(
        1.8, "significant wave height Hm0 = 4 sqrt(m0) (Section V)", "m", ge=0, le=30
    )
    tp_s: float = param(6.75, "peak period (Section V)", "s", gt=0, le=40)
    gamma: float = param(
        3.3, "JONSWAP peak enhancement (Tab. II; DNV-RP-C205 3.5.5: 1-7 typical)", ge=1, le=10
    )
    main_direction_rad: float = param(
        -0.7854, "main propagation direction zeta, toward, from North clockwise (Tab. II)", "rad",
        ge=-_TWO_PI, le=_TWO_PI,
    )  # fmt: skip
    spreading_s: float = param(2.0, "spreading exponent s of cos^(2s) (Tab. II)", gt=0, le=100)
    n_frequencies: int = param(40, "number of frequency components", ge=1, le=10000)
    n_directions: int = param(
        9, "number of directions (1: long-crested along the main direction)", ge=1, le=10000
    )
    # Discretised band as multiples of the peak frequency 2 pi / Tp: [0.5, 4] omega_p holds
    # 99.7 % of the gamma = 3.3 variance (Hs within 0.2 %), and the cut tail carries periods
    # below 1.7 s that have decayed to < 1e-3 of their surface amplitude 5 m down.
    omega_min_over_peak: float = param(
        0.5, "lower end of the discretised band / omega_p", gt=0, lt=1
    )
    omega_max_over_peak: float = param(
        4.0, "upper end of the discretised band / omega_p", gt=1, le=20
    )
    sigma_a: float = param(
        0.07, "JONSWAP peak width below omega_p (Hasselmann et al. 1973)", gt=0, le=1
    )
    sigma_b: float = param(0.09, "JONSWAP peak width above omega_p", gt=0, le=1)

    @property
    def peak_frequency_rad_s(self) -> float:
        """omega_p = 2 pi / Tp."""
        return _TWO_PI / self.tp_s


@lru_cache(maxsize=64)
def _jonswap_shape_integral(gamma: float, sigma_a: float, sigma_b: float) -> float:
    """I = int_0^inf x^-5 exp(-5/4 x^-4) gamma^r(x) dx with x = omega / omega_p.

    Normalising with the exact integral (not a sum over some frequency grid) makes S independent of
    where it is sampled; with gamma = 1 the integral is exactly 1/5 (substitute u = 5/4 x^-4).
    The split at x = 1 is where sigma switches, so both halves are smooth for quad.
    """

    def shape(x: float) -> float:
        sigma = sigma_a if x <= 1.0 else sigma_b
        peak = gamma ** math.exp(-((x - 1.0) ** 2) / (2 * sigma**2))
        return x**-5 * math.exp(-1.25 * x**-4) * peak

    # exp(-1.25 x^-4) < 1e-300 for x < 0.25: the lower limit loses nothing.
    low, _ = integrate.quad(shape, 0.25, 1.0, epsabs=0.0, epsrel=1e-13, limit=200)
    high, _ = integrate.quad(shape, 1.0, np.inf, epsabs=0.0, epsrel=1e-13, limit=200)
    return low + high


def jonswap_spectrum(
    omega: np.ndarray | float,
    hs_m: float,
    tp_s: float,
    gamma: float,
    sigma_a: float = 0.07,
    sigma_b: float = 0.09,
) -> np.ndarray:
    """JONSWAP wave spectrum S(omega) in m^2 s / rad, scaled so that 4 sqrt(m0) = Hs.

    Hasselmann et al. (1973) form, as in wavespectra's ``construct.frequency.jonswap`` and
    DNV-RP-C205 (2021) section 3.5.5 / Fossen (2021) section 10.2.1:
        S(omega) ~ omega^-5 exp(-5/4 (omega_p / omega)^4) gamma^exp(-(omega - omega_p)^2
                   / (2 sigma^2 omega_p^2)),   sigma = sigma_a (omega <= omega_p) else sigma_b,
    with the Phillips constant replaced by the factor that gives m0 = int_0^inf S = Hs^2 / 16.
    The shape is the same in f and omega (omega = 2 pi f, S(omega) = E(f) / (2 pi)).
    omega <= 0 gives 0.
    """
    w = np.asarray(omega, dtype=np.float64)
    if not (hs_m >= 0.0 and tp_s > 0.0 and gamma >= 1.0 and sigma_a > 0.0 and sigma_b > 0.0):
        raise ValueError(
            f"jonswap_spectrum(hs_m={hs_m}, tp_s={tp_s}, gamma={gamma}, sigma_a={sigma_a}, "
            f"sigma_b={sigma_b}): need hs_m >= 0, tp_s > 0, gamma >= 1, sigmas > 0"
        )
    omega_p = _TWO_PI / tp_s
    integral = _jonswap_shape_integral(float(gamma), float(sigma_a), float(sigma_b))
    positive = w > 0.0
    x = np.where(positive, w / omega_p, 1.0)
    sigma = np.where(x <= 1.0, sigma_a, sigma_b)
    shape = x**-5 * np.exp(-1.25 * x**-4) * gamma ** np.exp(-((x - 1.0) ** 2) / (2.0 * sigma**2))
    # m0 = int S domega = (Hs^2/16) when S = (Hs^2/16) shape(x) / (omega_p I), since domega =
    # omega_p dx.
    s = (hs_m**2 / 16.0) / (omega_p * integral) * shape
    return np.where(positive, s, 0.0)


def wave_number(omega: np.ndarray | float, depth_m: float, g: float) -> np.ndarray:
    """Wave number k (rad/m) of the finite-depth dispersion relation omega^2 = g k tanh(k d).

    DNV-RP-C205 (2021) section 3.2.2 / Fossen (2021) section 10.2. Solved for x = k d from
    x tanh(x) = omega^2 d / g by Newton's method started at Eckart's (1952) approximation
    x0 = y / sqrt(tanh(y)), y = omega^2 d / g (within 5 %), which converges to machine precision in
    at most six steps for every y. depth_m = inf gives the deep-water k = omega^2 / g.
    """
    w = np.asarray(omega, dtype=np.float64)
    if not (depth_m > 0.0 and g > 0.0):
        raise ValueError(f"wave_number(depth_m={depth_m}, g={g}): need depth_m > 0 and g > 0")
    k_deep = w * w / g
    if math.isinf(depth_m):
        return k_deep
    y = k_deep * depth_m
    safe_y = np.where(y > 0.0, y, 1.0)
    x = safe_y / np.sqrt(np.tanh(safe_y))
    for _ in range(50):
        t = np.tanh(x)
        # F(x) = x tanh x - y,  F'(x) = tanh x + x (1 - tanh^2 x); F' > 0, F convex: monotone.
        step = (x * t - safe_y) / (t + x * (1.0 - t * t))
        x = x - step
        if np.all(np.abs(step) <= 4.0 * np.finfo(np.float64).eps * x):
            break
    return np.where(y > 0.0, x / depth_m, 0.0)


def spreading_function(
    theta: np.ndarray | float, main_direction_rad: float, s: float
) -> np.ndarray:
    """cos^(2s) directional spreading D(theta) (1/rad), unit integral over |theta - theta0| < pi/2.

    Fossen (2021) section 10.2 (also DNV-RP-C205 (2021) section 3.5.8):
        D(psi) = 2^(2s-1) s! (s-1)! / (pi (2s-1)!) cos^(2s)(psi - psi0),  |psi - psi0| < pi / 2,
    with the factorials as gamma functions, n! = Gamma(n + 1), so that non-integer s works.
    The difference theta - theta0 is wrapped to (-pi, pi] first.
    """
    if not s > 0.0:
        raise ValueError(f"spreading_function(s={s}): need s > 0")
    th = np.asarray(theta, dtype=np.float64)
    delta = np.angle(np.exp(1j * (th - main_direction_rad)))
    log_norm = (
        (2.0 * s - 1.0) * math.log(2.0)
        + special.gammaln(s + 1.0)
        + special.gammaln(s)
        - math.log(math.pi)
        - special.gammaln(2.0 * s)
    )
    inside = np.abs(delta) < 0.5 * math.pi
    c = np.where(inside, np.cos(delta), 0.0)
    return np.where(inside, math.exp(log_norm) * c ** (2.0 * s), 0.0)


def _bin_integrals(func: Any, edges: np.ndarray, kink: float | None = None) -> np.ndarray:
    """Integral of func over each [edges[i], edges[i+1]] by adaptive quadrature (QUADPACK).

    ``kink`` is a point where func is not smooth (the JONSWAP sigma switch at omega_p); a bin
    that contains it is split there so quad sees smooth pieces.
    """
    out = np.empty(edges.size - 1)
    for i, (lo, hi) in enumerate(itertools.pairwise(edges)):
        pieces = [lo, kink, hi] if kink is not None and lo < kink < hi else [lo, hi]
        out[i] = sum(
            integrate.quad(lambda x: float(func(x)), a, b, epsabs=0.0, epsrel=1e-12, limit=100)[0]
            for a, b in itertools.pairwise(pieces)
        )
    return out


class WaveField:
    """A seeded realisation of the short-crested sea with Airy finite-depth kinematics.

    Everything that depends on neither time nor position (frequencies, wave numbers, directions,
    amplitudes, phases, depth-profile normalisation) is computed once here, so that
    ``kinematics`` costs a handful of vectorised numpy operations per call.

    Discretisation: n_frequencies equal-width bins on [omega_min, omega_max] (multiples of
    omega_p from the parameters), and n_directions equal-width bins spanning the support
    |beta - beta0| < pi/2 of the spreading function, each represented by its centre. Component
    (i, j) gets its own frequency drawn uniformly inside frequency bin i (so the record does not
    repeat after 2 pi / d_omega and components sharing a bin do not lock into one sinusoid at a
    point), and its own wave number from the dispersion relation. The variance
    of component (i, j) is the integral of S(omega) D(beta) over its bin (scipy quad per bin),
    a_ij = sqrt(2 int_bin S domega int_bin D dbeta): this equals the textbook
    sqrt(2 S(omega_i) d_omega D(beta_j) d_beta) to first order, but keeps the total variance equal
    to the band's m0 whatever frequency the random draw picks inside a bin.
    Random numbers: rng = default_rng(seed); first the (n_frequencies, n_directions) in-bin
    offsets, then the (n_frequencies, n_directions) phases.

    trig_precision: the phases are always formed and reduced to one cycle in float64; with
    "float32" (default) the sines, cosines, depth profiles and the final weighted sum run in
    float32, because numpy's float32 sin/cos are SIMD-vectorised while its float64 ones are scalar
    libm (about 6x faster per call with the paper's 360 components and 40 points). The kinematics
    then carry a relative error of a few 1e-6 of their magnitude (bounded in the tests), three
    orders below the sensor noise; "float64" gives the reference result.

    use_jit: with numba present (a pinned requirement), :meth:`point_kinematics` (the plant's
    query at the vehicle origin, twice per physics step) runs as one compiled loop
    (``rov_sim.wave_kernel``) instead of the numpy array form, several times cheaper because the
    numpy form is dominated by per-call overhead. The two agree to the rounding of the chosen
    precision, not to the bit (the order of the sum differs); ``use_jit=False`` keeps the numpy
    form (the reference of the tests). :meth:`kinematics` (many points: the tether's nodes)
    stays numpy, whose SIMD float32 sin/cos beat the compiled scalar loop there.
    """

    def __init__(
        self,
        params: WaveParams,
        depth_m: float,
        g: float,
        seed: int,
        *,
        trig_precision: str = "float32",
        use_jit: bool = True,
    ) -> None:
        if not (math.isfinite(depth_m) and depth_m > 0.0):
            raise ValueError(f"environment.water_depth_m = {depth_m!r}: must be finite and > 0")
        if not (math.isfinite(g) and g > 0.0):
            raise ValueError(f"environment.gravity_m_s2 = {g!r}: must be finite and > 0")
        if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
            raise ValueError(f"seed = {seed!r}: must be an integer >= 0")
        self.params = params
        self.depth_m = float(depth_m)
        self.g = float(g)
        self.seed = int(seed)

        p = params
        omega_p = p.peak_frequency_rad_s
        nf, nd = p.n_frequencies, p.n_directions
        rng = np.random.default_rng(self.seed)
        omega_edges = omega_p * np.linspace(p.omega_min_over_peak, p.omega_max_over_peak, nf + 1)
        d_omega = np.diff(omega_edges)
        # Every component gets its own frequency inside its bin: with one frequency shared by all
        # directions of a bin, those components add up at any fixed point to a single sinusoid of
        # random amplitude, and a 3 h record at one point then shows Hs off by up to +-15 % from
        # seed to seed (measured); distinct frequencies make the point statistics ergodic.
        omega = omega_edges[:-1, None] + d_omega[:, None] * rng.uniform(0.0, 1.0, (nf, nd))
        phases = rng.uniform(0.0, _TWO_PI, (nf, nd))

        def spectrum(w: np.ndarray) -> np.ndarray:
            return jonswap_spectrum(w, p.hs_m, p.tp_s, p.gamma, p.sigma_a, p.sigma_b)

        variance_f = _bin_integrals(spectrum, omega_edges, kink=omega_p)
        if nd == 1:
            beta = np.array([p.main_direction_rad])
            weight_d = np.ones(1)
        else:
            beta_edges = p.main_direction_rad + np.linspace(-0.5 * math.pi, 0.5 * math.pi, nd + 1)
            beta = 0.5 * (beta_edges[:-1] + beta_edges[1:])

            def spreading(b: np.ndarray) -> np.ndarray:
                return spreading_function(b, p.main_direction_rad, p.spreading_s)

            weight_d = _bin_integrals(spreading, beta_edges)
            # Renormalise the ~1e-12 quadrature residue so the sea keeps the band's m0 exactly.
            weight_d = weight_d / weight_d.sum()

        amplitude = np.sqrt(2.0 * variance_f[:, None] * weight_d[None, :])  # (nf, nd)

        # Flattened component arrays, length m = nf * nd, frequency-major (index i * nd + j).
        self.omega_rad_s = omega.ravel()
        self.k_rad_m = wave_number(self.omega_rad_s, self.depth_m, self.g)
        self.direction_rad = np.tile(beta, nf)
        self.amplitude_m = amplitude.ravel()
        self.phase_rad = phases.ravel()
        for arr in (
            self.omega_rad_s,
            self.k_rad_m,
            self.direction_rad,
            self.amplitude_m,
            self.phase_rad,
        ):
            arr.setflags(write=False)
        if trig_precision not in ("float32", "float64"):
            raise ValueError(f"trig_precision = {trig_precision!r}: must be 'float32' or 'float64'")
        self.trig_precision = trig_precision
        self._enabled = p.enabled and p.hs_m > 0.0
        m = nf * nd

        # Phases are carried in cycles: reducing x - rint(x) to [-1/2, 1/2] is exact in float64.
        cb, sb = np.cos(self.direction_rad), np.sin(self.direction_rad)
        self._k_ne_cyc = np.vstack((self.k_rad_m * cb, self.k_rad_m * sb)) / _TWO_PI  # (2, m)
        self._phase_cyc = self.phase_rad / _TWO_PI
        self._omega_cyc = self.omega_rad_s / _TWO_PI

        # cosh(k(d - D)) / sinh(kd) = (e^{-kD} + e^{-k(2d - D)}) / (1 - e^{-2kd}), and the same with
        # a minus for sinh: this form never overflows, unlike the textbook one once kd > ~700
        # (DNV-RP-C205 Table 3-1 rewritten); 1 / (1 - e^{-2kd}) goes into the weights.
        self._two_d = 2.0 * self.depth_m
        inv_norm = 1.0 / (-np.expm1(-2.0 * self.k_rad_m * self.depth_m))
        aw = self.amplitude_m * self.omega_rad_s * inv_norm
        aww = aw * self.omega_rad_s
        # One weight matrix maps the four products {e^{-kD}, e^{-k(2d-D)}} x {cos chi, sin chi} of
        # every component to [vN, vE, vD, aN, aE, aD]. cosh-type terms (horizontal) take both
        # exponentials with +, sinh-type terms (vertical) the second one with -; the NED sign flip
        # (w_D = -w_up, a_D = -a_up) is folded in as well.
        w = np.zeros((2, 2, m, 6))
        for i, sign in enumerate((1.0, -1.0)):
            w[i, 0, :, 0], w[i, 0, :, 1] = aw * cb, aw * sb  # cos: horizontal velocity
            w[i, 1, :, 3], w[i, 1, :, 4] = aww * cb, aww * sb  # sin: horizontal acceleration
            w[i, 0, :, 5] = sign * aww  # cos: a_D = -a_up = +a omega^2 sinh/sinh cos(chi)
            w[i, 1, :, 2] = -sign * aw  # sin: w_D = -w_up = -a omega sinh/sinh sin(chi)
        self._dtype = np.float32 if trig_precision == "float32" else np.float64
        self._weights = w.reshape(4 * m, 6).astype(self._dtype)
        self._weights_4 = self._weights.reshape(2, 2, m, 6)  # [exponential, trig, component, out]
        self._neg_k = (-self.k_rad_m).astype(self._dtype)
        self._two_pi_t = self._dtype(_TWO_PI)
        self._buffers: dict[int, tuple[np.ndarray, ...]] = {}
        self._jit_args: tuple[Any, ...] | None = None
        if use_jit and self._enabled and wave_kernel.AVAILABLE:
            rows = {
                "k_n_cyc": self._k_ne_cyc[0],
                "k_e_cyc": self._k_ne_cyc[1],
                "phase_cyc": self._phase_cyc,
                "omega_cyc": self._omega_cyc,
                "k_rad_m": self.k_rad_m,
                "exp_2kd": np.exp(-2.0 * self.k_rad_m * self.depth_m),
                "amp_v": aw,
                "cos_beta": cb,
                "sin_beta": sb,
                "omega_rad_s": self.omega_rad_s,
            }
            self._jit_args = (
                np.array([rows[name] for name in wave_kernel.COMPONENT_ROWS], dtype=np.float64),
                self.depth_m,
                trig_precision == "float32",
                np.zeros((2, m)),  # cos / sin(omega dt) for the last offset dt (wave_kernel)
                np.full(1, np.nan),  # that dt; NaN: none yet
            )
            # Compile (or load numba's on-disk cache) here rather than inside the first query.
            self._jit_point(np.zeros(3), np.zeros(1))

    @property
    def jit_sea(self) -> tuple[Any, ...] | None:
        """The arguments of ``wave_kernel.airy_point`` after the times (components, depth,
        precision flag, rotation cache), for a compiled caller; None without the kernel or
        with the sea switched off."""
        return self._jit_args

    def _jit_point(self, point: np.ndarray, times: np.ndarray) -> np.ndarray:
        """(k, 6) [v, a] at one point (3,) for times (k,) from the compiled sum (wave_kernel)."""
        out = np.empty((times.size, 6))
        wave_kernel.airy_point(point, times, *self._jit_args, out)
        return out

    @property
    def n_components(self) -> int:
        """Number of regular components m = n_frequencies * n_directions."""
        return int(self.amplitude_m.size)

    @property
    def variance_m2(self) -> float:
        """Variance of the synthesised elevation, sum a^2 / 2 (0 when disabled)."""
        return float(0.5 * np.sum(self.amplitude_m**2)) if self._enabled else 0.0

    def elevation(
        self, north: np.ndarray | float, east: np.ndarray | float, t: np.ndarray | float
    ) -> np.ndarray:
        """Free-surface elevation eta_w (m, positive UP, i.e. toward -D) at broadcast (N, E, t).

        eta_w = sum a cos(k (N cos beta + E sin beta) - omega t + phi) (Fossen 2021 section 10.2).
        Returns an array of the broadcast shape of the three inputs.
        """
        n_b, e_b, t_b = np.broadcast_arrays(
            np.asarray(north, dtype=np.float64),
            np.asarray(east, dtype=np.float64),
            np.asarray(t, dtype=np.float64),
        )
        shape = n_b.shape
        out = np.zeros(n_b.size, dtype=np.float64)
        if not self._enabled:
            return out.reshape(shape)
        n_f, e_f, t_f = n_b.ravel(), e_b.ravel(), t_b.ravel()
        # Chunks of rows keep the (rows, m) phase matrix to a few MB for long records.
        chunk = max(1, 2**19 // self.n_components)
        for start in range(0, out.size, chunk):
            sl = slice(start, start + chunk)
            cycles = (
                np.outer(n_f[sl], self._k_ne_cyc[0])
                + np.outer(e_f[sl], self._k_ne_cyc[1])
                - np.outer(t_f[sl], self._omega_cyc)
                + self._phase_cyc
            )
            cycles -= np.rint(cycles)
            out[sl] = np.cos(_TWO_PI * cycles) @ self.amplitude_m
        return out.reshape(shape)

    def kinematics(
        self, points_ned: np.ndarray, t_s: float | np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Wave particle velocity and acceleration (NED, m/s and m/s^2) at points (n, 3) at t_s.

        Airy finite-depth theory (DNV-RP-C205 (2021) Table 3-1; Fossen 2021 section 10.2), per
        component with chi = k (N cos beta + E sin beta) - omega t + phi and D clipped to [0, d]:
            horizontal speed  a omega cosh(k(d - D)) / sinh(kd) cos(chi), along (cos beta, sin beta)
            up velocity       a omega sinh(k(d - D)) / sinh(kd) sin(chi)  (= d eta_w / dt at D = 0)
            accelerations     their partial time derivatives (linear theory: no convective term).
        The D components returned are minus the up components. A (3,) input is one point and
        gives (1, 3) outputs. t_s is one time for all points or one time per point, shape (n,).
        """
        pts = np.asarray(points_ned, dtype=np.float64)
        if pts.ndim == 1:
            pts = pts.reshape(1, -1)
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise ValueError(f"points_ned has shape {np.shape(points_ned)}: must be (n, 3)")
        n = pts.shape[0]
        if not self._enabled:
            return np.zeros((n, 3)), np.zeros((n, 3))
        t = np.asarray(t_s, dtype=np.float64)
        if t.ndim == 0:
            time_cyc = self._phase_cyc - self._omega_cyc * float(t)
        elif t.shape == (n,):
            time_cyc = self._phase_cyc - t[:, None] * self._omega_cyc
        else:
            raise ValueError(f"t_s has shape {t.shape}: must be a scalar or ({n},)")
        # The tether's node query (15 Hz, the same n each time) writes into buffers kept per n:
        # the same ufuncs on arrays of the same shapes, strides and dtypes as fresh ones (so
        # the same float32 kernels and bits), without allocating five arrays a call.
        buf = self._buffers.get(n)
        if buf is None:
            buf = self._new_buffers(n)
        cycles, rint, chi, trig, arg, e, products, flat, out32 = buf
        np.matmul(pts[:, :2], self._k_ne_cyc, out=cycles)
        cycles += time_cyc
        cycles -= np.rint(cycles, out=rint)
        chi[...] = cycles  # astype(float32): the same round-to-nearest cast
        chi *= self._two_pi_t
        np.cos(chi, out=trig[:, 0, 0])
        np.sin(chi, out=trig[:, 0, 1])
        depth = np.minimum(np.maximum(pts[:, 2], 0.0), self.depth_m)  # np.clip, less dispatch
        arg[:, 0, 0] = depth
        arg[:, 1, 0] = self._two_d - depth
        np.multiply(arg, self._neg_k, out=e)
        np.exp(e, out=e)  # [e^{-kD}, e^{-k(2d - D)}], (n, 2, m)
        np.multiply(e[:, :, None, :], trig, out=products)  # (n, 2 exponentials, 2 trig, m)
        np.matmul(flat, self._weights, out=out32)
        out = out32.astype(np.float64)
        return out[:, :3], out[:, 3:]

    def _new_buffers(self, n: int) -> tuple[np.ndarray, ...]:
        """The work arrays of :meth:`kinematics` for n points (kept: a few per sea)."""
        dtype = self._dtype
        m = self._phase_cyc.size
        products = np.empty((n, 2, 2, m), dtype=dtype)
        buf = (
            np.empty((n, m)),  # cycles
            np.empty((n, m)),  # rint(cycles)
            np.empty((n, m), dtype=dtype),  # chi
            np.empty((n, 1, 2, m), dtype=dtype),  # trig
            np.empty((n, 2, 1), dtype=dtype),  # arg
            np.empty((n, 2, m), dtype=dtype),  # e
            products,
            products.reshape(n, 4 * m),  # a view: the product's rows
            np.empty((n, 6), dtype=dtype),  # out32
        )
        if len(self._buffers) < 8:
            self._buffers[n] = buf
        return buf

    def point_kinematics(
        self, point_ned: np.ndarray, times_s: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`kinematics` at ONE point (3,) for k times (k,): velocity and acceleration (k, 3).

        The same numbers as ``kinematics(np.tile(point, (k, 1)), times)`` up to float32 rounding,
        at about the cost of one call: the spatial phase and the two depth profiles are formed once
        for the point and folded into the weights, leaving one (k, 2m) trig block and one product
        with a (2m, 6) matrix. This is the plant's per-step query at the vehicle origin.
        """
        p = np.asarray(point_ned, dtype=np.float64).reshape(3)
        times = np.asarray(times_s, dtype=np.float64).reshape(-1)
        k = times.size
        if not self._enabled:
            return np.zeros((k, 3)), np.zeros((k, 3))
        if self._jit_args is not None:
            out = self._jit_point(np.ascontiguousarray(p), np.ascontiguousarray(times))
            return out[:, :3], out[:, 3:]
        dtype = self._dtype
        m = self._phase_cyc.size
        kne = self._k_ne_cyc
        space = p[0] * kne[0]
        space += p[1] * kne[1]
        space += self._phase_cyc
        cycles = space - times[:, None] * self._omega_cyc
        cycles -= np.rint(cycles)
        chi = cycles.astype(dtype)
        chi *= dtype(_TWO_PI)
        trig = np.empty((k, 2, m), dtype=dtype)
        np.cos(chi, out=trig[:, 0])
        np.sin(chi, out=trig[:, 1])
        depth = min(max(float(p[2]), 0.0), self.depth_m)
        arg = np.array([[depth], [self._two_d - depth]], dtype=dtype)
        e = np.exp(arg * self._neg_k)  # (2, m)
        # Depth profiles folded into the weights: W_p[trig, j] = sum_exp e[exp, j] W[exp, trig, j].
        w = self._weights_4
        w_p = e[0, None, :, None] * w[0]
        w_p += e[1, None, :, None] * w[1]
        out = (trig.reshape(k, 2 * m) @ w_p.reshape(2 * m, 6)).astype(np.float64)
        return out[:, :3], out[:, 3:]
