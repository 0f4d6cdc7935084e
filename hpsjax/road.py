"""Road profiles: vertical road height as a function of travelled distance.

Every road is a small immutable pytree with two pure, jnp-compatible methods (they broadcast over arrays
and work under `jax.jit`, `jax.vmap` and `jax.grad`):

- ``height(s)``: road height z(s) in m at travelled distance s in m;
- ``slope(s)``: dz/ds (dimensionless), so that the vertical rate seen by a tyre at forward speed V is
  V dz/ds in m/s.

The random profiles (ISO 8608, the Belgian paving proxy, the correlated two-track profiles) are generated once,
with NumPy and a seeded `numpy.random.default_rng`, and returned as a `SampledProfile` that is interpolated
linearly. `sample_road` tabulates height and rate at the full and half steps an RK4 integrator needs.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import os
from collections.abc import Callable
from typing import Any, Protocol

import jax
import jax.numpy as jnp
import numpy as np

from hpsjax._checks import (
    as_numbers,
    check_allocation,
    check_choice,
    check_positive,
    check_range,
    check_seed,
    is_concrete,
    short_repr,
)

#: Reference spatial frequency of ISO 8608, cycles/m.
ISO8608_REFERENCE_WAVENUMBER = 0.1  # cycles/m

#: Geometric-mean displacement PSD G_d(n0) of each ISO 8608 class (ISO 8608:2016, Table 1), m^3.
#: The class limits are a factor 2 below and above these values (e.g. class C spans 128e-6 to 512e-6 m^3);
#: the upper limits are *not* the class values.
ISO8608_CLASS_PSD = {
    "A": 16e-6,
    "B": 64e-6,
    "C": 256e-6,
    "D": 1024e-6,
    "E": 4096e-6,
    "F": 16384e-6,
    "G": 65536e-6,
    "H": 262144e-6,
}  # m^3


class Road(Protocol):
    """Anything with a road height and slope as functions of travelled distance."""

    def height(self, s: jax.Array) -> jax.Array:
        """Road height z(s) in m at travelled distance s in m."""
        ...

    def slope(self, s: jax.Array) -> jax.Array:
        """Road slope dz/ds (dimensionless) at travelled distance s in m."""
        ...


def _as_distance(s: Any) -> jax.Array:
    return jnp.asarray(s, dtype=float)


def _register(cls: type, fields: tuple[str, ...]) -> type:
    """Register `cls` as a pytree whose leaves are `fields`.

    Unflattening bypasses `__init__`, so JAX's placeholder leaves never reach the validation.
    """

    def flatten(road: Any) -> tuple[tuple[Any, ...], None]:
        return tuple(getattr(road, name) for name in fields), None

    def unflatten(_: None, leaves: tuple[Any, ...]) -> Any:
        road = object.__new__(cls)
        for name, leaf in zip(fields, leaves, strict=True):
            object.__setattr__(road, name, leaf)
        return road

    jax.tree_util.register_pytree_node(cls, flatten, unflatten)
    return cls


@dataclasses.dataclass(frozen=True)
class Flat:
    """A perfectly flat road, z(s) = 0."""

    def height(self, s: jax.Array) -> jax.Array:
        """Road height, z(s) = 0 m."""
        return jnp.zeros_like(_as_distance(s))

    def slope(self, s: jax.Array) -> jax.Array:
        """Road slope, dz/ds = 0."""
        return jnp.zeros_like(_as_distance(s))


_register(Flat, ())


@dataclasses.dataclass(frozen=True)
class HalfCosineBump:
    """A single smooth bump (negative `height` gives a dip).

    z(s) = h/2 (1 − cos(2π (s − s0)/L))  for 0 <= s − s0 <= L, else 0,

    dz/ds = (π h/L) sin(2π (s − s0)/L) inside the bump, else 0. Height and slope are continuous.

    Args:
        height: peak height h in m (stored as `bump_height`).
        length: bump length L in m (> 0).
        start: distance s0 in m where the bump begins.
    """

    bump_height: float  # m, peak height h
    length: float  # m, bump length L
    start: float = 0.0  # m, distance s0 where the bump begins

    def __init__(self, height: float, length: float, start: float = 0.0):
        object.__setattr__(self, "bump_height", height)
        object.__setattr__(self, "length", length)
        object.__setattr__(self, "start", start)
        check_range("height", height, "m")
        check_positive("length", length, "m")
        check_range("start", start, "m")

    def _phase(self, s: jax.Array) -> tuple[jax.Array, jax.Array]:
        u = _as_distance(s) - self.start
        inside = (u >= 0.0) & (u <= self.length)
        return 2.0 * jnp.pi * u / self.length, inside

    def height(self, s: jax.Array) -> jax.Array:
        """Road height z(s) in m."""
        phase, inside = self._phase(s)
        return jnp.where(inside, 0.5 * self.bump_height * (1.0 - jnp.cos(phase)), 0.0)

    def slope(self, s: jax.Array) -> jax.Array:
        """Road slope dz/ds."""
        phase, inside = self._phase(s)
        return jnp.where(inside, jnp.pi * self.bump_height / self.length * jnp.sin(phase), 0.0)


_register(HalfCosineBump, ("bump_height", "length", "start"))


@dataclasses.dataclass(frozen=True)
class Sine:
    """A sinusoidal road starting at `start`.

    z(s) = A sin(2π (s − s0)/λ) for s >= s0, else 0;  dz/ds = (2π A/λ) cos(2π (s − s0)/λ) for s >= s0.

    The height is continuous at s0 (it starts from zero); the slope jumps there from 0 to 2π A/λ.
    """

    amplitude: float  # m, A
    wavelength: float  # m, λ
    start: float = 0.0  # m, s0

    def __post_init__(self) -> None:
        check_range("amplitude", self.amplitude, "m")
        check_positive("wavelength", self.wavelength, "m")
        check_range("start", self.start, "m")

    def height(self, s: jax.Array) -> jax.Array:
        """Road height z(s) in m."""
        u = _as_distance(s) - self.start
        return jnp.where(u >= 0.0, self.amplitude * jnp.sin(2.0 * jnp.pi * u / self.wavelength), 0.0)

    def slope(self, s: jax.Array) -> jax.Array:
        """Road slope dz/ds."""
        u = _as_distance(s) - self.start
        k = 2.0 * jnp.pi / self.wavelength
        return jnp.where(u >= 0.0, self.amplitude * k * jnp.cos(k * u), 0.0)


_register(Sine, ("amplitude", "wavelength", "start"))


@dataclasses.dataclass(frozen=True)
class Step:
    """A step of height h at distance s0: z(s) = h for s >= s0, else 0.

    The slope is returned as 0 everywhere: the Dirac delta h δ(s − s0) of the true derivative is not
    represented, so a model driven by `slope` (tyre velocity) sees only the height jump. Use a short
    `HalfCosineBump`-like ramp if the rate input matters.

    Args:
        height: step height h in m (stored as `step_height`).
        start: distance s0 in m of the step.
    """

    step_height: float  # m, step height h
    start: float = 0.0  # m, s0

    def __init__(self, height: float, start: float = 0.0):
        object.__setattr__(self, "step_height", height)
        object.__setattr__(self, "start", start)
        check_range("height", height, "m")
        check_range("start", start, "m")

    def height(self, s: jax.Array) -> jax.Array:
        """Road height z(s) in m."""
        return jnp.where(_as_distance(s) >= self.start, self.step_height, 0.0)

    def slope(self, s: jax.Array) -> jax.Array:
        """Road slope, 0 (the delta at the step is not represented)."""
        return jnp.zeros_like(_as_distance(s))


_register(Step, ("step_height", "start"))


@dataclasses.dataclass(frozen=True, eq=False)
class SampledProfile:
    """A measured or generated profile, interpolated by the natural cubic spline through its samples.

    On [s_i, s_{i+1}], with h_i = s_{i+1} − s_i, t = s − s_i and M_i = z''(s_i) the spline's curvatures:

        z(s) = z_i + b_i t + M_i t²/2 + (M_{i+1} − M_i) t³/(6 h_i),
        b_i = (z_{i+1} − z_i)/h_i − h_i (2 M_i + M_{i+1})/6,

    where the M_i solve the tridiagonal system h_{i−1} M_{i−1} + 2 (h_{i−1} + h_i) M_i + h_i M_{i+1} =
    6 [(z_{i+1} − z_i)/h_i − (z_i − z_{i−1})/h_{i−1}], M_0 = M_{n−1} = 0 (natural end conditions; de Boor, *A
    Practical Guide to Splines*, 1978, ch. IV). dz/ds is the spline's exact derivative. Outside the grid the end
    heights hold and the slope is 0. The grid may be non-uniform; two points give the straight line.

    Why a C2 spline and not the straight lines between samples: a vehicle's right-hand side sees z(V t) and
    V dz/ds; with straight lines dz/ds jumps at every sample, and each jump that falls inside an RK4 step costs
    the method its order there (a local error O(dt²)), so the error of a ride metric fell only as dt² (1.1e-4 at
    dt = 1 ms on the benchmark's ISO road at 20 m/s). With the spline z is C2 and its third derivative jumps
    at the samples: the local error at a sample is O(dt⁴) and RK4 keeps its fourth order at any dt
    (tests/test_simulate.py measures the slope). The spline passes through every sample.

    Args:
        distance: sample distances s_i in m, shape (n,), strictly increasing, n >= 2 (stored as
            `grid_distance`).
        height: sample heights z_i in m, shape (n,) (stored as `grid_height`).
    """

    grid_distance: jax.Array  # m, shape (n,), strictly increasing, n >= 2
    grid_height: jax.Array  # m, shape (n,)

    def __init__(self, distance: Any, height: Any):
        if is_concrete((distance, height)):
            distance = as_numbers("distance", distance, "m")
            height = as_numbers("height", height, "m")
            _validate_grid(distance, height)
        object.__setattr__(self, "grid_distance", distance)
        object.__setattr__(self, "grid_height", height)

    def _segments(self, s: jax.Array):
        """(inside, t, h, z_i, b_i, M_i, M_{i+1}) of the spline segment containing each s."""
        distance = jnp.asarray(self.grid_distance, dtype=float)
        height = jnp.asarray(self.grid_height, dtype=float)
        spacing = jnp.diff(distance)
        secant = jnp.diff(height) / spacing
        curvature = _natural_spline_curvatures(spacing, secant)
        index = jnp.clip(jnp.searchsorted(distance, s, side="right") - 1, 0, distance.shape[0] - 2)
        h, m0, m1 = spacing[index], curvature[index], curvature[index + 1]
        t = s - distance[index]
        b = secant[index] - h * (2.0 * m0 + m1) / 6.0
        inside = (s >= distance[0]) & (s <= distance[-1])
        return inside, t, h, height[index], b, m0, m1

    def height(self, s: jax.Array) -> jax.Array:
        """Road height z(s) in m (end values hold outside the grid)."""
        s = _as_distance(s)
        inside, t, h, z0, b, m0, m1 = self._segments(s)
        spline = z0 + t * (b + t * (0.5 * m0 + t * (m1 - m0) / (6.0 * h)))
        ends = jnp.where(
            s < jnp.asarray(self.grid_distance)[0], jnp.asarray(self.grid_height)[0], jnp.asarray(self.grid_height)[-1]
        )
        return jnp.where(inside, spline, ends)

    def slope(self, s: jax.Array) -> jax.Array:
        """Road slope dz/ds: the spline's derivative, 0 outside the grid."""
        s = _as_distance(s)
        inside, t, h, _, b, m0, m1 = self._segments(s)
        return jnp.where(inside, b + t * (m0 + t * (m1 - m0) / (2.0 * h)), 0.0)


def _natural_spline_curvatures(spacing: jax.Array, secant: jax.Array) -> jax.Array:
    """Second derivatives M_i (1/m) of the natural cubic spline, from the spacings h_i and secant slopes."""
    if spacing.shape[0] < 2:
        return jnp.zeros(spacing.shape[0] + 1, dtype=spacing.dtype)
    lower = jnp.concatenate([jnp.zeros(1, spacing.dtype), spacing[1:-1]])
    diagonal = 2.0 * (spacing[:-1] + spacing[1:])
    upper = jnp.concatenate([spacing[1:-1], jnp.zeros(1, spacing.dtype)])
    rhs = 6.0 * jnp.diff(secant)
    interior = jax.lax.linalg.tridiagonal_solve(lower, diagonal, upper, rhs[:, None])[:, 0]
    zero = jnp.zeros(1, spacing.dtype)
    return jnp.concatenate([zero, interior, zero])


_register(SampledProfile, ("grid_distance", "grid_height"))


def _validate_grid(distance: np.ndarray, height: np.ndarray) -> None:
    if distance.ndim != 1 or height.shape != distance.shape:
        raise ValueError(
            f"distance and height must be 1-D arrays of equal length, got shapes {distance.shape} and {height.shape}"
        )
    if distance.size < 2:
        raise ValueError(f"a sampled profile needs at least 2 points, got {distance.size}")
    check_range("distance", distance, "m")
    check_range("height", height, "m")
    steps = np.diff(distance)
    if np.any(steps <= 0.0):
        i = int(np.argmax(steps <= 0.0))
        raise ValueError(
            f"distance must be strictly increasing: distance[{i + 1}] = {distance[i + 1]!r} m follows "
            f"distance[{i}] = {distance[i]!r} m"
        )


# ---------------------------------------------------------------------------------------------------------
# Random profiles (ISO 8608)


def _harmonic_amplitudes(
    psd_reference: float, n_points: int, spacing: float, n_min: float, n_max: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Harmonic indices k, wavenumbers n_k (cycles/m) and amplitudes A_k (m) of the periodic synthesis.

    Harmonic k (1 <= k < N/2, n_k = k/(N Δ)) stands for the band [n_k − Δn/2, n_k + Δn/2] clipped to
    [n_min, n_max], and carries that band's variance exactly: A_k²/2 = ∫_band G_d(n) dn with
    ∫ G_d dn = G_d(n0) n0² (1/n_a − 1/n_b) for G_d = G_d(n0)(n/n0)^−2.
    """
    period = n_points * spacing
    dn = 1.0 / period
    k = np.arange(1, (n_points + 1) // 2)  # strictly below the Nyquist bin
    n_k = k * dn
    lower = np.clip(n_k - 0.5 * dn, n_min, n_max)
    upper = np.clip(n_k + 0.5 * dn, n_min, n_max)
    n0 = ISO8608_REFERENCE_WAVENUMBER
    band_variance = psd_reference * n0**2 * (1.0 / lower - 1.0 / upper)
    keep = upper > lower
    return k[keep], n_k[keep], np.sqrt(2.0 * band_variance[keep])


def _synthesise(coefficients: np.ndarray, k: np.ndarray, n_points: int) -> np.ndarray:
    """z_j = Re Σ_k c_k exp(2πi k j/N), j = 0..N−1, by one inverse real FFT."""
    spectrum = np.zeros(n_points // 2 + 1, dtype=complex)
    spectrum[k] = 0.5 * n_points * coefficients
    return np.fft.irfft(spectrum, n=n_points)


def _start_ramp(distance: np.ndarray, ramp_length: float) -> np.ndarray:
    """Cosine ramp w(s) = (1 − cos(π s/L_r))/2 for s < L_r, else 1 (w(0) = 0, w'(0) = 0)."""
    if ramp_length <= 0.0:
        return np.ones_like(distance)
    return np.where(distance < ramp_length, 0.5 * (1.0 - np.cos(np.pi * distance / ramp_length)), 1.0)


def _random_profile_setup(
    road_class: str,
    length: float,
    spacing: float,
    n_min: float,
    n_max: float | None,
    ramp_length: float,
) -> tuple[float, int, float, np.ndarray]:
    check_choice("road_class", road_class, tuple(ISO8608_CLASS_PSD))
    check_positive("length", length, "m")
    check_positive("spacing", spacing, "m")
    if length < 2.0 * spacing:
        raise ValueError(
            f"length = {length!r} m is outside the allowed range [2 spacing, inf) = [{2.0 * spacing:g}, inf) m"
        )
    nyquist = 0.5 / spacing
    check_range("n_min", n_min, "cycles/m", lower=0.0, upper=nyquist, upper_inclusive=False)
    n_max = nyquist if n_max is None else n_max
    check_range("n_max", n_max, "cycles/m", lower=n_min, upper=nyquist)
    check_range("ramp_length", ramp_length, "m", lower=0.0, upper=length, lower_inclusive=True)
    n_points = length / spacing  # a float first: 1e12 m would not fit in any memory
    # the synthesis holds about six float arrays of the grid (distance, harmonics, their spectrum, the profile)
    check_allocation(
        f"a random profile of length = {length:g} m at spacing = {spacing:g} m", 48.0 * n_points, "shorten it"
    )
    n_points = math.ceil(n_points - 1e-9)
    distance = spacing * np.arange(n_points + 1)
    return n_max, n_points, nyquist, distance


def iso8608_profile(
    road_class: str,
    length: float,
    *,
    seed: int,
    spacing: float = 0.05,
    n_min: float = 0.01,
    n_max: float | None = None,
    ramp_length: float = 5.0,
) -> SampledProfile:
    """Random road profile of an ISO 8608 roughness class, by the sum-of-harmonics (inverse FFT) method.

    The one-sided displacement PSD is G_d(n) = G_d(n0) (n/n0)^−2, n0 = 0.1 cycles/m, with G_d(n0) the class
    geometric mean (`ISO8608_CLASS_PSD`: A 16e-6 ... H 262144e-6 m^3). The profile is

        z(s) = Σ_k A_k cos(2π n_k s + φ_k),  n_k = k/(N Δ),  A_k² / 2 = ∫_{band k} G_d(n) dn,

    with independent phases φ_k ~ U[0, 2π) from `numpy.random.default_rng(seed)`, so the mean square over the
    period N Δ equals ∫_{n_min}^{n_max} G_d(n) dn (up to the half-bin Δn/2 = 1/(2 N Δ) at the ends of the
    representable band [Δn/2, Nyquist − Δn/2]). The grid is s_j = j Δ, j = 0..N, N = ceil(length/Δ); the
    last point repeats the first (the synthesis is periodic).

    To start a simulation at static equilibrium on flat ground, the profile is multiplied by the cosine ramp
    w(s) = (1 − cos(π s/L_r))/2 over the first `ramp_length` L_r metres (z(0) = 0, dz/ds(0) = 0); this lowers
    the variance by about (3/8)(L_r/length) of itself.

    Reference: ISO 8608:2016, *Mechanical vibration — Road surface profiles — Reporting of measured data*;
    synthesis as in Cebon, *Handbook of Vehicle-Road Interaction* (1999), and Agostinacchio, Ciampa & Olita,
    "The vibrations induced by surface irregularities in road pavements", Eur. Transp. Res. Rev. 6 (2014).

    Args:
        road_class: ISO 8608 class letter, "A" to "H".
        length: minimum profile length in m (> 0); the grid end is the next multiple of `spacing`.
        seed: seed of `numpy.random.default_rng`; the same seed gives the same profile.
        spacing: sample spacing Δ in m.
        n_min: lowest spatial frequency in cycles/m (0 < n_min < Nyquist).
        n_max: highest spatial frequency in cycles/m (defaults to the Nyquist frequency 1/(2Δ)).
        ramp_length: length L_r of the initial cosine ramp in m (0 disables it).

    Returns:
        A `SampledProfile` with N + 1 points.
    """
    check_seed("seed", seed)
    n_max, n_points, _, distance = _random_profile_setup(road_class, length, spacing, n_min, n_max, ramp_length)
    k, _, amplitude = _harmonic_amplitudes(ISO8608_CLASS_PSD[road_class], n_points, spacing, n_min, n_max)
    phase = np.random.default_rng(seed).uniform(0.0, 2.0 * np.pi, size=k.size)
    periodic = _synthesise(amplitude * np.exp(1j * phase), k, n_points)
    height = np.append(periodic, periodic[0]) * _start_ramp(distance, ramp_length)
    return SampledProfile(distance, height)


# Polynomial coefficients (highest power first, for np.polyval) of Abramowitz & Stegun 9.8.3 (I1),
# 9.8.7 (K1, 0 < x <= 2) and 9.8.8 (K1, x >= 2).
_I1_SERIES = (0.00032411, 0.00301532, 0.02658733, 0.15084934, 0.51498869, 0.87890594, 0.5)
_K1_SMALL = (-0.00004686, -0.00110404, -0.01919402, -0.18156897, -0.67278579, 0.15443144, 1.0)
_K1_LARGE = (-0.00068245, 0.00325614, -0.00780353, 0.01504268, -0.03655620, 0.23498619, 1.25331414)


def _bessel_k1(x: np.ndarray) -> np.ndarray:
    """Modified Bessel function of the second kind K1(x) for x > 0.

    Polynomial approximations of Abramowitz & Stegun, *Handbook of Mathematical Functions* (1964), 9.8.3,
    9.8.7 and 9.8.8 (relative error about 1e-7); SciPy is not a core dependency.
    """
    x = np.asarray(x, dtype=float)
    small = np.minimum(x, 2.0)
    bessel_i1 = small * np.polyval(_I1_SERIES, (small / 3.75) ** 2)
    k1_small = (small * np.log(small / 2.0) * bessel_i1 + np.polyval(_K1_SMALL, (small / 2.0) ** 2)) / small
    large = np.maximum(x, 2.0)
    k1_large = np.exp(-large) / np.sqrt(large) * np.polyval(_K1_LARGE, 2.0 / large)
    return np.where(x <= 2.0, k1_small, k1_large)


def isotropic_coherency(wavenumber: Any, track_width: float) -> np.ndarray:
    """Left/right coherency of an isotropic road surface with ISO 8608 waviness w = 2.

    γ(n) = ζ K1(ζ),  ζ = 2π n B,

    the real ratio of the cross-spectrum of two parallel tracks a distance B apart to the track
    auto-spectrum (the magnitude-squared coherence is γ²). γ(0) = 1 and γ falls monotonically to 0; it
    follows from integrating the isotropic 2-D spectrum S(|κ|) ∝ |κ|^−3 along the lateral wavenumber.

    Reference: Kamash & Robson, "The application of isotropy in road surface modelling", J. Sound Vib. 57(1)
    (1978) 89–100; see also Bogsjö, "Coherence of road roughness in left and right wheel-path", Veh. Syst.
    Dyn. 46 (2008) 599–609, who compares it with measured roads.

    Args:
        wavenumber: spatial frequency n in cycles/m (>= 0), any shape.
        track_width: lateral distance B between the wheel tracks in m.

    Returns:
        γ(n), same shape as `wavenumber`.
    """
    zeta = 2.0 * np.pi * np.asarray(wavenumber, dtype=float) * track_width
    positive = zeta > 0.0
    safe = np.where(positive, zeta, 1.0)
    return np.where(positive, safe * _bessel_k1(safe), 1.0)


def two_track_iso8608(
    road_class: str,
    length: float,
    track_width: float,
    *,
    seed: int,
    spacing: float = 0.05,
    n_min: float = 0.01,
    n_max: float | None = None,
    ramp_length: float = 5.0,
) -> tuple[SampledProfile, SampledProfile]:
    """Correlated left and right ISO 8608 wheel tracks for a roll-plane model.

    Both tracks have the class PSD G_d(n) of `iso8608_profile` (the left track is built exactly as there,
    the right one has it in expectation) and the isotropic-surface coherency γ(n) = ζ K1(ζ), ζ = 2π n B
    (`isotropic_coherency`, Kamash & Robson 1978). With independent phases φ_k, ψ_k ~ U[0, 2π):

        z_L = Re Σ A_k e^{iφ_k} e^{2πi n_k s},
        z_R = Re Σ A_k (γ_k e^{iφ_k} + sqrt(1 − γ_k²) e^{iψ_k}) e^{2πi n_k s},

    so E[cross-spectrum] = γ G_d and E[right auto-spectrum] = G_d. Both tracks get the same start ramp.

    Args:
        road_class: ISO 8608 class letter, "A" to "H".
        length: minimum profile length in m.
        track_width: lateral distance B between the wheel tracks in m (> 0).
        seed: seed of `numpy.random.default_rng`.
        spacing: sample spacing in m, as in `iso8608_profile`.
        n_min: lowest spatial frequency in cycles/m, as in `iso8608_profile`.
        n_max: highest spatial frequency in cycles/m, as in `iso8608_profile`.
        ramp_length: length of the initial ramp in m, as in `iso8608_profile`.

    Returns:
        (left, right) `SampledProfile`s on the same grid.
    """
    check_positive("track_width", track_width, "m", shape=())
    n_max, n_points, _, distance = _random_profile_setup(road_class, length, spacing, n_min, n_max, ramp_length)
    k, n_k, amplitude = _harmonic_amplitudes(ISO8608_CLASS_PSD[road_class], n_points, spacing, n_min, n_max)
    check_seed("seed", seed)
    rng = np.random.default_rng(seed)
    phase_left = rng.uniform(0.0, 2.0 * np.pi, size=k.size)
    phase_own = rng.uniform(0.0, 2.0 * np.pi, size=k.size)
    coherency = isotropic_coherency(n_k, track_width)
    left_coefficients = amplitude * np.exp(1j * phase_left)
    right_coefficients = amplitude * (
        coherency * np.exp(1j * phase_left) + np.sqrt(1.0 - coherency**2) * np.exp(1j * phase_own)
    )
    ramp = _start_ramp(distance, ramp_length)
    tracks = []
    for coefficients in (left_coefficients, right_coefficients):
        periodic = _synthesise(coefficients, k, n_points)
        tracks.append(SampledProfile(distance, np.append(periodic, periodic[0]) * ramp))
    return tracks[0], tracks[1]


#: ISO 8608 G_d(n0) of the Belgian paving proxy: the geometric mean of the class D and E means, i.e. the
#: D/E class boundary, m^3.
BELGIAN_PAVING_PSD = math.sqrt(ISO8608_CLASS_PSD["D"] * ISO8608_CLASS_PSD["E"])  # m^3


def belgian_paving(
    length: float,
    *,
    seed: int,
    spacing: float = 0.01,
    stone_length: float = 0.15,
    crown_height: float = 0.01,
    n_min: float = 0.01,
    ramp_length: float = 5.0,
) -> SampledProfile:
    """A *proxy* for the rough Belgian paving track at Gerotek used by the 4S4 group (Els et al.).

    The measured Gerotek profile is not public, so this is a stand-in with a documented construction, not a
    reproduction:

        z(s) = w(s) [z_r(s) + c (|sin(π s/ℓ)| − 2/π)],

    - z_r: an ISO 8608 random profile (as `iso8608_profile`, same seeding) with G_d(n0) = 2048e-6 m^3 =
      sqrt(G_D G_E), the boundary between classes D and E. Rough Belgian paving is usually placed in the
      D–E range of ISO 8608; the boundary splits that range without favouring either class. This is an
      assumption: the value was not checked against a measured Gerotek PSD (the Gerotek tracks were
      profiled by Becker & Els, "Profiling of rough terrain", Int. J. Veh. Des. 64 (2014), but that data
      is not public).
    - the cobblestone term: stones of length ℓ (default 0.15 m; Belgian-block setts are about 0.1–0.2 m long)
      with crowns of height c (default 0.01 m) between joints, zero mean; it puts a periodic line at
      1/ℓ cycles/m and its harmonics, above the ISO band.
    - w(s): the cosine start ramp of `iso8608_profile`.

    The default spacing of 0.01 m resolves the stones (15 samples per stone); no tyre enveloping is applied.

    Args:
        length: minimum profile length in m.
        seed: seed of `numpy.random.default_rng`.
        spacing: sample spacing in m.
        stone_length: cobblestone length ℓ in m (>= 4 spacing).
        crown_height: cobblestone crown height c in m (>= 0).
        n_min: lowest spatial frequency of the random part in cycles/m.
        ramp_length: initial cosine ramp length in m.

    Returns:
        A `SampledProfile`.
    """
    check_positive("spacing", spacing, "m")
    check_range("stone_length", stone_length, "m", lower=4.0 * spacing, lower_inclusive=True)
    check_range("crown_height", crown_height, "m", lower=0.0, lower_inclusive=True)
    n_max, n_points, _, distance = _random_profile_setup("D", length, spacing, n_min, None, ramp_length)
    k, _, amplitude = _harmonic_amplitudes(BELGIAN_PAVING_PSD, n_points, spacing, n_min, n_max)
    check_seed("seed", seed)
    phase = np.random.default_rng(seed).uniform(0.0, 2.0 * np.pi, size=k.size)
    periodic = _synthesise(amplitude * np.exp(1j * phase), k, n_points)
    random_part = np.append(periodic, periodic[0])
    cobbles = crown_height * (np.abs(np.sin(np.pi * distance / stone_length)) - 2.0 / np.pi)
    return SampledProfile(distance, (random_part + cobbles) * _start_ramp(distance, ramp_length))


def enveloped(profile: SampledProfile, contact_length: float = 0.2) -> SampledProfile:
    """The profile seen by a tyre: a moving average over the contact-patch length (base-length filter).

    A point-contact tyre follows every sharp joint between paving stones, which a real tyre bridges; averaging
    over the contact length L is the simplest enveloping model (Gillespie, *Fundamentals of Vehicle Dynamics*,
    1992, ch. 5; the "moving average" tyre filter of ISO 8608 practice). Requires a uniform grid.

    Args:
        profile: a uniformly sampled profile.
        contact_length: L, m (passenger-car and light-truck tyres: about 0.15-0.25 m).
    """
    if not isinstance(profile, SampledProfile):
        raise TypeError(f"profile = {short_repr(profile)} is not an hpsjax.road.SampledProfile")
    distance = np.asarray(profile.grid_distance)
    height = np.asarray(profile.grid_height)
    # a contact patch at most as long as the profile (longer, the average would be of the padding)
    check_range("contact_length", contact_length, "m", lower=0.0, upper=float(distance[-1] - distance[0]), shape=())
    spacing = np.diff(distance)
    if not np.allclose(spacing, spacing[0], rtol=1e-6):
        raise ValueError("enveloped() needs a uniformly sampled profile")
    n = max(1, int(round(contact_length / spacing[0])))
    kernel = np.ones(n) / n
    padded = np.concatenate([np.full(n // 2, height[0]), height, np.full(n - 1 - n // 2, height[-1])])
    return SampledProfile(distance, np.convolve(padded, kernel, mode="valid"))


# ---------------------------------------------------------------------------------------------------------
# Measured profiles


def csv_profile(path: str | os.PathLike[str]) -> SampledProfile:
    """Read a profile from a CSV file with columns distance (m), height (m).

    Format: one data point per line, two comma-separated numbers; an optional single header line (the first
    non-comment line, if it is not numeric); '#' starts a comment (whole line or trailing); blank lines are
    ignored. Distance must be strictly increasing, all values finite, at least 2 points.

    Args:
        path: file path.

    Returns:
        A `SampledProfile` interpolating the points.

    Raises:
        ValueError: naming the file, the line number and the problem, for a malformed file.
    """
    data = _read_csv_columns(path, ("distance m", "height m"), "a profile")
    return SampledProfile(data[:, 0], data[:, 1])


def _read_csv_columns(path: str | os.PathLike[str], columns: tuple[str, ...], what: str) -> np.ndarray:
    """The data rows of a profile CSV (the rules of `csv_profile`, with `columns` columns), shape (n, columns).

    Raises:
        ValueError: naming the file, the line number and the problem; `what` names the profile in the message.
    """
    name = os.fspath(path)
    rows: list[list[float]] = []
    previous_line = 0
    seen_content = False
    with open(name, encoding="utf-8") as handle:
        for number, raw in enumerate(handle, start=1):
            text = raw.split("#", 1)[0].strip()
            if not text:
                continue
            fields = [field.strip() for field in text.split(",")]
            is_first = not seen_content
            seen_content = True
            try:
                values = [float(field) for field in fields]
            except ValueError:
                if is_first:
                    continue  # header line
                bad = next(f for f in fields if not _is_float(f))
                raise ValueError(f"{name}, line {number}: non-numeric value {bad!r}") from None
            if len(values) != len(columns):
                raise ValueError(
                    f"{name}, line {number}: expected {len(columns)} columns ({', '.join(columns)}), "
                    f"found {len(values)}"
                )
            if not all(math.isfinite(v) for v in values):
                raise ValueError(f"{name}, line {number}: non-finite value in {text!r}")
            if rows and values[0] <= rows[-1][0]:
                raise ValueError(
                    f"{name}, line {number}: distance {values[0]!r} m is not greater than the previous "
                    f"distance {rows[-1][0]!r} m (line {previous_line}); distance must be strictly increasing"
                )
            rows.append(values)
            previous_line = number
    if len(rows) < 2:
        where = f"line {previous_line}" if rows else "no data line"
        raise ValueError(f"{name}: {what} needs at least 2 data points, found {len(rows)} ({where})")
    return np.asarray(rows)


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


# ---------------------------------------------------------------------------------------------------------
# Sampling for the integrator and the CLI factory


def sample_road(road: Road, speed: Any, dt: float, n_steps: int) -> tuple[jax.Array, jax.Array]:
    """Road height and vertical rate at the full and half steps of an RK4 integration.

    t_k = k dt/2, s_k = V t_k, k = 0..2 n_steps;  z_k = z(s_k),  ż_k = V dz/ds(s_k).

    Args:
        road: any `Road`.
        speed: forward speed V in m/s (> 0); may be traced (e.g. differentiated).
        dt: integrator step in s (> 0).
        n_steps: number of integrator steps (>= 1).

    Returns:
        (height in m, rate in m/s), each of shape (2 n_steps + 1,).
    """
    check_positive("speed", speed, "m/s")
    check_positive("dt", dt, "s")
    if not isinstance(n_steps, (int, np.integer)) or isinstance(n_steps, bool) or n_steps < 1:
        raise ValueError(f"n_steps = {n_steps!r} is outside the allowed range [1, inf) (an integer)")
    time = 0.5 * jnp.asarray(dt, dtype=float) * jnp.arange(2 * int(n_steps) + 1)
    distance = speed * time
    return road.height(distance), speed * road.slope(distance)


def sample_wheel_paths(
    left: Road, right: Road | None, speed: Any, dt: float, n_steps: int, wheelbase: Any
) -> tuple[jax.Array, jax.Array]:
    """Road height and rate under the four wheels of a two-axle vehicle (FL, FR, RL, RR) at the RK4 half steps.

    The front wheels run on the left and right tracks at s_k = V t_k, the rear wheels on the same tracks a
    wheelbase behind, at s_k - L (the rear wheels meet every feature L/V later); a profile read at a negative
    distance holds its start value (zero for every generated road). `right=None` drives both sides with `left`
    (a single-track profile).

    Args:
        left: road of the left wheel track.
        right: road of the right wheel track.
        speed: forward speed V in m/s (> 0); may be traced.
        dt: integrator step in s.
        n_steps: number of steps.
        wheelbase: L in m (> 0); may be traced.

    Returns:
        (height in m, rate in m/s), each of shape (4, 2 n_steps + 1).
    """
    for name, road in (("left", left), ("right", right)):
        if not (road is None and name == "right") and not callable(getattr(road, "height", None)):
            raise TypeError(f"{name} = {short_repr(road)} is not a road profile: expected one of hpsjax.road's")
    check_positive("wheelbase", wheelbase, "m")
    right = left if right is None else right
    front_left, front_left_rate = sample_road(left, speed, dt, n_steps)
    time = 0.5 * jnp.asarray(dt, dtype=float) * jnp.arange(2 * int(n_steps) + 1)
    distance = speed * time
    heights, rates = [front_left], [front_left_rate]
    for road, offset in ((right, 0.0), (left, wheelbase), (right, wheelbase)):
        heights.append(road.height(distance - offset))
        rates.append(speed * road.slope(distance - offset))
    return jnp.stack(heights), jnp.stack(rates)


def two_track_belgian_paving(
    length: float,
    track_width: float,
    *,
    seed: int,
    spacing: float = 0.01,
    stone_length: float = 0.15,
    crown_height: float = 0.01,
    n_min: float = 0.01,
    ramp_length: float = 5.0,
) -> tuple[SampledProfile, SampledProfile]:
    """Left and right wheel tracks of the Belgian paving proxy (`belgian_paving`).

    The random part of each track is the D/E-boundary ISO 8608 profile, correlated across the vehicle with the
    isotropic coherency of `two_track_iso8608` (the left track's random part is exactly `belgian_paving`'s for the
    same seed); the cobblestone term is the same on both tracks (the setts are laid in rows across the road).
    This is a proxy, with the assumptions of `belgian_paving`.

    Returns:
        (left, right) `SampledProfile`s on the same grid.
    """
    check_positive("spacing", spacing, "m")
    check_range("stone_length", stone_length, "m", lower=4.0 * spacing, lower_inclusive=True)
    check_range("crown_height", crown_height, "m", lower=0.0, lower_inclusive=True)
    check_positive("track_width", track_width, "m", shape=())
    n_max, n_points, _, distance = _random_profile_setup("D", length, spacing, n_min, None, ramp_length)
    k, n_k, amplitude = _harmonic_amplitudes(BELGIAN_PAVING_PSD, n_points, spacing, n_min, n_max)
    check_seed("seed", seed)
    rng = np.random.default_rng(seed)
    phase_left = rng.uniform(0.0, 2.0 * np.pi, size=k.size)
    phase_own = rng.uniform(0.0, 2.0 * np.pi, size=k.size)
    coherency = isotropic_coherency(n_k, track_width)
    cobbles = crown_height * (np.abs(np.sin(np.pi * distance / stone_length)) - 2.0 / np.pi)
    ramp = _start_ramp(distance, ramp_length)
    tracks = []
    for coefficients in (
        amplitude * np.exp(1j * phase_left),
        amplitude * (coherency * np.exp(1j * phase_left) + np.sqrt(1.0 - coherency**2) * np.exp(1j * phase_own)),
    ):
        periodic = _synthesise(coefficients, k, n_points)
        tracks.append(SampledProfile(distance, (np.append(periodic, periodic[0]) + cobbles) * ramp))
    return tracks[0], tracks[1]


def csv_two_track(path: str | os.PathLike[str]) -> tuple[SampledProfile, SampledProfile]:
    """Read left and right wheel tracks from a CSV file with columns distance (m), left height (m), right height (m).

    The format rules are those of `csv_profile` (optional header line, '#' comments, strictly increasing
    distance, finite values, at least 2 points), with three columns instead of two.

    Raises:
        ValueError: naming the file, the line number and the problem, for a malformed file.
    """
    data = _read_csv_columns(path, ("distance m", "left height m", "right height m"), "a two-track profile")
    return SampledProfile(data[:, 0], data[:, 1]), SampledProfile(data[:, 0], data[:, 2])


_ROAD_KINDS: dict[str, Callable[..., Any]] = {
    "flat": Flat,
    "bump": HalfCosineBump,
    "sine": Sine,
    "step": Step,
    "csv": csv_profile,
    "iso8608": iso8608_profile,
    "belgian-paving": belgian_paving,
}


def make_road(kind: str, **params: Any) -> Road:
    """Build a road by name (for the CLI and configuration files).

    Kinds and their parameters: "flat" (none); "bump" (height, length, start); "sine" (amplitude,
    wavelength, start); "step" (height, start); "csv" (path); "iso8608" (road_class, length, seed, spacing,
    n_min, n_max, ramp_length); "belgian-paving" (length, seed, spacing, stone_length, crown_height, n_min,
    ramp_length). Parameters without a default in the constructor are required.

    Raises:
        ValueError: for an unknown kind, a missing required parameter or an unknown parameter.
    """
    check_choice("kind", kind, tuple(_ROAD_KINDS))
    factory = _ROAD_KINDS[kind]
    signature = inspect.signature(factory)
    accepted = {name for name in signature.parameters if name != "self"}
    unknown = sorted(set(params) - accepted)
    if unknown:
        raise ValueError(
            f"road kind {kind!r} does not take parameter(s) {', '.join(unknown)}; "
            f"it takes {', '.join(sorted(accepted)) or 'none'}"
        )
    missing = [
        name
        for name, parameter in signature.parameters.items()
        if name != "self" and parameter.default is inspect.Parameter.empty and name not in params
    ]
    if missing:
        raise ValueError(f"road kind {kind!r} needs parameter(s) {', '.join(missing)}")
    return factory(**params)


__all__ = [
    "BELGIAN_PAVING_PSD",
    "ISO8608_CLASS_PSD",
    "ISO8608_REFERENCE_WAVENUMBER",
    "Flat",
    "HalfCosineBump",
    "Road",
    "SampledProfile",
    "Sine",
    "Step",
    "belgian_paving",
    "csv_profile",
    "csv_two_track",
    "iso8608_profile",
    "isotropic_coherency",
    "make_road",
    "sample_road",
    "sample_wheel_paths",
    "two_track_belgian_paving",
    "two_track_iso8608",
]
