"""Verification of the full vehicle: kinematics, decoupling into quarter cars, steady cornering against the bicycle
model, energy balance, SciPy Radau on the same equations written separately (Newton-Euler, axle coordinates),
finite-difference gradients, vmap over loads, bad input.

One horizon and one time step for most simulations, so that the compiled scan is reused between tests.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from hpsjax import full_vehicle as fv
from hpsjax import simulation as sim
from hpsjax.gas import GAS_CONSTANT, GasModel
from hpsjax.road import HalfCosineBump, sample_road
from hpsjax.strut import Strut
from hpsjax.vehicle import GRAVITY, QuarterCar

DT = 1e-3
N_STEPS = 1000
MASS, WHEELBASE, CG_FRONT = 2400.0, 2.794, 1.25


def decoupled_vehicle(**changes):
    b = WHEELBASE - CG_FRONT
    # every test vehicle has the same pytree structure (pairs everywhere), so that compilations are shared
    # every number given (not the preset's), so that the measured errors quoted in the docs do not move with it
    base = fv.FullVehicle(
        sprung_mass=MASS,
        wheelbase=WHEELBASE,
        cg_to_front_axle=CG_FRONT,
        cg_height=0.95,
        roll_inertia=1218.0,
        pitch_inertia=MASS * CG_FRONT * b,
        yaw_inertia=5441.0,
        track_width=(1.486, 1.486),
        strut_spacing=(1.2, 1.3),
        roll_centre_height=(0.4, 0.5),
        unsprung_mass=(90.0, 85.0),
        wheel_centre_height=(0.40, 0.37),
        tyre_stiffness=(420e3, 380e3),
        tyre_damping=(300.0, 250.0),
    )
    return base.replace(**changes)


# ---------------------------------------------------------------------------------------------------------------
# Kinematics


def test_kinematic_matrices_against_rigid_body_rotation():
    """The linear strut and contact kinematics are the first-order terms of the exact rigid-body motion."""
    v = decoupled_vehicle(strut_spacing=(1.1, 1.2), roll_centre_height=(0.35, 0.5))
    strut_matrix, contact, _ = (np.asarray(m) for m in v.kinematics())
    x = np.asarray(v.corner_stations())
    t = np.asarray(fv._corners(v.track_width))
    s = np.asarray(fv._corners(v.strut_spacing))
    side = np.array([1.0, -1.0, 1.0, -1.0])
    eps = 1e-6
    rng = np.random.default_rng(0)
    z, phi, theta = rng.normal(size=3) * eps
    z_u = rng.normal(size=4) * eps

    def rotation(phi, theta):  # roll about x, then pitch about y (nose down positive = rotation about +y)
        rx = np.array([[1, 0, 0], [0, np.cos(phi), -np.sin(phi)], [0, np.sin(phi), np.cos(phi)]])
        ry = np.array([[np.cos(theta), 0, np.sin(theta)], [0, 1, 0], [-np.sin(theta), 0, np.cos(theta)]])
        return ry @ rx

    body_points = np.stack([x, side * s / 2, np.zeros(4)], axis=1)  # strut tops, relative to the CG
    moved = body_points @ rotation(phi, theta).T + np.array([0.0, 0.0, z])
    axle_heave = np.array([(z_u[0] + z_u[1]) / 2] * 2 + [(z_u[2] + z_u[3]) / 2] * 2)
    axle_roll = np.array([(z_u[0] - z_u[1]) / t[0]] * 2 + [(z_u[2] - z_u[3]) / t[2]] * 2)
    exact = axle_heave + side * s / 2 * axle_roll - moved[:, 2]
    position = np.concatenate([[z, phi, theta], [0.0, 0.0], z_u])
    np.testing.assert_allclose(strut_matrix @ position, exact, rtol=1e-5, atol=1e-16)
    # lateral: the body point at the roll centre (height h_rc - h below the CG) carries the axle
    h_rc = np.asarray(fv._corners(v.roll_centre_height))
    centre = np.stack([x, 0 * x, h_rc - v.cg_height], axis=1) @ rotation(phi, 0.0).T
    lateral_exact = centre[:, 1] + h_rc * axle_roll  # the axle swings about the ground by its roll
    np.testing.assert_allclose(contact @ position, lateral_exact, rtol=1e-5, atol=1e-16)
    # the unsprung masses at the wheel centres, h_u above the ground on the same axle
    h_u = np.asarray(fv._corners(v.wheel_centre_height))
    wheel_centre_exact = centre[:, 1] + (h_rc - h_u) * axle_roll
    np.testing.assert_allclose(
        np.asarray(v.unsprung_lateral_matrix()) @ position, wheel_centre_exact, rtol=1e-5, atol=1e-16
    )


def test_kinematic_matrices_vanish_outside_their_declared_columns():
    """`derivatives` multiplies the kinematic matrices by their possibly non-zero columns only: every other
    column is zero for any geometry (here one with every length distinct and non-zero)."""
    v = decoupled_vehicle(
        strut_spacing=(1.1, 1.2), roll_centre_height=(0.35, 0.5), track_width=(1.49, 1.53), wheel_centre_height=0.41
    )
    strut_matrix, contact, longitudinal = (np.asarray(m) for m in v.kinematics())
    lateral = np.asarray(v.unsprung_lateral_matrix())
    for matrix, columns in (
        (strut_matrix, fv._STRUT_COLUMNS),
        (contact, fv._CONTACT_COLUMNS),
        (lateral, fv._CONTACT_COLUMNS),
        (longitudinal, fv._LONGITUDINAL_COLUMNS),
    ):
        others = [j for j in range(matrix.shape[1]) if j not in columns]
        assert np.all(matrix[:, others] == 0.0)
        assert np.all(np.any(matrix[:, list(columns)] != 0.0, axis=0))  # and each declared column is used


def test_column_sum_products_and_their_derivatives_equal_matrix_products():
    """`_matvec`/`_rmatvec` (column sums, with `dot` tangents) against `@`, values and both modes' derivatives."""
    rng = np.random.default_rng(3)
    matrix, vector, rows = rng.normal(size=(4, 9)), rng.normal(size=9), rng.normal(size=4)
    np.testing.assert_allclose(fv._matvec(matrix, vector), matrix @ vector, rtol=1e-14)
    np.testing.assert_allclose(fv._rmatvec(matrix, rows), matrix.T @ rows, rtol=1e-14)
    cotangent = rng.normal(size=4)
    for fn, reference in (
        (lambda m, x: cotangent @ fv._matvec(m, x), lambda m, x: cotangent @ (m @ x)),
        (lambda m, x: vector @ fv._rmatvec(m, x[:4]), lambda m, x: vector @ (m.T @ x[:4])),
    ):
        for got, want in zip(jax.grad(fn, (0, 1))(matrix, vector), jax.grad(reference, (0, 1))(matrix, vector)):
            np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-15)
        tangent = (rng.normal(size=(4, 9)), rng.normal(size=9))
        np.testing.assert_allclose(
            jax.jvp(fn, (matrix, vector), tangent)[1], jax.jvp(reference, (matrix, vector), tangent)[1], rtol=1e-13
        )


def test_planar_kinematics_large_yaw():
    """The earth-frame rates of the CG are not linearised in the yaw angle: at psi = 2.5 rad with lateral
    velocity v, (X', Y') = (U cos psi - v sin psi, U sin psi + v cos psi), psi' = r."""
    vehicle = decoupled_vehicle()
    speed, v_lat, r, yaw = 10.0, 0.5, 0.3, 2.5
    ex = fv.road_excitation(vehicle, DT, 10, speed)
    setup = fv.make_setup(vehicle, Strut(gas=GasModel("ideal-isothermal")), ex)
    y = fv.initial_state(setup)._replace(
        planar_position=jnp.array([3.0, -2.0, yaw]), planar_velocity=jnp.array([v_lat, r])
    )
    dy, _ = jax.jit(fv.derivatives)(setup, y, jnp.zeros(4), jnp.zeros(4), 0.0, fv.passive_commands(setup))
    expected = [speed * np.cos(yaw) - v_lat * np.sin(yaw), speed * np.sin(yaw) + v_lat * np.cos(yaw), r]
    np.testing.assert_allclose(dy.planar_position, expected, rtol=1e-14)


# ---------------------------------------------------------------------------------------------------------------
# Decoupling: i = I_y/(m a b) = 1, equal tracks, no steering -> four quarter cars


@pytest.mark.parametrize("gas", ["bwr-ee"])
def test_decoupling_into_quarter_cars(gas):
    vehicle = decoupled_vehicle()
    strut = Strut(gas=GasModel(gas))
    speed = 8.0
    bump = HalfCosineBump(0.06, 0.8, 1.0)
    ex = fv.road_excitation(vehicle, DT, N_STEPS, speed, bump)
    tr = sim.simulate(vehicle, strut, ex, DT)
    comp = np.asarray(tr.history["compression"])
    b = WHEELBASE - CG_FRONT
    for corners, share, offset, m_u, k_t, c_t in (
        ((0, 1), b, 0.0, 90.0, 420e3, 300.0),
        ((2, 3), CG_FRONT, WHEELBASE, 85.0, 380e3, 250.0),
    ):
        qc = QuarterCar(
            sprung_mass=MASS * share / (2 * WHEELBASE), unsprung_mass=m_u, tyre_stiffness=k_t, tyre_damping=c_t
        )
        h, r = sample_road(HalfCosineBump(0.06, 0.8, 1.0 + offset), speed, DT, N_STEPS)
        tq = sim.simulate(qc, strut, sim.Excitation(h[None], r[None], jnp.zeros(2 * N_STEPS + 1)), DT)
        reference = np.asarray(tq.history["compression"][0])
        assert np.max(np.abs(reference)) > 0.03
        for corner in corners:
            error = np.max(np.abs(comp[corner] - reference)) / np.max(np.abs(reference))
            print(f"decoupling {fv.CORNERS[corner]}: {error:.2e}")
            assert error < 1e-10, (corner, error)
            np.testing.assert_allclose(tr.history["gas_pressure"][corner], tq.history["gas_pressure"][0], rtol=1e-10)
    assert np.max(np.abs(np.asarray(tr.history["body_position"][1]))) < 1e-12  # no roll
    assert np.max(np.abs(np.asarray(tr.history["yaw_rate"]))) < 1e-12


# ---------------------------------------------------------------------------------------------------------------
# Steady cornering at small lateral acceleration

#: Horizon of the steady-cornering runs: 8 s at 1 ms. On the soft 32 mm isothermal strut the slowest mode of this
#: vehicle (roll with lateral velocity, eigenvalue -1.83 +- 1.04j 1/s, tau 0.55 s) still holds 0.2 % of the
#: yaw rate's step after 4 s, and the understeer gradient, the small difference delta - L r/U (8 % of delta),
#: magnifies it about 12 times: 2.8 % above the bicycle model at 4 s, 0.1 % at 5 s, -0.12 % from 6 s on.
STEADY_STEPS = 8000


def steady_values(history, *names):
    """The mean over the last 0.3 s of each named output, after checking that it has settled: the mean over the
    0.3 s one second earlier agrees to 1e-4 of the output's magnitude (a transient left over fails here, not as
    a gap to the closed form)."""
    values = []
    for name in names:
        signal = np.asarray(history[name])
        last = np.mean(signal[..., -300:], axis=-1)
        earlier = np.mean(signal[..., -1300:-1000], axis=-1)
        scale = np.max(np.abs(last))
        assert np.all(np.abs(last - earlier) <= 1e-4 * scale), (name, last, earlier)
        values.append(last if last.ndim else float(last))
    return values


def roll_gradient_closed_form(vehicle, strut, setup):
    """dphi/da_y = [m_s h' + sum_j K_s,j (m_j h_rc,j + 2 m_u,j h_u,j)/(K_s,j + K_t,j)] / (K_eff - m_s g h'),
    K_eff = sum_j K_s,j K_t,j/(K_s,j + K_t,j), with K_s = k_s s^2/2 (strut roll stiffness, k_s = p_s A^2/V_s for
    the isothermal gas), K_t = k_t t^2/2, m_j = m_s b/L, m_s a/L the axles' sprung shares; 2 m_u,j a_y h_u,j is
    the unsprung masses' own moment on axle j, which rolls the axle on its tyres, rad/(m/s^2)."""
    p_s = np.asarray(setup.charge.static_pressure)
    volume = np.asarray(jnp.sum(setup.charge.static_volumes, axis=-1))
    k_s = p_s * strut.piston_area**2 / volume
    s, t = np.asarray(vehicle.strut_spacing), np.asarray(vehicle.track_width)
    k_strut = k_s[[0, 2]] * s**2 / 2
    k_tyre = np.asarray(vehicle.tyre_stiffness) * t**2 / 2
    a, b = CG_FRONT, WHEELBASE - CG_FRONT
    h_rc = np.asarray(vehicle.roll_centre_height)
    h_axis = vehicle.cg_height - (b * h_rc[0] + a * h_rc[1]) / WHEELBASE
    shares = MASS * np.array([b, a]) / WHEELBASE
    k_eff = np.sum(k_strut * k_tyre / (k_strut + k_tyre))
    axle_moment = shares * h_rc + 2 * np.asarray(vehicle.unsprung_mass) * np.asarray(vehicle.wheel_centre_height)
    return (MASS * h_axis + np.sum(k_strut * axle_moment / (k_strut + k_tyre))) / (k_eff - MASS * GRAVITY * h_axis)


@pytest.mark.parametrize(
    "piston_area",
    [
        1.9635e-3,  # a 50 mm strut (3.4 MPa static front): understeer -0.02 %, roll -4e-7 measured
        None,  # the 32 mm default (8.2 MPa static front, 2.4 times softer in roll): -0.12 %, -1e-4 measured
    ],
)
def test_steady_state_cornering_against_bicycle_model_and_roll_closed_form(piston_area):
    """Two small constant steers at 15 m/s, run to steady state (`STEADY_STEPS`).

    Understeer gradient K = d(delta - L r/U)/d a_y against the linear bicycle model K = m_f/C_f - m_r/C_r, with
    the axles' masses m_f = m_s b/L + 2 m_u,f (m_r alike) and C the Magic Formula's cornering stiffness at the
    static wheel loads (two tyres per axle); each axle's slip angle per lateral acceleration against m_f/C_f and
    m_r/C_r as well (K is their small difference). What is left (-0.12 % in K, +0.41 % and +0.45 % in the axles'
    slip on the 32 mm strut) is the load transfer's effect on the Magic Formula's cornering stiffness,
    C(F_z + dF) + C(F_z - dF) < 2 C(F_z), which the linear model omits: second order in a_y, about -0.2 % of the
    axle's stiffness at 0.3 m/s^2 here.

    Roll gradient against `roll_gradient_closed_form`, the linear (a_y -> 0) limit: phi/a_y = g (1 + c a_y^2)
    from the two runs extrapolated to a_y = 0 (Richardson). The cubic term is the gas springs' own: at 0.06 rad
    (the 32 mm strut at 0.3 m/s^2) the struts travel +-37 mm, A x/V = 7 %, and the pair's roll stiffness is
    (A x/V)^2 = 0.55 % softer than the linear one (the body rises to keep the sum of the forces), which this
    vehicle's roll stiffness margin (K_eff/(K_eff - m_s g h') = 2.7) turns into +1.4 % in phi/a_y at that a_y."""
    vehicle = decoupled_vehicle(tyre_damping=(2000.0, 2000.0))
    strut = Strut(gas=GasModel("ideal-isothermal"), damper_coefficients=(6000.0, 6000.0))
    if piston_area is not None:
        strut = strut.replace(piston_area=piston_area)
    speed = 15.0
    points = []
    for steer in (0.002, 0.004):
        ex = fv.road_excitation(
            vehicle,
            DT,
            STEADY_STEPS,
            speed,
            steering=lambda t, steer=steer: steer * (1.0 - jnp.exp(-((t / 0.5) ** 2))),
        )
        tr = sim.simulate(
            vehicle,
            strut,
            ex,
            DT,
            outputs=("body_position", "lateral_acceleration", "yaw_rate", "slip_angle"),
        )
        body, ay, r, slip = steady_values(tr.history, "body_position", "lateral_acceleration", "yaw_rate", "slip_angle")
        points.append((steer - WHEELBASE * r / speed, ay, np.array([slip[:2].mean(), slip[2:].mean()]), body[1]))
    assert 0.1 < points[0][1] < points[1][1] < 1.0
    (d1, a1, s1, roll1), (d2, a2, s2, roll2) = points
    measured = (d2 - d1) / (a2 - a1)
    slip_gradient = (s2 - s1) / (a2 - a1)
    a, b = CG_FRONT, WHEELBASE - CG_FRONT
    m_u = np.array([90.0, 85.0])
    axle_mass = MASS * np.array([b, a]) / WHEELBASE + 2 * m_u
    wheel_load = MASS * GRAVITY * np.array([b, a]) / (2 * WHEELBASE) + m_u * GRAVITY
    stiffness = 2 * np.asarray(vehicle.tyre.cornering_stiffness(jnp.asarray(wheel_load)))
    expected = axle_mass[0] / stiffness[0] - axle_mass[1] / stiffness[1]
    print(
        f"understeer gradient {measured:.6g} rad/(m/s^2), bicycle model {expected:.6g}: {measured / expected - 1:.2e};"
        f" axle slip gradients {slip_gradient / (axle_mass / stiffness) - 1}"
    )
    assert expected > 0.0
    assert abs(measured / expected - 1.0) < 0.02, (measured, expected)
    np.testing.assert_allclose(slip_gradient, axle_mass / stiffness, rtol=0.02)

    roll_gradient = (a2**2 * roll1 / a1 - a1**2 * roll2 / a2) / (a2**2 - a1**2)
    closed_form = roll_gradient_closed_form(vehicle, strut, tr.setup)
    print(
        f"roll gradient {roll_gradient:.6g} rad/(m/s^2) (at a_y {a1:.3f}: {roll1 / a1:.6g}, at {a2:.3f}: "
        f"{roll2 / a2:.6g}), closed form {closed_form:.6g}: {roll_gradient / closed_form - 1:.2e}"
    )
    assert abs(roll_gradient / closed_form - 1.0) < 0.02, (roll_gradient, closed_form)


def test_steady_state_lateral_load_transfer_per_axle_against_statics():
    """In a steady turn (0.004 rad steer at 15 m/s, the cornering test's vehicle) each axle's lateral load transfer
    dF_j = (F_z,R - F_z,L)/2 against the statics of the axle (moments about its ground centre, steady state):

        dF_j t_j = m_j a_y h_rc,j + (s_j/2)(S_R - S_L)_j + 2 m_u,j a_y h_u,j,

    the sprung share m_j = m_s b/L, m_s a/L through the roll centre (the body's lateral and yaw balance), the
    struts' roll moment from the strut forces S, and the unsprung masses' own inertia at the wheel-centre height.
    And the sum over the axles against the whole vehicle's roll moment, a_y and the roll angle phi only (the body's
    moment balance about its CG, the struts eliminated): sum_j dF_j t_j = m_s a_y h + sum_j 2 m_u,j a_y h_u,j
    + m_s g h' sin(phi), as the roll plane's (docs/models/vehicles.md). Measured: a_y = 0.298 m/s^2, the statics
    within 1.1e-5 of the transfer (the steady state's own settling is checked to 1e-4); the unsprung part is
    3.0 % (front) and 2.7 % (rear) of the transfer, 270 times the tolerance."""
    vehicle = decoupled_vehicle(tyre_damping=(2000.0, 2000.0))
    strut = Strut(gas=GasModel("ideal-isothermal"), damper_coefficients=(6000.0, 6000.0))
    steer, speed = 0.004, 15.0
    ex = fv.road_excitation(
        vehicle, DT, STEADY_STEPS, speed, steering=lambda t: steer * (1.0 - jnp.exp(-((t / 0.5) ** 2)))
    )
    tr = sim.simulate(
        vehicle, strut, ex, DT, outputs=("body_position", "lateral_acceleration", "tyre_force", "strut_force")
    )
    body, ay, tyre, strut_force = steady_values(
        tr.history, "body_position", "lateral_acceleration", "tyre_force", "strut_force"
    )
    a, b = CG_FRONT, WHEELBASE - CG_FRONT
    t, s = np.asarray(vehicle.track_width), np.asarray(vehicle.strut_spacing)
    h_rc, h_u = np.asarray(vehicle.roll_centre_height), np.asarray(vehicle.wheel_centre_height)
    m_u = np.asarray(vehicle.unsprung_mass)
    shares = MASS * np.array([b, a]) / WHEELBASE
    transfer = 0.5 * (tyre[[1, 3]] - tyre[[0, 2]])  # per axle, right minus left over 2
    strut_moment = 0.5 * s * (strut_force[[1, 3]] - strut_force[[0, 2]])
    unsprung = 2 * m_u * ay * h_u / t
    statics = (shares * ay * h_rc + strut_moment) / t + unsprung
    print(f"a_y {ay:.4f} m/s^2, transfer {transfer} N, statics {statics} N, unsprung part {unsprung / transfer}")
    assert 0.2 < ay < 1.0
    assert np.all(unsprung / transfer > 0.02)
    np.testing.assert_allclose(transfer, statics, rtol=1e-4)
    h_axis = vehicle.cg_height - (b * h_rc[0] + a * h_rc[1]) / WHEELBASE
    whole = MASS * ay * vehicle.cg_height + np.sum(2 * m_u * ay * h_u) + MASS * GRAVITY * h_axis * np.sin(body[1])
    np.testing.assert_allclose(np.sum(transfer * t), whole, rtol=1e-4)


def test_iso4138_rising_speed_circle_against_bicycle_model():
    """ISO 4138 method 1 on the full vehicle: the preview driver holds a 400 m circle while the speed rises so that
    a_y = V^2/R grows by 0.002 m/s^2 per second (from 0.12 m/s^2, V 6.9 -> 11.0 m/s over 90 s), read over
    a_y = 0.14-0.30 m/s^2 (after the 10 s entry).

    - The understeer gradient d(delta - L r/V)/d a_y (the steady-state path radius V/r, `circle_metrics`) against
      the bicycle model m_f/C_f - m_r/C_r (as in the constant-steer test): +0.31 % measured.
    - The steer angle gradient d delta/d a_y against the quasi-steady bicycle model on the same samples,
      delta = L/R + K a_y + L (m_r/C_r) a_y'/V (the side slip angle falls by (m_r/C_r) a_y' per second, so the
      yaw rate is V/R - beta'): -1.97 % from K alone, -0.36 % with the side-slip term.
    The run is slow on purpose: at a_y' = 0.01 m/s^3 (R = 400 m, a_y 0.21-0.36) the understeer gradient came out
    4.4 % low (the lags of the lateral dynamics change with V), and at low speed (3-5 m/s) the driver's entry
    transient on a 100 m circle takes 10 s to settle."""
    from hpsjax.driver import PreviewDriver
    from hpsjax.manoeuvre import SteadyStateCircle

    vehicle = decoupled_vehicle(tyre_damping=(2000.0, 2000.0))
    strut = Strut(gas=GasModel("ideal-isothermal"), damper_coefficients=(6000.0, 6000.0), piston_area=1.9635e-3)
    rate = 0.002
    circle = SteadyStateCircle(
        radius=400.0, initial_speed=float(np.sqrt(0.12 * 400.0)), lateral_acceleration_rate=rate, duration=90.0
    )
    n = round(circle.duration / DT)
    ex = fv.road_excitation(vehicle, DT, n, circle, driver=PreviewDriver(), path=circle.path)
    tr = sim.simulate(
        vehicle, strut, ex, DT, outputs=("lateral_acceleration", "yaw_rate", "steering_angle", "planar_position")
    )
    result = fv.circle_metrics(tr, circle, DT, start_time=10.0)
    low, high = (float(v) for v in result["lateral_acceleration_span"])
    assert low < 0.15 and high > 0.29
    assert float(result["max_radius_deviation"]) < 0.01  # the driver holds the circle
    a, b = CG_FRONT, WHEELBASE - CG_FRONT
    m_u = np.array([90.0, 85.0])
    axle_mass = MASS * np.array([b, a]) / WHEELBASE + 2 * m_u
    wheel_load = MASS * GRAVITY * np.array([b, a]) / (2 * WHEELBASE) + m_u * GRAVITY
    stiffness = 2 * np.asarray(vehicle.tyre.cornering_stiffness(jnp.asarray(wheel_load)))
    gradient = axle_mass[0] / stiffness[0] - axle_mass[1] / stiffness[1]
    understeer = float(result["understeer_gradient"])
    steer = float(result["steer_angle_gradient"])
    # the quasi-steady closed form of the steer angle on the samples used
    time = DT * np.arange(n)
    ay = np.asarray(tr.history["lateral_acceleration"])
    used = (time >= 10.0) & (ay >= low) & (ay <= high)
    quasi_steady = gradient * ay + WHEELBASE * axle_mass[1] / stiffness[1] * rate / np.asarray(circle.speed(time))
    steer_expected = np.polyfit(ay[used], quasi_steady[used], 1)[0]
    print(
        f"ISO 4138: understeer gradient {understeer:.6g} rad/(m/s^2), bicycle model {gradient:.6g}: "
        f"{understeer / gradient - 1:+.2e}; steer angle gradient {steer:.6g} against K {steer / gradient - 1:+.2e}, "
        f"against the quasi-steady form {steer_expected:.6g}: {steer / steer_expected - 1:+.2e}"
    )
    assert abs(understeer / gradient - 1.0) < 0.02, (understeer, gradient)
    assert abs(steer / steer_expected - 1.0) < 0.02, (steer, steer_expected)


# ---------------------------------------------------------------------------------------------------------------
# Energy balance


def energy_residual(vehicle, strut, ex, dt):
    tr = sim.simulate(vehicle, strut, ex, dt)
    setup, h = tr.setup, tr.history
    commands = fv.passive_commands(setup)
    last_inputs = (ex.road_height[:, -1], ex.road_rate[:, -1], ex.steering_angle[-1])
    _, last = sim.derivatives(setup, tr.final_state, *last_inputs, commands)
    y0 = sim.initial_state(setup)

    def integral(name):
        power = np.append(np.asarray(h[name]), float(last[name]))
        return dt * (power.sum() - 0.5 * (power[0] + power[-1]))

    work = integral("road_power") + integral("manoeuvre_power")
    e0 = sim.mechanical_energy(setup, y0, ex.road_height[:, 0])
    e1 = sim.mechanical_energy(setup, tr.final_state, ex.road_height[:, -1])
    dissipated = integral("dissipated_power")
    return work - float(e1 - e0) - dissipated + integral("heat_to_gas"), dissipated, tr


@pytest.mark.parametrize("case", ["bump-left", "steer", "steer-rising-speed"])
def test_energy_balance(case):
    vehicle = decoupled_vehicle(pitch_inertia=3000.0)
    strut = Strut(gas=GasModel("bwr-ee"))
    if case == "bump-left":
        # Gaussian bumps in time (smooth, as in the Radau test): the trapezoid sums of the powers keep their order;
        # half-cosine bumps (a kink in the road acceleration) leave about 1e-4 of the dissipation at dt = 1 ms
        t = 0.5 * DT * np.arange(2 * N_STEPS + 1)
        delay = WHEELBASE / 8.0

        def bump(height, centre):
            value = height * np.exp(-(((t - centre) / 0.05) ** 2))
            return value, -2.0 * (t - centre) / 0.05**2 * value

        parts = [bump(0.03, 0.2), bump(0.01, 0.25), bump(0.03, 0.2 + delay), bump(0.01, 0.25 + delay)]
        ex = fv.FullExcitation(
            jnp.asarray(np.stack([p[0] for p in parts])),
            jnp.asarray(np.stack([p[1] for p in parts])),
            jnp.zeros(2 * N_STEPS + 1),
            8.0,
        )
    else:  # a lane-change-like steer: sine of 0.05 rad over one second at 15 m/s
        speed = 15.0
        if case == "steer-rising-speed":  # the drive force's m U' U is in the work, 1/2 m U^2 in the energy
            from hpsjax.manoeuvre import SteadyStateCircle

            # a smooth speed history, 12 -> 15.6 m/s in 1 s (a piecewise-linear one's kinks in U' cost the
            # trapezoid sums of the powers their order)
            speed = SteadyStateCircle(radius=100.0, initial_speed=12.0, lateral_acceleration_rate=1.0, duration=1.0)
        ex = fv.road_excitation(
            vehicle, DT, N_STEPS, speed, steering=lambda t: 0.05 * jnp.sin(2 * jnp.pi * t) * (t < 1.0)
        )
    residual, dissipated, tr = energy_residual(vehicle, strut, ex, DT)
    assert float(np.min(np.asarray(tr.history["tyre_force"]))) > 0.0
    assert dissipated > 50.0
    assert np.max(np.abs(np.asarray(tr.history["body_position"][1]))) > 1e-3  # the body rolls
    print(f"energy {case}: residual {residual:.3g} J of {dissipated:.4g} J dissipated")
    assert abs(residual) < 1e-4 * dissipated, (residual, dissipated)


def test_one_set_of_defaults_for_the_three_vehicle_models():
    """The full vehicle's preset, the roll plane's defaults (one axle) and the quarter car's (one corner) are one
    vehicle, `hpsjax.vehicle.DEFENDER_110_DATA`: the same masses, heights, tyres and track, each axle's share of the
    sprung mass and of the roll inertia, and the same strut at the same static pressure at every corner."""
    from hpsjax.design import defender_roll_plane
    from hpsjax.strut import charge
    from hpsjax.vehicle import DEFENDER_110_DATA, RollPlane

    vehicle, strut = fv.defender_110()
    assert strut == Strut()
    axle, corner = RollPlane(), QuarterCar()
    assert defender_roll_plane() == axle
    length, a = vehicle.wheelbase, vehicle.cg_to_front_axle
    front_share = (length - a) / length
    for value, expected in (
        (vehicle.sprung_mass, DEFENDER_110_DATA.sprung_mass),
        (axle.sprung_mass, vehicle.sprung_mass * front_share),
        (corner.sprung_mass, vehicle.sprung_mass * front_share / 2),
        (axle.roll_inertia, vehicle.roll_inertia * front_share),
        (axle.cg_height_above_roll_axis, vehicle.cg_height - vehicle.roll_centre_height),
        (axle.roll_centre_height, vehicle.roll_centre_height),
        (axle.track_width, vehicle.track_width),
        (axle.unsprung_mass, vehicle.unsprung_mass),
        (corner.unsprung_mass, vehicle.unsprung_mass),
        (axle.wheel_centre_height, vehicle.wheel_centre_height),
        (vehicle.wheel_centre_height, DEFENDER_110_DATA.wheel_centre_height),
        (axle.tyre_stiffness, vehicle.tyre_stiffness),
        (corner.tyre_stiffness, vehicle.tyre_stiffness),
        (axle.tyre_damping, vehicle.tyre_damping),
        (corner.tyre_damping, vehicle.tyre_damping),
        (vehicle.pitch_inertia / (vehicle.sprung_mass * a * (length - a)), 1.0),  # dynamic index
    ):
        assert value == pytest.approx(expected, rel=1e-3), (value, expected)
    assert axle.strut_spacing is None and vehicle.strut_spacing is None  # struts at the track
    setup = fv.make_setup(vehicle, strut)
    quarter = charge(strut, corner.strut_load(corner.sprung_mass)[0], corner.strut_load(corner.sprung_mass)[0])
    np.testing.assert_allclose(setup.charge.static_pressure, float(quarter.static_pressure), rtol=1e-12)
    assert 6e6 < float(quarter.static_pressure) < 10e6  # the sources' range


def test_driven_double_lane_change_and_its_energy_balance():
    """The preview driver steers the Defender preset through the ISO 3888-1 course at 45 km/h: no cone struck,
    the body rolls, and the work of the tyres' lateral forces and the drive force balances the energy."""
    from hpsjax.driver import PreviewDriver
    from hpsjax.manoeuvre import DEFAULT_DLC_SPEED, double_lane_change_course

    vehicle, strut = fv.defender_110()
    course = double_lane_change_course()
    speed = DEFAULT_DLC_SPEED
    n = round((course.course_length / speed + 1.5) / DT)
    ex = fv.road_excitation(vehicle, DT, n, speed, driver=PreviewDriver(), path=course.path, start=(-5.0, 0.0, 0.0))
    residual, dissipated, tr = energy_residual(vehicle, strut, ex, DT)
    result = fv.course_metrics(tr, course, vehicle_length=fv.DEFENDER_LENGTH)
    print({k: float(v) for k, v in result.items()}, f"energy residual {residual:.3g} J of {dissipated:.4g} J")
    assert int(result["cone_strikes"]) == 0
    assert float(result["peak_roll_on_course"]) > np.radians(2.0)
    assert float(np.max(np.abs(np.asarray(tr.history["lateral_acceleration"])))) > 4.0
    assert abs(residual) < 1e-4 * dissipated, (residual, dissipated)


def test_obstacle_avoidance_clean_with_the_tuned_driver():
    """ISO 3888-2 on the Defender preset in the handling setting (valve 3 closed) at 13.5 m/s (48.6 km/h, the
    largest speed of the scan in experiments/obstacle_avoidance.py that it drives without a strike): the tuned
    driver (`driver.obstacle_avoidance_driver`) strikes no cone and stays inside the lanes; the default driver
    strikes one. Both in one vmapped run."""
    from hpsjax.driver import PreviewDriver, obstacle_avoidance_driver
    from hpsjax.manoeuvre import obstacle_avoidance_course

    vehicle, strut = fv.defender_110()
    strut = strut.replace(valve3_open=0.0)
    course = obstacle_avoidance_course()
    speed = 13.5
    n = round((10.0 + course.course_length + 10.0) / speed / DT)
    drivers = jax.tree_util.tree_map(lambda *x: jnp.array(x), obstacle_avoidance_driver(), PreviewDriver())

    def one(driver):
        ex = fv.road_excitation(vehicle, DT, n, speed, driver=driver, path=course.path, start=(-10.0, 0.0, 0.0))
        tr = sim.simulate(vehicle, strut, ex, DT, outputs=("planar_position", "body_position"))
        return fv.course_metrics(tr, course, vehicle_length=fv.DEFENDER_LENGTH)

    result = jax.device_get(jax.jit(jax.vmap(one))(drivers))
    print({k: np.asarray(v).tolist() for k, v in result.items()})
    tuned, default = (int(c) for c in result["cone_strikes"])
    assert tuned == 0 and float(result["max_lane_violation"][0]) == 0.0
    assert float(result["max_path_deviation"][0]) < 0.75
    assert float(result["peak_roll_on_course"][0]) > np.radians(3.0)  # a severe manoeuvre: the body rolls
    assert default >= 1


# ---------------------------------------------------------------------------------------------------------------
# SciPy Radau on the same equations written separately: Newton-Euler in axle heave/roll coordinates


def newton_euler_rhs(vehicle, strut, speed, road, steering):
    """Independent NumPy right-hand side: ideal adiabatic gas, linear dampers (closed-form cylinder pressure), no
    end-stop contact, the Magic Formula written out, the rigid-axle Newton-Euler equations with the link forces as
    unknowns."""
    m_s, i_x, i_y, i_z = vehicle.sprung_mass, vehicle.roll_inertia, vehicle.pitch_inertia, vehicle.yaw_inertia
    a = vehicle.cg_to_front_axle
    b = vehicle.wheelbase - a
    h = vehicle.cg_height
    x_axle = np.array([a, -b])
    t = np.asarray(fv._pair(vehicle.track_width))
    s = np.asarray(fv._pair(vehicle.strut_spacing))
    h_rc = np.asarray(fv._pair(vehicle.roll_centre_height))
    h_u = np.asarray(fv._pair(vehicle.wheel_centre_height))
    m_u = np.asarray(fv._pair(vehicle.unsprung_mass))
    k_t, c_t = np.asarray(fv._pair(vehicle.tyre_stiffness)), np.asarray(fv._pair(vehicle.tyre_damping))
    h_axis = h - (b * h_rc[0] + a * h_rc[1]) / vehicle.wheelbase
    area, p_atm, n_exp = strut.piston_area, strut.atmospheric_pressure, float(strut.gas.exponent())
    t_a = strut.gas.ambient_temperature
    c1, c2 = strut.damper_coefficients
    g1 = area**2 / c1
    g2d, g3 = area**2 / c2, strut.valve3_open * area**2 / strut.valve3_coefficient
    g2 = g2d * g3 / (g2d + g3)
    load = m_s * GRAVITY * np.array([b, a]) / (2 * vehicle.wheelbase)  # per strut, per axle
    p_static = p_atm + load / area
    volumes = np.asarray(strut.accumulator_volumes)
    gas_mass = p_static[:, None] * volumes[None, :] / (GAS_CONSTANT * t_a)  # (axle, accumulator)
    static_tyre = load + m_u * GRAVITY
    tyre = vehicle.tyre
    sigma = tyre.relaxation_length

    def magic_formula(alpha, load):  # pure side slip, no shifts, no camber (MF 5.2, Pacejka 2012, 4.3.2)
        if load <= 0.0:
            return 0.0
        dfz = (load - tyre.FNOMIN) / tyre.FNOMIN
        peak = (tyre.PDY1 + tyre.PDY2 * dfz) * load
        stiffness = tyre.PKY1 * tyre.FNOMIN * np.sin(2.0 * np.arctan(load / (tyre.PKY2 * tyre.FNOMIN)))
        slope = stiffness / (tyre.PCY1 * peak)
        curvature = min(tyre.PEY1 + tyre.PEY2 * dfz, 1.0)
        x = slope * -alpha  # the .tir (ISO-W) formula at the ISO slip angle -alpha
        return peak * np.sin(tyre.PCY1 * np.arctan(x - curvature * (x - np.arctan(x))))

    # state: z, phi, theta, w, p, q, [z_a, phi_a] x2, [w_a, phi_a'] x2, V (2 axles x 2 sides x 2), T (same),
    # X, Y, psi, v, r, alpha (4)
    def rhs(time, state):
        z, phi, theta, w, p, q = state[:6]
        z_a, roll_a = state[6:8], state[8:10]
        w_a, rate_a = state[10:12], state[12:14]
        volume = state[14:22].reshape(2, 2, 2)  # axle, side (L, R), accumulator
        temperature = state[22:30].reshape(2, 2, 2)
        yaw, v_lat, r = state[32], state[33], state[34]
        alpha = state[35:39].reshape(2, 2)
        side = np.array([1.0, -1.0])
        height, height_rate = road(time)  # (axle, side)
        strut_force = np.zeros((2, 2))
        volume_rate = np.zeros((2, 2, 2))
        temperature_rate = np.zeros((2, 2, 2))
        tyre_load = np.zeros((2, 2))
        for j in range(2):
            for k in range(2):
                y_s = side[k] * s[j] / 2
                x_rate = w_a[j] + y_s * rate_a[j] - w - y_s * p + x_axle[j] * q
                pressure = gas_mass[j] * GAS_CONSTANT * temperature[j, k] / volume[j, k]
                flow = area * x_rate
                pc = (flow + g1 * pressure[0] + g2 * pressure[1]) / (g1 + g2)
                branch = np.array([g1, g2]) * (pc - pressure)
                volume_rate[j, k] = -branch
                temperature_rate[j, k] = -(n_exp - 1.0) * temperature[j, k] * volume_rate[j, k] / volume[j, k]
                strut_force[j, k] = (pc - p_atm) * area
                y_w = side[k] * t[j] / 2
                wheel_z = z_a[j] + y_w * roll_a[j]
                wheel_w = w_a[j] + y_w * rate_a[j]
                tyre_load[j, k] = max(
                    k_t[j] * (static_tyre[j] / k_t[j] + height[j, k] - wheel_z)
                    + c_t[j] * (height_rate[j, k] - wheel_w),
                    0.0,
                )
        delta = np.array([steering(time), 0.0])
        # contact velocities: the axle's lateral velocity (both wheels), longitudinal U - y r
        lateral_axle = v_lat + x_axle * r + (h - h_rc) * p + h_rc * rate_a
        force_y = np.zeros((2, 2))
        force_x = np.zeros((2, 2))
        alpha_rate = np.zeros((2, 2))
        for j in range(2):
            for k in range(2):
                forward = speed - side[k] * t[j] / 2 * r
                u_w = forward * np.cos(delta[j]) + lateral_axle[j] * np.sin(delta[j])
                v_w = -forward * np.sin(delta[j]) + lateral_axle[j] * np.cos(delta[j])
                alpha_rate[j, k] = u_w / sigma * (-np.arctan(v_w / u_w) - alpha[j, k])
                f = magic_formula(alpha[j, k], tyre_load[j, k])
                force_x[j, k], force_y[j, k] = -f * np.sin(delta[j]), f * np.cos(delta[j])
        # vertical: body heave and pitch, axle heave
        z_acc = (strut_force.sum() - m_s * GRAVITY) / m_s
        theta_acc = -np.sum(x_axle[:, None] * strut_force) / i_y
        w_a_acc = (tyre_load.sum(axis=1) - strut_force.sum(axis=1) - 2 * m_u * GRAVITY) / (2 * m_u)
        roll_struts = np.sum(side[None, :] * s[:, None] / 2 * strut_force)
        # unknowns: v', r', p', phi_a'' (2), link forces F_l (2)
        matrix = np.zeros((7, 7))
        rhs_vec = np.zeros(7)
        transport = speed * r
        # sprung lateral: m_s (v' + U r) = F_lf + F_lr
        matrix[0, 0] = m_s
        matrix[0, 5:7] = -1.0
        rhs_vec[0] = -m_s * transport
        # axle lateral, at its centre of gravity (the wheel centres, h_u above the ground):
        # 2 m_u (l_j' + U r) = F_y,j - F_l,j, l_j' = v' + x_j r' + (h - h_rc) p' + (h_rc - h_u) phi_a''
        for j in range(2):
            row = 1 + j
            matrix[row, 0] = 2 * m_u[j]
            matrix[row, 1] = 2 * m_u[j] * x_axle[j]
            matrix[row, 2] = 2 * m_u[j] * (h - h_rc[j])
            matrix[row, 3 + j] = 2 * m_u[j] * (h_rc[j] - h_u[j])
            matrix[row, 5 + j] = 1.0
            rhs_vec[row] = force_y[j].sum() - 2 * m_u[j] * transport
        # whole-vehicle yaw about the CG
        matrix[3, 1] = i_z + np.sum(2 * m_u * (t / 2) ** 2)
        for j in range(2):
            matrix[3, :] += x_axle[j] * matrix[1 + j, :] * np.array([1, 1, 1, 1, 1, 0, 0])
        rhs_vec[3] = (
            np.sum(x_axle[:, None] * force_y)
            - np.sum(side[None, :] * t[:, None] / 2 * force_x)
            - np.sum(x_axle * 2 * m_u * transport)
        )
        # body roll about the CG: I_x p' = sum F_l,j (h - h_rc,j) + strut moment + m_s g h' sin(phi)
        matrix[4, 2] = i_x
        matrix[4, 5:7] = -(h - h_rc)
        rhs_vec[4] = roll_struts + m_s * GRAVITY * h_axis * np.sin(phi)
        # axle roll about its centre of gravity (h_u above the ground): the link force -F_l acts h_rc - h_u above
        # it, the tyres' lateral forces h_u below it:
        # 2 m_u (t/2)^2 phi_a'' = (t/2)(F_tL - F_tR) - (s/2)(F_sL - F_sR) + (h_rc - h_u) F_l + h_u F_y,j
        for j in range(2):
            matrix[5 + j, 3 + j] = 2 * m_u[j] * (t[j] / 2) ** 2
            matrix[5 + j, 5 + j] = -(h_rc[j] - h_u[j])
            rhs_vec[5 + j] = (
                t[j] / 2 * (tyre_load[j, 0] - tyre_load[j, 1])
                - s[j] / 2 * (strut_force[j, 0] - strut_force[j, 1])
                + h_u[j] * force_y[j].sum()
            )
        solution = np.linalg.solve(matrix, rhs_vec)
        v_acc, r_acc, p_acc = solution[:3]
        roll_a_acc = solution[3:5]
        planar = [speed * np.cos(yaw) - v_lat * np.sin(yaw), speed * np.sin(yaw) + v_lat * np.cos(yaw), r]
        return np.concatenate(
            [
                [w, p, q, z_acc, p_acc, theta_acc],
                w_a,
                rate_a,
                w_a_acc,
                roll_a_acc,
                volume_rate.ravel(),
                temperature_rate.ravel(),
                planar,
                [v_acc, r_acc],
                alpha_rate.ravel(),
            ]
        )

    initial = np.zeros(39)
    initial[14:22] = np.broadcast_to(volumes, (2, 2, 2)).ravel()
    initial[22:30] = t_a
    return rhs, initial


def test_agreement_with_radau_on_newton_euler_equations():
    vehicle = decoupled_vehicle(roll_centre_height=(0.35, 0.5), pitch_inertia=3000.0)
    strut = Strut(gas=GasModel("ideal-adiabatic"))
    speed, duration = 12.0, 0.8
    n = round(duration / DT)

    def bump(time, height, centre, xp):  # Gaussian bumps: smooth, so that RK4 keeps its order
        value = height * xp.exp(-(((time - centre) / 0.05) ** 2))
        return value, -2.0 * (time - centre) / 0.05**2 * value

    delay = WHEELBASE / speed

    def road_of(time, xp):
        left_f, left_f_rate = bump(time, 0.04, 0.25, xp)
        right_f, right_f_rate = bump(time, 0.02, 0.3, xp)
        left_r, left_r_rate = bump(time, 0.04, 0.25 + delay, xp)
        right_r, right_r_rate = bump(time, 0.02, 0.3 + delay, xp)
        return (
            xp.stack([left_f, right_f, left_r, right_r]),
            xp.stack([left_f_rate, right_f_rate, left_r_rate, right_r_rate]),
        )

    def steering(time, xp=np):
        return 0.04 * xp.exp(-(((time - 0.45) / 0.15) ** 2))

    t_half = 0.5 * DT * np.arange(2 * n + 1)
    height, rate = road_of(t_half, np)
    ex = fv.FullExcitation(jnp.asarray(height), jnp.asarray(rate), jnp.asarray(steering(t_half)), speed)
    tr = sim.simulate(vehicle, strut, ex, DT)

    rhs, y0 = newton_euler_rhs(
        vehicle, strut, speed, lambda time: tuple(v.reshape(2, 2) for v in road_of(time, np)), steering
    )
    times = DT * np.arange(n)
    solution = solve_ivp(rhs, (0.0, times[-1]), y0, method="Radau", t_eval=times, rtol=1e-10, atol=1e-12)
    assert solution.success
    ref = solution.y
    checks = {
        "heave": (np.asarray(tr.history["body_position"][0]), ref[0]),
        "roll": (np.asarray(tr.history["body_position"][1]), ref[1]),
        "pitch": (np.asarray(tr.history["body_position"][2]), ref[2]),
        "yaw rate": (np.asarray(tr.history["yaw_rate"]), ref[34]),
        "lateral velocity": (np.asarray(tr.history["lateral_velocity"]), ref[33]),
        "gas volume FL 1": (np.asarray(tr.history["gas_volume"][0, 0]), ref[14]),
        "gas temperature RR 2": (np.asarray(tr.history["gas_temperature"][3, 1]), ref[29]),
        "Y": (np.asarray(tr.history["planar_position"][1]), ref[31]),
    }
    for name, (ours, theirs) in checks.items():
        scale = np.max(np.abs(theirs - theirs[0])) if name.startswith("gas") else np.max(np.abs(theirs))
        error = np.max(np.abs(ours - theirs)) / scale
        print(f"Radau {name}: {error:.2e}")
        assert error < 2e-5, (name, error)


# ---------------------------------------------------------------------------------------------------------------
# Gradients and transformations


def test_finite_difference_gradients_through_contact_and_lift_off():
    """Forward-mode derivatives of roll, travel and pitch objectives with respect to the accumulator volumes,
    damper 1, the tyres' friction coefficient PDY1 and the driver's gain, against central differences, over a bump
    large enough for bump-stop contact and tyre lift-off, with a steer pulse that saturates the tyres."""
    vehicle = decoupled_vehicle(pitch_inertia=3000.0)
    strut = Strut(gas=GasModel("ideal-ee"))
    speed = 10.0
    from hpsjax.driver import PreviewDriver
    from hpsjax.manoeuvre import double_lane_change_course

    # the driver follows the lane change's first transition (from x = 15 m; the run starts at x = 8 m)
    course = double_lane_change_course()
    ex = fv.road_excitation(
        vehicle,
        DT,
        N_STEPS,
        speed,
        HalfCosineBump(0.16, 1.0, 1.0),
        HalfCosineBump(0.04, 1.0, 1.0),
        steering=lambda t: 0.3 * jnp.exp(-(((t - 0.4) / 0.15) ** 2)),
        driver=PreviewDriver(),
        path=course.path,
        start=(8.0, 0.0, 0.0),
    )

    def objective(params):
        volume_1, volume_2, damper_1, friction, gain = params
        s = strut.replace(
            accumulator_volumes=jnp.stack([volume_1, volume_2]), damper_coefficients=jnp.stack([damper_1, 3000.0])
        )
        v = vehicle.replace(tyre=vehicle.tyre.replace(PDY1=friction))
        e = ex._replace(driver=ex.driver.replace(gain=gain))
        h = sim.simulate(v, s, e, DT, outputs=("body_position", "compression", "tyre_force")).history
        return jnp.stack(
            [
                jnp.sum(h["body_position"][1] ** 2) * 1e3,
                jnp.sum(h["compression"] ** 2),
                jnp.sum(jnp.abs(h["body_position"][2])),
            ]
        )

    params = jnp.array([1.0e-4, 4.0e-4, 3000.0, float(vehicle.tyre.PDY1), 1.0])
    values = jax.jit(objective)(params)
    h = jax.jit(lambda p: sim.simulate(vehicle, strut, ex, DT).history)(params)
    assert float(jnp.max(h["end_stop_force"])) > 1e3  # bump-stop contact
    assert float(jnp.min(h["tyre_force"])) == 0.0  # lift-off
    saturation = jnp.abs(h["lateral_tyre_force"]) / vehicle.tyre.peak_force(h["tyre_force"])
    assert float(jnp.nanmax(jnp.where(h["tyre_force"] > 1e3, saturation, 0.0))) > 0.9  # near the friction limit
    jacobian = np.asarray(jax.jit(jax.jacfwd(objective))(params))
    f = jax.jit(objective)
    for i in range(5):
        step = 1e-5 * float(params[i])
        fd = (np.asarray(f(params.at[i].add(step))) - np.asarray(f(params.at[i].add(-step)))) / (2 * step)
        scale = np.abs(np.asarray(values)) / float(params[i])
        print(f"parameter {i}: relative FD error {np.max(np.abs(jacobian[:, i] - fd) / np.abs(fd)):.2e}")
        np.testing.assert_allclose(
            jacobian[:, i], fd, rtol=2e-4, atol=1e-6 * float(np.max(scale)), err_msg=f"parameter {i}"
        )


def test_vmap_over_loads_equals_loop():
    vehicle = decoupled_vehicle(pitch_inertia=3000.0)
    strut = Strut(gas=GasModel("ideal-ee"))
    ex = fv.road_excitation(
        vehicle, DT, 300, 10.0, HalfCosineBump(0.05, 1.0, 0.5), steering=lambda t: 0.03 * jnp.sin(6.0 * t)
    )
    masses = jnp.array([2000.0, 2400.0, 2900.0])

    def run(m):
        return sim.simulate(
            vehicle.replace(sprung_mass=m), strut, ex, DT, outputs=("compression", "body_position")
        ).history

    batched = jax.vmap(run)(masses)
    for i, m in enumerate(masses):
        single = run(m)
        for key in ("compression", "body_position"):
            np.testing.assert_allclose(batched[key][i], single[key], rtol=1e-9, atol=1e-13)


# ---------------------------------------------------------------------------------------------------------------
# Bad input


@pytest.mark.parametrize(
    "changes, match",
    [
        ({"cg_to_front_axle": 3.0}, "cg_to_front_axle"),
        ({"track_width": -1.0}, "track_width"),
        ({"roll_centre_height": (0.4, 1.2)}, "roll_centre_height"),
        ({"strut_spacing": 1.6}, "strut_spacing"),
        ({"unsprung_mass": (80.0, 0.0)}, "unsprung_mass"),
        ({"wheel_centre_height": (0.4, -0.01)}, "wheel_centre_height"),
    ],
)
def test_bad_parameters_are_rejected(changes, match):
    vehicle = decoupled_vehicle(**changes)
    ex = fv.road_excitation(decoupled_vehicle(), DT, 10, 10.0)
    with pytest.raises(ValueError, match=match):
        sim.simulate(vehicle, Strut(), ex, DT)


def test_rear_strut_with_another_gas_model_is_rejected():
    vehicle = decoupled_vehicle(strut_rear=Strut(gas=GasModel("ideal-ee")))
    ex = fv.road_excitation(vehicle, DT, 10, 10.0)
    with pytest.raises(ValueError, match="strut_rear.gas"):
        sim.simulate(vehicle, Strut(), ex, DT)


# ---------------------------------------------------------------------------------------------------------------
# Command line


FULL_CONFIG = """
[vehicle]
model = "full-vehicle"
sprung_mass = 2400.0
pitch_inertia = {pitch_inertia}
wheelbase = 2.8
cg_to_front_axle = 1.3
unsprung_mass = [90.0, 85.0]
tyre_stiffness = [400e3, 380e3]
speed = 8.0

[strut]
piston_area = 8.35e-4
gas_model = "ideal-ee"
accumulator_volumes = [1.4e-4, 1.6e-4]
{rear}
[road]
kind = "bump"
height = 0.05
length = 0.8
start = 1.0
duration = 1.2

[solver]
dt = 1e-3
"""

QUARTER_CONFIG = """
[vehicle]
model = "quarter-car"
sprung_mass = {mass}
unsprung_mass = {unsprung}
tyre_stiffness = {tyre}

[strut]
piston_area = 8.35e-4
gas_model = "ideal-ee"
accumulator_volumes = [1.4e-4, 1.6e-4]

[road]
kind = "bump"
height = 0.05
length = 0.8
start = {start}
speed = 8.0
duration = 1.2

[solver]
dt = 1e-3
"""


def test_cli_full_vehicle_decouples_into_quarter_cars(tmp_path):
    """`hpsjax simulate` on a full vehicle with I_y = m a b: the per-corner maxima equal those of two quarter-car
    configurations with m b/(2L) and m a/(2L) (the rear one on the bump a wheelbase later)."""
    from hpsjax.config import run_config

    m, length, a = 2400.0, 2.8, 1.3
    b = length - a
    import json

    from hpsjax.cli import main

    config = tmp_path / "full.toml"
    config.write_text(FULL_CONFIG.format(pitch_inertia=m * a * b, rear=""))
    assert main(["simulate", str(config), "--json", str(tmp_path / "full.json")]) == 0  # the command itself
    payload = json.loads((tmp_path / "full.json").read_text())
    assert set(payload["per_corner"]) == {
        "max_compression",
        "max_extension",
        "min_tyre_force",
        "peak_gas_pressure",
        "peak_gas_temperature",
    }
    assert all(len(v) == 4 for v in payload["per_corner"].values())
    for axle, (mass, unsprung, tyre, start) in enumerate(
        ((m * b / (2 * length), 90.0, 400e3, 1.0), (m * a / (2 * length), 85.0, 380e3, 1.0 + length))
    ):
        quarter = tmp_path / f"quarter{axle}.toml"
        quarter.write_text(QUARTER_CONFIG.format(mass=mass, unsprung=unsprung, tyre=tyre, start=start))
        reference = run_config(quarter)["metrics"]
        for key in ("max_compression", "max_extension", "min_tyre_force", "peak_gas_pressure"):
            for corner in (2 * axle, 2 * axle + 1):
                np.testing.assert_allclose(
                    payload["per_corner"][key][corner],
                    reference[key],
                    rtol=1e-9,
                    err_msg=f"{key} at {fv.CORNERS[corner]}",
                )


def test_cli_strut_rear_overrides_and_errors(tmp_path):
    from hpsjax.config import ConfigError, load_config

    config = tmp_path / "full.toml"
    config.write_text(FULL_CONFIG.format(pitch_inertia=4000.0, rear="\n[strut_rear]\npiston_area = 1.0e-3\n"))
    spec = load_config(config)
    assert spec.vehicle.strut_rear.piston_area == 1.0e-3
    assert spec.strut.piston_area == 8.35e-4
    assert spec.vehicle.strut_rear.accumulator_volumes == (1.4e-4, 1.6e-4)
    config.write_text(FULL_CONFIG.format(pitch_inertia=4000.0, rear='\n[strut_rear]\ngas_model = "bwr"\n'))
    with pytest.raises(ConfigError, match="strut_rear"):
        load_config(config)
    config.write_text(
        FULL_CONFIG.format(pitch_inertia=4000.0, rear="")
        .replace("speed = 8.0\n", "")
        .replace('kind = "bump"\nheight = 0.05\nlength = 0.8\nstart = 1.0\n', 'kind = "flat"\n')
    )
    with pytest.raises(ConfigError, match=r"\[vehicle\] speed"):
        load_config(config)
    config.write_text(
        FULL_CONFIG.format(pitch_inertia=4000.0, rear="").replace(
            "unsprung_mass = [90.0, 85.0]", "unsprung_mass = [90.0, 85.0, 80.0]"
        )
    )
    with pytest.raises(ConfigError, match=r"\[vehicle\] unsprung_mass"):
        load_config(config)
    for value, accepted in (("[0.40, 0.36]", True), ("-0.1", False)):
        config.write_text(
            FULL_CONFIG.format(pitch_inertia=4000.0, rear="").replace(
                "unsprung_mass = [90.0, 85.0]", f"unsprung_mass = [90.0, 85.0]\nwheel_centre_height = {value}"
            )
        )
        if accepted:
            assert load_config(config).vehicle.wheel_centre_height == (0.40, 0.36)
        else:
            with pytest.raises(ConfigError, match=r"\[vehicle\] wheel_centre_height"):
                load_config(config)
