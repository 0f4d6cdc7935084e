"""The two studies of the 4S4 procedure as presets of `Study`, for any vehicle and strut.

The 4S4 procedure (van der Westhuizen & Els 2015, introduction; Els 2006): accumulator 1 and damper 1 are sized for
*handling* (valve 3 closed, bypass valves closed: minimise body roll in a severe double lane change); accumulator
2 and damper 2 then complete the *ride* setting (valve 3 open, bypass valves open: minimise the ISO 2631-1
Wk-weighted vertical acceleration over rough Belgian paving). Here both are solved with exact gradients of the
simulation (L-BFGS from optax) instead of SQP with finite differences.

With no arguments the presets are the Defender-like roll-plane and quarter-car studies; `optimise/design_4s4.py`
runs them with the full-stroke constraint also at the gross axle load, bypass valve 2 closed in the ride setting and
a wider damper-2 box, and on the full vehicle (`vehicle=hpsjax.defender_110()[0]`). Every ingredient (vehicle,
strut, road or manoeuvre, variables, constraints) can be replaced.
"""

from __future__ import annotations

from hpsjax._checks import check_positive, check_range, check_unit_interval, short_repr
from hpsjax.design.study import Constraints, Study
from hpsjax.design.variables import Variable, assign, check_path
from hpsjax.driver import PreviewDriver
from hpsjax.full_vehicle import FullVehicle, road_excitation
from hpsjax.gas import GasModel
from hpsjax.manoeuvre import (
    DEFAULT_DLC_SPEED,
    DEFENDER_110_WIDTH,
    Course,
    DoubleLaneChange,
    double_lane_change,
    double_lane_change_course,
)
from hpsjax.road import Flat, belgian_paving, enveloped, two_track_belgian_paving
from hpsjax.simulation import Excitation
from hpsjax.strut import Strut
from hpsjax.vehicle import QuarterCar, RollPlane

#: The names of the four 4S4 design variables and their paths.
DESIGN_PATHS = {
    "accumulator_1_volume": "strut.accumulator_volumes[0]",
    "damper_1_coefficient": "strut.damper_coefficients[0]",
    "accumulator_2_volume": "strut.accumulator_volumes[1]",
    "damper_2_coefficient": "strut.damper_coefficients[1]",
}


def defender_roll_plane() -> RollPlane:
    """Roll-plane model of one axle of a Land Rover Defender 110-class vehicle (the `RollPlane` defaults).

    Sprung mass 1200 kg per axle (2,400 kg sprung, shared evenly by the axles), roll inertia 545 kg m^2 about the
    sprung CG (a uniform box 1.79 m wide and 1.5 m high: m (w^2 + h^2)/12), track 1.486 m (the specification), CG
    0.85 m above the ground with the roll centre 0.30 m above the ground (0.55 m of the CG's height above the
    roll axis, so the moment through the struts is that of the earlier preset), struts at the track (motion ratio
    1), 80 kg unsprung mass per wheel, 235/85 R16 tyres of 275 kN/m with the wheel centre 0.38 m above the
    ground. The 4S4 vehicle's own data are not public; docs/models/vehicles.md gives the source of
    each number.
    """
    return RollPlane(
        sprung_mass=1200.0,
        roll_inertia=545.0,
        track_width=1.486,
        strut_spacing=None,
        cg_height_above_roll_axis=0.55,
        roll_centre_height=0.30,
        wheel_centre_height=0.38,
        unsprung_mass=80.0,
        tyre_stiffness=275e3,
    )


def handling_variables(volume=(0.1e-3, 1.0e-3), damping=(1000.0, 15000.0)) -> tuple[Variable, ...]:
    """Accumulator 1 volume (m^3) and damper 1 coefficient (N s/m), log-scaled, with their bounds."""
    return (
        Variable(DESIGN_PATHS["accumulator_1_volume"], *volume, name="accumulator_1_volume"),
        Variable(DESIGN_PATHS["damper_1_coefficient"], *damping, name="damper_1_coefficient"),
    )


def ride_variables(volume=(0.1e-3, 2.0e-3), damping=(1000.0, 15000.0)) -> tuple[Variable, ...]:
    """Accumulator 2 volume (m^3) and damper 2 coefficient (N s/m), log-scaled, with their bounds."""
    return (
        Variable(DESIGN_PATHS["accumulator_2_volume"], *volume, name="accumulator_2_volume"),
        Variable(DESIGN_PATHS["damper_2_coefficient"], *damping, name="damper_2_coefficient"),
    )


def _check_strut(strut) -> None:
    if not isinstance(strut, Strut):
        raise TypeError(f"strut = {short_repr(strut)} is not an hpsjax.Strut")


def handling_study(
    *,
    vehicle=None,
    strut: Strut | None = None,
    manoeuvre: DoubleLaneChange | Course | None = None,
    dt: float = 1e-3,
    speed: float | None = None,
    gas: str = "bwr-ee",
    variables=None,
    constraints: Constraints | None = None,
    gradient: str = "auto",
    driver: PreviewDriver | None = None,
    run_out: float = 3.0,
) -> Study:
    """Accumulator 1 and damper 1 for handling: valve 3 and bypass valves closed, double lane change.

    On the roll plane the lateral acceleration of the path is prescribed (`DoubleLaneChange`); objective: the RMS
    roll angle over the run (rad). On a `FullVehicle` the preview driver steers the vehicle through the ISO 3888-1
    cone course (`hpsjax.manoeuvre.double_lane_change_course`), so that the roll comes from the tyres' lateral
    forces at the wheel loads the struts move; objective: the RMS roll angle while the CG is on the course
    (`rms_roll_on_course`, rad), with the cone constraint (`Constraints.cone_strikes`). The same strut is fitted
    at all four corners unless the vehicle has a `strut_rear` (then the variables' paths name the axle:
    `vehicle.strut_rear.accumulator_volumes[0]`).

    Args:
        vehicle: a roll-plane vehicle (default `defender_roll_plane()`) or a `FullVehicle`.
        strut: the base strut (default: the default `Strut` with levelling and the `gas` model); the handling
            setting (valve 3 and both bypass valves closed) is applied to it (and to the vehicle's `strut_rear`).
        manoeuvre: the lane change: on the roll plane a `DoubleLaneChange` (default the ISO 3888-1 path at
            `speed`, `double_lane_change(speed)`), on the full vehicle a cone `Course` (default
            `double_lane_change_course()` for the Defender's 1.79 m width).
        dt: time step, s.
        speed: m/s (default 45 km/h); on the roll plane ignored when `manoeuvre` is given.
        gas: gas model of the default strut.
        variables: design variables (default `handling_variables()`).
        constraints: the constraints.
        gradient: "auto", "forward" or "reverse" (see `Study`).
        driver: the full vehicle's driver (default `hpsjax.driver.PreviewDriver()`).
        run_out: on the full vehicle, time simulated after the CG would reach the course's end at `speed`, s.
    """
    check_positive("dt", dt, "s")
    vehicle = defender_roll_plane() if vehicle is None else vehicle
    if not isinstance(vehicle, (RollPlane, FullVehicle)):
        raise TypeError(
            f"vehicle = {short_repr(vehicle)} is not a vehicle with roll: expected an hpsjax RollPlane or FullVehicle "
            "(the handling study scores body roll; a QuarterCar has none)"
        )
    strut = Strut(gas=GasModel(gas), levelling=True) if strut is None else strut
    _check_strut(strut)
    strut = strut.replace(valve3_open=0.0, bypass_valves_open=(0.0, 0.0))
    common = dict(
        name="handling",
        dt=dt,
        variables=variables or handling_variables(),
        metric_scale=0.01,
        constraints=constraints or Constraints(),
        gradient=gradient,
    )
    if isinstance(vehicle, FullVehicle):
        check_range("run_out", run_out, "s", lower=0.0, lower_inclusive=True)
        if vehicle.strut_rear is not None:
            vehicle = vehicle.replace(
                strut_rear=vehicle.strut_rear.replace(valve3_open=0.0, bypass_valves_open=(0.0, 0.0))
            )
        course = manoeuvre or double_lane_change_course(DEFENDER_110_WIDTH)
        if not isinstance(course, Course):
            raise TypeError(
                "on a FullVehicle the manoeuvre is a cone Course (hpsjax.manoeuvre.double_lane_change_course)"
            )
        speed = DEFAULT_DLC_SPEED if speed is None else speed
        check_positive("speed", speed, "m/s")
        n = int(round((course.course_length / speed + run_out) / dt))
        excitation = road_excitation(vehicle, dt, n, speed, driver=driver or PreviewDriver(), path=course.path)
        return Study(
            vehicle=vehicle, strut=strut, excitation=excitation, metric="rms_roll_on_course", course=course, **common
        )
    dlc = manoeuvre or double_lane_change(speed)
    n = int(round(dlc.duration / dt))
    excitation = Excitation.from_road(Flat(), dlc.speed, n * dt, dt, vehicle, lateral_acceleration=dlc)
    return Study(vehicle=vehicle, strut=strut, excitation=excitation, metric="rms_roll_angle", **common)


def ride_study(
    handling_design: dict | None = None,
    *,
    vehicle=None,
    strut: Strut | None = None,
    road=None,
    dt: float = 1e-3,
    duration: float = 10.0,
    speed: float = 15 / 3.6,
    seed: int = 1,
    gas: str = "bwr-ee",
    variables=None,
    constraints: Constraints | None = None,
    gradient: str = "auto",
    bypass_valves_open=(1.0, 1.0),
) -> Study:
    """Accumulator 2 and damper 2 for ride: valve 3 open, bypass valves open, Belgian paving.

    Objective: ISO 2631-1 Wk-weighted RMS vertical acceleration of the sprung mass (m/s^2; on the full vehicle at
    the CG, from heave, over four wheel paths with the rear wheels a wheelbase behind the front).

    Args:
        handling_design: accumulator 1 and damper 1 (`{"accumulator_1_volume": ..., "damper_1_coefficient": ...}`,
            or any design keyed by `DESIGN_PATHS` names or paths), written into the strut first.
        vehicle: default `QuarterCar()`; a `FullVehicle` runs on two correlated tracks of the paving
            (`hpsjax.road.two_track_belgian_paving`, each enveloped by a 0.2 m contact patch).
        strut: the base strut (default: the default `Strut` with levelling and the `gas` model); the ride setting
            (valve 3 open, the bypass valves at `bypass_valves_open`) is applied to it. The bypass valves act in
            parallel with the dampers: where they pass most of the flow, damper 2 has little effect (a warning
            says so).
        road: the road (default: the Belgian-paving proxy `hpsjax.road.belgian_paving` of length
            speed x duration + 5 m, seed `seed`, enveloped by a 0.2 m tyre contact patch); on the full vehicle a
            (left, right) pair of roads, or one road under both tracks.
        dt: time step, s.
        duration: length of the run, s.
        speed: m/s (default 15 km/h).
        seed: road seed of the default road.
        gas: gas model of the default strut.
        variables: design variables (default `ride_variables()`).
        constraints: the constraints.
        gradient: "auto", "forward" or "reverse" (see `Study`).
        bypass_valves_open: openings of bypass valves 1 and 2 in the ride setting (the 4S4's is both open;
            closing bypass valve 2 leaves the damping of accumulator 2's branch to damper 2, so that the ride design
            chooses it).
    """
    check_positive("dt", dt, "s")
    check_positive("duration", duration, "s")
    check_positive("speed", speed, "m/s")
    for i, opening in enumerate(bypass_valves_open):
        check_unit_interval(f"bypass_valves_open[{i}]", opening)
    vehicle = QuarterCar() if vehicle is None else vehicle
    if not isinstance(vehicle, (QuarterCar, RollPlane, FullVehicle)):
        raise TypeError(
            f"vehicle = {short_repr(vehicle)} is not a vehicle: expected an hpsjax QuarterCar, RollPlane or FullVehicle"
        )
    full = isinstance(vehicle, FullVehicle)
    setting = dict(valve3_open=1.0, bypass_valves_open=tuple(float(b) for b in bypass_valves_open))
    strut = Strut(gas=GasModel(gas), levelling=True) if strut is None else strut
    _check_strut(strut)
    strut = strut.replace(**setting)
    if full and vehicle.strut_rear is not None:
        vehicle = vehicle.replace(strut_rear=vehicle.strut_rear.replace(**setting))
    if handling_design:
        values = {DESIGN_PATHS.get(k, k): v for k, v in handling_design.items()}
        for path in values:
            check_path(path, strut, vehicle)
        vehicle, strut = assign(vehicle, strut, values)
    length = speed * duration + 5.0
    if full:
        if road is None:
            left, right = two_track_belgian_paving(length, float(vehicle.corner_lateral_positions()[0] * 2), seed=seed)
            road = (enveloped(left, 0.2), enveloped(right, 0.2))
        left, right = road if isinstance(road, tuple) else (road, None)
        excitation = road_excitation(vehicle, dt, int(round(duration / dt)), speed, left, right)
    else:
        if road is None:
            road = enveloped(belgian_paving(length, seed=seed), 0.2)
        excitation = Excitation.from_road(road, speed, duration, dt, vehicle)
    return Study(
        name="ride",
        vehicle=vehicle,
        strut=strut,
        excitation=excitation,
        dt=dt,
        variables=variables or ride_variables(),
        metric="wk_rms_sprung_acceleration",
        metric_scale=1.0,
        constraints=constraints or Constraints(),
        gradient=gradient,
    )


__all__ = [
    "DESIGN_PATHS",
    "defender_roll_plane",
    "handling_study",
    "handling_variables",
    "ride_study",
    "ride_variables",
]
