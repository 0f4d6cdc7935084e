"""Tests of hpsjax.metrics: ISO 2631-1 Table 3, SciPy freqs, closed forms, finite differences."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.test_util import check_grads
from scipy import signal

from hpsjax import metrics


def _sine(frequency, duration, dt, amplitude=1.0):
    t = np.arange(round(duration / dt)) * dt
    return amplitude * np.sin(2.0 * np.pi * frequency * t)


# ISO 2631-1:1997 Table 3, weighting Wk (quoted to three significant digits).
@pytest.mark.parametrize(
    ("frequency", "table_value"),
    [
        (0.5, 0.418),
        (1.0, 0.482),
        (2.0, 0.531),
        (4.0, 0.967),
        (6.3, 1.054),
        (8.0, 1.036),
        (80.0, 0.132),
    ],
)
def test_wk_magnitude_matches_iso_table(frequency, table_value):
    magnitude = float(jnp.abs(metrics.wk_frequency_response(frequency)))
    assert magnitude == pytest.approx(table_value, rel=5e-3)


def test_wk_upward_step_without_gain_factor():
    # The (omega6/omega5)^2-scaled H_s would give 0.964 at 1 Hz, twice the table value.
    magnitude = float(jnp.abs(metrics.wk_frequency_response(1.0)))
    assert abs(magnitude - 0.482) < abs(magnitude * (3.35 / 2.37) ** 2 - 0.482)


def test_wk_matches_scipy_freqs_of_expanded_polynomials():
    corners = {"w1": 0.4, "w2": 100.0, "w3": 12.5, "w4": 12.5, "w5": 2.37, "w6": 3.35}  # Hz
    w = {name: 2 * np.pi * f for name, f in corners.items()}
    q = 1 / np.sqrt(2)
    numerators = [[1, 0, 0], [w["w2"] ** 2], [1 / w["w3"], 1], [1, w["w5"] / 0.91, w["w5"] ** 2]]
    denominators = [
        [1, w["w1"] / q, w["w1"] ** 2],
        [1, w["w2"] / q, w["w2"] ** 2],
        [1 / w["w4"] ** 2, 1 / (0.63 * w["w4"]), 1],
        [1, w["w6"] / 0.91, w["w6"] ** 2],
    ]
    b, a = np.array([1.0]), np.array([1.0])
    for numerator, denominator in zip(numerators, denominators, strict=True):
        b, a = np.polymul(b, numerator), np.polymul(a, denominator)
    frequency = np.logspace(-1, 2.6, 37)
    _, expected = signal.freqs(b, a, worN=2 * np.pi * frequency)
    np.testing.assert_allclose(np.asarray(metrics.wk_frequency_response(frequency)), expected, rtol=1e-10)


@pytest.mark.parametrize("frequency", [1.0, 4.0, 10.0])
def test_weighted_rms_of_sine_after_transient(frequency):
    dt, amplitude = 1e-3, 2.0
    weighted = metrics.wk_weighted(_sine(frequency, 20.0, dt, amplitude), dt)
    settled = weighted[int(10.0 / dt) :]  # 10 s of whole periods after the 0.4 Hz high-pass settles
    expected = amplitude / np.sqrt(2) * float(jnp.abs(metrics.wk_frequency_response(frequency)))
    assert float(metrics.rms(settled)) == pytest.approx(expected, rel=5e-3)


@pytest.mark.parametrize("dt", [1e-3, 5e-4])
@pytest.mark.parametrize("kind", ["noise", 1.0, 4.0, 10.0])
def test_fft_and_iir_weighting_agree(dt, kind):
    if kind == "noise":
        x = np.random.default_rng(0).standard_normal(round(20.0 / dt))
        start = 0
    else:
        x = _sine(kind, 20.0, dt)
        start = int(10.0 / dt)
    fft_rms = metrics.rms(metrics.wk_weighted(x, dt)[start:])
    iir_rms = metrics.rms(metrics.wk_weighted_iir(x, dt)[start:])
    assert float(fft_rms) == pytest.approx(float(iir_rms), rel=1e-2)


def test_fft_and_iir_agree_sample_by_sample_for_smooth_input():
    dt = 1e-3
    x = _sine(2.0, 10.0, dt) + 0.5 * _sine(7.0, 10.0, dt)
    fft = np.asarray(metrics.wk_weighted(x, dt))
    iir = np.asarray(metrics.wk_weighted_iir(x, dt))
    assert np.max(np.abs(fft - iir)) < 5e-3 * np.max(np.abs(iir))


def test_weighting_removes_dc():
    dt = 1e-3
    weighted = metrics.wk_weighted(np.ones(20000), dt)
    assert abs(float(weighted[-1])) < 1e-3


def test_vdv_of_sine_closed_form():
    dt, amplitude, duration = 1e-3, 2.0, 5.0
    x = _sine(2.0, duration, dt, amplitude)
    expected = amplitude * (3 * duration / 8) ** 0.25
    assert float(metrics.vdv(x, dt, weighted=False)) == pytest.approx(expected, rel=1e-10)


def test_weighted_vdv_of_sine_scales_with_wk():
    dt, duration, frequency = 1e-3, 30.0, 4.0
    x = _sine(frequency, duration, dt)
    gain = float(jnp.abs(metrics.wk_frequency_response(frequency)))
    expected = gain * (3 * duration / 8) ** 0.25
    assert float(metrics.vdv(x, dt)) == pytest.approx(expected, rel=1e-2)


def test_peak_rms_crest_factor_of_sine():
    x = _sine(5.0, 2.0, 1e-3, amplitude=3.0)
    assert float(metrics.peak(x)) == pytest.approx(3.0, rel=1e-6)
    assert float(metrics.rms(x)) == pytest.approx(3.0 / np.sqrt(2), rel=1e-10)
    assert float(metrics.crest_factor(x)) == pytest.approx(np.sqrt(2), rel=1e-6)


def test_gradients_match_finite_differences():
    dt = 1e-3
    x = jnp.asarray(np.random.default_rng(1).standard_normal(64))
    check_grads(metrics.rms, (x,), order=1, modes=("rev",))
    check_grads(lambda a: metrics.vdv(a, dt, weighted=False), (x,), order=1, modes=("rev",))
    check_grads(lambda a: metrics.vdv(a, dt), (x,), order=1, modes=("rev",))
    check_grads(lambda a: metrics.wk_weighted_rms(a, dt), (x,), order=1, modes=("rev",))
    check_grads(lambda a: metrics.crest_factor(a), (x,), order=1, modes=("rev",))


def test_gradient_with_respect_to_amplitude_central_difference():
    dt = 1e-3
    x = jnp.asarray(_sine(3.0, 4.0, dt) + 0.3 * _sine(11.0, 4.0, dt))

    def objective(scale):
        return metrics.wk_weighted_rms(scale * x, dt) + metrics.vdv(scale * x, dt)

    h = 1e-5
    central = (objective(1.3 + h) - objective(1.3 - h)) / (2 * h)
    assert float(jax.grad(objective)(1.3)) == pytest.approx(float(central), rel=1e-7)


def test_gradients_finite_at_zero_signal():
    zeros = jnp.zeros(128)
    for fn in (
        metrics.rms,
        metrics.crest_factor,
        lambda a: metrics.vdv(a, 1e-3),
        lambda a: metrics.vdv(a, 1e-3, weighted=False),
        lambda a: metrics.wk_weighted_rms(a, 1e-3),
    ):
        gradient = jax.grad(fn)(zeros)
        assert np.all(np.isfinite(gradient))
        np.testing.assert_array_equal(gradient, 0.0)


def test_a_nan_or_infinite_signal_is_not_reported_as_zero():
    # a diverged run must not read as a perfectly smooth one: NaN and inf propagate through the root of the metric,
    # in the value and in the forward-mode tangent (the custom JVP of the Wk RMS)
    signal_ = jnp.asarray(_sine(3.0, 2.0, 1e-3))
    for bad, expected in ((jnp.nan, np.isnan), (jnp.inf, lambda v: np.isnan(v) or np.isinf(v))):
        x = signal_.at[700].set(bad)
        for fn in (
            metrics.rms,
            lambda a: metrics.vdv(a, 1e-3),
            lambda a: metrics.vdv(a, 1e-3, weighted=False),
            lambda a: metrics.wk_weighted_rms(a, 1e-3),
        ):
            assert expected(float(fn(x)))
    _, tangent = jax.jvp(lambda a: metrics.wk_weighted_rms(a, 1e-3), (signal_.at[5].set(jnp.nan),), (signal_,))
    assert np.isnan(float(tangent))


def test_vmap_and_broadcasting_equal_a_loop():
    dt = 1e-3
    batch = jnp.asarray(np.random.default_rng(2).standard_normal((3, 2000)))
    loop = np.array([float(metrics.wk_weighted_rms(row, dt)) for row in batch])
    np.testing.assert_allclose(jax.vmap(metrics.wk_weighted_rms, in_axes=(0, None))(batch, dt), loop, rtol=1e-12)
    np.testing.assert_allclose(metrics.wk_weighted_rms(batch, dt), loop, rtol=1e-12)
    iir_loop = np.array([float(metrics.rms(metrics.wk_weighted_iir(row, dt))) for row in batch])
    np.testing.assert_allclose(metrics.rms(metrics.wk_weighted_iir(batch, dt)), iir_loop, rtol=1e-12)
    vdv_loop = np.array([float(metrics.vdv(row, dt)) for row in batch])
    np.testing.assert_allclose(jax.jit(jax.vmap(metrics.vdv, in_axes=(0, None)))(batch, dt), vdv_loop, rtol=1e-12)


def test_jit_with_traced_dt_matches_eager():
    x = jnp.asarray(_sine(4.0, 3.0, 1e-3))
    eager = metrics.wk_weighted_rms(x, 1e-3)
    assert float(jax.jit(metrics.wk_weighted_rms)(x, 1e-3)) == pytest.approx(float(eager), rel=1e-12)


@pytest.mark.parametrize("fn", [metrics.wk_weighted, metrics.wk_weighted_iir, metrics.wk_weighted_rms, metrics.vdv])
@pytest.mark.parametrize("dt", [0.0, -1e-3])
def test_non_positive_dt_raises(fn, dt):
    with pytest.raises(ValueError, match=r"dt = .* s is outside"):
        fn(np.zeros(16), dt)


def test_fft_length_too_short_raises():
    with pytest.raises(ValueError, match="fft_length"):
        metrics.wk_weighted(np.zeros(16), 1e-3, fft_length=16)


def test_default_fft_length_is_the_smallest_fast_length():
    for n in (1, 7, 100, 2000, 6000, 10_000, 10_241, 30_000):
        length = metrics._fft_length(n)
        assert length >= 2 * n
        odd = length >> (length & -length).bit_length() - 1
        assert odd in (1, 3, 5)
        # no smaller 2^k, 3 2^k or 5 2^k reaches 2N
        assert all(m << k < 2 * n or m << k >= length for m in (1, 3, 5) for k in range(40))


def test_default_fft_length_matches_a_longer_transform():
    """The default DFT length (20,480 for 10,000 samples) and the next power of two give the same RMS: the
    L-periodic impulse response's wrap-around is far below rounding for a 10 s record."""
    x = jnp.asarray(np.random.default_rng(5).standard_normal(10_000))
    short = metrics.rms(metrics.wk_weighted(x, 1e-3))
    long = metrics.rms(metrics.wk_weighted(x, 1e-3, fft_length=32_768))
    assert float(short) == pytest.approx(float(long), rel=1e-8)


def test_wk_rms_adjoint_jvp_equals_autodiff_of_the_composition():
    """`wk_weighted_rms`'s custom JVP (the adjoint form) against autodiff of rms(wk_weighted(a, dt)): forward
    mode with a batch of tangents, reverse mode, the dt derivative, and second order. (The first-order check
    against finite differences is `test_gradients_match_finite_differences`.)"""
    dt = 1e-3
    rng = np.random.default_rng(4)
    a = jnp.asarray(rng.standard_normal((3, 700)))
    tangents = jnp.asarray(rng.standard_normal((2, 3, 700)))

    def plain(x, step):
        return metrics.rms(metrics.wk_weighted(x, step))

    def derivatives(f):
        jvps = jax.vmap(lambda t: jax.jvp(lambda x: f(x, dt), (a,), (t,))[1])(tangents)
        grad = jax.grad(lambda x: f(x, dt).sum())(a)
        grad_dt = jax.grad(lambda s: f(a, s).sum())(dt)
        hessian = jax.hessian(lambda c: f(c * a[0, :50], dt))(1.5)
        return jvps, grad, grad_dt, hessian

    custom, reference = jax.jit(lambda: derivatives(metrics.wk_weighted_rms))(), jax.jit(lambda: derivatives(plain))()
    for got, want, atol in zip(custom, reference, (1e-15, 1e-15, 0.0, 1e-13)):
        np.testing.assert_allclose(got, want, rtol=1e-10, atol=atol)


def test_tyre_load_metrics():
    static, amplitude = 20e3, 3e3
    force = static + _sine(2.0, 2.0, 1e-3, amplitude)
    result = metrics.tyre_load_metrics(jnp.stack([force, force]), jnp.array([static, static]))
    np.testing.assert_allclose(result["min_tyre_force"], static - amplitude, rtol=1e-6)
    np.testing.assert_allclose(result["dynamic_tyre_load_rms"], amplitude / np.sqrt(2), rtol=1e-10)
    np.testing.assert_allclose(result["dynamic_load_coefficient"], amplitude / np.sqrt(2) / static, rtol=1e-10)
    with pytest.raises(ValueError, match="static_tyre_force"):
        metrics.tyre_load_metrics(force, -1.0)


def test_travel_metrics():
    compression = 0.02 + _sine(1.0, 1.0, 1e-3, 0.05)
    result = metrics.travel_metrics(compression)
    assert float(result["max_compression"]) == pytest.approx(0.07, rel=1e-6)
    assert float(result["max_extension"]) == pytest.approx(0.03, rel=1e-5)
    assert float(result["rms_travel"]) == pytest.approx(np.sqrt(0.02**2 + 0.05**2 / 2), rel=1e-10)
