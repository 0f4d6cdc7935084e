"""Tests of hpsjax.tyre: the Magic Formula against its closed form, published properties, relaxation, gradients."""

import dataclasses
import math
import re
import warnings
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.test_util import check_grads
from scipy.integrate import solve_ivp
from scipy.optimize import minimize_scalar

from hpsjax.tyre import (
    RADIAL_CORNERING_COEFFICIENT,
    MagicFormulaTyre,
    default_tyre,
    kinematic_slip_angle,
    read_tir,
    slip_angle_rate,
    write_tir,
)

#: An asymmetric tyre with every lateral term active: Chrono's UAZ 225/75 R16 PAC2002 set (lateral block of
#: data/vehicle/uaz/tire/UAZBUS_Pac02Tire.tir, FNOMIN x LFZO folded in).
ASYMMETRIC = MagicFormulaTyre(
    FNOMIN=4000.0 * 1.449275362,
    PCY1=1.3223,
    PDY1=1.0141,
    PDY2=-0.12274,
    PDY3=-1.0426,
    PEY1=-0.63772,
    PEY2=-0.050782,
    PEY3=-0.27333,
    PEY4=-8.3143,
    PKY1=-19.797,
    PKY2=1.7999,
    PKY3=0.0095418,
    PHY1=0.0011453,
    PHY2=-6.6688e-05,
    PHY3=0.044112,
    PVY1=0.031305,
    PVY2=-0.0085749,
    PVY3=-0.092912,
    PVY4=-0.27907,
    relaxation_length=0.55,
)


def reference_force(tyre, alpha, fz, gamma=0.0):
    """MF 5.2 pure side slip written out from Pacejka (2012), eqs. (4.E19)-(4.E30), in the ISO-W frame (numpy).

    Independent of the library's rearrangement (sin(2 atan u) kept as is, B_y = K_ya/(C_y D_y)).
    """
    t = tyre
    alpha_iso = -alpha  # the library's slip angle is minus the ISO one
    dfz = (fz - t.FNOMIN) / t.FNOMIN
    shy = t.PHY1 + t.PHY2 * dfz + t.PHY3 * gamma
    ay = alpha_iso + shy
    cy = t.PCY1
    muy = (t.PDY1 + t.PDY2 * dfz) * (1.0 - t.PDY3 * gamma**2)
    dy = muy * fz
    ey = min((t.PEY1 + t.PEY2 * dfz) * (1.0 - (t.PEY3 + t.PEY4 * gamma) * np.sign(ay)), 1.0)
    kya = t.PKY1 * t.FNOMIN * math.sin(2.0 * math.atan(fz / (t.PKY2 * t.FNOMIN))) * (1.0 - t.PKY3 * abs(gamma))
    by = kya / (cy * dy)
    svy = fz * (t.PVY1 + t.PVY2 * dfz + (t.PVY3 + t.PVY4 * dfz) * gamma)
    return dy * math.sin(cy * math.atan(by * ay - ey * (by * ay - math.atan(by * ay)))) + svy


@pytest.mark.parametrize("tyre", [default_tyre(), ASYMMETRIC], ids=["default", "asymmetric"])
@pytest.mark.parametrize("gamma", [0.0, 0.05, -0.03])
def test_force_matches_closed_form(tyre, gamma):
    loads = np.array([300.0, 2500.0, 7000.0, 12000.0])[:, None]
    slips = np.array([-0.6, -0.1, -0.01, 0.003, 0.05, 0.2, 1.0])[None, :]
    got = np.asarray(tyre.lateral_force(slips, loads, gamma))
    expected = np.vectorize(lambda a, f: reference_force(tyre, a, f, gamma))(slips, loads)
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-9)


def test_sign_convention():
    """A wheel sliding to the right (v_sy < 0, e.g. steered left) has alpha > 0 and is pushed to the left."""
    tyre = default_tyre()
    alpha = kinematic_slip_angle(-0.5, 10.0)
    assert float(alpha) == pytest.approx(math.atan(0.05))
    assert float(tyre.lateral_force(alpha, 7000.0)) > 0.0
    assert float(tyre.cornering_stiffness(7000.0)) > 0.0
    # symmetric tyre: F_y is odd in alpha
    a = jnp.linspace(-0.8, 0.8, 41)
    np.testing.assert_allclose(tyre.lateral_force(a, 5000.0), -tyre.lateral_force(-a, 5000.0), atol=1e-9)


@pytest.mark.parametrize("fz", [1000.0, 7000.0, 15000.0])
def test_peak_is_d(fz):
    tyre = default_tyre()
    force = jax.jit(tyre.lateral_force)
    result = minimize_scalar(
        lambda a: -float(force(a, fz)), bounds=(0.01, 1.2), method="bounded", options={"xatol": 1e-10}
    )
    peak = -result.fun
    mu = tyre.PDY1 + tyre.PDY2 * (fz - tyre.FNOMIN) / tyre.FNOMIN
    assert peak == pytest.approx(mu * fz, rel=1e-9)
    assert float(tyre.peak_force(fz)) == pytest.approx(mu * fz, rel=1e-14)
    # at the peak C atan(phi) = pi/2 (Pacejka 2012, eq. 4.50)
    slope = float(tyre.cornering_stiffness(fz)) / (tyre.PCY1 * mu * fz)
    x = slope * result.x
    e = tyre.PEY1 + tyre.PEY2 * (fz - tyre.FNOMIN) / tyre.FNOMIN
    assert tyre.PCY1 * math.atan(x - e * (x - math.atan(x))) == pytest.approx(math.pi / 2, abs=1e-4)


def test_cornering_stiffness_is_bcd_and_load_dependence():
    """C_a = B C D = -PKY1 F_z0 sin(2 atan(F_z/(PKY2 F_z0))), peaking at F_z = PKY2 F_z0 with -PKY1 F_z0."""
    tyre = default_tyre()
    loads = np.linspace(100.0, 25000.0, 20)
    expected = -tyre.PKY1 * tyre.FNOMIN * np.sin(2.0 * np.arctan(loads / (tyre.PKY2 * tyre.FNOMIN)))
    np.testing.assert_allclose(tyre.cornering_stiffness(loads), expected, rtol=1e-13)
    autodiff = jax.vmap(jax.grad(tyre.lateral_force), in_axes=(None, 0))(0.0, jnp.asarray(loads))
    np.testing.assert_allclose(autodiff, expected, rtol=1e-12)
    stiffness = jax.jit(tyre.cornering_stiffness)
    best = minimize_scalar(lambda f: -float(stiffness(f)), bounds=(1e3, 3e4), method="bounded", options={"xatol": 1e-6})
    assert best.x == pytest.approx(tyre.PKY2 * tyre.FNOMIN, rel=1e-5)
    assert -best.fun == pytest.approx(-tyre.PKY1 * tyre.FNOMIN, rel=1e-10)
    # the default tyre's published anchor: 0.15 F_z per degree at F_z0 (Gillespie 1992)
    assert float(tyre.cornering_stiffness(tyre.FNOMIN)) == pytest.approx(0.15 * 180 / math.pi * tyre.FNOMIN)
    assert RADIAL_CORNERING_COEFFICIENT == pytest.approx(8.594, abs=1e-3)
    # degressive: doubling the load less than doubles the cornering stiffness (load transfer loses grip)
    pair = tyre.cornering_stiffness(jnp.array([3000.0, 6000.0]))
    assert float(pair[1]) < 2.0 * float(pair[0])


@pytest.mark.parametrize("gamma", [0.0, 0.04])
@pytest.mark.parametrize("fz", [800.0, 5797.0, 11000.0])
def test_cornering_stiffness_with_shifts_matches_autodiff(fz, gamma):
    analytic = float(ASYMMETRIC.cornering_stiffness(fz, gamma))
    autodiff = float(jax.grad(ASYMMETRIC.lateral_force)(0.0, fz, gamma))
    assert analytic == pytest.approx(autodiff, rel=1e-12)
    assert analytic > 0.0


def _force(tyre, alpha, load, gamma):
    return tyre.lateral_force(alpha, load, gamma)


# module level, so that every tyre and load reuses one compilation
_FORCE_GRADIENTS = jax.jit(jax.grad(_force, argnums=(0, 1, 2, 3)))
_LOAD_CURVATURE = jax.jit(jax.hessian(_force, argnums=2))


@pytest.mark.parametrize("fz", [0.0, -500.0, -1e-12])
def test_lift_off_zero_force_finite_gradients(fz):
    for tyre in (default_tyre(), ASYMMETRIC):
        assert float(tyre.lateral_force(0.1, fz, 0.02)) == 0.0
        assert float(tyre.cornering_stiffness(fz)) == 0.0
        grads = _FORCE_GRADIENTS(tyre, 0.1, fz, 0.02)
        assert all(np.all(np.isfinite(leaf)) for leaf in jax.tree_util.tree_leaves(grads))
        assert np.isfinite(float(_LOAD_CURVATURE(tyre, 0.1, fz, 0.02)))


def test_force_continuous_at_touchdown():
    """F_y -> 0 linearly as F_z -> 0+, with a finite load derivative just above touchdown."""
    tyre = default_tyre()
    small = jnp.array([1e-6, 1e-3, 1.0])
    force = tyre.lateral_force(0.1, small)
    ratio = np.asarray(force) / np.asarray(small)
    assert np.all(np.isfinite(ratio))
    np.testing.assert_allclose(ratio[:2], ratio[2], rtol=1e-3)
    assert np.isfinite(float(jax.grad(tyre.lateral_force, argnums=1)(0.1, 1e-9)))


@pytest.mark.parametrize("tyre", [default_tyre(), ASYMMETRIC], ids=["default", "asymmetric"])
def test_check_grads(tyre):
    # loads and forces in kN so that every argument is O(1) for the finite differences; eps = 1e-5 because the
    # curve bends on a slip scale 1/B ~ 0.15 rad and check_grads' inner products cancel: the central-difference
    # truncation error (~eps^2, checked to converge as eps^2) exceeds rtol 1e-5 at the default eps = 1e-4
    def force_kn(alpha, load_kn, gamma):
        return tyre.lateral_force(alpha, 1e3 * load_kn, gamma) / 1e3

    check_grads(force_kn, (0.07, 4.5, 0.01), order=2, modes=("fwd",), eps=1e-5)
    check_grads(force_kn, (0.07, 4.5, 0.01), order=1, modes=("rev",), eps=1e-5)
    # (not at camber 0: MF 5.2's (1 - PKY3 |gamma|) has a kink there)
    check_grads(force_kn, (-0.3, 9.0, -0.02), order=1, modes=("fwd", "rev"), eps=1e-5)
    check_grads(lambda t: t.lateral_force(0.07, 4500.0, 0.01) / 1e3, (tyre,), order=1, modes=("fwd", "rev"), eps=1e-5)
    check_grads(lambda f: tyre.cornering_stiffness(1e3 * f) / 1e3, (4.5,), order=1, modes=("fwd", "rev"))


def test_vmap_equals_loop():
    tyre = default_tyre()
    alpha = jnp.linspace(-0.3, 0.3, 4)
    loads = jnp.linspace(2000.0, 9000.0, 4)
    batched = jax.vmap(tyre.lateral_force)(alpha, loads)
    looped = jnp.stack([tyre.lateral_force(a, f) for a, f in zip(alpha, loads)])
    np.testing.assert_allclose(batched, looped, rtol=1e-15)
    stiffness = jnp.array([-8.0, -10.0, -12.0])
    tyres = jax.vmap(lambda k: dataclasses.replace(tyre, PKY1=k))(stiffness)
    batched = jax.vmap(lambda t: t.lateral_force(0.05, 7000.0))(tyres)
    looped = [float(dataclasses.replace(tyre, PKY1=float(k)).lateral_force(0.05, 7000.0)) for k in stiffness]
    np.testing.assert_allclose(batched, looped, rtol=1e-14)


def test_relaxation_step_reaches_63_percent_after_sigma():
    """Step in lateral slip velocity at t = 0: alpha(t) = alpha_kin (1 - exp(-V t/sigma)), 63.2 % at t = sigma/V."""
    speed, sigma, v_sy = 15.0, 0.57, -0.8
    alpha_kin = -math.atan(v_sy / speed)

    def rate(t, y):
        return [float(slip_angle_rate(y[0], v_sy, speed, sigma))]

    t_relax = sigma / speed
    solution = solve_ivp(rate, (0.0, 3 * t_relax), [0.0], rtol=1e-11, atol=1e-14, dense_output=True)
    assert solution.sol(t_relax)[0] / alpha_kin == pytest.approx(1.0 - math.exp(-1.0), rel=1e-8)
    times = np.linspace(0.0, 3 * t_relax, 7)
    np.testing.assert_allclose(
        solution.sol(times)[0], alpha_kin * (1.0 - np.exp(-speed * times / sigma)), rtol=1e-8, atol=1e-14
    )
    # the relaxed force lags: at sigma/V it is short of the steady-state force
    tyre = default_tyre()
    lagging = tyre.lateral_force(solution.sol(t_relax)[0], 7000.0) / tyre.lateral_force(alpha_kin, 7000.0)
    assert 0.5 < float(lagging) < 0.7


def test_kinematic_slip_is_exact_at_large_angles():
    np.testing.assert_allclose(kinematic_slip_angle(jnp.array([-10.0, 10.0]), 10.0), [math.pi / 4, -math.pi / 4])
    assert float(slip_angle_rate(0.2, -1.0, 10.0, 0.5)) == pytest.approx(20.0 * (math.atan(0.1) - 0.2))


@pytest.mark.parametrize(
    ("change", "name"),
    [
        ({"PKY1": 10.0}, "PKY1"),
        ({"FNOMIN": 0.0}, "FNOMIN"),
        ({"PCY1": 2.5}, "PCY1"),
        ({"PDY1": -1.0}, "PDY1"),
        ({"relaxation_length": 0.0}, "relaxation_length"),
        ({"PKY2": float("nan")}, "PKY2"),
        ({"PDY2": -0.6}, "PDY1 + 2 PDY2"),
    ],
)
def test_validate_rejects(change, name):
    with pytest.raises(ValueError, match=re.escape(name)):
        default_tyre().replace(**change).validate()


# ----- .tir files ------------------------------------------------------------------------------------------

CONFIG_TIR = Path(__file__).resolve().parents[1] / "configs" / "defender_235_85R16.tir"

#: A PAC2002-style file in the layout Adams and Chrono write: header, '$' and '!' comments, quoted strings,
#: unknown sections (with a table), unknown keys, scaling factors, a Fortran exponent. Written for this test.
SAMPLE_TIR = """[MDI_HEADER]
FILE_TYPE                ='tir'
FILE_VERSION             =3.0
FILE_FORMAT              ='ASCII'
! : TIRE_VERSION : PAC2002
$----------------------------------------------------------------units
[UNITS]
LENGTH                   ='meter'
FORCE                    ='newton'
ANGLE                    ='radian'
$----------------------------------------------------------------model
[MODEL]
PROPERTY_FILE_FORMAT     ='PAC2002'
USE_MODE                 = 14                   $Tyre use switch (IUSED)
TYRESIDE                 = 'LEFT'
$-----------------------------------------------------------dimensions
[DIMENSION]
UNLOADED_RADIUS          = 0.4                  $Free tyre radius
WIDTH                    = 0.235
[SHAPE]
{radial width}
 1.0    0.0
 1.0    0.4
[VERTICAL]
VERTICAL_STIFFNESS       = 2.5e+005             $Tyre vertical stiffness
FNOMIN                   = 5000                 $Nominal wheel load
[SCALING_COEFFICIENTS]
LFZO                     = 1.2
LKY                      = 0.9
LMUY                     = 1.1
[LONGITUDINAL_COEFFICIENTS]
PCX1                     = 1.65
[LATERAL_COEFFICIENTS]
PCY1                     = 1.3                  $Shape factor Cfy for lateral forces
PDY1                     = 0.95
PDY2                     = -0.1
PEY1                     = -0.5D+00             $Fortran exponent
PEY2                     = -0.05
PKY1                     = -12.0
PKY2                     = 1.8
PHY1                     = 0.002
PVY1                     = 0.01
RBY1                     = 7.0                  $combined slip: not read
PTY1                     = 2.0
PTY2                     = 2.0
"""


def test_read_sample_tir_folds_scaling(tmp_path):
    file = tmp_path / "sample.tir"
    file.write_text(SAMPLE_TIR)
    tyre = read_tir(file)
    assert tyre.FNOMIN == pytest.approx(6000.0)  # FNOMIN x LFZO
    assert tyre.PKY1 == pytest.approx(-10.8)  # x LKY
    assert (tyre.PDY1, tyre.PDY2) == pytest.approx((1.045, -0.11))  # x LMUY
    assert tyre.PVY1 == pytest.approx(0.011)  # x LVY LMUY
    assert tyre.PEY1 == -0.5 and tyre.PHY1 == 0.002 and tyre.PCY1 == 1.3 and tyre.PDY3 == 0.0
    # sigma = PTY1 sin(2 atan(1/PTY2)) R0 LFZO
    assert tyre.relaxation_length == pytest.approx(2.0 * math.sin(2.0 * math.atan(0.5)) * 0.4 * 1.2)
    assert float(tyre.cornering_stiffness(6000.0)) == pytest.approx(
        10.8 * 6000.0 * math.sin(2.0 * math.atan(1.0 / 1.8)), rel=2e-3
    )  # the small PHY1 shift
    assert read_tir(file, relaxation_length=0.7).relaxation_length == 0.7


def test_config_tir_is_the_default_tyre():
    assert read_tir(CONFIG_TIR) == default_tyre()


@pytest.mark.parametrize("tyre", [default_tyre(), ASYMMETRIC], ids=["default", "asymmetric"])
def test_tir_round_trip(tmp_path, tyre):
    file = tmp_path / "tyre.tir"
    write_tir(tyre, file)
    assert read_tir(file) == tyre


def _replace(text, old, new):
    assert old in text
    return text.replace(old, new)


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda t: _replace(t, "PKY1                     = -12.0\n", ""), r"missing required key PKY1"),
        (lambda t: _replace(t, "FNOMIN                   = 5000", "FNOMIN = "), r"line 26: malformed line"),
        (lambda t: _replace(t, "PDY1                     = 0.95", "PDY1 = abc"), r"line 35, key PDY1: value 'abc'"),
        (lambda t: _replace(t, "PDY1                     = 0.95", "PDY1 = '0.95'"), r"line 35, key PDY1"),
        (lambda t: _replace(t, "PDY1                     = 0.95", "PDY1 = nan"), r"key PDY1: .* not a finite"),
        (lambda t: t + "PKY2 = 1.9\n", r"line 46, key PKY2: duplicate key \(first given on line 40"),
        (lambda t: _replace(t, "LENGTH                   ='meter'", "LENGTH = 'furlong'"), r"line 8, key LENGTH"),
        (lambda t: _replace(t, "ANGLE                    ='radian'", "ANGLE = 'degree'"), r"key ANGLE: unit"),
        (lambda t: _replace(t, "PKY1                     = -12.0", "PKY1 = 12.0"), r"line 39, key PKY1"),
        (lambda t: _replace(t, "PTY2                     = 2.0", "PTY2 = 0.0"), r"key PTY2: .*relaxation_length"),
        (lambda t: _replace(t, "PTY1                     = 2.0\n", ""), r"missing PTY1 .*relaxation_length"),
        (lambda t: _replace(t, "PCY1                     = 1.3 ", "PCY1 = 'unterminated "), r"line 34: malformed"),
        (lambda t: "\n".join(line for line in t.splitlines() if not line.startswith("[")), r"no \[SECTION\]"),
    ],
    ids=[
        "missing",
        "empty-value",
        "non-numeric",
        "quoted-number",
        "nan",
        "duplicate",
        "length-unit",
        "angle-unit",
        "positive-pky1",
        "pty2-zero",
        "no-pty1",
        "unterminated-quote",
        "no-sections",
    ],
)
def test_malformed_tir_rejected(tmp_path, edit, match):
    file = tmp_path / "bad.tir"
    file.write_text(edit(SAMPLE_TIR))
    with pytest.raises(ValueError, match=match) as error:
        read_tir(file)
    assert str(file) in str(error.value)


def test_binary_file_rejected(tmp_path):
    file = tmp_path / "tyre.tir"
    file.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(range(256)))
    with pytest.raises(ValueError, match=r"binary data \(byte 0x1a at offset 6\)"):
        read_tir(file)


def test_mf6_terms_warn(tmp_path):
    file = tmp_path / "mf61.tir"
    file.write_text(SAMPLE_TIR + "PKY4 = 1.9\nPKY5 = 0.0\n")
    with pytest.warns(UserWarning, match="PKY4 = 1.9 is an MF 6.x term"):
        read_tir(file)


# ----- bad input: the tyre used directly, outside a FullVehicle ---------------------------------------------


def test_lateral_force_refuses_text_as_a_load():
    with pytest.raises(TypeError, match=r"vertical_load_N = '5000' is not a number: expected a value in .* N"):
        default_tyre().lateral_force(0.05, "5000")


@pytest.mark.parametrize(("change", "name"), [({"PKY2": 0.0}, "PKY2 = 0.0"), ({"FNOMIN": 0.0}, "FNOMIN = 0.0 N")])
@pytest.mark.parametrize("method", ["lateral_force", "cornering_stiffness", "peak_force"])
def test_methods_validate_a_concrete_tyre(change, name, method):
    # these coefficients gave NaN forces (or a wrong peak) when the tyre was used directly
    tyre = default_tyre().replace(**change)
    arguments = (0.05, 5000.0) if method == "lateral_force" else (5000.0,)
    with pytest.raises(ValueError, match=re.escape(name) + r".* is outside the allowed range \(0, inf\)"):
        getattr(tyre, method)(*arguments)
    # a traced tyre is not checked (jit, vmap, grad), and a valid one gives the same force under jit
    np.testing.assert_allclose(
        jax.jit(lambda t: t.lateral_force(0.05, 5000.0))(default_tyre()),
        default_tyre().lateral_force(0.05, 5000.0),
        rtol=1e-14,
    )


def test_lateral_force_shapes_must_broadcast():
    with pytest.raises(ValueError, match=r"slip_angle_rad of shape \(2,\), vertical_load_N of shape \(3,\) and"):
        default_tyre().lateral_force(np.full(2, 0.05), np.full(3, 5000.0))
    with pytest.raises(ValueError, match=r"vertical_load_N of shape \(3,\) and camber_angle_rad of shape \(2,\)"):
        default_tyre().cornering_stiffness(np.full(3, 5000.0), np.zeros(2))


@pytest.mark.parametrize("sigma", [0.0, -0.5])
def test_slip_angle_rate_refuses_a_non_positive_relaxation_length(sigma):
    with pytest.raises(ValueError, match=rf"relaxation_length = {sigma!r} m is outside the allowed range \(0, inf\) m"):
        slip_angle_rate(0.1, -1.0, 10.0, sigma)
    # traced, it is not checked
    assert np.isfinite(float(jax.jit(slip_angle_rate)(0.1, -1.0, 10.0, 0.5)))


def test_read_tir_refuses_text_as_a_relaxation_length(tmp_path):
    file = tmp_path / "sample.tir"
    file.write_text(SAMPLE_TIR)
    with pytest.raises(TypeError, match=r"relaxation_length = '0.3' is not a number: expected a value in \(0, inf\) m"):
        read_tir(file, relaxation_length="0.3")


@pytest.mark.parametrize(
    ("old", "new", "match"),
    [
        (
            "FORCE                    ='newton'",
            "FORCE = 'kN'",
            r"line 26: FNOMIN = 5000.0 with \[UNITS\] FORCE = 'kN' is 5e\+06 N",
        ),
        (
            "LENGTH                   ='meter'",
            "LENGTH = 'mm'",
            r"line 18: UNLOADED_RADIUS = 0.4 with \[UNITS\] LENGTH = 'mm' is 0.0004 m",
        ),
    ],
    ids=["force-kN", "length-mm"],
)
def test_tir_units_that_do_not_match_the_numbers_warn(tmp_path, old, new, match):
    file = tmp_path / "units.tir"
    file.write_text(_replace(SAMPLE_TIR, old, new))
    with pytest.warns(UserWarning, match=match + r", implausible for a road vehicle tyre"):
        read_tir(file)


def test_tir_units_that_match_the_numbers_do_not_warn(tmp_path):
    file = tmp_path / "kN.tir"
    text = _replace(SAMPLE_TIR, "FORCE                    ='newton'", "FORCE = 'kilonewton'")
    file.write_text(_replace(text, "FNOMIN                   = 5000 ", "FNOMIN = 5.0 "))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert read_tir(file).FNOMIN == pytest.approx(6000.0)
