"""Semi-active control of the 4S4: a sensor model, valve-command strategies and a differentiable switching rule.

Every controller is a pure function with the signature that `hpsjax.simulation.simulate` expects,

    controller(measurements, state, params) -> (valve commands, shape (W, 3), in [0, 1]; new state),

with the commands ordered (bypass 1, bypass 2, valve 3) and evaluated once per integration step (zero-order hold);
they then pass through the strut's first-order valve lag `Strut.valve_time_constant`. All controllers share one
state (`ControllerState`, from `initial_state`) and one parameter pytree (`ControllerParameters`), so they can be
swapped, jitted, vmapped and differentiated alike.

Sensor model (`SensorModel`, applied by every closed-loop controller). Each channel c of `Measurements` reads

    y_k = x_k + sigma_c n_k,     n_k ~ N(0, 1) from jax.random.fold_in(noise_key, k)   (k: the step counter),
    f_k = f_(k-1) + alpha (y_k - f_(k-1)),   alpha = 1 - exp(-dt/tau_s)                (first-order low-pass),

so the noise is reproducible and independent of jit/vmap; the lateral accelerometer has its own, slower low-pass
(`SensorModel.lateral_low_pass_time_constant`). The body's absolute heave velocity, which skyhook needs
and no sensor gives directly, is estimated by a leaky integrator of the filtered heave acceleration,

    v_k = exp(-dt/tau_l) v_(k-1) + tau_l (1 - exp(-dt/tau_l)) a_k,

i.e. the integrator 1/s behind a first-order high-pass tau_l s/(1 + tau_l s) (corner 1/(2 pi tau_l), 0.16 Hz for
tau_l = 1 s): it removes the accelerometer's bias drift at the price of phase lead below the corner. The absolute
vertical velocity of the body at strut i adds the measured roll rate: v_body,i = v + y_i p, with y_i the lateral
position of the strut (+s/2 left, -s/2 right; `lateral_positions`).

The lateral accelerometer (`SensorModel.lateral_accelerometer`): "path" reads the vehicle's path acceleration a_y;
"body-fixed" (the default) is a sensor fixed to the body at height h_a above the roll axis, whose sensitive axis
rolls with the body (roll phi positive with the left side up, as in `hpsjax.vehicle`):

    a_sensor = a_y cos(phi) + g sin(phi) - h_a phi'',

the specific force (acceleration minus gravity) along the body's lateral axis: the path acceleration, the gravity
component of the body roll (the same combination as the roll moment in `RollPlane.external_load`), and the
tangential acceleration of a point h_a above the roll axis.
The simulation passes the true roll rate p; the sensor model integrates it to phi (trapezoidal rule) and
differences it to phi'' (backward difference, half a step late), both in the controller state. A body-fixed sensor
reads a static tilt as lateral acceleration: after a lane change in the handling setting, valve 3 traps the oil
of accumulator 2 at the pressures it was closed at, the body stays rolled and the rule would hold handling for
good. With `SensorModel.tilt_compensation` (default) the controller subtracts g sin(phi_s) of the suspension roll
phi_s = -sum_i y_i x_i / sum_i y_i^2 (least squares over the strut travel transducers x_i at lateral positions
y_i; (x_R - x_L)/s for the roll plane, 0 for a quarter car); the road's own cross-slope and the roll acceleration
term stay in the reading.

The pressure channel (`Measurements.gas_pressure`, both accumulators of each strut): the difference
p_1 - p_2 across valve 3, with `SensorModel.pressure_noise` on each transducer and its own first-order low-pass
(`SensorModel.pressure_low_pass_time_constant`), for `valve3_update`.

The steering channel (`ControllerParameters.steering`): a production 4S4 can read the steering-wheel angle and rate,
which lead the lateral acceleration by the vehicle's lateral response. The roll plane has no steering, so the
steering signal comes with the scenario (`steering_signal`): the kinematic steer angle of the path,
delta = (L + K V^2) kappa, expressed as the steady-state lateral acceleration it commands,
a_delta = V^2 delta/(L + K V^2) = V^2 kappa (m/s^2), and its rate; the vehicle's lateral acceleration follows it
through a first-order lateral response a_y = a_delta/(1 + tau_y s) (`lateral_response`). The controller reads the
sample of its step, with noise and the same low-pass.

Strategies (the 4S4 settings: "ride" = valve 3 open, bypass valves open (soft spring, low damping); "handling" =
valve 3 closed, bypass valves closed (stiff spring, high damping); `ValveSettings`):

- `fixed`: a constant blend of the two settings (the passive ride and handling settings, and the passive
  compromises between them).
- `switching`: the 4S4 rule (Els 2006; van der Westhuizen & Els 2015): switch to handling when the signal
  s = |a_y| + k |p| + k_d |a_delta| + k_r |a_delta'| (filtered lateral acceleration, roll rate, steering channel and
  its rate; `switching_signal`) exceeds an upper threshold; switch back to ride
  once s has stayed below a lower threshold for a hold time (hysteresis; the timer lives in the state). With
  `SwitchingRule.relaxed` the comparisons are sigmoids (see `switching_update`), so that the scenario metrics are
  differentiable in the thresholds, the hold time, the gain and the sharpness. `SwitchingRule.hold` chooses how
  the hold is counted (uninterrupted, or cumulative since the last exceedance), `SwitchingRule.release_time` ramps
  the return to ride, `SwitchingRule.damping_release_time` keeps the bypass valves closed on a ramp of their
  own after valve 3 reopens (`damping_update`), and `SwitchingRule.release_pressure_rate` reopens each strut's
  valve 3 no faster than the pressure difference trapped across it allows (`valve3_update`; off by default).
- `skyhook`: two-state (on-off) skyhook (Karnopp, Crosby & Harwood 1974): high damping (bypass valves closed)
  when v_body (v_body - v_wheel) > 0, else low damping; the spring stays in the ride setting (valve 3 open).
- `relative_on_off`: the on-off damper of Rakheja & Sankar (1985), which uses only the suspension's relative
  displacement and velocity: high damping when x_rel v_rel < 0 (the damper force opposes the spring force, so
  the force transmitted to the body is reduced), low damping when x_rel v_rel > 0; spring in the ride setting.
- `switching_skyhook`: the 4S4 rule for the spring (and high damping in handling), skyhook on the bypass valves
  while in ride.

References:
    D. Karnopp, M. J. Crosby, R. A. Harwood, "Vibration control using semi-active force generators",
    ASME J. Eng. Ind. 96(2) (1974) 619-626.
    S. Rakheja, S. Sankar, "Vibration and shock isolation performance of a semi-active 'on-off' damper",
    ASME J. Vib. Acoust. Stress Reliab. Des. 107 (1985) 398-403.
    P. S. Els, "The ride comfort vs. handling compromise for off-road vehicles", PhD thesis, University of
    Pretoria (2006), sec. 2.2-2.3 (suspension classes; Karnopp, Hoelscher & Huang, Rakheja & Sankar strategies).
    Th. van der Westhuizen, P. S. Els, "Comparison of different gas models to calculate the spring force of a
    hydropneumatic suspension", J. Terramechanics 57 (2015), sec. 1 (the 4S4 and its switching).

The ride-and-handling scenario (`Scenario`, `scenario`, `scenario_metrics`) sits here as well: one run of the
roll-plane half car over a rough two-track road with a double lane change in the middle scores ride comfort (on
the straight parts) and handling (during the manoeuvre).
"""

from __future__ import annotations

import dataclasses
import json
import math
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

from hpsjax import metrics
from hpsjax._checks import (
    check_choice,
    check_flag,
    check_positive,
    check_range,
    check_seed,
    check_unit_interval,
    is_concrete,
    short_repr,
)
from hpsjax.gas import GasModel
from hpsjax.manoeuvre import DoubleLaneChange, double_lane_change, sample_lateral_acceleration
from hpsjax.road import two_track_iso8608, sample_road
from hpsjax.simulation import Excitation, Measurements, Trajectory, simulate
from hpsjax.strut import Strut
from hpsjax.vehicle import GRAVITY, QuarterCar, RollPlane


def _static(default):
    return dataclasses.field(default=default, metadata={"static": True})


#: Choices of `SensorModel.lateral_accelerometer`.
LATERAL_ACCELEROMETERS = ("body-fixed", "path")

#: Choices of `SwitchingRule.hold`: how the release timer counts the time below the lower threshold.
HOLD_MODES = ("continuous", "cumulative")

#: Time constant tau_y of the first-order lateral response a_y = a_delta/(1 + tau_y s) of the scenario's vehicle to
#: its steering, s. A linear bicycle model of a Defender 110-like vehicle at 45 km/h (2700 kg, I_z = 4200 kg m^2,
#: CG 1.45 m behind the front axle of 2.794 m, cornering stiffness 90/110 kN/rad front/rear, 0.5 m tyre relaxation
#: length) delays a_y behind the steer angle by 0.21, 0.20 and 0.18 s in phase at 0.2, 0.4 and 0.6 Hz (the lane
#: change's band; 63 % step-response time 0.26 s); 1/(1 + 0.2 s) delays by 0.19 s at 0.4 Hz. An assumption, not a
#: fitted Defender value (the linear bicycle model; the vehicle data are not public).
LATERAL_RESPONSE_TIME_CONSTANT = 0.2  # s


# ---------------------------------------------------------------------------------------------------------------
# Parameters and state


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class ValveSettings:
    """The two 4S4 settings as valve commands (bypass 1, bypass 2, valve 3), each in [0, 1].

    Attributes:
        ride: soft spring (valve 3 open), low damping (bypass valves open).
        handling: stiff spring (valve 3 closed), high damping (bypass valves closed).
    """

    ride: jax.Array = (1.0, 1.0, 1.0)  # fraction open
    handling: jax.Array = (0.0, 0.0, 0.0)  # fraction open

    def blend(self, handling_fraction) -> jax.Array:
        """Commands ride + f (handling - ride) for a handling fraction f (any shape), shape f.shape + (3,)."""
        ride = jnp.asarray(self.ride, dtype=float)
        handling = jnp.asarray(self.handling, dtype=float)
        f = jnp.asarray(handling_fraction, dtype=float)[..., None]
        return ride + f * (handling - ride)


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class SensorModel:
    """Noise and low-pass filtering of the measurements (defaults: automotive MEMS-grade sensors).

    Attributes:
        low_pass_time_constant: tau_s of the first-order low-pass on every channel, s (5 ms: 32 Hz corner).
        vertical_acceleration_noise: RMS white noise per sample on the heave accelerometer, m/s^2.
        lateral_acceleration_noise: on the lateral accelerometer, m/s^2.
        roll_rate_noise: on the roll-rate gyro, rad/s.
        travel_noise: on each strut displacement transducer, m.
        travel_velocity_noise: on each strut velocity signal, m/s.
        steering_noise: on the steering channel a_delta, m/s^2 (0.01: a 0.2 deg steering-wheel resolution at a
            steering ratio of 17 and a steady-state gain of 51 m/s^2 per rad of road-wheel angle, 45 km/h).
        steering_rate_noise: on its rate, m/s^3 (0.1: 2 deg/s at the steering wheel, same conversion).
        lateral_accelerometer: "body-fixed" (rolls with the body; module doc) or "path" (static).
        accelerometer_height: h_a of the lateral accelerometer above the roll axis, m (0.55: at the Defender-like
            body's centre of gravity, `hpsjax.design.defender_roll_plane`).
        tilt_compensation: subtract g sin(phi_s) of the suspension roll measured by the strut transducers from the
            body-fixed reading (static; module doc).
        lateral_low_pass_time_constant: tau of the lateral accelerometer's own first-order low-pass, s (0.1 s:
            1.6 Hz corner). The body-fixed sensor's h_a phi'' term reaches 1-2 m/s^2 on a class C road in the stiff
            handling setting (roll and wheel-hop content at several Hz), which would hold the rule in handling;
            the steering channel makes up for the lag.
        pressure_noise: on each accumulator gas-pressure transducer, Pa (1e4: 0.1 bar, 0.04 % of a 250 bar range).
        pressure_low_pass_time_constant: tau_p of the first-order low-pass on the pressure difference across valve 3,
            s (`SwitchingRule.release_pressure_rate`): the rule needs the quasi-static difference that valve 3
            traps, not the damper's and the road's pressure ripple at the body and wheel-hop frequencies.
    """

    low_pass_time_constant: float = 0.005  # s
    vertical_acceleration_noise: float = 0.05  # m/s^2
    lateral_acceleration_noise: float = 0.05  # m/s^2
    roll_rate_noise: float = 0.005  # rad/s
    travel_noise: float = 5e-4  # m
    travel_velocity_noise: float = 0.01  # m/s
    steering_noise: float = 0.01  # m/s^2
    steering_rate_noise: float = 0.1  # m/s^3
    lateral_accelerometer: str = _static("body-fixed")
    accelerometer_height: float = 0.55  # m
    tilt_compensation: bool = _static(True)
    lateral_low_pass_time_constant: float = 0.1  # s
    pressure_noise: float = 1e4  # Pa
    pressure_low_pass_time_constant: float = 0.1  # s

    def noiseless(self) -> SensorModel:
        """The same filter without noise."""
        return dataclasses.replace(
            self,
            vertical_acceleration_noise=0.0,
            lateral_acceleration_noise=0.0,
            roll_rate_noise=0.0,
            travel_noise=0.0,
            travel_velocity_noise=0.0,
            steering_noise=0.0,
            steering_rate_noise=0.0,
            pressure_noise=0.0,
        )


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class SwitchingRule:
    """The 4S4 ride/handling switching rule on s = |a_y| + k |p| + k_d |a_delta| + k_r |a_delta'| (`switching_signal`).

    Attributes:
        upper_threshold: switch to handling when s exceeds it, m/s^2.
        lower_threshold: s must stay below it for `hold_time` to switch back to ride, m/s^2.
        hold_time: s.
        roll_rate_gain: k, m/s^2 per rad/s (0: lateral acceleration alone).
        steering_gain: k_d on the steering channel a_delta, dimensionless (0: not used).
        steering_rate_gain: k_r on its rate, s (0: not used).
        sharpness: beta of the relaxed comparisons sigma(beta (x - x_0)/x_0) (dimensionless; only when relaxed).
        release_time: t_r, s: the return to ride is a ramp of the mode from handling to ride over t_r (the valve
            commands follow it; `switching_update`) instead of a step; the switch to handling stays a step.
            Reopening valve 3 joins accumulator 2, trapped at the pressure at which it was closed, to accumulator
            1: a step opening releases the difference (several bar after a lane change) as a jolt of the body; a
            ramp lets it equalise through the throttled valve. 0: a step (needs a valve that can be commanded
            part-open, a proportional or pulse-width-modulated one).
        damping_release_time: t_d, s: the bypass valves (damping) follow the mode with their own release ramp,
            d' = max(m', d - dt/t_d), so they stay (partly) closed for up to t_d after valve 3 starts to reopen:
            reconnecting accumulator 2, trapped at other pressures than accumulator 1, shifts the struts'
            equilibrium and would ring the ride setting's lightly damped heave mode (0.83 Hz on the roll plane);
            the high damping absorbs it. 0: the bypass valves follow the mode (`switching_update`). A scalar, or one
            value per strut, shape (W,) (e.g. the full vehicle's front axle only: (3, 3, 0, 0) in the corner order
            FL, FR, RL, RR).
        release_pressure_rate: rho, Pa/s: valve 3 of each strut reopens no faster than the pressure difference
            across it allows, |Delta p| times its opening rate at most rho: its handling fraction
            v' = max(m', v - rho dt/|Delta p|), with Delta p the filtered difference p_1 - p_2 of the accumulators'
            gas pressures (`valve3_update`). Where the pressures match, valve 3 follows the mode; where it has
            trapped a large difference it cracks open and bleeds it off (1 bar in 1e5/rho s, 5 bar in 5e5/rho s).
            0: valve 3 follows the mode.
        hold: "continuous" (the timer restarts whenever s rises above s_low: the hold is t_hold of uninterrupted
            time below) or "cumulative" (the timer counts every step below s_low since the last exceedance of
            s_high and restarts only there: a signal hovering around s_low, e.g. sensor noise on the settling after
            a manoeuvre, delays the release by the time it spends above s_low instead of restarting the hold at
            every crossing) (static).
        relaxed: sigmoid comparisons (differentiable) instead of hard ones (static).
    """

    upper_threshold: float = 1.0  # m/s^2
    lower_threshold: float = 0.5  # m/s^2
    hold_time: float = 1.0  # s
    roll_rate_gain: float = 0.0  # m/s^2 per rad/s
    steering_gain: float = 0.0  # (-)
    steering_rate_gain: float = 0.0  # s
    sharpness: float = 100.0  # (-)
    release_time: float = 0.0  # s
    damping_release_time: float | jax.Array = 0.0  # s, scalar or shape (W,)
    release_pressure_rate: float = 0.0  # Pa/s
    hold: str = _static("continuous")
    relaxed: bool = _static(False)

    def replace(self, **changes) -> SwitchingRule:
        return dataclasses.replace(self, **changes)


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class ControllerParameters:
    """Everything a controller needs besides its measurements and state.

    Attributes:
        time_step: the integration step dt of the simulation the controller runs in, s.
        strut_lateral_positions: y_i of each strut relative to the roll axis, m, shape (W,) (+ left).
        settings: the ride and handling valve commands.
        sensors: the sensor model.
        switching: the 4S4 switching rule.
        skyhook_leak_time_constant: tau_l of the leaky integrator that estimates the body heave velocity, s.
        fixed_handling_fraction: the blend of the settings used by `fixed` (0 ride, 1 handling).
        noise_key: raw PRNG key (uint32, shape (2,)) of the sensor noise.
        steering: the steering channel, one row per step: (a_delta in m/s^2, its rate in m/s^3), shape (N, 2)
            (`steering_signal`; steps past the end read the last row); `None`: read it from the measured
            steering angle (`Measurements.steering_angle`, the full vehicle), or 0 where there is none.
        steering_acceleration_gain: G_delta, the lateral acceleration per rad of road-wheel angle with which a
            measured steering angle becomes the channel a_delta = G_delta delta (its rate a backward difference
            over the step), m/s^2 per rad; `full_vehicle_parameters` sets the kinematic V^2/L.
    """

    time_step: float  # s
    strut_lateral_positions: jax.Array  # m, shape (W,)
    settings: ValveSettings = ValveSettings()  # noqa: RUF009 (frozen)
    sensors: SensorModel = SensorModel()  # noqa: RUF009
    switching: SwitchingRule = SwitchingRule()  # noqa: RUF009
    skyhook_leak_time_constant: float = 1.0  # s
    fixed_handling_fraction: float = 0.0  # (-)
    noise_key: jax.Array = dataclasses.field(default_factory=lambda: jax.random.key_data(jax.random.key(0)))
    steering: jax.Array | None = None  # (m/s^2, m/s^3), shape (N, 2)
    steering_acceleration_gain: float = 0.0  # m/s^2 per rad

    def replace(self, **changes) -> ControllerParameters:
        return dataclasses.replace(self, **changes)

    def validate(self) -> None:
        """Raise `ValueError` naming the parameter for a value outside its physical range (concrete values), and
        `TypeError` for a record of the wrong kind or a static switch that is not a boolean."""
        for name, kind in (("settings", ValveSettings), ("sensors", SensorModel), ("switching", SwitchingRule)):
            if not isinstance(getattr(self, name), kind):
                raise TypeError(f"{name} = {short_repr(getattr(self, name))} is not an hpsjax.control.{kind.__name__}")
        check_flag("sensors.tilt_compensation", self.sensors.tilt_compensation)
        check_flag("switching.relaxed", self.switching.relaxed)
        check_positive("time_step", self.time_step, "s")
        check_positive("sensors.low_pass_time_constant", self.sensors.low_pass_time_constant, "s")
        check_positive("sensors.lateral_low_pass_time_constant", self.sensors.lateral_low_pass_time_constant, "s")
        check_positive("sensors.pressure_low_pass_time_constant", self.sensors.pressure_low_pass_time_constant, "s")
        for name in (
            "vertical_acceleration_noise",
            "lateral_acceleration_noise",
            "roll_rate_noise",
            "travel_noise",
            "travel_velocity_noise",
            "steering_noise",
            "steering_rate_noise",
            "pressure_noise",
        ):
            check_range(f"sensors.{name}", getattr(self.sensors, name), "(SI)", lower=0.0, lower_inclusive=True)
        check_choice("sensors.lateral_accelerometer", self.sensors.lateral_accelerometer, LATERAL_ACCELEROMETERS)
        check_range("sensors.accelerometer_height", self.sensors.accelerometer_height, "m", lower=-5.0, upper=5.0)
        if self.steering is not None and (np.ndim(self.steering) != 2 or np.shape(self.steering)[1] != 2):
            raise ValueError(
                f"steering has shape {np.shape(self.steering)}: expected (N, 2), one row (m/s^2, m/s^3) per step"
            )
        if self.steering is not None:
            check_range("steering", self.steering, "(m/s^2, m/s^3)")  # finite
        check_positive("switching.upper_threshold", self.switching.upper_threshold, "m/s^2")
        check_positive("switching.lower_threshold", self.switching.lower_threshold, "m/s^2")
        check_positive("switching.hold_time", self.switching.hold_time, "s")
        check_range(
            "switching.roll_rate_gain",
            self.switching.roll_rate_gain,
            "m/s^2 per rad/s",
            lower=0.0,
            lower_inclusive=True,
        )
        check_range("switching.steering_gain", self.switching.steering_gain, "(-)", lower=0.0, lower_inclusive=True)
        check_range(
            "switching.steering_rate_gain", self.switching.steering_rate_gain, "s", lower=0.0, lower_inclusive=True
        )
        check_positive("switching.sharpness", self.switching.sharpness, "(-)")
        check_range("switching.release_time", self.switching.release_time, "s", lower=0.0, lower_inclusive=True)
        check_range(
            "switching.damping_release_time",
            self.switching.damping_release_time,
            "s",
            lower=0.0,
            lower_inclusive=True,
        )
        n_struts = np.shape(self.strut_lateral_positions)[0]
        if is_concrete(self.switching.damping_release_time) and np.shape(self.switching.damping_release_time) not in (
            (),
            (n_struts,),
        ):
            raise ValueError(
                f"switching.damping_release_time has shape {np.shape(self.switching.damping_release_time)}: "
                f"expected a scalar or one value per strut, ({n_struts},), s"
            )
        check_range(
            "switching.release_pressure_rate",
            self.switching.release_pressure_rate,
            "Pa/s",
            lower=0.0,
            lower_inclusive=True,
        )
        check_choice("switching.hold", self.switching.hold, HOLD_MODES)
        check_range(
            "steering_acceleration_gain",
            self.steering_acceleration_gain,
            "m/s^2 per rad",
            lower=0.0,
            lower_inclusive=True,
        )
        check_positive("skyhook_leak_time_constant", self.skyhook_leak_time_constant, "s")
        check_range(
            "fixed_handling_fraction", self.fixed_handling_fraction, "(-)", lower=0.0, upper=1.0, lower_inclusive=True
        )
        for name in ("ride", "handling"):  # valve commands: (bypass 1, bypass 2, valve 3), each a fraction open
            check_unit_interval(f"settings.{name}", getattr(self.settings, name), shape=(3,))
        if is_concrete((self.switching.upper_threshold, self.switching.lower_threshold)) and not (
            float(self.switching.lower_threshold) <= float(self.switching.upper_threshold)
        ):
            raise ValueError(
                f"switching.lower_threshold = {self.switching.lower_threshold!r} m/s^2 is above "
                f"switching.upper_threshold = {self.switching.upper_threshold!r} m/s^2: the rule switches to handling "
                "above the upper threshold and back to ride below the lower one"
            )


class ControllerState(NamedTuple):
    """State shared by all controllers.

    step: step counter k (int32; indexes the sensor noise).
    filtered: the low-pass filtered measurements (a `Measurements`; its `time` is the raw time).
    heave_velocity: leaky-integrated body heave velocity estimate, m/s.
    handling_fraction: the switching rule's mode (0 ride, 1 handling; in between when relaxed or on a ramp).
    time_below: time for which the switching signal has stayed below the lower threshold, s (`SwitchingRule.hold`).
    steering: the filtered steering channel (a_delta in m/s^2, its rate in m/s^3), shape (2,).
    roll_angle: the body roll angle integrated from the true roll rate (the body-fixed sensor's tilt), rad.
    roll_rate: the true roll rate of the previous step (for the roll acceleration), rad/s.
    steering_input: the previous step's a_delta from the measured steering angle (for its rate), m/s^2.
    damping_fraction: the switching rule's damping mode of each strut's bypass valves, shape (W,)
        (`SwitchingRule.damping_release_time`).
    pressure_difference: the filtered gas-pressure difference p_1 - p_2 across valve 3 of each strut, Pa, shape (W,).
    valve3_fraction: valve 3's handling fraction at each strut (`valve3_update`), shape (W,).
    """

    step: jax.Array
    filtered: Measurements
    heave_velocity: jax.Array
    handling_fraction: jax.Array
    time_below: jax.Array
    steering: jax.Array
    roll_angle: jax.Array
    roll_rate: jax.Array
    steering_input: jax.Array
    damping_fraction: jax.Array
    pressure_difference: jax.Array
    valve3_fraction: jax.Array


class Sensed(NamedTuple):
    """What `sense` returns: the filtered measurements (the low-pass state; their `lateral_acceleration` is the
    accelerometer's reading), the measurements the controllers use (the same, with the tilt compensation applied to
    the lateral acceleration), the heave-velocity estimate (m/s), the filtered steering channel (m/s^2, m/s^3) and
    the sensor model's roll angle (rad), true roll rate (rad/s), the steering channel's raw a_delta (m/s^2) and the
    filtered pressure difference across valve 3 of each strut (Pa, shape (W,); zero without pressure measurements)."""

    filtered: Measurements
    measured: Measurements
    heave_velocity: jax.Array
    steering: jax.Array
    roll_angle: jax.Array
    roll_rate: jax.Array
    steering_input: jax.Array
    pressure_difference: jax.Array


def lateral_positions(vehicle) -> jax.Array:
    """Lateral position y_i of each strut (m; + left): the roll column of the strut Jacobian (roll plane), 0 for a
    quarter car; for a `hpsjax.FullVehicle` minus the roll column of its strut matrix (the compression rate holds
    -y_i p), in the corner order FL, FR, RL, RR."""
    from hpsjax.full_vehicle import FullVehicle

    if isinstance(vehicle, FullVehicle):
        return _full_vehicle_strut_positions(vehicle)
    jac = vehicle.strut_jacobian()
    return jac[:, 1] if jac.shape[1] > 1 else jnp.zeros(jac.shape[0])


@jax.jit
def _full_vehicle_strut_positions(vehicle):
    return -vehicle.kinematics()[0][:, 1]


def parameters(vehicle: QuarterCar | RollPlane, time_step: float, *, seed: int = 0, **changes) -> ControllerParameters:
    """`ControllerParameters` for `vehicle` at step `time_step` (s), noise from `seed`, other fields by keyword."""
    if not isinstance(vehicle, (QuarterCar, RollPlane)) and type(vehicle).__name__ != "FullVehicle":
        raise TypeError(
            f"vehicle = {short_repr(vehicle)} is not a vehicle: expected an hpsjax QuarterCar, RollPlane or FullVehicle"
        )
    check_positive("time_step", time_step, "s", shape=())
    check_seed("seed", seed)
    p = ControllerParameters(
        time_step=float(time_step),
        strut_lateral_positions=lateral_positions(vehicle),
        noise_key=jax.random.key_data(jax.random.key(seed)),
        **changes,
    )
    p.validate()
    return p


def initial_state(n_struts: int) -> ControllerState:
    """The state at static rest: filters and estimates at zero, ride mode, below-threshold timer at zero."""
    if isinstance(n_struts, bool) or not isinstance(n_struts, (int, np.integer)) or n_struts < 1:
        raise ValueError(
            f"n_struts = {n_struts!r} is outside the allowed range: an integer >= 1 (the vehicle's n_struts)"
        )
    zero = jnp.zeros(())
    meas = Measurements(
        time=zero,
        vertical_acceleration=zero,
        lateral_acceleration=zero,
        roll_rate=zero,
        travel=jnp.zeros(n_struts),
        travel_velocity=jnp.zeros(n_struts),
    )
    return ControllerState(
        step=jnp.zeros((), dtype=jnp.int32),
        filtered=meas,
        heave_velocity=zero,
        handling_fraction=zero,
        time_below=zero,
        steering=jnp.zeros(2),
        roll_angle=zero,
        roll_rate=zero,
        steering_input=zero,
        damping_fraction=jnp.zeros(n_struts),
        pressure_difference=jnp.zeros(n_struts),
        valve3_fraction=jnp.zeros(n_struts),
    )


# ---------------------------------------------------------------------------------------------------------------
# Sensing


def lateral_accelerometer(path_acceleration, roll_angle, roll_acceleration, sensors: SensorModel):
    """The lateral accelerometer's reading, m/s^2: a_y (path) or a_y cos(phi) + g sin(phi) - h_a phi'' (body-fixed).

    Args:
        path_acceleration: a_y, m/s^2 (positive to the left).
        roll_angle: phi, rad (positive with the left side up).
        roll_acceleration: phi'', rad/s^2.
        sensors: the sensor model (its `lateral_accelerometer` and `accelerometer_height`).
    """
    if sensors.lateral_accelerometer == "path":
        return path_acceleration
    return (
        path_acceleration * jnp.cos(roll_angle)
        + GRAVITY * jnp.sin(roll_angle)
        - sensors.accelerometer_height * roll_acceleration
    )


def sense(measurements: Measurements, state: ControllerState, params: ControllerParameters) -> Sensed:
    """Noisy, low-pass filtered measurements, the heave-velocity estimate and the steering channel (module doc).

    `measurements` are the simulation's true values; the lateral accelerometer reads `lateral_accelerometer` of
    them (body-fixed by default), the steering channel reads row `state.step` of `params.steering`.
    """
    s = params.sensors
    dt = params.time_step
    key = jax.random.fold_in(params.noise_key, state.step)
    keys = jax.random.split(key, 6)
    w = measurements.travel.shape

    def noisy(x, sigma, k):
        return x + sigma * jax.random.normal(k, jnp.shape(x), dtype=jnp.result_type(float))

    roll_rate = jnp.asarray(measurements.roll_rate, dtype=float)
    roll_angle = state.roll_angle + 0.5 * dt * (state.roll_rate + roll_rate)
    accelerometer = lateral_accelerometer(
        measurements.lateral_acceleration, roll_angle, (roll_rate - state.roll_rate) / dt, s
    )
    steering_input = state.steering_input
    if params.steering is not None:
        table = jnp.asarray(params.steering, dtype=float)
        steering = table[jnp.minimum(state.step, table.shape[0] - 1)]
    elif measurements.steering_angle is not None:
        steering_input = params.steering_acceleration_gain * jnp.asarray(measurements.steering_angle, dtype=float)
        steering = jnp.stack([steering_input, (steering_input - state.steering_input) / dt])
    else:
        steering = jnp.zeros(2)
    steering = steering + jnp.stack([s.steering_noise, s.steering_rate_noise]) * jax.random.normal(
        keys[5], (2,), dtype=jnp.result_type(float)
    )
    raw = Measurements(
        time=measurements.time,
        vertical_acceleration=noisy(measurements.vertical_acceleration, s.vertical_acceleration_noise, keys[0]),
        lateral_acceleration=noisy(accelerometer, s.lateral_acceleration_noise, keys[1]),
        roll_rate=noisy(measurements.roll_rate, s.roll_rate_noise, keys[2]),
        travel=noisy(jnp.broadcast_to(measurements.travel, w), s.travel_noise, keys[3]),
        travel_velocity=noisy(jnp.broadcast_to(measurements.travel_velocity, w), s.travel_velocity_noise, keys[4]),
    )
    alpha = -jnp.expm1(-dt / s.low_pass_time_constant)
    alpha_lateral = -jnp.expm1(-dt / s.lateral_low_pass_time_constant)
    prev = state.filtered
    filtered = Measurements(
        time=measurements.time,
        vertical_acceleration=prev.vertical_acceleration
        + alpha * (raw.vertical_acceleration - prev.vertical_acceleration),
        lateral_acceleration=prev.lateral_acceleration
        + alpha_lateral * (raw.lateral_acceleration - prev.lateral_acceleration),
        roll_rate=prev.roll_rate + alpha * (raw.roll_rate - prev.roll_rate),
        travel=prev.travel + alpha * (raw.travel - prev.travel),
        travel_velocity=prev.travel_velocity + alpha * (raw.travel_velocity - prev.travel_velocity),
    )
    measured = filtered
    check_flag("sensors.tilt_compensation", s.tilt_compensation)  # static: also under jit
    if s.lateral_accelerometer == "body-fixed" and s.tilt_compensation:
        y = jnp.asarray(params.strut_lateral_positions, dtype=float)
        norm = jnp.sum(y * y)
        suspension_roll = -jnp.sum(y * filtered.travel) / jnp.where(norm > 0, norm, 1.0)
        measured = filtered._replace(
            lateral_acceleration=filtered.lateral_acceleration - GRAVITY * jnp.sin(suspension_roll)
        )
    pressure_difference = state.pressure_difference
    if measurements.gas_pressure is not None:
        gas = jnp.asarray(measurements.gas_pressure, dtype=float)
        # its own key (fold_in, not a 7th split) so that the other channels' noise is the same as without it
        noise = s.pressure_noise * jax.random.normal(jax.random.fold_in(key, 6), gas.shape, dtype=gas.dtype)
        measured_difference = (gas[..., 0] + noise[..., 0]) - (gas[..., 1] + noise[..., 1])
        alpha_pressure = -jnp.expm1(-dt / s.pressure_low_pass_time_constant)
        pressure_difference = pressure_difference + alpha_pressure * (measured_difference - pressure_difference)
    tau = params.skyhook_leak_time_constant
    decay = jnp.exp(-dt / tau)
    heave_velocity = decay * state.heave_velocity + tau * (1.0 - decay) * filtered.vertical_acceleration
    return Sensed(
        filtered=filtered,
        measured=measured,
        heave_velocity=heave_velocity,
        steering=state.steering + alpha * (steering - state.steering),
        roll_angle=roll_angle,
        roll_rate=roll_rate,
        steering_input=steering_input,
        pressure_difference=pressure_difference,
    )


def _advance(
    state: ControllerState,
    sensed: Sensed,
    handling_fraction=None,
    time_below=None,
    damping_fraction=None,
    valve3_fraction=None,
):
    return ControllerState(
        step=state.step + 1,
        filtered=sensed.filtered,
        heave_velocity=sensed.heave_velocity,
        handling_fraction=state.handling_fraction if handling_fraction is None else handling_fraction,
        time_below=state.time_below if time_below is None else time_below,
        steering=sensed.steering,
        roll_angle=sensed.roll_angle,
        roll_rate=sensed.roll_rate,
        steering_input=sensed.steering_input,
        damping_fraction=state.damping_fraction if damping_fraction is None else damping_fraction,
        pressure_difference=sensed.pressure_difference,
        valve3_fraction=state.valve3_fraction if valve3_fraction is None else valve3_fraction,
    )


# ---------------------------------------------------------------------------------------------------------------
# The switching rule


def switching_signal(filtered: Measurements, rule: SwitchingRule, steering=None) -> jax.Array:
    """s = |a_y| + k |p| + k_d |a_delta| + k_r |a_delta'|, m/s^2.

    Args:
        filtered: filtered measurements (lateral accelerometer a_y, roll rate p).
        rule: the gains k, k_d, k_r.
        steering: filtered steering channel (a_delta in m/s^2, its rate in m/s^3), shape (2,); `None`: zero.
    """
    s = jnp.abs(filtered.lateral_acceleration) + rule.roll_rate_gain * jnp.abs(filtered.roll_rate)
    if steering is not None:
        s = s + rule.steering_gain * jnp.abs(steering[0]) + rule.steering_rate_gain * jnp.abs(steering[1])
    return s


def _smooth_above(x, threshold, sharpness):
    return jax.nn.sigmoid(sharpness * (x - threshold) / threshold)


def switching_update(signal, handling_fraction, time_below, rule: SwitchingRule, time_step):
    """One step of the 4S4 switching rule: (mode m, timer T) -> (m', T') from the signal s (m/s^2).

    Hard rule (b, e in {0, 1}):

        b = [s < s_low],   T' = b (T + dt),   e = [s > s_high],
        m' = 1 if e, else 0 if T' >= t_hold, else m,

    i.e. handling on an exceedance of the upper threshold, ride once s has stayed below the lower threshold for the
    hold time; in between the mode is kept (hysteresis). With `SwitchingRule.hold` = "cumulative" the timer is
    T' = (1 - e)(T + b dt): it adds the time below since the last exceedance and restarts only at an exceedance.
    With a release time t_r > 0 the mode falls at most dt/t_r per step, m' <- max(m', m - dt/t_r): the return to
    ride is a ramp over t_r (kept where the rule holds the mode part-way), the switch to handling a step
    (`SwitchingRule.release_time`).

    Relaxed rule (sharpness beta): the comparisons become sigmoids,

        b = sigma(beta (s_low - s)/s_low),   e = sigma(beta (s - s_high)/s_high),   T' = b (T + dt),

    and the release is a survival ratio: with S(T) = sigma(-beta (T - t_hold)/t_hold) (the smooth [T < t_hold]),

        m' = e + (1 - e) [b S(T + dt)/S(T) + 1 - b] m
        (cumulative hold: m' = e + (1 - e) S(T + b dt)/S(T) m, T' = (1 - e)(T + b dt)).

    While the signal stays below, the factors telescope to S(T)/S(0), so the mode is released smoothly around
    T = t_hold (m = 1/2 there, independently of dt) instead of leaking a little at every step; a reset of the
    timer (b -> 0) leaves m unchanged, as in the hard rule. The relaxed rule tends to the hard one as beta -> inf
    (except at exact ties), and every quantity in it is differentiable in s_low, s_high, t_hold and beta.
    """
    check_flag("switching.relaxed", rule.relaxed)  # static: also under jit
    cumulative = rule.hold == "cumulative"
    if not rule.relaxed:
        below = (signal < rule.lower_threshold).astype(float)
        exceed = signal > rule.upper_threshold
        if cumulative:
            time_below = jnp.where(exceed, 0.0, time_below + below * time_step)
        else:
            time_below = below * (time_below + time_step)
        release = time_below >= rule.hold_time
        mode = jnp.where(exceed, 1.0, jnp.where(release, 0.0, handling_fraction))
        return _ramp_down(mode, handling_fraction, rule.release_time, time_step), time_below
    beta = rule.sharpness
    below = 1.0 - _smooth_above(signal, rule.lower_threshold, beta)
    exceed = _smooth_above(signal, rule.upper_threshold, beta)

    def log_survival(t):
        return jax.nn.log_sigmoid(-beta * (t - rule.hold_time) / rule.hold_time)

    if cumulative:
        counted = time_below + below * time_step
        kept = jnp.exp(log_survival(counted) - log_survival(time_below))
        time_below = (1.0 - exceed) * counted
    else:
        survival_ratio = jnp.exp(log_survival(time_below + time_step) - log_survival(time_below))
        kept = below * survival_ratio + 1.0 - below
        time_below = below * (time_below + time_step)
    mode = exceed + (1.0 - exceed) * kept * handling_fraction
    return _ramp_down(mode, handling_fraction, rule.release_time, time_step), time_below


def damping_update(mode, damping_fraction, rule: SwitchingRule, time_step):
    """The damping mode d' = max(m', d - dt/t_d) that the bypass valves follow (t_d = 0: d' = m').

    Args:
        mode: the new mode m' of `switching_update` (0 ride, 1 handling).
        damping_fraction: the previous damping mode d, scalar or shape (W,).
        rule: its `damping_release_time` t_d, s (scalar or one per strut, shape (W,)).
        time_step: dt, s.
    """
    return _ramp_down(mode, damping_fraction, rule.damping_release_time, time_step)


def valve3_update(mode, valve3_fraction, pressure_difference, rule: SwitchingRule, time_step):
    """Valve 3's handling fraction at each strut, reopened no faster than the pressure difference across it allows:

        v' = max(m', v - rho dt/|Delta p|),

    i.e. |Delta p| times the opening rate of valve 3 stays below rho (`SwitchingRule.release_pressure_rate`), with m'
    the new mode (`switching_update`, its own release ramp over t_r included) and Delta p the filtered gas-pressure
    difference p_1 - p_2 across the strut's valve 3. Where the two sides match, the valve follows the mode; where
    valve 3 has trapped a difference (it closed with the body rolled or heaved, e.g. between the two lane changes),
    it opens in |Delta p|/rho, so the throttled valve bleeds the difference off instead of releasing it as a step of
    the strut force. The rate never reaches zero (a difference that does not equalise cannot hold handling for
    good), and the switch to handling stays a step (v' >= m'). rho = 0: v' = m'. The limit is continuous in rho
    (differentiable almost everywhere, as the release ramp's max), so the relaxed rule takes it unchanged.

    Args:
        mode: m', the new mode (0 ride, 1 handling), scalar or shape (W,).
        valve3_fraction: v, the previous handling fraction of each strut's valve 3, shape (W,).
        pressure_difference: Delta p of each strut, Pa, shape (W,).
        rule: its `release_pressure_rate` rho, Pa/s.
        time_step: dt, s.
    """
    mode = jnp.broadcast_to(mode, jnp.shape(valve3_fraction))
    rho = jnp.asarray(rule.release_pressure_rate, dtype=float)
    # 1 Pa: below any transducer's resolution; keeps the division finite where the pressures match exactly
    allowed = rho * time_step / jnp.maximum(jnp.abs(pressure_difference), 1.0)
    return jnp.where(rho > 0, jnp.maximum(mode, valve3_fraction - allowed), mode)


def _ramp_down(mode, previous, ramp_time, time_step):
    """The mode falling at most dt/ramp_time per step from `previous` (ramp_time = 0: unchanged)."""
    t_r = jnp.asarray(ramp_time, dtype=float)
    ramped = jnp.maximum(mode, previous - time_step / jnp.where(t_r > 0, t_r, 1.0))
    return jnp.where(t_r > 0, ramped, mode)


# ---------------------------------------------------------------------------------------------------------------
# Controllers


def fixed(measurements: Measurements, state: ControllerState, params: ControllerParameters):
    """A passive setting: the constant blend `settings.blend(fixed_handling_fraction)` at every strut."""
    w = measurements.travel.shape[0]
    commands = jnp.broadcast_to(params.settings.blend(params.fixed_handling_fraction), (w, 3))
    return commands, state._replace(step=state.step + 1)


def _switching_modes(measurements: Measurements, state: ControllerState, params: ControllerParameters):
    """(sensed, mode, timer, damping mode, valve 3's fractions) of one step of the 4S4 rule (`switching_update`,
    `damping_update`, `valve3_update`)."""
    sensed = sense(measurements, state, params)
    mode, timer = switching_update(
        switching_signal(sensed.measured, params.switching, sensed.steering),
        state.handling_fraction,
        state.time_below,
        params.switching,
        params.time_step,
    )
    damping = damping_update(mode, state.damping_fraction, params.switching, params.time_step)
    valve3 = valve3_update(mode, state.valve3_fraction, sensed.pressure_difference, params.switching, params.time_step)
    return sensed, mode, timer, damping, valve3


def switching(measurements: Measurements, state: ControllerState, params: ControllerParameters):
    """The 4S4 ride/handling switching rule (`switching_update`) on the filtered, noisy measurements: valve 3 from
    the mode as released by `valve3_update` (the mode itself without a release pressure difference), the bypass
    valves from the damping mode (`damping_update`; the mode itself when t_d = 0)."""
    sensed, mode, timer, damping, valve3 = _switching_modes(measurements, state, params)
    w = measurements.travel.shape[0]
    commands = _damping_commands(jnp.broadcast_to(damping, (w,)), params, valve3)
    return commands, _advance(state, sensed, mode, timer, damping, valve3)


def body_velocity(filtered: Measurements, heave_velocity, params: ControllerParameters) -> jax.Array:
    """Estimated absolute vertical velocity of the body at each strut, v + y_i p, m/s, shape (W,)."""
    return heave_velocity + jnp.asarray(params.strut_lateral_positions) * filtered.roll_rate


def skyhook_high_damping(body_velocity_at_strut, travel_velocity) -> jax.Array:
    """Two-state skyhook (Karnopp et al. 1974): 1 (high damping) where v_b (v_b - v_w) > 0, else 0.

    The strut's travel velocity is the compression rate v_w - v_b, so v_b - v_w = -travel_velocity.
    """
    return (body_velocity_at_strut * (-travel_velocity) > 0).astype(float)


def relative_high_damping(travel, travel_velocity) -> jax.Array:
    """Rakheja & Sankar (1985) on-off rule: 1 (high damping) where x_rel v_rel < 0, else 0.

    x_rel = -travel and v_rel = -travel_velocity, so x_rel v_rel = travel travel_velocity (sign-convention free).
    """
    return (travel * travel_velocity < 0).astype(float)


def _damping_commands(high, params: ControllerParameters, spring_handling_fraction=0.0):
    """Per-strut commands: bypass valves from the handling setting where `high`, else from the ride setting;
    valve 3 from the blend of the settings at `spring_handling_fraction`."""
    ride = jnp.asarray(params.settings.ride, dtype=float)
    handling = jnp.asarray(params.settings.handling, dtype=float)
    bypass = ride[:2] + high[:, None] * (handling[:2] - ride[:2])
    valve3 = params.settings.blend(spring_handling_fraction)[..., 2]
    return jnp.concatenate([bypass, jnp.broadcast_to(valve3, high.shape)[:, None]], axis=1)


def skyhook(measurements: Measurements, state: ControllerState, params: ControllerParameters):
    """Two-state skyhook on the bypass valves, spring in the ride setting (valve 3 as in `settings.ride`)."""
    sensed = sense(measurements, state, params)
    high = skyhook_high_damping(
        body_velocity(sensed.measured, sensed.heave_velocity, params), sensed.measured.travel_velocity
    )
    return _damping_commands(high, params), _advance(state, sensed)


def relative_on_off(measurements: Measurements, state: ControllerState, params: ControllerParameters):
    """Rakheja & Sankar (1985) on-off damping on the bypass valves, spring in the ride setting."""
    sensed = sense(measurements, state, params)
    high = relative_high_damping(sensed.measured.travel, sensed.measured.travel_velocity)
    return _damping_commands(high, params), _advance(state, sensed)


def switching_skyhook(measurements: Measurements, state: ControllerState, params: ControllerParameters):
    """The 4S4 rule for the spring and for damping in handling (the damping mode, `damping_update`); two-state
    skyhook on the bypass valves in ride."""
    sensed, mode, timer, damping, valve3 = _switching_modes(measurements, state, params)
    sky = skyhook_high_damping(
        body_velocity(sensed.measured, sensed.heave_velocity, params), sensed.measured.travel_velocity
    )
    high = damping + (1.0 - damping) * sky
    return _damping_commands(high, params, valve3), _advance(state, sensed, mode, timer, damping, valve3)


CONTROLLERS = {
    "fixed": fixed,
    "switching": switching,
    "skyhook": skyhook,
    "relative-on-off": relative_on_off,
    "switching-skyhook": switching_skyhook,
}


# ---------------------------------------------------------------------------------------------------------------
# The ride-and-handling scenario

#: Default 4S4 design of the scenario (SI). Accumulator 1 and damper 1: the handling optimum of the 4S4 design
#: study on the current defaults (docs/guide/design.md, the full run of `optimise/design_4s4.py`: the 32 mm strut
#: at 7.42 MPa static, V1 = 0.1828 L where the full-stroke constraint binds at the gross load, c1 = 15.00 kN s/m at
#: the box's upper bound). Damper 2: the ride study's 424 N s/m. Accumulator 2: NOT the ride study's 1.137 L,
#: which leaves the roll plane's ride setting statically unstable in roll (`ride_roll_stability` about 0.6: the
#: 32 mm strut carries its load at 7.4 MPa, so its gas spring A^2 dP/dV is 2.5 times softer per litre than the
#: earlier 50 mm strut's at 3.1 MPa, and the quarter-car ride study cannot see roll); 0.25 L, which keeps the ride
#: setting's connected gas at 0.43 L: body frequency 0.83 Hz (the low end of the design layer's usual 0.8-2.5 Hz),
#: slow (isothermal) roll stiffness 1.84 times the gravity moment m g h'. `design_variables` reads the four numbers
#: from a design JSON; `--design` in experiments/semi_active.py uses it.
DEFAULT_DESIGN = {
    "accumulator_1_volume": 0.1828e-3,  # m^3
    "damper_1_coefficient": 15000.0,  # N s/m
    "accumulator_2_volume": 0.25e-3,  # m^3
    "damper_2_coefficient": 424.0,  # N s/m
}


def design_variables(data: dict) -> dict:
    """The four 4S4 design variables (SI: `accumulator_1_volume`, `damper_1_coefficient`, `accumulator_2_volume`,
    `damper_2_coefficient`) from the dict that `optimise/design_4s4.py --json` writes (its `handling` and `ride`
    sections), e.g. to update `DEFAULT_DESIGN`."""
    try:
        h, r = data["handling"], data["ride"]
        return {
            "accumulator_1_volume": float(h["accumulator_1_volume_m3"]),
            "damper_1_coefficient": float(h["damper_1_coefficient_N_s_per_m"]),
            "accumulator_2_volume": float(r["accumulator_2_volume_m3"]),
            "damper_2_coefficient": float(r["damper_2_coefficient_N_s_per_m"]),
        }
    except (KeyError, TypeError) as error:
        raise ValueError(
            f"expected the handling/ride results of optimise/design_4s4.py --json (missing {error})"
        ) from None


def read_design(path: str | Path | None) -> dict:
    """The four 4S4 design variables (SI) from a `optimise/design_4s4.py --json` file, or `DEFAULT_DESIGN`."""
    if path is None:
        return dict(DEFAULT_DESIGN)
    try:
        return design_variables(json.loads(Path(path).read_text()))
    except ValueError as error:
        raise ValueError(f"design file {path}: {error}") from None


def design_strut(design: dict, gas: str = "bwr-ee", *, levelling: bool = True, **changes) -> Strut:
    """The 4S4 strut of a design (valve settings are commanded by the controller; the strut's own are unused).

    `levelling` (default on, as on the sources' vehicle): at a load other than the nominal one the ride height is
    restored by the oil volume, so the strut stays at its nominal static position (`Strut.levelling`).
    """
    needed = ("accumulator_1_volume", "accumulator_2_volume", "damper_1_coefficient", "damper_2_coefficient")
    missing = [key for key in needed if key not in design]
    if missing:
        raise ValueError(f"design: {missing} missing; a 4S4 design gives {', '.join(needed)} (SI)")
    strut = Strut(
        gas=GasModel(gas),
        accumulator_volumes=jnp.array([design["accumulator_1_volume"], design["accumulator_2_volume"]]),
        damper_coefficients=jnp.array([design["damper_1_coefficient"], design["damper_2_coefficient"]]),
        bypass_valves_open=(1.0, 1.0),
        valve3_open=1.0,
        levelling=levelling,
        **changes,
    )
    strut.validate()
    return strut


def ride_roll_stability(vehicle: RollPlane, strut: Strut, sprung_mass: float | None = None) -> float:
    """Static roll stability of the ride setting (valve 3 open): K/(m_s g h'), dimensionless; below 1 the body
    falls over onto its end stops.

    K is the roll stiffness of the struts, sum_i k_i J_i^2 (J_i = +-s/2, the strut Jacobian's roll column), in
    series with the tyres', k_t t^2/2. Each strut is the slow gas spring k = A^2 |dP/dV| along the isotherm of the
    BWR equation (`hpsjax.gas.isentrope` of the isothermal "bwr" model: a roll that builds over seconds lets the
    gas reach the wall temperature) of its connected static volume at the load (`hpsjax.strut.charge`, charged at
    the nominal load); m_s g h' is the gravity moment of the body about the roll axis (`RollPlane.external_load`).

    Args:
        vehicle: the roll plane.
        strut: the 4S4 strut (both accumulators count; valve 3 open).
        sprung_mass: the axle's sprung mass, kg (default the vehicle's own).
    """
    _check_roll_plane(vehicle, strut)
    if sprung_mass is not None:
        check_positive("sprung_mass", sprung_mass, "kg", shape=())
    mass = float(vehicle.sprung_mass if sprung_mass is None else sprung_mass)
    check_positive("sprung_mass", mass, "kg")
    return float(_ride_roll_stability(vehicle, strut, mass))


def _check_roll_plane(vehicle, strut) -> None:
    """`TypeError` unless `vehicle` is a `RollPlane` and `strut` (when given) a `Strut`."""
    if not isinstance(vehicle, RollPlane):
        raise TypeError(
            f"vehicle = {short_repr(vehicle)} is not a roll plane: expected an hpsjax RollPlane, the half car with "
            "roll (a QuarterCar has none)"
        )
    if strut is not None and not isinstance(strut, Strut):
        raise TypeError(f"strut = {short_repr(strut)} is not an hpsjax.Strut")


@jax.jit
def _ride_roll_stability(vehicle: RollPlane, strut: Strut, mass):
    from hpsjax.gas import isentrope
    from hpsjax.strut import charge

    nominal = vehicle.sprung_mass if vehicle.nominal_sprung_mass is None else vehicle.nominal_sprung_mass
    ch = charge(strut, vehicle.strut_load(nominal)[0], vehicle.strut_load(mass)[0])
    volume = jnp.sum(jnp.asarray(ch.static_volumes))
    isotherm = GasModel("bwr", ambient_temperature=strut.gas.ambient_temperature)
    slope = jax.jvp(
        lambda ratio: isentrope(isotherm, ch.static_pressure, strut.gas.ambient_temperature, ratio)[0],
        (jnp.ones(()),),
        (jnp.ones(()),),
    )[1]
    k_strut = strut.piston_area**2 * slope / volume
    roll_struts = k_strut * jnp.sum(vehicle.strut_jacobian()[:, 1] ** 2)
    roll_tyres = vehicle.tyre_stiffness * vehicle.track_width**2 / 2
    roll = roll_struts * roll_tyres / (roll_struts + roll_tyres)
    return roll / (mass * GRAVITY * vehicle.cg_height_above_roll_axis)


class _Windows:
    """The time grid and the straight/course masks of a ride-and-handling run (needs n_steps, dt and
    handling_window)."""

    @property
    def duration(self) -> float:
        return self.n_steps * self.dt

    def time(self) -> np.ndarray:
        return np.arange(self.n_steps) * self.dt

    def straight_mask(self) -> np.ndarray:
        """1 on the straight parts (outside the course), else 0, per output sample."""
        t = self.time()
        start, end = self.handling_window
        return ((t < start) | (t > end)).astype(float)

    def handling_mask(self) -> np.ndarray:
        t = self.time()
        start, end = self.handling_window
        return ((t >= start) & (t <= end)).astype(float)


@dataclasses.dataclass(frozen=True)
class Scenario(_Windows):
    """One run of the roll-plane half car that scores both ride and handling.

    Attributes:
        vehicle, strut: the half car and its 4S4 strut.
        excitation: rough two-track road plus the vehicle's lateral acceleration, at half steps.
        dt: step, s.
        manoeuvre: the double lane change (its course runs from `start_time` to `exit_time`).
        road_class: ISO 8608 class of the road.
        speed: forward speed (road and manoeuvre), m/s.
        steering: the steering channel (a_delta in m/s^2, its rate in m/s^3) at the start of each step, shape
            (N, 2) (`steering_signal`; `ControllerParameters.steering`).
        lateral_response_time_constant: tau_y of a_y = a_delta/(1 + tau_y s), s (`None`: a_y = a_delta, the
            path's acceleration without lag).
    """

    vehicle: RollPlane
    strut: Strut
    excitation: Excitation
    dt: float
    manoeuvre: DoubleLaneChange
    road_class: str
    speed: float
    steering: np.ndarray
    lateral_response_time_constant: float | None

    @property
    def n_steps(self) -> int:
        return self.excitation.n_steps

    @property
    def handling_window(self) -> tuple[float, float]:
        """The lane-change course, entry to exit, s."""
        return self.manoeuvre.start_time, self.manoeuvre.exit_time


def _check_ride_roll_stability(vehicle: RollPlane, strut: Strut) -> None:
    """Warn (with the numbers) when the ride setting is statically unstable in roll (`ride_roll_stability` < 1)."""
    stability = ride_roll_stability(vehicle, strut)
    if stability < 1.0:
        warnings.warn(
            f"the ride setting (valve 3 open) is statically unstable in roll: its slow roll stiffness is "
            f"{stability:.2f} times the gravity moment m g h' = {float(vehicle.sprung_mass * GRAVITY):.0f} N x "
            f"{float(vehicle.cg_height_above_roll_axis):.2f} m per rad (accumulators "
            f"{float(strut.accumulator_volumes[0]) * 1e3:.3g} + {float(strut.accumulator_volumes[1]) * 1e3:.3g} L, "
            f"piston area {float(strut.piston_area) * 1e4:.3g} cm^2), so the body leans onto its end stops on the "
            f"straight road; use a smaller accumulator 2 (control.ride_roll_stability)",
            stacklevel=3,
        )


def lateral_response(steer_acceleration, sample_time: float, time_constant: float | None) -> np.ndarray:
    """The vehicle's lateral acceleration a_y = a_delta/(1 + tau_y s) from its steering a_delta, zero initial state.

    Exact for a_delta linear between samples (first-order hold): with a = exp(-h/tau_y),

        y_(k+1) = a y_k + (1 - a) u_k + (u_(k+1) - u_k) (1 - tau_y (1 - a)/h).

    Args:
        steer_acceleration: a_delta samples, m/s^2, shape (M,).
        sample_time: h, s.
        time_constant: tau_y, s (`None` or 0: no lag, a_y = a_delta).
    """
    u = np.asarray(steer_acceleration, dtype=float)
    if u.ndim != 1 or u.size < 1:
        raise ValueError(f"steer_acceleration has shape {u.shape}: expected (M,), M >= 1 samples")
    if not time_constant:
        return u.copy()
    check_positive("time_constant", time_constant, "s")
    check_positive("sample_time", sample_time, "s")
    a = math.exp(-sample_time / time_constant)
    b = 1.0 - time_constant * (1.0 - a) / sample_time
    y = np.empty_like(u)
    y[0] = 0.0
    for k in range(u.size - 1):
        y[k + 1] = a * y[k] + (1.0 - a) * u[k] + (u[k + 1] - u[k]) * b
    return y


def steering_signal(steer_acceleration, dt: float) -> np.ndarray:
    """The steering channel at the start of each step from a_delta at half steps (shape (2N + 1,)): rows
    (a_delta(t_k), its rate), the rate a backward difference over the last half step (causal), shape (N, 2)."""
    u = np.asarray(steer_acceleration, dtype=float)
    if u.ndim != 1 or u.size < 3 or u.size % 2 == 0:
        raise ValueError(f"steer_acceleration has shape {u.shape}: expected (2N + 1,), N >= 1 steps at half steps")
    check_positive("dt", dt, "s", shape=())
    value = u[:-1:2]
    previous = np.concatenate(([u[0]], u[1:-2:2]))
    return np.stack([value, (value - previous) / (0.5 * dt)], axis=1)


def scenario(
    *,
    dt: float = 1e-3,
    straight_time: float = 10.0,
    road_class: str = "C",
    speed: float | None = None,
    seed: int = 1,
    design: dict | None = None,
    vehicle: RollPlane | None = None,
    strut: Strut | None = None,
    sprung_mass: float | None = None,
    lateral_response_time_constant: float | None = LATERAL_RESPONSE_TIME_CONSTANT,
) -> Scenario:
    """The ride-and-handling scenario: straight rough road, an ISO 3888-1 double lane change, straight rough road.

    The Defender-like half car (`hpsjax.design.defender_roll_plane`) drives at the lane change's speed (default
    45 km/h) over correlated left/right ISO 8608 tracks (`two_track_iso8608`, track width apart); the course entry
    is at `straight_time` and the run ends `straight_time` after the course exit, so the manoeuvre sits in the
    middle of the run. The driver steers the path's kinematic steer angle (`steering_signal`); the body's lateral
    acceleration follows through the first-order lateral response `lateral_response` (tau_y).

    Args:
        dt: step, s.
        straight_time: length of each straight part, s.
        road_class: ISO 8608 class ("C": average-to-poor road; "D": poor).
        speed: m/s (default `hpsjax.manoeuvre.DEFAULT_DLC_SPEED`).
        seed: road seed.
        design: the four design variables (default `DEFAULT_DESIGN`).
        vehicle: override of the vehicle (default `hpsjax.design.defender_roll_plane()`).
        strut: override of the strut (default `design_strut(design)`).
        sprung_mass: the axle's sprung mass in kg, with the accumulators charged at the vehicle's own (nominal)
            mass and the roll inertia scaled in proportion (the payload distributed like the body); `None`: nominal.
            The default strut (`design_strut`) is levelled, so it stays at its nominal static position.
        lateral_response_time_constant: tau_y, s (default `LATERAL_RESPONSE_TIME_CONSTANT`; `None`: a_y is the
            path's V^2 kappa without lag, and the steering channel equals it).

    A warning says so when the ride setting is statically unstable in roll (`ride_roll_stability` below 1).
    """
    from hpsjax.design import defender_roll_plane

    check_positive("dt", dt, "s")
    check_positive("straight_time", straight_time, "s")
    vehicle = defender_roll_plane() if vehicle is None else vehicle
    _check_roll_plane(vehicle, strut)
    if sprung_mass is not None:
        check_positive("sprung_mass", sprung_mass, "kg")
        nominal = vehicle.sprung_mass if vehicle.nominal_sprung_mass is None else vehicle.nominal_sprung_mass
        vehicle = vehicle.replace(
            sprung_mass=float(sprung_mass),
            nominal_sprung_mass=nominal,
            roll_inertia=vehicle.roll_inertia * float(sprung_mass) / vehicle.sprung_mass,
        )
    strut = design_strut(design or DEFAULT_DESIGN) if strut is None else strut
    _check_ride_roll_stability(vehicle, strut)
    dlc = double_lane_change(speed, start_time=straight_time, settle_time=straight_time)
    n = int(round(dlc.duration / dt))
    left, right = two_track_iso8608(road_class, dlc.speed * dlc.duration + 10.0, vehicle.track_width, seed=seed)
    zl, rl = sample_road(left, dlc.speed, dt, n)
    zr, rr = sample_road(right, dlc.speed, dt, n)
    steer = np.asarray(sample_lateral_acceleration(dlc, dt, n))
    ay = lateral_response(steer, 0.5 * dt, lateral_response_time_constant)
    excitation = Excitation(jnp.stack([zl, zr]), jnp.stack([rl, rr]), jnp.asarray(ay))
    return Scenario(
        vehicle=vehicle,
        strut=strut,
        excitation=excitation,
        dt=dt,
        manoeuvre=dlc,
        road_class=road_class,
        speed=dlc.speed,
        steering=steering_signal(steer, dt),
        lateral_response_time_constant=lateral_response_time_constant,
    )


@dataclasses.dataclass(frozen=True)
class FullVehicleScenario(_Windows):
    """The ride-and-handling run on the full vehicle: straight rough road, the driven ISO 3888-1 double lane
    change, straight rough road.

    Attributes:
        vehicle, strut: the `hpsjax.FullVehicle` and its strut (all four corners, `strut_rear` if the vehicle has
            one).
        excitation: roads under the four wheels and the preview driver on the course's path
            (`hpsjax.full_vehicle.FullExcitation`).
        dt: step, s.
        course: the cone course (`hpsjax.manoeuvre.double_lane_change_course`).
        speed: forward speed, m/s.
        straight_time: the straight part before the course entry and after its exit, s.
        road: which road: "iso8608" (`hpsjax.road.two_track_iso8608` of class `road_class`, the roll plane's) or
            "belgian-paving" (`hpsjax.road.two_track_belgian_paving`); each track enveloped over the contact length.
        road_class: the ISO 8608 class of the "iso8608" road (`None` for the Belgian paving).
    """

    vehicle: object
    strut: Strut
    excitation: object
    dt: float
    course: object
    speed: float
    straight_time: float
    road: str
    road_class: str | None = None

    @property
    def n_steps(self) -> int:
        return self.excitation.n_steps

    @property
    def handling_window(self) -> tuple[float, float]:
        """The time the CG is on the course (entry X = 0 to exit, at the constant speed), s."""
        return self.straight_time, self.straight_time + self.course.course_length / self.speed


#: Roads of `full_vehicle_scenario`.
FULL_VEHICLE_ROADS = ("iso8608", "belgian-paving")


def full_vehicle_scenario(
    *,
    dt: float = 1e-3,
    straight_time: float = 10.0,
    speed: float | None = None,
    seed: int = 1,
    vehicle=None,
    strut: Strut | None = None,
    contact_length: float = 0.2,
    road: str = "iso8608",
    road_class: str = "C",
    sprung_mass: float | None = None,
) -> FullVehicleScenario:
    """The ride-and-handling scenario on the full vehicle (`FullVehicleScenario`).

    `hpsjax.full_vehicle.defender_110()` (vehicle and strut, unless given) drives at the lane change's speed
    (default 45 km/h) over two correlated wheel tracks, left and right, the rear wheels a wheelbase behind, each
    track enveloped over the tyre's contact length; the preview driver (`hpsjax.driver.PreviewDriver`) steers it
    along the ISO 3888-1 course's centre line, which the CG enters at `straight_time` and leaves `straight_time`
    before the end of the run.

    The road is by default the roll plane's (`scenario`): ISO 8608 class C (`two_track_iso8608`, the same tracks
    for the same seed). On the Belgian paving proxy (`two_track_belgian_paving`, the D/E class boundary) at
    45 km/h the soft ride setting of the default strut rides on its end stops for up to 64 % of a straight and its
    wheels leave the ground up to 45 % of the time (docs/guide/semi-active.md), so that road scores end-stop
    impacts, not the ride comfort the 4S4's ride setting is for; it stays available as `road="belgian-paving"`.

    Args:
        dt: step, s.
        straight_time: length of each straight part, s.
        speed: m/s (default `hpsjax.manoeuvre.DEFAULT_DLC_SPEED`).
        seed: road seed.
        vehicle: the `FullVehicle` (default the preset's).
        strut: its strut (default the preset's).
        contact_length: the tyre's enveloping length, m.
        road: "iso8608" or "belgian-paving" (`FULL_VEHICLE_ROADS`).
        road_class: ISO 8608 class of the "iso8608" road ("C": average-to-poor).
        sprung_mass: the whole body's sprung mass in kg, with the accumulators charged at the vehicle's own
            (nominal) mass and the three body inertias scaled in proportion (the payload distributed like the
            body); `None`: nominal. Give a levelled strut (`Strut.levelling`) to keep the nominal ride height.
    """
    from hpsjax.driver import PreviewDriver
    from hpsjax.full_vehicle import FullVehicle, defender_110, road_excitation
    from hpsjax.manoeuvre import DEFAULT_DLC_SPEED, double_lane_change_course
    from hpsjax.road import enveloped, two_track_belgian_paving

    check_positive("dt", dt, "s")
    check_positive("straight_time", straight_time, "s")
    check_choice("road", road, FULL_VEHICLE_ROADS)
    preset_vehicle, preset_strut = defender_110()
    vehicle = preset_vehicle if vehicle is None else vehicle
    strut = preset_strut if strut is None else strut
    if not isinstance(vehicle, FullVehicle):
        raise TypeError(
            f"vehicle = {short_repr(vehicle)} is not a full vehicle: expected an hpsjax FullVehicle (control.scenario "
            "is the roll plane's)"
        )
    if not isinstance(strut, Strut):
        raise TypeError(f"strut = {short_repr(strut)} is not an hpsjax.Strut")
    if sprung_mass is not None:
        check_positive("sprung_mass", sprung_mass, "kg")
        nominal = vehicle.sprung_mass if vehicle.nominal_sprung_mass is None else vehicle.nominal_sprung_mass
        scale = float(sprung_mass) / float(vehicle.sprung_mass)
        vehicle = vehicle.replace(
            sprung_mass=float(sprung_mass),
            nominal_sprung_mass=nominal,
            roll_inertia=vehicle.roll_inertia * scale,
            pitch_inertia=vehicle.pitch_inertia * scale,
            yaw_inertia=vehicle.yaw_inertia * scale,
        )
    speed = DEFAULT_DLC_SPEED if speed is None else float(speed)
    check_positive("speed", speed, "m/s")
    course = double_lane_change_course()
    duration = 2.0 * straight_time + course.course_length / speed
    n = int(round(duration / dt))
    track = float(np.max(np.asarray(vehicle.track_width)))
    if road == "iso8608":
        left, right = two_track_iso8608(road_class, speed * duration + 10.0, track, seed=seed)
    else:
        left, right = two_track_belgian_paving(speed * duration + 10.0, track, seed=seed)
    excitation = road_excitation(
        vehicle,
        dt,
        n,
        speed,
        enveloped(left, contact_length),
        enveloped(right, contact_length),
        driver=PreviewDriver(),
        path=course.path,
        start=(-speed * straight_time, 0.0, 0.0),
    )
    return FullVehicleScenario(
        vehicle=vehicle,
        strut=strut,
        excitation=excitation,
        dt=dt,
        course=course,
        speed=speed,
        straight_time=straight_time,
        road=road,
        road_class=road_class if road == "iso8608" else None,
    )


def scenario_parameters(sc: Scenario | FullVehicleScenario, *, seed: int = 0, **changes) -> ControllerParameters:
    """`ControllerParameters` for a scenario's vehicle, noise from `seed`, other fields by keyword.

    Roll plane: the steering channel is the scenario's table (`Scenario.steering`). Full vehicle: it is read
    from the measured road-wheel angle with the kinematic gain V^2/L (m/s^2 per rad: the steady-state lateral
    acceleration of a neutral-steer vehicle at that steer angle), and the body-fixed accelerometer sits at the
    CG, h - h_roll axis above the roll axis (unless `sensors` is given).
    """
    from hpsjax.full_vehicle import FullVehicle

    if isinstance(sc.vehicle, FullVehicle):
        v = sc.vehicle
        height = float(v.cg_height - v.roll_axis_height())
        defaults = {
            "steering_acceleration_gain": sc.speed**2 / float(v.wheelbase),
            "sensors": SensorModel(accelerometer_height=height),
        }
    else:
        defaults = {"steering": jnp.asarray(sc.steering)}
    return parameters(sc.vehicle, sc.dt, seed=seed, **{**defaults, **changes})


_OUTPUTS = ("body_acceleration", "body_position", "valves", "compression", "tyre_force", "end_stop_force")


def run(
    sc: Scenario | FullVehicleScenario,
    controller,
    params: ControllerParameters,
    state: ControllerState | None = None,
    outputs: tuple[str, ...] = _OUTPUTS,
) -> Trajectory:
    """Simulate the scenario under a controller (jit-compiled once per controller function)."""
    state = initial_state(sc.vehicle.n_struts) if state is None else state
    return simulate(
        sc.vehicle,
        sc.strut,
        sc.excitation,
        sc.dt,
        controller=controller,
        controller_params=params,
        controller_state=state,
        outputs=outputs,
    )


def _masked_rms(x, mask):
    return jnp.sqrt(jnp.sum(mask * x**2, axis=-1) / jnp.sum(mask))


#: The unit of every `scenario_metrics` key.
SCENARIO_METRIC_UNITS = {
    "wk_rms_sprung_acceleration": "m/s^2",
    "rms_roll_angle": "rad",
    "wk_rms_sprung_acceleration_whole_run": "m/s^2",
    "peak_roll_angle": "rad",
}


def scenario_metrics(trajectory: Trajectory, sc: Scenario | FullVehicleScenario) -> dict:
    """Ride and handling scores of one scenario run (differentiable; batch axes allowed before time; the full
    vehicle's heave and roll are its body's, at the CG).

    Keys (the names of `hpsjax.simulation.summary_metrics`, restricted to the parts of the run; units in
    `SCENARIO_METRIC_UNITS`):
        wk_rms_sprung_acceleration: ISO 2631-1 Wk-weighted body heave acceleration (weighted from rest
            over the whole run), RMS over the straight parts (outside the course): ride comfort.
        rms_roll_angle: RMS body roll angle over the course (entry to exit): handling.
        wk_rms_sprung_acceleration_whole_run: the same Wk RMS over the whole run, manoeuvre included.
        peak_roll_angle: max |roll| over the course.
    """
    h = trajectory.history
    aw = metrics.wk_weighted(h["body_acceleration"][..., 0, :], sc.dt)
    roll = h["body_position"][..., 1, :]
    straight = jnp.asarray(sc.straight_mask())
    course = jnp.asarray(sc.handling_mask())
    return {
        "wk_rms_sprung_acceleration": _masked_rms(aw, straight),
        "rms_roll_angle": _masked_rms(roll, course),
        "wk_rms_sprung_acceleration_whole_run": metrics.rms(aw),
        "peak_roll_angle": jnp.max(jnp.abs(roll) * course, axis=-1),
    }


def scenario_objective(metrics_: dict, reference: dict, ride_weight: float = 0.5):
    """J = w a_w/a_w,ride + (1 - w) phi/phi_handling: the ride score normalised by the passive ride setting's and
    the roll score by the passive handling setting's, so J = 1 when both are matched at once."""
    check_range("ride_weight", ride_weight, "(-)", lower=0.0, upper=1.0, lower_inclusive=True)
    return (
        ride_weight * metrics_["wk_rms_sprung_acceleration"] / reference["wk_rms_sprung_acceleration"]
        + (1.0 - ride_weight) * metrics_["rms_roll_angle"] / reference["rms_roll_angle"]
    )


#: The switching rule's optimisable parameters, in the order of the unconstrained coordinates u of `to_rule`:
#: the upper threshold, the ratio of the lower to the upper threshold, the hold time, the three gains and the
#: release pressure rate.
SWITCHING_PARAMETERS = (
    "upper_threshold",
    "lower_ratio",
    "hold_time",
    "roll_rate_gain",
    "steering_gain",
    "steering_rate_gain",
    "release_pressure_rate",
)

#: Scales of the positive parameters in `to_rule`: value = scale softplus(u) (roll rate m/s^2 per rad/s, steering
#: (-), its rate s, the release pressure rate Pa/s).
GAIN_SCALES = {
    "roll_rate_gain": 1.0,
    "steering_gain": 1.0,
    "steering_rate_gain": 0.1,
    "release_pressure_rate": 1e5,
}


def _check_names(names) -> tuple[str, ...]:
    names = tuple(names)
    for name in names:
        check_choice("names", name, SWITCHING_PARAMETERS)
    for required in SWITCHING_PARAMETERS[:3]:
        if required not in names:
            raise ValueError(f"names = {names!r} must include {required!r} (the thresholds and the hold time)")
    return names


def to_rule(u, base: SwitchingRule, names=SWITCHING_PARAMETERS) -> SwitchingRule:
    """Unconstrained u -> rule: s_high = exp(u), s_low = s_high sigmoid(u), t_hold = exp(u), each gain and the
    release pressure rate scale softplus(u) (`GAIN_SCALES`), one coordinate per name of `names` (a subset of
    `SWITCHING_PARAMETERS` with the first three); those not named keep `base`'s values."""
    values = dict(zip(_check_names(names), u))
    upper = jnp.exp(values["upper_threshold"])
    gains = {k: GAIN_SCALES[k] * jax.nn.softplus(values[k]) for k in GAIN_SCALES if k in values}
    return base.replace(
        upper_threshold=upper,
        lower_threshold=upper * jax.nn.sigmoid(values["lower_ratio"]),
        hold_time=jnp.exp(values["hold_time"]),
        **gains,
    )


def from_rule(rule: SwitchingRule, names=SWITCHING_PARAMETERS) -> jnp.ndarray:
    """The unconstrained coordinates u of `rule` (inverse of `to_rule`); every named gain (and the release
    pressure rate, if named) must be positive."""
    names = _check_names(names)
    check_positive("switching.upper_threshold", rule.upper_threshold, "m/s^2")
    check_positive("switching.hold_time", rule.hold_time, "s")
    ratio = float(rule.lower_threshold) / float(rule.upper_threshold)
    check_range("lower_threshold/upper_threshold", ratio, "(-)", lower=0.0, upper=1.0)
    values = {
        "upper_threshold": np.log(float(rule.upper_threshold)),
        "lower_ratio": np.log(ratio / (1 - ratio)),
        "hold_time": np.log(float(rule.hold_time)),
    }
    for k, scale in GAIN_SCALES.items():
        if k in names:
            check_positive(f"switching.{k}", getattr(rule, k), "(SI)")
            values[k] = np.log(np.expm1(float(getattr(rule, k)) / scale))
    return jnp.array([values[k] for k in names])


def rule_json(rule: SwitchingRule) -> dict:
    """The rule's numbers as a JSON-ready dict (SI; keys with their units)."""
    return {
        "upper_threshold_m_s2": float(rule.upper_threshold),
        "lower_threshold_m_s2": float(rule.lower_threshold),
        "hold_time_s": float(rule.hold_time),
        "roll_rate_gain_m_s2_per_rad_s": float(rule.roll_rate_gain),
        "steering_gain": float(rule.steering_gain),
        "steering_rate_gain_s": float(rule.steering_rate_gain),
        "sharpness": float(rule.sharpness),
        "release_time_s": float(rule.release_time),
        "damping_release_time_s": _json_number(rule.damping_release_time),
        "release_pressure_rate_Pa_s": float(rule.release_pressure_rate),
        "hold": rule.hold,
    }


def _json_number(value):
    """A float, or a list of floats for a per-strut value."""
    array = np.asarray(value, dtype=float)
    return float(array) if array.ndim == 0 else [float(x) for x in array]


def _from_json_number(value):
    return jnp.asarray(value, dtype=float) if isinstance(value, (list, tuple)) else value


#: The numbers of a `rule_json` dict: (unit, lower bound, lower bound included), as `ControllerParameters.validate`.
_RULE_JSON_NUMBERS = {
    "upper_threshold_m_s2": ("m/s^2", 0.0, False),
    "lower_threshold_m_s2": ("m/s^2", 0.0, False),
    "hold_time_s": ("s", 0.0, False),
    "roll_rate_gain_m_s2_per_rad_s": ("m/s^2 per rad/s", 0.0, True),
    "steering_gain": ("(-)", 0.0, True),
    "steering_rate_gain_s": ("s", 0.0, True),
    "sharpness": ("(-)", 0.0, False),
    "release_time_s": ("s", 0.0, True),
    "damping_release_time_s": ("s", 0.0, True),
    "release_pressure_rate_Pa_s": ("Pa/s", 0.0, True),
}


def rule_from_json(data: dict, base: SwitchingRule | None = None) -> SwitchingRule:
    """The rule of a `rule_json` dict (`base` gives the static choices; default a hard `SwitchingRule`)."""
    base = SwitchingRule() if base is None else base
    if not isinstance(data, Mapping):
        raise TypeError(f"rule = {short_repr(data)} is not a dict: expected a `rule_json` dict")
    if not isinstance(base, SwitchingRule):
        raise TypeError(f"base = {short_repr(base)} is not an hpsjax.control.SwitchingRule")
    needed = ("upper_threshold_m_s2", "lower_threshold_m_s2", "hold_time_s", "roll_rate_gain_m_s2_per_rad_s")
    missing = [key for key in needed if key not in data]
    if missing:
        raise ValueError(f"rule: {missing} missing (a `rule_json` dict holds {', '.join(needed)})")
    for key, (unit, lower, lower_inclusive) in _RULE_JSON_NUMBERS.items():
        if key in data:  # numbers, not text (a string would be compared as a threshold only inside the run)
            check_range(f"rule[{key!r}]", data[key], unit, lower=lower, lower_inclusive=lower_inclusive)
    if "hold" in data:
        check_choice("rule['hold']", data["hold"], HOLD_MODES)
    return base.replace(
        upper_threshold=data["upper_threshold_m_s2"],
        lower_threshold=data["lower_threshold_m_s2"],
        hold_time=data["hold_time_s"],
        roll_rate_gain=data["roll_rate_gain_m_s2_per_rad_s"],
        steering_gain=data.get("steering_gain", 0.0),
        steering_rate_gain=data.get("steering_rate_gain_s", 0.0),
        sharpness=data.get("sharpness", base.sharpness),
        release_time=data.get("release_time_s", base.release_time),
        damping_release_time=_from_json_number(data.get("damping_release_time_s", base.damping_release_time)),
        release_pressure_rate=data.get("release_pressure_rate_Pa_s", base.release_pressure_rate),
        hold=data.get("hold", base.hold),
    )


def switching_objective(sc: Scenario, params: ControllerParameters, reference: dict, controller=None):
    """`rule -> J` of one scenario run (`scenario_objective` against the passive settings' `reference`), for
    `optimise_switching`; `controller` defaults to `switching`."""
    controller = switching if controller is None else controller

    def objective(rule: SwitchingRule):
        m = scenario_metrics(run(sc, controller, params.replace(switching=rule)), sc)
        return scenario_objective(m, reference)

    return objective


def optimise_switching(
    objective,
    initial_rule: SwitchingRule,
    steps: int,
    *,
    names=SWITCHING_PARAMETERS,
    learning_rate: float = 0.03,
    progress=None,
):
    """Tune the 4S4 switching rule: Adam (optax) on the relaxed (sigmoid) rule's objective, with forward-mode
    gradients through the simulation (a few parameters, ~1e4 steps: no stored trajectory), in the unconstrained
    coordinates of `to_rule` over `names`.

    Args:
        objective: `rule -> J`, a jittable scalar of a `SwitchingRule` (lower is better; e.g. the mean over a set
            of cases of `scenario_objective`, or `switching_objective` of one scenario). It is called with the
            relaxed rule for the gradient and with the hard rule for the score.
        initial_rule: the start (its sharpness is the relaxed rule's; `relaxed` is set here).
        steps: Adam steps (the start is scored too: steps + 1 evaluations).
        names: the parameters to tune (`SWITCHING_PARAMETERS` or a subset with the thresholds and the hold time).
        learning_rate: Adam's step in the unconstrained coordinates (0.03: 3 % on the log-scaled parameters).
        progress: called with a note after each step, or `None`.

    Every iterate is also scored with the hard rule (the vehicle runs the hard rule), and the best of those is
    returned: (rule, history, index of the selected step).
    """
    names = _check_names(names)
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 0:
        raise ValueError(f"steps = {steps!r} is outside the allowed range: an integer >= 0 (Adam steps)")
    check_positive("learning_rate", learning_rate, "(-)", shape=())
    hard = initial_rule.replace(relaxed=False)
    relaxed = initial_rule.replace(relaxed=True)

    def relaxed_objective(u):
        return objective(to_rule(u, relaxed, names))

    # forward mode: a few parameters, and no stored trajectory (the scan has ~1e4 steps)
    value_and_grad = jax.jit(lambda u: (relaxed_objective(u), jax.jacfwd(relaxed_objective)(u)))
    hard_objective = jax.jit(lambda u: objective(to_rule(u, hard, names)))
    optimiser = optax.adam(learning_rate)
    u = from_rule(initial_rule, names)
    opt_state = optimiser.init(u)
    history = []
    for step in range(steps + 1):
        j, g = value_and_grad(u)
        j_hard = float(hard_objective(u))
        history.append(
            {
                "step": step,
                "relaxed_objective": float(j),
                "hard_objective": j_hard,
                "gradient": [float(x) for x in g],
                **rule_json(to_rule(u, hard, names)),
            }
        )
        if progress is not None:
            progress(f"J relaxed {float(j):.4f}, hard {j_hard:.4f}")
        if step < steps:
            updates, opt_state = optimiser.update(g, opt_state, u)
            u = optax.apply_updates(u, updates)
    best = min(history, key=lambda h: h["hard_objective"])
    return rule_from_json(best, hard), history, best["step"]


def switching_time(valves, dt: float, fraction: float = 0.9) -> float:
    """First time (s) at which a valve opening history (time last) has moved `fraction` of the way from its first
    to its last value (NaN if never)."""
    v = np.asarray(valves, dtype=float)
    if v.ndim < 1 or v.shape[-1] < 1:
        raise ValueError(f"valves has shape {v.shape}: expected (..., N), N >= 1 samples")
    check_positive("dt", dt, "s", shape=())
    if np.all(v[-1] == v[0]):  # a history that ends where it started never moved
        return math.nan
    progress = (v - v[0]) / (v[-1] - v[0])
    hit = np.nonzero(progress >= fraction)[0]
    return float(hit[0] * dt) if hit.size else math.nan


__all__ = [
    "CONTROLLERS",
    "ControllerParameters",
    "ControllerState",
    "DEFAULT_DESIGN",
    "FULL_VEHICLE_ROADS",
    "FullVehicleScenario",
    "GAIN_SCALES",
    "HOLD_MODES",
    "LATERAL_ACCELEROMETERS",
    "LATERAL_RESPONSE_TIME_CONSTANT",
    "SCENARIO_METRIC_UNITS",
    "SWITCHING_PARAMETERS",
    "Scenario",
    "Sensed",
    "SensorModel",
    "SwitchingRule",
    "ValveSettings",
    "body_velocity",
    "damping_update",
    "design_strut",
    "design_variables",
    "fixed",
    "from_rule",
    "full_vehicle_scenario",
    "initial_state",
    "lateral_accelerometer",
    "lateral_positions",
    "lateral_response",
    "optimise_switching",
    "parameters",
    "read_design",
    "relative_high_damping",
    "relative_on_off",
    "ride_roll_stability",
    "rule_from_json",
    "rule_json",
    "run",
    "scenario",
    "scenario_metrics",
    "scenario_objective",
    "scenario_parameters",
    "sense",
    "skyhook",
    "skyhook_high_damping",
    "steering_signal",
    "switching",
    "switching_objective",
    "switching_signal",
    "switching_skyhook",
    "switching_time",
    "switching_update",
    "to_rule",
    "valve3_update",
]
