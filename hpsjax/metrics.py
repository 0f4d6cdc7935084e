"""Ride-comfort and vehicle metrics: ISO 2631-1 Wk weighting, RMS, VDV, tyre load, strut travel.

Every function is pure `jax.numpy`, reduces over the *last* axis (time) and broadcasts over any
leading batch axes, so it composes with `jax.jit`, `jax.vmap` and `jax.grad`. Square and fourth
roots are guarded with the double-`where` pattern so that gradients stay finite (and equal to the
zero subgradient) at an all-zero signal.

The frequency weighting is ISO 2631-1:1997 Annex A, weighting Wk (vertical whole-body vibration,
seated and standing), with the filter parameters of ISO 2631-1 Table A.2 (also in ISO 8041:2005):

    f1 = 0.4 Hz, f2 = 100 Hz (Q1 = Q2 = 1/sqrt(2)), f3 = f4 = 12.5 Hz, Q4 = 0.63,
    f5 = 2.37 Hz, Q5 = 0.91, f6 = 3.35 Hz, Q6 = 0.91.

Time is sampled uniformly with step `dt` (s); signals have shape `(..., n_samples)`.
"""

from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

from hpsjax._checks import check_allocation, check_flag, check_positive, check_real

# ISO 2631-1:1997 Table A.2 / ISO 8041:2005, weighting Wk.
_F1 = 0.4  # Hz, band-limiting high-pass corner
_F2 = 100.0  # Hz, band-limiting low-pass corner
_Q_BAND = 1.0 / math.sqrt(2.0)  # Butterworth quality factor of both band-limiting filters
_F3 = 12.5  # Hz, acceleration-velocity transition, numerator corner
_F4 = 12.5  # Hz, acceleration-velocity transition, denominator corner
_Q4 = 0.63
_F5 = 2.37  # Hz, upward step, numerator corner
_Q5 = 0.91
_F6 = 3.35  # Hz, upward step, denominator corner
_Q6 = 0.91


def _as_float(x: jax.typing.ArrayLike) -> jax.Array:
    x = jnp.asarray(x)
    if not jnp.issubdtype(x.dtype, jnp.inexact):
        x = x.astype(jnp.result_type(float))
    return x


def _as_signal(name: str, x: jax.typing.ArrayLike, unit: str = "(the signal's unit)") -> jax.Array:
    """`x` as a float array of shape (..., N), N >= 1 samples on the last axis (a shape is known even when traced,
    so this is checked inside `jit` too): an empty or scalar signal has no RMS or peak; text, `None`, booleans and
    complex numbers are a `TypeError` naming `name`."""
    check_real(name, x, unit)
    x = _as_float(x)
    if x.ndim == 0 or x.shape[-1] == 0:
        raise ValueError(f"{name} has shape {x.shape}: expected (..., N), N >= 1 samples on the last axis")
    return x


def _safe_root(value: jax.Array, exponent: float) -> jax.Array:
    """`value ** exponent` for `value >= 0`, with a zero (not NaN) gradient at `value == 0`.

    Only an exact zero is special-cased: a NaN or an infinity (a diverged signal) propagates to the result instead
    of reading as 0."""
    zero = value == 0
    safe_value = jnp.where(zero, jnp.ones_like(value), value)
    return jnp.where(zero, jnp.zeros_like(value), safe_value**exponent)


def _analog_sections() -> tuple[tuple[tuple[float, float, float], tuple[float, float, float], float], ...]:
    """The four second-order analog sections of Wk as `(numerator, denominator, prewarp_frequency)`.

    Polynomials are coefficients of (s^2, s, 1) in rad/s; the prewarp frequency (rad/s) is where the
    bilinear transform of `wk_weighted_iir` matches the analog response exactly.
    """
    w1, w2, w3, w4, w5, w6 = (2.0 * math.pi * f for f in (_F1, _F2, _F3, _F4, _F5, _F6))
    high_pass = ((1.0, 0.0, 0.0), (1.0, w1 / _Q_BAND, w1**2), w1)
    low_pass = ((0.0, 0.0, w2**2), (1.0, w2 / _Q_BAND, w2**2), w2)
    # H_t = (1 + s/w3) / (1 + s/(Q4 w4) + s^2/w4^2), multiplied through by w4^2.
    transition = ((0.0, w4**2 / w3, w4**2), (1.0, w4 / _Q4, w4**2), w4)
    upward_step = ((1.0, w5 / _Q5, w5**2), (1.0, w6 / _Q6, w6**2), math.sqrt(w5 * w6))
    return high_pass, low_pass, transition, upward_step


def wk_frequency_response(frequency_hz: jax.typing.ArrayLike) -> jax.Array:
    r"""Complex frequency response of the ISO 2631-1 Wk weighting, evaluated at `s = 2 pi i f`.

    $$W_k(s) = H_h(s)\,H_l(s)\,H_t(s)\,H_s(s),$$

    $$H_h = \frac{s^2}{s^2 + \omega_1 s/Q_1 + \omega_1^2},\quad
      H_l = \frac{\omega_2^2}{s^2 + \omega_2 s/Q_2 + \omega_2^2},\quad
      H_t = \frac{1 + s/\omega_3}{1 + s/(Q_4\omega_4) + s^2/\omega_4^2},\quad
      H_s = \frac{s^2 + \omega_5 s/Q_5 + \omega_5^2}{s^2 + \omega_6 s/Q_6 + \omega_6^2},$$

    with omega_i = 2 pi f_i and the Wk parameters listed in the module docstring. `H_s` is used
    *without* a gain factor (omega_6/omega_5)^2: this form reproduces the tabulated weighting
    factors of ISO 2631-1 Table 3 (|Wk| = 0.418 at 0.5 Hz, 0.482 at 1 Hz, 1.054 at 6.3 Hz, 0.132 at
    80 Hz), whereas multiplying by (omega_6/omega_5)^2 = 1.998 would double every value (0.964 at
    1 Hz). At DC `H_s` therefore has gain (omega_5/omega_6)^2 = 0.50, which is why |Wk| plateaus near
    0.48 between 0.6 and 1.6 Hz.

    Source: ISO 2631-1:1997, Annex A (Table A.2) and Table 3; ISO 8041:2005.

    Args:
        frequency_hz: Frequencies in Hz, any shape, >= 0.

    Returns:
        Complex array of the same shape: the dimensionless weighting Wk(2 pi i f).

    Examples:
        >>> import jax.numpy as jnp
        >>> from hpsjax.metrics import wk_frequency_response
        >>> gain = jnp.abs(wk_frequency_response(jnp.array([0.5, 1.0, 6.3, 80.0])))
        >>> [round(float(g), 3) for g in gain]  # ISO 2631-1 Table 3: 0.418, 0.482, 1.054, 0.132
        [0.418, 0.482, 1.054, 0.132]
    """
    check_real("frequency_hz", frequency_hz, "Hz")
    f = _as_float(frequency_hz)
    s = 2j * jnp.pi * f
    response = jnp.ones_like(s)
    for numerator, denominator, _ in _analog_sections():
        b0, b1, b2 = numerator
        a0, a1, a2 = denominator
        response = response * ((b0 * s + b1) * s + b2) / ((a0 * s + a1) * s + a2)
    return response


def _fft_length(n_samples: int) -> int:
    """The smallest L >= 2N of the form 2^k, 3 2^k or 5 2^k: such lengths keep the FFT on its fastest radices
    (measured on this project's benchmark machine, 1024 x 20,000-point records: L = 20,480 takes 0.28 s, the next
    power of two, 32,768, 0.56 s)."""
    need = max(2, 2 * n_samples)
    return min(m << max(0, (-(-need // m) - 1).bit_length()) for m in (1, 3, 5))


def wk_weighted(
    acceleration: jax.typing.ArrayLike, dt: jax.typing.ArrayLike, *, fft_length: int | None = None
) -> jax.Array:
    r"""Wk-weighted acceleration a_w(t), by multiplication in the frequency domain.

    $$a_w = \mathrm{IDFT}_L\big[W_k(f_j)\,\mathrm{DFT}_L[a\,\Vert\,0]\big][0:N],
      \qquad f_j = j/(L\,\Delta t),$$

    where the N samples are zero-padded to length L >= 2N (the smallest 2^k, 3 2^k or 5 2^k) and the result
    truncated back to N samples. Multiplying the DFT by the sampled response is a circular
    convolution with the L-periodic impulse response h_L[k] = sum_p h[k + pL], h being the discrete
    impulse response whose spectrum is Wk below the Nyquist frequency. For the first N output
    samples the wrap-around only reaches lags >= L - N + 1 >= N + 1, so the result equals *causal
    filtering from rest* (zero initial state, exactly what an IIR realisation such as
    `wk_weighted_iir` computes) up to (i) the impulse-response tail beyond N dt, which decays like
    exp(-omega_1 t / (2 Q_1)) = exp(-1.78 t / s) and is negligible for records of a few seconds or
    more (pass a larger `fft_length` for short records), and (ii) discretisation: |Wk| is not
    exactly zero above Nyquist (1e-3 at 500 Hz), so the sampled response differs from any
    exact digital filter by that aliased remainder.

    Source: ISO 2631-1:1997 Annex A (the weighting); Oppenheim & Schafer, Discrete-Time Signal
    Processing, 3rd ed., Sec. 8.7 (linear convolution by zero-padded DFT).

    Args:
        acceleration: Acceleration, m/s^2, shape `(..., N)` with time on the last axis.
        dt: Sample interval, s, > 0 (scalar).
        fft_length: Optional static DFT length L >= 2N; default the smallest 2^k, 3 2^k or 5 2^k >= 2N.

    Returns:
        Weighted acceleration a_w, m/s^2, shape `(..., N)`.
    """
    check_positive("dt", dt, "s", shape=())
    a = _as_signal("acceleration", acceleration, "m/s^2")
    n_samples = a.shape[-1]
    if fft_length is not None and (isinstance(fft_length, bool) or not isinstance(fft_length, (int, np.integer))):
        raise TypeError(f"fft_length = {fft_length!r} (samples) is not an integer: expected None or an integer >= 2N")
    length = _fft_length(n_samples) if fft_length is None else int(fft_length)
    if length < 2 * n_samples:
        raise ValueError(
            f"fft_length = {length} (samples) is outside the allowed range [{2 * n_samples}, inf) (samples)"
        )
    # the padded records and their spectra (complex, half length) of every batch element, before XLA allocates them
    batch = math.prod(a.shape[:-1])
    check_allocation(
        f"fft_length = {length} (samples) for {batch} record(s)", 8.0 * 3 * batch * length, "give a smaller fft_length"
    )
    frequency = jnp.arange(length // 2 + 1, dtype=a.dtype) / (length * jnp.asarray(dt, dtype=a.dtype))
    spectrum = jnp.fft.rfft(a, n=length, axis=-1) * wk_frequency_response(frequency)
    return jnp.fft.irfft(spectrum, n=length, axis=-1)[..., :n_samples]


def _bilinear_biquad(
    numerator: tuple[float, float, float],
    denominator: tuple[float, float, float],
    prewarp: float,
    dt: jax.Array,
) -> tuple[jax.Array, jax.Array]:
    """Digital biquad (b, a), a[0] = 1, of an analog biquad by the prewarped bilinear transform."""
    k = prewarp / jnp.tan(prewarp * dt / 2.0)

    def transform(p: tuple[float, float, float]) -> jax.Array:
        c2, c1, c0 = p[0] * k**2, p[1] * k, p[2] * jnp.ones_like(k)
        return jnp.stack([c2 + c1 + c0, 2.0 * (c0 - c2), c2 - c1 + c0])

    b, a = transform(numerator), transform(denominator)
    return b / a[0], a / a[0]


def wk_weighted_iir(acceleration: jax.typing.ArrayLike, dt: jax.typing.ArrayLike) -> jax.Array:
    r"""Wk-weighted acceleration by a cascade of four bilinear-transformed biquads, from rest.

    Each analog section (b2 s^2 + b1 s + b0)/(a2 s^2 + a1 s + a0) of `wk_frequency_response` maps by

    $$s = K\,\frac{1 - z^{-1}}{1 + z^{-1}},\qquad K = \frac{\omega_p}{\tan(\omega_p\,\Delta t/2)},$$

    prewarped at the section's own characteristic frequency omega_p (omega_1, omega_2, omega_4 and
    sqrt(omega_5 omega_6)), and run in transposed direct form II with zero initial state by
    `lax.scan`. This is an independent cross-check of the FFT route in `wk_weighted`; the bilinear
    transform compresses the response towards Nyquist, so the two differ slightly above ~100 Hz
    where |Wk| < 0.09.

    Source: Oppenheim & Schafer, Discrete-Time Signal Processing, 3rd ed., Sec. 7.2.2 (bilinear
    transform and prewarping); ISO 2631-1:1997 Annex A (the analog weighting).

    Args:
        acceleration: Acceleration, m/s^2, shape `(..., N)` with time on the last axis.
        dt: Sample interval, s, > 0 (scalar).

    Returns:
        Weighted acceleration a_w, m/s^2, shape `(..., N)`.
    """
    check_positive("dt", dt, "s", shape=())
    a = _as_signal("acceleration", acceleration, "m/s^2")
    step = jnp.asarray(dt, dtype=a.dtype)
    coefficients = [_bilinear_biquad(n, d, w, step) for n, d, w in _analog_sections()]
    b = jnp.stack([c[0] for c in coefficients])  # (4, 3)
    den = jnp.stack([c[1] for c in coefficients])  # (4, 3)

    def sample(state: jax.Array, x: jax.Array) -> tuple[jax.Array, jax.Array]:
        # state: (4, 2, *batch), the two delay registers of each section.
        new_state = []
        for i in range(4):
            y = b[i, 0] * x + state[i, 0]
            new_state.append(jnp.stack([b[i, 1] * x - den[i, 1] * y + state[i, 1], b[i, 2] * x - den[i, 2] * y]))
            x = y
        return jnp.stack(new_state), x

    samples = jnp.moveaxis(a, -1, 0)
    initial = jnp.zeros((4, 2) + samples.shape[1:], dtype=a.dtype)
    _, weighted = jax.lax.scan(sample, initial, samples)
    return jnp.moveaxis(weighted, 0, -1)


def rms(x: jax.typing.ArrayLike) -> jax.Array:
    r"""Root-mean-square over the last axis, $x_{rms} = \sqrt{\tfrac{1}{N}\sum_n x_n^2}$.

    The gradient at an all-zero signal is zero (double-`where` guard) instead of NaN.

    Source: ISO 2631-1:1997 Sec. 6.2.1, in discrete form.

    Args:
        x: Signal, any unit, shape `(..., N)`.

    Returns:
        RMS in the unit of `x`, shape `(...)`.

    Examples:
        >>> import jax.numpy as jnp
        >>> from hpsjax.metrics import rms
        >>> float(rms(jnp.array([3.0, -3.0, 3.0, -3.0])))
        3.0
    """
    x = _as_signal("x", x)
    return _safe_root(jnp.mean(x**2, axis=-1), 0.5)


def wk_weighted_rms(acceleration: jax.typing.ArrayLike, dt: jax.typing.ArrayLike) -> jax.Array:
    r"""Wk-weighted RMS acceleration, $a_w = \sqrt{\tfrac{1}{T}\int_0^T a_w^2(t)\,dt}$.

    The weighting is applied from rest by `wk_weighted`, so the filter's start-up transient is
    included.

    Source: ISO 2631-1:1997 Sec. 6.2.1 and Annex A.

    Args:
        acceleration: Unweighted acceleration, m/s^2, shape `(..., N)`.
        dt: Sample interval, s, > 0.

    Returns:
        Weighted RMS acceleration, m/s^2, shape `(...)`.

    Forward-mode derivative by the adjoint: with the weighting linear, a_w = W a, the tangent is
    d a_rms = <W^T W a, da>/(N a_rms), with W^T W a computed once from the primal (one `jax.vjp` of the
    weighting), so each tangent costs a dot product instead of an FFT pair (equal to autodiff of the
    plain composition to rounding: tests/test_metrics.py).
    """
    check_positive("dt", dt, "s", shape=())
    return _wk_weighted_rms(_as_signal("acceleration", acceleration, "m/s^2"), dt)


@jax.custom_jvp
def _wk_weighted_rms(acceleration, dt):
    return rms(wk_weighted(acceleration, dt))


@functools.partial(_wk_weighted_rms.defjvp, symbolic_zeros=True)
def _wk_weighted_rms_jvp(primals, tangents):
    a, dt = primals
    a_dot, dt_dot = tangents
    weighted, weighting_vjp = jax.vjp(lambda x: wk_weighted(x, dt), a)
    value = rms(weighted)
    tangent = jnp.zeros_like(value)
    if not isinstance(a_dot, jax.custom_derivatives.SymbolicZero):
        (adjoint,) = weighting_vjp(weighted)
        zero = value == 0  # the zero gradient of `rms` at a zero signal; a NaN value keeps a NaN tangent
        scale = jnp.where(zero, 0.0, 1.0 / (a.shape[-1] * jnp.where(zero, 1.0, value)))
        tangent = tangent + jnp.sum(adjoint * a_dot, axis=-1) * scale
    if not isinstance(dt_dot, jax.custom_derivatives.SymbolicZero):
        tangent = tangent + jax.jvp(lambda t: rms(wk_weighted(a, t)), (dt,), (dt_dot,))[1]
    return value, tangent


def vdv(acceleration: jax.typing.ArrayLike, dt: jax.typing.ArrayLike, weighted: bool = True) -> jax.Array:
    r"""Fourth-power vibration dose value, $\mathrm{VDV} = \big(\int_0^T a_w^4(t)\,dt\big)^{1/4}$.

    The integral is the rectangle sum $\Delta t \sum_n a_n^4$ (exact for a sampled sine over whole
    periods).

    Source: ISO 2631-1:1997 Sec. 6.3.2.

    Args:
        acceleration: Acceleration, m/s^2, shape `(..., N)`.
        dt: Sample interval, s, > 0.
        weighted: Static; apply the Wk weighting first (ISO definition) when True, else use
            `acceleration` as given (e.g. already weighted).

    Returns:
        VDV, m/s^1.75, shape `(...)`.
    """
    check_positive("dt", dt, "s", shape=())
    check_flag("weighted", weighted)  # static: "no" or None would be read as a truth value
    a = wk_weighted(acceleration, dt) if weighted else _as_signal("acceleration", acceleration, "m/s^2")
    return _safe_root(jnp.sum(a**4, axis=-1) * dt, 0.25)


def peak(x: jax.typing.ArrayLike) -> jax.Array:
    """Peak magnitude over the last axis, max_n |x_n|.

    Args:
        x: Signal, any unit, shape `(..., N)`.

    Returns:
        Peak in the unit of `x`, shape `(...)`.
    """
    return jnp.max(jnp.abs(_as_signal("x", x)), axis=-1)


def crest_factor(x: jax.typing.ArrayLike) -> jax.Array:
    """Crest factor, peak(x) / rms(x); 0 for an all-zero signal.

    For the ISO quantity pass the *weighted* acceleration (`wk_weighted`): ISO 2631-1 regards the
    basic RMS method as insufficient above a crest factor of 9.

    Source: ISO 2631-1:1997 Sec. 6.2.1 and 6.3.

    Args:
        x: Signal, any unit, shape `(..., N)`.

    Returns:
        Dimensionless crest factor, shape `(...)`.
    """
    x_rms = rms(x)
    zero = x_rms == 0  # only an all-zero signal: a NaN signal keeps its NaN
    safe_rms = jnp.where(zero, jnp.ones_like(x_rms), x_rms)
    return jnp.where(zero, jnp.zeros_like(x_rms), peak(x) / safe_rms)


def tyre_load_metrics(
    tyre_force: jax.typing.ArrayLike, static_tyre_force: jax.typing.ArrayLike
) -> dict[str, jax.Array]:
    r"""Road-holding measures of a tyre (vertical) force history.

    $$F_{min} = \min_n F_n,\qquad F_{dyn,rms} = \mathrm{rms}(F - F_{static}),\qquad
      \mathrm{DLC} = F_{dyn,rms} / F_{static}.$$

    F_min <= 0 means the wheel left the ground; the dynamic load coefficient (DLC) is the standard
    road-damage and road-holding measure, about 0.05 to 0.4 for heavy vehicles.

    Source: Sweatman, "A study of dynamic wheel forces in axle group suspensions of heavy vehicles",
    ARRB Special Report 27 (1983); Cebon, Handbook of Vehicle-Road Interaction (1999), Ch. 2.

    Args:
        tyre_force: Tyre vertical force, N, compressive positive, shape `(..., N_t)`.
        static_tyre_force: Static tyre load, N, > 0, shape broadcastable to `(...)`.

    Returns:
        Dict with `min_tyre_force` (N), `dynamic_tyre_load_rms` (N) and `dynamic_load_coefficient`
        (-), each of shape `(...)`.
    """
    check_positive("static_tyre_force", static_tyre_force, "N")
    force = _as_signal("tyre_force", tyre_force, "N")
    batch = force.shape[:-1]
    try:
        fits = np.broadcast_shapes(np.shape(static_tyre_force), batch) == batch
    except ValueError:
        fits = False
    if not fits:  # a static load of another batch would broadcast the results to a shape of neither
        raise ValueError(
            f"static_tyre_force has shape {np.shape(static_tyre_force)}: expected a shape that broadcasts to the "
            f"tyre force's batch shape {batch} (tyre_force has shape {force.shape}, time last)"
        )
    static = jnp.asarray(static_tyre_force, dtype=force.dtype)
    dynamic_rms = rms(force - static[..., None])
    return {
        "min_tyre_force": jnp.min(force, axis=-1),
        "dynamic_tyre_load_rms": dynamic_rms,
        "dynamic_load_coefficient": dynamic_rms / static,
    }


def travel_metrics(compression: jax.typing.ArrayLike) -> dict[str, jax.Array]:
    r"""Working-space measures of a strut compression history (from static, compression positive).

    $$c_{max} = \max_n c_n,\qquad e_{max} = \max_n (-c_n),\qquad c_{rms} = \mathrm{rms}(c).$$

    Compare `max_compression` with the bump-stop clearance and `max_extension` with the rebound
    clearance.

    Args:
        compression: Strut compression relative to the static position, m, shape `(..., N)`.

    Returns:
        Dict with `max_compression` (m), `max_extension` (m) and `rms_travel` (m), each of shape
        `(...)`.
    """
    c = _as_signal("compression", compression, "m")
    return {
        "max_compression": jnp.max(c, axis=-1),
        "max_extension": jnp.max(-c, axis=-1),
        "rms_travel": rms(c),
    }


__all__ = [
    "crest_factor",
    "peak",
    "rms",
    "travel_metrics",
    "tyre_load_metrics",
    "vdv",
    "wk_frequency_response",
    "wk_weighted",
    "wk_weighted_iir",
    "wk_weighted_rms",
]
