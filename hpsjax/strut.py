"""The 4S4 hydropneumatic strut as a small hydraulic network (Els 2006; van der Westhuizen & Els 2015, Fig. 1).

    cylinder (piston area A, compression x, displaced flow Q = A dx/dt)
      |-- branch 1: damper 1 || bypass valve 1 ------------------------> accumulator 1 (gas p1, V1, T1)
      '-- branch 2: valve 3 -- (damper 2 || bypass valve 2) -----------> accumulator 2 (gas p2, V2, T2)

The oil is incompressible and the rod side is at atmospheric pressure, so the strut force on the body is
F = (p_c - p_atm) A plus the bump stops. Each branch passes the flow Q_i = q_i(p_c - p_i); the cylinder pressure p_c
follows from the flow balance Q_1 + Q_2 = Q, and each gas volume shrinks by the flow into its accumulator,
dV_i/dt = -Q_i.

Damper coefficients are equivalent linear *wheel* damping c (N s/m): a restriction passing the whole displaced
flow gives F = c dx/dt, i.e. a hydraulic resistance c/A^2 (Pa s/m^3). Valve openings are continuous in [0, 1]
(0 closed, 1 open), so gradients pass through them:

    linear law:   G_1 = A^2/c_1 + s_1 A^2/c_b1,  G_2d = A^2/c_2 + s_2 A^2/c_b2,  G_3 = s_3 A^2/c_3,
                  G_2 = G_3 G_2d/(G_3 + G_2d)   (valve 3 in series with damper branch 2),
                  p_c = (Q + G_1 p_1 + G_2 p_2)/(G_1 + G_2)            (closed form).

With valve 3 closed (s_3 = 0), G_2 = 0 and accumulator 2 is isolated at its own pressure.

The valve law (`Strut.valve_law`, static) maps an opening s to the fraction of the full-open conductance that the
valve passes: "linear" (the default; s, as above) or "quadratic" (s^2: a laminar passage whose conductance goes as
the square of its flow area, Hagen-Poiseuille G ~ d^4 ~ A^2, with s the area fraction; a 10 % opening passes 1 %
of the full-open flow at the same pressure drop). The same law applies to all three valves.

The topology is a static choice (`Strut.accumulators`): 2 (the 4S4 network above, the default) or 1, where valve 3
is permanently closed and accumulator 2 stays isolated at its static charge, so the right-hand side evaluates one
gas charge instead of two. Accumulator 2 keeps its place in the state (shapes (W, 2)); its volume and temperature
stay at their static values and its pressure is the static pressure. The results equal those of the
two-accumulator strut with valve 3 held closed (`valve3_open=0` and no controller opening it) to rounding.

The `orifice` law adds a square-law orifice to each damper's laminar bleed (smooth and monotone):

    q(dp) = G_lam dp + K dp / (dp^2 + dp_s^2)^(1/4),

sized so that the damper gives the equivalent linear wheel damping c at the reference velocity
`orifice_reference_velocity` (half of the flow through the bleed, half through the orifice there); p_c then comes
from a monotone scalar Newton solve of q_1(p_c - p_1) + q_2(p_c - p_2) = Q with implicit-function gradients.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from hpsjax._checks import check_choice, check_positive, check_range, check_unit_interval, is_concrete
from hpsjax._newton import newton_root
from hpsjax._pytree import parameters
from hpsjax.gas import STANDARD_ATMOSPHERE, GasModel

DAMPER_LAWS = ("linear", "orifice")
VALVE_LAWS = ("linear", "quadratic")
ACCUMULATOR_COUNTS = (1, 2)


def _static(default):
    return dataclasses.field(default=default, metadata={"static": True})


@parameters
@dataclasses.dataclass(frozen=True)
class Strut:
    """Parameters of one 4S4 strut. Array fields broadcast; every float field is differentiable.

    The defaults put the strut in the operating range of the sources (Els 2006, ch. 2, after Els 1993: static
    pressures of 6-10 MPa, 40 MPa at most) at the default corner load (600 kg, `QuarterCar`): a 32 mm bore
    (A = 8.0425e-4 m^2) gives 7.42 MPa static; accumulator 1 (0.15 L) alone reaches 26.5 MPa at the bump stop on
    the real-gas isentrope (CoolProp), 36 MPa at 760 kg; both (0.40 L) reach 10.6 MPa. Adiabatic static rates
    (real gas): 49.5 kN/m with valve 3 closed, 18.6 kN/m open (1.45 and 0.89 Hz on 600 kg). The 4S4's own bore,
    volumes and stroke are not published; docs/models/vehicles.md has the derivation.

    Attributes:
        piston_area: A, m^2.
        accumulator_volumes: static gas volumes (V_1, V_2) at ambient temperature under the nominal static load,
            both accumulators at the same static pressure, m^3 (the design variables).
        damper_coefficients: equivalent linear wheel damping of dampers 1 and 2, N s/m.
        bypass_coefficients: equivalent wheel damping of bypass valves 1 and 2 when fully open, N s/m.
        valve3_coefficient: equivalent wheel damping of valve 3 when fully open, N s/m.
        bypass_valves_open: openings of bypass valves 1 and 2 in [0, 1] (passive setting).
        valve3_open: opening of valve 3 in [0, 1] (passive setting).
        valve_time_constant: first-order lag of the valve openings, s (the 4S4 switches in < 100 ms).
        bump_travel: compression from the nominal static position to the bump stop, m.
        rebound_travel: extension from the nominal static position to the rebound stop, m.
        bump_stop_stiffness: stiffness of the end stops once engaged, N/m.
        bump_stop_transition: length over which the stops stiffen smoothly (quadratic onset), m.
        atmospheric_pressure: pressure on the rod side, Pa.
        gas: the gas-spring model of both accumulators.
        damper_law: "linear" or "orifice" (static).
        orifice_reference_velocity: wheel velocity at which the orifice damper equals c, m/s.
        levelling: ride-height levelling (static). If true, oil is added or removed at rest so that the strut
            sits at its nominal static position at any load (as most hydropneumatic suspensions do); the gas
            charges stay fixed, so the gas volumes, and with them the stiffness, still change with load. If false
            the strut sinks or rises with the load towards its end stops.
        accumulators: topology (static): 2, the 4S4 network with valve 3; 1, valve 3 permanently closed and
            accumulator 2 isolated at its static charge (valve-3 settings and commands are then ignored).
        valve_law: conductance of a valve against its opening s (static): "linear" (s) or "quadratic" (s^2).
        thermal_time_constant_reference_volume: V_ref, m^3, or `None` (the default: both accumulators have the gas
            model's `thermal_time_constant`). When set, that time constant belongs to an accumulator of static gas
            volume V_ref, and accumulator i gets tau_i = tau (V_i/V_ref)^(1/3) with V_i its
            `accumulator_volumes` entry (see `thermal_time_constants`); differentiable in V_i and V_ref.
    """

    piston_area: float = 8.0425e-4  # m^2 (32 mm bore)
    accumulator_volumes: jax.Array = (1.5e-4, 2.5e-4)  # m^3
    damper_coefficients: jax.Array = (3000.0, 3000.0)  # N s/m
    bypass_coefficients: jax.Array = (3000.0, 3000.0)  # N s/m
    valve3_coefficient: float = 100.0  # N s/m
    bypass_valves_open: jax.Array = (0.0, 0.0)  # fraction open
    valve3_open: float = 1.0  # fraction open
    valve_time_constant: float = 0.05  # s
    bump_travel: float = 0.10  # m
    rebound_travel: float = 0.10  # m
    bump_stop_stiffness: float = 2.0e6  # N/m
    bump_stop_transition: float = 0.005  # m
    atmospheric_pressure: float = STANDARD_ATMOSPHERE  # Pa
    gas: GasModel = GasModel()  # noqa: RUF009 (frozen, so a shared default is safe)
    damper_law: str = _static("linear")
    orifice_reference_velocity: float = 0.5  # m/s
    levelling: bool = _static(False)
    accumulators: int = _static(2)
    valve_law: str = _static("linear")
    thermal_time_constant_reference_volume: float | None = None  # m^3

    def validate(self) -> None:
        """Raise `ValueError` naming the parameter for any value outside its physical range."""
        check_positive("piston_area", self.piston_area, "m^2", shape=())
        check_positive("accumulator_volumes", self.accumulator_volumes, "m^3", shape=(2,))
        check_positive("damper_coefficients", self.damper_coefficients, "N s/m", shape=(2,))
        check_positive("bypass_coefficients", self.bypass_coefficients, "N s/m", shape=(2,))
        check_positive("valve3_coefficient", self.valve3_coefficient, "N s/m", shape=())
        check_unit_interval("bypass_valves_open", self.bypass_valves_open, shape=(2,))
        check_unit_interval("valve3_open", self.valve3_open, shape=())
        check_positive("valve_time_constant", self.valve_time_constant, "s", shape=())
        check_positive("bump_travel", self.bump_travel, "m", shape=())
        check_positive("rebound_travel", self.rebound_travel, "m", shape=())
        check_positive("bump_stop_stiffness", self.bump_stop_stiffness, "N/m", shape=())
        check_positive("bump_stop_transition", self.bump_stop_transition, "m", shape=())
        check_range(
            "atmospheric_pressure",
            self.atmospheric_pressure,
            "Pa",
            lower=0.0,
            upper=1e6,
            lower_inclusive=True,
            shape=(),
        )
        if not isinstance(self.gas, GasModel):
            raise TypeError(f'gas = {self.gas!r} is not an hpsjax.gas.GasModel: expected e.g. GasModel("bwr-ee")')
        check_choice("damper_law", self.damper_law, DAMPER_LAWS)
        check_positive("orifice_reference_velocity", self.orifice_reference_velocity, "m/s", shape=())
        # static choices: exact types (2.0 accumulators, or levelling = "no", would be compiled into the program)
        if not isinstance(self.levelling, (bool, np.bool_)):
            raise TypeError(f"levelling = {self.levelling!r} is not a boolean: expected True or False")
        if isinstance(self.accumulators, bool) or not isinstance(self.accumulators, (int, np.integer)):
            raise TypeError(f"accumulators = {self.accumulators!r} is not an integer: expected one of 1, 2")
        check_choice("accumulators", self.accumulators, ACCUMULATOR_COUNTS)
        check_choice("valve_law", self.valve_law, VALVE_LAWS)
        if self.thermal_time_constant_reference_volume is not None:
            check_positive(
                "thermal_time_constant_reference_volume", self.thermal_time_constant_reference_volume, "m^3", shape=()
            )

    @property
    def single_accumulator(self) -> bool:
        """True for the static one-accumulator topology (valve 3 permanently closed)."""
        return self.accumulators == 1

    def replace(self, **changes) -> Strut:
        return dataclasses.replace(self, **changes)

    def thermal_time_constants(self) -> jax.Array:
        """Thermal time constants of accumulators 1 and 2, s, shape (2,).

        tau = m c_v/(h A_w) (Els 2006, Eq. 2-6; Pourmovahed & Otis 1990). Accumulators of similar shape charged to
        the same static state hold a gas mass m proportional to their gas volume V and a wall area A_w
        proportional to V^(2/3); with a heat transfer coefficient h that does not depend on size (turbulent
        natural convection, Nu ~ Ra^(1/3), makes h independent of the length scale), tau ~ V^(1/3):

            tau_i = tau_ref (V_i/V_ref)^(1/3),

        with tau_ref the gas model's `thermal_time_constant` (Els 1993: about 6 s) and V_ref
        `thermal_time_constant_reference_volume`. Without V_ref both get tau_ref.
        """
        tau = jnp.asarray(self.gas.thermal_time_constant, dtype=float)
        if self.thermal_time_constant_reference_volume is None:
            return jnp.broadcast_to(tau, (2,))
        volumes = jnp.asarray(self.accumulator_volumes, dtype=float)
        return tau * jnp.cbrt(volumes / self.thermal_time_constant_reference_volume)

    def accumulator_gas(self, index: int | None = None) -> GasModel:
        """The gas model with the accumulators' own time constants (all of them, or accumulator `index`).

        Without `thermal_time_constant_reference_volume` this is `gas` itself.
        """
        if self.thermal_time_constant_reference_volume is None:
            return self.gas
        taus = self.thermal_time_constants()
        return dataclasses.replace(self.gas, thermal_time_constant=taus if index is None else taus[index])

    def valve_commands(self) -> jax.Array:
        """The passive valve openings as one array (bypass 1, bypass 2, valve 3)."""
        bypass = jnp.broadcast_to(jnp.asarray(self.bypass_valves_open, dtype=float), (2,))
        return jnp.concatenate([bypass, jnp.reshape(jnp.asarray(self.valve3_open, dtype=float), (1,))])


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Charge:
    """Gas charges of the two accumulators and the static state they give at the actual load.

    Attributes:
        gas_mass: nitrogen mass of accumulators 1 and 2, kg (fixed by the nominal static load).
        static_pressure: gas and cylinder pressure at rest under the actual load, Pa.
        static_volumes: gas volumes at rest under the actual load, at ambient temperature, m^3.
        static_offset: compression of the actual static position beyond the nominal one, m (positive when
            the actual load exceeds the nominal load); the end stops are fixed relative to the nominal position.
    """

    gas_mass: jax.Array
    static_pressure: jax.Array
    static_volumes: jax.Array
    static_offset: jax.Array


def static_pressure(strut: Strut, load):
    """Cylinder pressure that carries the static strut load F (N): p = p_atm + F/A, Pa."""
    return strut.atmospheric_pressure + load / strut.piston_area


def charge(strut: Strut, nominal_load, load=None) -> Charge:
    """Gas masses from the nominal static load and the static state at the actual load (N).

    The design variables `accumulator_volumes` are the gas volumes at T_a under `nominal_load`; the masses are
    m_i = V_i / v(T_a, p_nominal) (Newton on the EOS). At another `load` the same masses sit at
    p = p_atm + load/A, so V_i = m_i v(T_a, p). Differentiable in every argument.

    Examples:
        The default strut (32 mm bore, 0.15 L + 0.25 L) carrying a 600 kg corner, charged at 500 kg:

        >>> from hpsjax.strut import Strut, charge
        >>> c = charge(Strut(), nominal_load=500 * 9.81, load=600 * 9.81)
        >>> round(float(c.static_pressure) / 1e6, 2)  # MPa
        7.42
        >>> [round(float(v) * 1e3, 3) for v in c.static_volumes]  # L: less than the design volumes
        [0.126, 0.209]
    """
    if not isinstance(strut, Strut):
        raise TypeError(f"strut = {strut!r:.60} is not an hpsjax.Strut")
    load = nominal_load if load is None else load
    volumes = jnp.asarray(strut.accumulator_volumes, dtype=float)
    p_nominal = static_pressure(strut, nominal_load)
    v_nominal = strut.gas.specific_volume(p_nominal)
    mass = volumes / v_nominal
    p = static_pressure(strut, load)
    v = strut.gas.specific_volume(p)
    static_volumes = mass * v
    offset = (jnp.sum(volumes) - jnp.sum(static_volumes)) / strut.piston_area
    if strut.levelling:
        offset = jnp.zeros_like(offset)
    return Charge(gas_mass=mass, static_pressure=p, static_volumes=static_volumes, static_offset=offset)


def check_static_position(strut: Strut, ch: Charge, load) -> None:
    """Raise `ValueError` when the static position at the actual `load` (N, per strut) lies on an end stop.

    The stops are fixed relative to the nominal static position, and a load above (below) the nominal one sinks
    (lifts) the strut by `static_offset`; once that reaches `bump_travel` (`rebound_travel`) the stop would carry
    part of the load at rest, and the run would start away from equilibrium. Checked on concrete values only.
    """
    if not is_concrete((strut, ch, load)):
        return
    offset = np.max(np.asarray(ch.static_offset, dtype=float))
    lift = -np.min(np.asarray(ch.static_offset, dtype=float))
    load = float(np.max(np.asarray(load, dtype=float)))
    fix = (
        "charge the accumulators for this load (nominal load closer to it), enlarge accumulator_volumes, "
        "or lengthen the travel (or level the ride height: Strut.levelling)"
    )
    bump, rebound = float(np.min(strut.bump_travel)), float(np.min(strut.rebound_travel))
    if offset >= bump:
        raise ValueError(
            f"the static strut load of {load:.4g} N sinks the strut {offset:.4g} m below its nominal position, "
            f"beyond the bump stop at bump_travel = {bump:g} m: {fix}"
        )
    if lift >= rebound:
        raise ValueError(
            f"the static strut load of {load:.4g} N lifts the strut {lift:.4g} m above its nominal position, "
            f"beyond the rebound stop at rebound_travel = {rebound:g} m: {fix}"
        )


def end_stop_force(strut: Strut, compression):
    """Force of the bump and rebound stops, N (positive pushes the body up), zero inside the stroke.

    With penetration d beyond a stop and transition length e: F = k d^2/(2e) for d < e, k (d - e/2) beyond,
    so force and stiffness are continuous (gradients exist everywhere) and the stops exert nothing at rest.
    """
    k, e = strut.bump_stop_stiffness, strut.bump_stop_transition

    def ramp(d):
        d = jnp.maximum(d, 0.0)
        return k * jnp.where(d < e, d**2 / (2 * e), d - e / 2)

    return ramp(compression - strut.bump_travel) - ramp(-compression - strut.rebound_travel)


def end_stop_energy(strut: Strut, compression):
    """Elastic energy stored in the end stops, J (the potential of `end_stop_force`)."""
    k, e = strut.bump_stop_stiffness, strut.bump_stop_transition

    def potential(d):
        d = jnp.maximum(d, 0.0)
        return k * jnp.where(d < e, d**3 / (6 * e), e**2 / 6 + (d**2 - e**2) / 2 - e / 2 * (d - e))

    return potential(compression - strut.bump_travel) + potential(-compression - strut.rebound_travel)


def valve_conductance_fraction(strut: Strut, valves):
    """Fraction of each valve's full-open conductance at openings `valves` (`Strut.valve_law`), same shape."""
    if strut.valve_law == "quadratic":
        return valves * valves
    return valves


def _branch_conductances(strut: Strut, valves):
    """Linear conductances (m^3/(s Pa)) of damper 1 || bypass 1, damper 2 || bypass 2, and valve 3."""
    area2 = strut.piston_area**2
    c = jnp.asarray(strut.damper_coefficients, dtype=float)
    cb = jnp.asarray(strut.bypass_coefficients, dtype=float)
    valves = valve_conductance_fraction(strut, valves)
    bypass = valves[..., :2]
    g_damper = area2 / c + bypass * area2 / cb
    g_valve3 = valves[..., 2] * area2 / strut.valve3_coefficient
    if strut.single_accumulator:
        g_valve3 = jnp.zeros_like(g_valve3)
    return g_damper[..., 0], g_damper[..., 1], g_valve3


def _series(g_a, g_b):
    """Conductance of two restrictions in series; zero when either is closed (no 0/0)."""
    total = g_a + g_b
    safe = jnp.where(total > 0, total, 1.0)
    return jnp.where(total > 0, g_a * g_b / safe, 0.0)


def _orifice_flow(dp, g_bleed, k_orifice, dp_smooth):
    return g_bleed * dp + k_orifice * dp * (dp**2 + dp_smooth**2) ** -0.25


def _orifice_coefficients(strut: Strut, c):
    """Bleed conductance and orifice coefficient so that each damper passes half its flow through each path at
    the reference velocity, where the pressure drop equals the linear damper's c v_ref / A."""
    area = strut.piston_area
    q_ref = area * strut.orifice_reference_velocity
    dp_ref = c * strut.orifice_reference_velocity / area
    g_bleed = 0.5 * q_ref / dp_ref
    k_orifice = 0.5 * q_ref / jnp.sqrt(dp_ref)
    return g_bleed, k_orifice, 1e-3 * dp_ref


def cylinder_pressure(strut: Strut, valves, gas_pressures, displaced_flow):
    """Cylinder pressure p_c (Pa) and branch flows (Q_1, Q_2) (m^3/s) from the flow balance Q_1 + Q_2 = Q.

    Args:
        strut: strut parameters.
        valves: openings (bypass 1, bypass 2, valve 3), shape (..., 3).
        gas_pressures: accumulator pressures (p_1, p_2), shape (..., 2), Pa.
        displaced_flow: Q = A dx/dt, m^3/s, shape (...).
    """
    p1, p2 = gas_pressures[..., 0], gas_pressures[..., 1]
    if strut.single_accumulator:
        # valve 3 closed: branch 1 alone (the same arithmetic as the two-branch form with G_2 = 0)
        if strut.damper_law == "linear":
            g1 = _branch_conductances(strut, valves)[0]
            # p_c = p_1 + Q/G_1 and Q_1 = Q (written so that no division is left in the right-hand side)
            pc = p1 + displaced_flow * (1.0 / g1)
            return pc, jnp.stack([displaced_flow + jnp.zeros_like(pc), jnp.zeros_like(pc)], axis=-1)
        return _orifice_network(strut, valves, p1, p2, displaced_flow)
    g1, g2d, g3 = _branch_conductances(strut, valves)
    if strut.damper_law == "linear":
        g2 = _series(g3, g2d)
        pc = (displaced_flow + g1 * p1 + g2 * p2) / (g1 + g2)
        return pc, jnp.stack([g1 * (pc - p1), g2 * (pc - p2)], axis=-1)
    return _orifice_network(strut, valves, p1, p2, displaced_flow)


def _orifice_network(strut: Strut, valves, p1, p2, displaced_flow):
    """Nonlinear dampers: solve sum_i q_i(p_c - p_i) = Q for p_c by Newton (monotone), implicit gradients.

    Bypass valves and valve 3 remain linear restrictions. In branch 2, valve 3 and the damper are in series; the
    branch flow solves q_damper(dp_d) = G_3 (p_c - p_2 - dp_d), an inner monotone solve.
    """
    area2 = strut.piston_area**2
    c = jnp.asarray(strut.damper_coefficients, dtype=float)
    cb = jnp.asarray(strut.bypass_coefficients, dtype=float)
    gb, ko, dps = _orifice_coefficients(strut, c)
    fraction = valve_conductance_fraction(strut, valves)
    g_bypass = fraction[..., :2] * area2 / cb
    g3 = fraction[..., 2] * area2 / strut.valve3_coefficient
    if strut.single_accumulator:
        g3 = jnp.zeros_like(g3)

    def damper_flow(i, dp):
        return _orifice_flow(dp, gb[i], ko[i], dps[i]) + g_bypass[..., i] * dp

    def branch2_flow(dp_total):
        # flow through valve 3 in series with damper 2: find the damper's share of the pressure drop
        def residual(dp_d):
            return damper_flow(1, dp_d) - g3 * (dp_total - dp_d)

        dp_d = newton_root(residual, dp_total * 0.5, 30)
        return g3 * (dp_total - dp_d)

    single = strut.single_accumulator

    def residual(pc):
        if single:
            return damper_flow(0, pc - p1) - displaced_flow
        return damper_flow(0, pc - p1) + branch2_flow(pc - p2) - displaced_flow

    # linear estimate with the bleed conductances as the starting point
    g1, g2d, _ = _branch_conductances(strut, valves)
    g2 = _series(g3, g2d)
    pc0 = (displaced_flow + g1 * p1 + g2 * p2) / (g1 + g2)
    pc = newton_root(residual, pc0, 40)
    q2 = jnp.zeros_like(pc) if single else branch2_flow(pc - p2)
    return pc, jnp.stack([damper_flow(0, pc - p1), q2], axis=-1)


def branch_conductances(strut: Strut, valves):
    """Linear conductances of the strut's branches at the valve openings `valves` (..., 3), m^3/(s Pa):
    (G_1 of damper 1 || bypass 1, G_2d of damper 2 || bypass 2, G_3 of valve 3); see the module's equations."""
    _check_valves(valves)
    return _branch_conductances(strut, jnp.asarray(valves, dtype=float))


def _check_valves(valves) -> None:
    """`ValueError` unless `valves` has the three openings (bypass 1, bypass 2, valve 3) on its last axis (a shape
    is known when traced: indexing a shorter one would clamp and read another valve), each in [0, 1] when
    concrete."""
    if np.shape(valves)[-1:] != (3,):
        raise ValueError(
            f"valves has shape {np.shape(valves)}: expected (..., 3), the openings of bypass 1, bypass 2 and valve 3"
        )
    check_unit_interval("valves", valves)


def series_conductance(g_a, g_b):
    """Conductance of two restrictions in series, G_a G_b/(G_a + G_b), m^3/(s Pa); zero when either is closed."""
    return _series(g_a, g_b)


def equivalent_damping(strut: Strut, valves=None):
    """Equivalent linear wheel damping of the strut at the valve openings `valves` (default its passive setting),
    N s/m: c = A^2/(G_1 + G_2), with G_2 = G_3 G_2d/(G_3 + G_2d) the branch to accumulator 2 (slow motions, where
    the gas pressures stay equal; for the `orifice` law the dampers' values at the reference velocity)."""
    if not isinstance(strut, Strut):
        raise TypeError(f"strut = {strut!r:.60} is not an hpsjax.Strut")
    valves = strut.valve_commands() if valves is None else valves
    g1, g2d, g3 = branch_conductances(strut, valves)
    return strut.piston_area**2 / (g1 + _series(g3, g2d))


__all__ = [
    "ACCUMULATOR_COUNTS",
    "DAMPER_LAWS",
    "VALVE_LAWS",
    "Charge",
    "check_static_position",
    "Strut",
    "branch_conductances",
    "charge",
    "cylinder_pressure",
    "end_stop_energy",
    "end_stop_force",
    "equivalent_damping",
    "series_conductance",
    "static_pressure",
    "valve_conductance_fraction",
]
