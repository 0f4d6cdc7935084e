"""Vehicle models: the quarter car (ride) and the roll-plane half car (handling).

Both are written in one form. The body has generalised coordinates q (quarter car: heave z; roll plane: heave z
and roll angle phi, positive with the left side up) and masses M. Each unsprung mass i (wheel, hub, axle share)
moves vertically by z_u,i and stands on a tyre: a linear spring k_t with optional damping c_t that cannot pull
(lift-off, F_t >= 0). Strut i is compressed by

    x = G z_u - J q                     (small-angle kinematics; G the motion ratios, J the body Jacobian)

and by the principle of virtual work its force F (compression positive) acts on the body as J^T F and on the
unsprung masses as -G^T F:

    M q'' = J^T F_strut + Q_ext(q, a_y) - M g e_z
    m_u z_u'' = F_tyre - G^T F_strut + Q_u(a_y) - m_u g

Q_ext is the roll moment of the lateral acceleration a_y (positive to the left) and of gravity about the roll
centre; Q_u the vertical wheel loads that the lateral acceleration puts straight on the tyres (the links' share
and the unsprung masses' own inertia). For the quarter car G = J = 1 and Q_ext = Q_u = 0.

Roll plane (`RollPlane`): the tyres and unsprung masses sit at the track, y = +-t/2; the struts at their spacing,
y = +-s/2. The wheel moves relative to the body by w_i = z_u,i - z -+ (t/2) phi, and the strut's travel is that
wheel travel times the motion ratio r = s/t, x_i = r w_i: the kinematics of a wheel on a transverse arm pivoted
at the body's centre line with the strut at s/2 along it (and of a beam axle in roll). So G = r I and
J = [[r, s/2], [r, -s/2]]; the strut force reaches the wheel as r F (the wheel rate is r^2 times the strut rate),
and the static strut load is m_s g/(2 r). With s = t (the default) r = 1 and the strut stands on the wheel.

Load transfer (Barton & Fieldhouse 2018, Automotive Chassis Engineering, sec. 3, the three components of
lateral load transfer; Milliken & Milliken 1995, RCVD ch. 18). The body rolls about the roll centre, at
`roll_centre_height` h_rc above the ground, with its CG `cg_height_above_roll_axis` h' above it:

    (I_cg + m_s h'^2) phi'' = (s/2)(F_L - F_R) + m_s h' (a_y cos(phi) + g sin(phi))

(parallel axis: `roll_inertia` I_cg is about the CG). Only this moment about the roll centre passes through the
struts. The lateral force m_s a_y that the links carry at the roll-centre height is reacted at the ground, which
moves m_s a_y h_rc/t from the inner to the outer tyre straight through the links (geometric load transfer), and
the unsprung masses' own inertia at the wheel centre height h_u moves 2 m_u a_y h_u/t; both enter as
Q_u = +-P with P = (m_s h_rc + 2 m_u h_u) a_y/t (left wheel lifted, right pushed down for a_y > 0). In steady state
the tyres then carry the statics of the whole axle:

    (F_tyre,R - F_tyre,L) t/2 = m_s a_y (h_rc + h' cos(phi)) + 2 m_u a_y h_u + m_s g h' sin(phi).

Simplifications (documented in docs/models/vehicles.md): the roll centre is fixed in the body-ground frame, the
link force is the quasi-static m_s a_y (the lateral reaction of the roll acceleration, m_s h' phi'', is left out
of the link transfer), the lateral force is shared equally by the two tyres (no jacking), and the link and
unsprung transfers act whether or not a tyre has lifted off.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp

from hpsjax._checks import check_positive, check_range, is_concrete
from hpsjax._pytree import parameters

#: g, m/s^2: the one value used everywhere in hpsjax (the vehicle models, the static loads, the manoeuvre's g units);
#: 9.81 as in the sources (Els 2006; the IJCRT tables' loads are masses times 9.81), 0.03 % above standard gravity.
GRAVITY = 9.81  # m/s^2


@dataclasses.dataclass(frozen=True)
class VehicleData:
    """One vehicle's data, from which every vehicle model's defaults derive: the full vehicle is the whole
    vehicle (`hpsjax.full_vehicle.FullVehicle`), the roll plane one axle of it (`RollPlane`), the quarter car one
    corner (`QuarterCar`). Plain floats (not a pytree): a model's own fields are what a simulation differentiates.

    `DEFENDER_110_DATA` is the Land Rover Defender 110-class vehicle of every default; docs/models/vehicles.md gives
    the source of each number (or says that it is an assumption).

    Attributes:
        sprung_mass: the whole sprung body, kg.
        front_axle_share: share of the sprung mass carried by the front axle (-); the CG is
            (1 - share) L behind the front axle.
        wheelbase: L, m.
        track_width: front and rear, m.
        cg_height: sprung CG above the ground at static rest, m.
        roll_centre_height: both axles' roll centres above the ground, m.
        unsprung_mass: per wheel, kg.
        tyre_stiffness: vertical, per tyre, N/m.
        tyre_damping: vertical, per tyre, N s/m.
        wheel_centre_height: the unsprung masses' CG above the ground (the tyre's loaded radius), m.
        roll_inertia: of the sprung body about its CG, kg m^2.
        pitch_inertia: of the sprung body about its CG, kg m^2.
        yaw_inertia: of the sprung body about its CG, kg m^2.
        body_length: overall length (the footprint for cone strikes), m.
        body_width: overall width (the ISO 3888 gates' vehicle width), m.
    """

    sprung_mass: float = 2400.0  # kg
    front_axle_share: float = 0.5  # -
    wheelbase: float = 2.794  # m
    track_width: float = 1.486  # m
    cg_height: float = 0.85  # m
    roll_centre_height: float = 0.30  # m
    unsprung_mass: float = 80.0  # kg
    tyre_stiffness: float = 275e3  # N/m
    tyre_damping: float = 0.0  # N s/m
    wheel_centre_height: float = 0.38  # m
    # a uniform box 4.6 m x 1.79 m x 1.5 m of 2,400 kg, m (W^2 + H^2)/12 etc. (1,090.8, 4,682, 4,873), rounded
    roll_inertia: float = 1090.0  # kg m^2
    pitch_inertia: float = 4680.0  # kg m^2
    yaw_inertia: float = 4870.0  # kg m^2
    body_length: float = 4.6  # m
    body_width: float = 1.79  # m

    @property
    def cg_to_front_axle(self) -> float:
        """a = (1 - front share) L, m."""
        return (1.0 - self.front_axle_share) * self.wheelbase

    @property
    def front_sprung_mass(self) -> float:
        """The front axle's share of the sprung mass, kg (the roll plane's `sprung_mass`)."""
        return self.front_axle_share * self.sprung_mass

    @property
    def corner_sprung_mass(self) -> float:
        """A front corner's share of the sprung mass, kg (the quarter car's `sprung_mass`)."""
        return 0.5 * self.front_sprung_mass

    @property
    def cg_height_above_roll_axis(self) -> float:
        """h' = h - h_rc, m."""
        return self.cg_height - self.roll_centre_height

    @property
    def front_roll_inertia(self) -> float:
        """The front axle's share of the roll inertia about the CG, kg m^2 (the roll plane's `roll_inertia`)."""
        return self.front_axle_share * self.roll_inertia


#: The Land Rover Defender 110-class vehicle of every default (sources in docs/models/vehicles.md).
DEFENDER_110_DATA = VehicleData()


@parameters
@dataclasses.dataclass(frozen=True)
class QuarterCar:
    """Quarter-car parameters (one corner: its share of the sprung mass, one strut, one tyre).

    The defaults are one corner of the Land Rover Defender 110-class vehicle `DEFENDER_110_DATA` (docs/models/
    vehicles.md gives the source of each number): 2,400 kg sprung, evenly shared by the four corners; a beam-axle
    wheel station of 80 kg; a 235/85 R16 tyre of 275 kN/m.

    Attributes:
        sprung_mass: the corner's share of the sprung mass, kg.
        unsprung_mass: wheel, hub and axle share, kg.
        tyre_stiffness: vertical tyre stiffness, N/m.
        tyre_damping: vertical tyre damping, N s/m (0 by default).
        nominal_sprung_mass: sprung mass at which the accumulators were charged (the static volumes are the design
            variables at this load), kg; `None` means `sprung_mass`.
    """

    sprung_mass: float = DEFENDER_110_DATA.corner_sprung_mass  # kg, 600
    unsprung_mass: float = DEFENDER_110_DATA.unsprung_mass  # kg, 80
    tyre_stiffness: float = DEFENDER_110_DATA.tyre_stiffness  # N/m, 275e3
    tyre_damping: float = DEFENDER_110_DATA.tyre_damping  # N s/m, 0
    nominal_sprung_mass: float | None = None  # kg

    n_struts = 1

    def validate(self) -> None:
        check_positive("sprung_mass", self.sprung_mass, "kg", shape=())
        check_positive("unsprung_mass", self.unsprung_mass, "kg", shape=())
        check_positive("tyre_stiffness", self.tyre_stiffness, "N/m", shape=())
        check_range("tyre_damping", self.tyre_damping, "N s/m", lower=0.0, lower_inclusive=True, shape=())
        if self.nominal_sprung_mass is not None:
            check_positive("nominal_sprung_mass", self.nominal_sprung_mass, "kg", shape=())

    def replace(self, **changes) -> QuarterCar:
        return dataclasses.replace(self, **changes)

    def body_mass(self):
        return jnp.stack([jnp.asarray(self.sprung_mass, dtype=float)])

    def strut_jacobian(self):
        """J: strut attachment displacement on the body per body coordinate, shape (1, 1)."""
        return jnp.ones((1, 1))

    def wheel_motion_ratio(self):
        """G: strut travel per unsprung-mass displacement, shape (1, 1) (the strut stands on the wheel)."""
        return jnp.ones((1, 1))

    def strut_load(self, sprung_mass):
        """Static strut load, N."""
        return jnp.reshape(sprung_mass * GRAVITY, (1,))

    def external_load(self, q, lateral_acceleration):
        return jnp.zeros(1)

    def wheel_load(self, lateral_acceleration):
        """Vertical forces on the unsprung masses from the lateral acceleration, N (none for the quarter car)."""
        return jnp.zeros(1)

    def external_potential(self, q):
        """Potential energy of the conservative part of `external_load`, J (none for the quarter car)."""
        return jnp.zeros(())


@parameters
@dataclasses.dataclass(frozen=True)
class RollPlane:
    """Roll-plane half-car parameters (one axle: two struts, two unsprung masses, two tyres).

    The defaults are one axle of the Land Rover Defender 110-class vehicle `DEFENDER_110_DATA`, the same as
    `hpsjax.design.defender_roll_plane()` and the front axle of `hpsjax.full_vehicle.FullVehicle()`
    (docs/models/vehicles.md gives the source of each number): half of 2,400 kg sprung,
    roll inertia 545 kg m^2 about the CG (a uniform box 1.79 m wide and 1.5 m high), track 1.486 m, CG 0.85 m
    above the ground with the roll centre 0.30 m above the ground, 80 kg unsprung per wheel, 275 kN/m tyres with
    the wheel centre at 0.38 m (235/85 R16 under load).

    Attributes:
        sprung_mass: the axle's share of the sprung mass, kg.
        roll_inertia: roll moment of inertia of that sprung mass about a longitudinal axis through its centre of
            gravity, kg m^2 (the model adds m_s h'^2 for the roll about the roll centre).
        track_width: lateral distance t between the tyres (and the unsprung masses), m.
        strut_spacing: lateral distance s between the struts, m; `None` means `track_width`. The motion ratio
            s/t scales the strut travel (x = (s/t) wheel travel) and the strut force on the wheel.
        cg_height_above_roll_axis: height h' of the sprung mass's centre of gravity above the roll centre, m.
        unsprung_mass: per wheel, kg.
        tyre_stiffness: per tyre, N/m.
        tyre_damping: per tyre, N s/m.
        nominal_sprung_mass: sprung mass at which the accumulators were charged, kg; `None`: `sprung_mass`.
        roll_centre_height: height h_rc of the roll centre above the ground, m. The links carry the lateral force
            at this height, so m_s a_y h_rc/t reaches the tyres without passing through the struts; 0 puts the
            whole roll moment through the struts.
        wheel_centre_height: height h_u of the unsprung masses' centre of gravity (the wheel centre: the tyre's
            loaded radius), m; their own lateral inertia moves 2 m_u a_y h_u/t across the axle.
    """

    sprung_mass: float = DEFENDER_110_DATA.front_sprung_mass  # kg, 1200
    roll_inertia: float = DEFENDER_110_DATA.front_roll_inertia  # kg m^2 about the sprung CG, 545
    track_width: float = DEFENDER_110_DATA.track_width  # m, 1.486
    strut_spacing: float | None = None  # m
    cg_height_above_roll_axis: float = DEFENDER_110_DATA.cg_height_above_roll_axis  # m, 0.55
    unsprung_mass: float = DEFENDER_110_DATA.unsprung_mass  # kg, 80
    tyre_stiffness: float = DEFENDER_110_DATA.tyre_stiffness  # N/m, 275e3
    tyre_damping: float = DEFENDER_110_DATA.tyre_damping  # N s/m, 0
    nominal_sprung_mass: float | None = None  # kg
    roll_centre_height: float = DEFENDER_110_DATA.roll_centre_height  # m, 0.30
    wheel_centre_height: float = DEFENDER_110_DATA.wheel_centre_height  # m, 0.38

    n_struts = 2

    def validate(self) -> None:
        check_positive("sprung_mass", self.sprung_mass, "kg", shape=())
        check_positive("roll_inertia", self.roll_inertia, "kg m^2", shape=())
        check_positive("track_width", self.track_width, "m", shape=())
        if self.strut_spacing is not None:
            # struts outboard of the wheels (motion ratio > 1) are allowed, but not beyond twice the track
            upper = 2.0 * float(self.track_width) if is_concrete(self.track_width) else None
            check_range("strut_spacing", self.strut_spacing, "m", lower=0.0, upper=upper, shape=())
        check_range(
            "cg_height_above_roll_axis",
            self.cg_height_above_roll_axis,
            "m",
            lower=0.0,
            lower_inclusive=True,
            upper=5.0,
            shape=(),
        )
        check_positive("unsprung_mass", self.unsprung_mass, "kg", shape=())
        check_positive("tyre_stiffness", self.tyre_stiffness, "N/m", shape=())
        check_range("tyre_damping", self.tyre_damping, "N s/m", lower=0.0, lower_inclusive=True, shape=())
        if self.nominal_sprung_mass is not None:
            check_positive("nominal_sprung_mass", self.nominal_sprung_mass, "kg", shape=())
        check_range("roll_centre_height", self.roll_centre_height, "m", lower=-1.0, upper=3.0, shape=())
        check_range(
            "wheel_centre_height", self.wheel_centre_height, "m", lower=0.0, lower_inclusive=True, upper=2.0, shape=()
        )

    def replace(self, **changes) -> RollPlane:
        return dataclasses.replace(self, **changes)

    def _strut_spacing(self):
        return self.track_width if self.strut_spacing is None else self.strut_spacing

    def motion_ratio(self):
        """r = s/t: strut travel per wheel travel, and wheel force per strut force."""
        return self._strut_spacing() / self.track_width

    def body_mass(self):
        """Heave mass m_s and the roll inertia about the roll centre, I_cg + m_s h'^2 (parallel axis)."""
        roll = self.roll_inertia + self.sprung_mass * self.cg_height_above_roll_axis**2
        return jnp.stack([jnp.asarray(self.sprung_mass, dtype=float), jnp.asarray(roll, dtype=float)])

    def strut_jacobian(self):
        """J (rows: left, right strut; columns: heave, roll): r and the struts' lateral positions +-s/2."""
        r = self.motion_ratio()
        half = 0.5 * self._strut_spacing()
        return jnp.stack([jnp.stack([r, half]), jnp.stack([r, -half])]).astype(float)

    def wheel_motion_ratio(self):
        """G = r I: strut travel per unsprung-mass displacement (each strut on its own wheel)."""
        return self.motion_ratio() * jnp.eye(2)

    def strut_load(self, sprung_mass):
        """Static strut load m_s g/(2 r), N (the strut carries its corner's weight through the motion ratio)."""
        return jnp.full((2,), 0.5 * sprung_mass * GRAVITY / self.motion_ratio())

    def external_load(self, q, lateral_acceleration):
        phi = q[1]
        moment = (
            self.sprung_mass
            * self.cg_height_above_roll_axis
            * (lateral_acceleration * jnp.cos(phi) + GRAVITY * jnp.sin(phi))
        )
        return jnp.stack([jnp.zeros_like(moment), moment])

    def lateral_transfer_force(self, lateral_acceleration):
        """P = (m_s h_rc + 2 m_u h_u) a_y/t: the tyre load moved across the axle outside the struts, N."""
        return (
            (self.sprung_mass * self.roll_centre_height + 2.0 * self.unsprung_mass * self.wheel_centre_height)
            * lateral_acceleration
            / self.track_width
        )

    def wheel_load(self, lateral_acceleration):
        """Q_u = (+P, -P): the links' and the unsprung masses' share of the lateral load transfer, N."""
        p = self.lateral_transfer_force(lateral_acceleration)
        return jnp.stack([p, -p])

    def external_potential(self, q):
        """Potential of the gravity part of `external_load` (m_s g h sin(phi)): m_s g h (cos(phi) - 1), J."""
        return self.sprung_mass * GRAVITY * self.cg_height_above_roll_axis * (jnp.cos(q[1]) - 1.0)


__all__ = ["DEFENDER_110_DATA", "GRAVITY", "QuarterCar", "RollPlane", "VehicleData"]
