"""Launch-vehicle parameters at frozen flight times, read from a documented TOML file.

A vehicle file (``models/vehicles/*.toml``, keys documented in
``docs/launch_vehicle.md``) describes one flexible booster in the pitch plane
(yaw by symmetry) at one or more frozen flight times ("time slices": liftoff,
max-q, burnout), each selected by name.  The physics follows the research note
``docs/launch_vehicle_model.md`` section 1 (CR-826 style "artificially
uncoupled" rigid body, slosh and bending), with its sign conventions:

* station coordinates ``x_m`` are metres FORWARD of the vehicle centre of mass
  at that flight time (gimbal ``x < 0``; centre of pressure ``x > 0`` for an
  aerodynamically unstable vehicle);
* pitch ``theta`` nose-up positive, lateral ``z`` positive "down";
* bending mode shapes normalised so the deflection at the gimbal is (usually)
  1, slopes ``dphi/dx`` with ``x`` forward (= Greensite's sigma); a sensor at
  ``x`` reads ``theta - sum_i phi_i'(x) eta_i``.

Every table may appear at the top level (shared by all flight times) or under
``[times.NAME]`` (that flight time only; it replaces the top-level table
whole).  Units are in the key names.  Every error names the file, the key
(``times.max_q.bending[2].damping_ratio``, indices from 0) and the fault.

This module only holds and checks numbers; :mod:`workbench.launch_vehicle.model`
assembles the state space.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from functools import partial
from pathlib import Path

from workbench.core.errors import InputFileError
from workbench.io._toml import read_toml
from workbench.launch_vehicle._vehicle_table import TEXT_KEYS as _TEXT_KEYS
from workbench.launch_vehicle._vehicle_table import VehicleTable as _Table
from workbench.launch_vehicle.trajectory import Trajectory, read_trajectory

__all__ = [
    "RigidBody", "Engine", "Actuator", "Slosh", "BendingMode", "Sensor", "SensorDynamics",
    "AutopilotParameters", "Digital", "FlightTime", "Vehicle", "read_vehicle", "load_flight_time",
    "GRAVITY_M_S2",
]

GRAVITY_M_S2 = 9.80665
_ACTUATOR_MODELS = ("ideal", "second_order", "third_order")
_SENSOR_KINDS = ("rate_gyro", "attitude")
_SHARED_TABLES = ("rigid_body", "engine", "actuator", "slosh", "bending", "sensor", "sensor_dynamics",
                  "autopilot", "digital", "criteria", "options")


# ---------------------------------------------------------------- parameter types
@dataclass(frozen=True)
class RigidBody:
    """Rigid-body data at one flight time (docs/launch_vehicle_model.md 1.3-1.4).

    ``mass_reduced_kg`` and ``pitch_inertia_reduced_kg_m2`` exclude the slosh
    masses (CR-826 "reduced" vehicle; inertia about the total c.g.).  The axial
    aerodynamic force is derived, ``D = T_T - m_T a``.
    """

    mass_reduced_kg: float
    pitch_inertia_reduced_kg_m2: float
    axial_accel_m_s2: float
    velocity_m_s: float
    thrust_gimballed_N: float
    thrust_total_N: float
    normal_force_slope_N_per_rad: float
    x_cp_m: float
    x_gimbal_m: float
    gravity_terms: bool = False
    flight_path_angle_deg: float = 90.0

    @property
    def l_c_m(self) -> float:
        """Gimbal distance aft of the c.g., m (``-x_gimbal_m``)."""
        return -self.x_gimbal_m

    @property
    def mu_c_per_s2(self) -> float:
        """Control effectiveness ``T_c l_c / I`` (CR-826), 1/s^2."""
        return self.thrust_gimballed_N * self.l_c_m / self.pitch_inertia_reduced_kg_m2

    @property
    def mu_alpha_per_s2(self) -> float:
        """Aerodynamic moment coefficient ``L_alpha x_cp / I`` (CR-826), 1/s^2; > 0 is unstable."""
        return self.normal_force_slope_N_per_rad * self.x_cp_m / self.pitch_inertia_reduced_kg_m2


@dataclass(frozen=True)
class Engine:
    """Gimballed engine(s) lumped at the gimbal, for the tail-wags-dog terms (docs/launch_vehicle_model.md 1.4.1)."""

    mass_kg: float = 0.0
    cg_aft_of_gimbal_m: float = 0.0
    inertia_about_gimbal_kg_m2: float = 0.0


@dataclass(frozen=True)
class Actuator:
    """TVC servo from command ``delta_c`` to gimbal angle ``delta`` (docs/launch_vehicle_model.md 1.6).

    ``ideal``: ``delta = delta_c`` (no tail-wags-dog inertia terms);
    ``second_order``: ``w^2/(s^2 + 2 zeta w s + w^2)``;
    ``third_order`` (CR-826 eq. 33): ``K_c w_c^2/(s^3 + 2 zeta_c w_c s^2 + w_c^2 s + K_c w_c^2)``.
    """

    model: str = "second_order"
    omega_rad_s: float = 0.0
    damping_ratio: float = 0.0
    K_c_per_s: float = 0.0
    omega_c_rad_s: float = 0.0
    zeta_c: float = 0.0


@dataclass(frozen=True)
class Slosh:
    """One propellant tank's first slosh mode as a mechanical analog (docs/launch_vehicle_model.md 1.3).

    Stored in spring-mass form: mass ``mass_kg`` at station ``x_m`` with natural
    frequency ``frequency_rad_s``.  A pendulum of length ``L`` hinged at ``h`` is
    converted on reading: ``x = h - L``, ``w = sqrt(a / L)``.
    """

    name: str
    mass_kg: float
    x_m: float
    frequency_rad_s: float
    damping_ratio: float
    model: str = "spring_mass"


@dataclass(frozen=True)
class BendingMode:
    """One free-free bending mode (docs/launch_vehicle_model.md 1.4.4).

    Deflections are dimensionless (the generalized coordinate ``eta`` is the
    deflection at the gimbal, m, when ``deflection_gimbal = 1``); slopes are
    ``dphi/dx`` in rad/m with ``x`` forward.  ``slope_at_sensor_rad_per_m`` has an
    entry for every sensor; ``deflection_at_slosh`` (tank name -> phi) is only used
    with slosh-bending inertial coupling.
    """

    name: str
    frequency_rad_s: float
    damping_ratio: float
    generalized_mass_kg: float
    deflection_gimbal: float
    slope_gimbal_rad_per_m: float
    deflection_cp: float = 0.0
    slope_at_sensor_rad_per_m: dict = field(default_factory=dict)
    deflection_at_sensor: dict = field(default_factory=dict)
    deflection_at_slosh: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Sensor:
    """An inertial sensor station: rate gyro and/or attitude reference at ``x_m``."""

    name: str
    x_m: float
    kinds: tuple[str, ...]


@dataclass(frozen=True)
class SensorDynamics:
    """Rate-gyro 2nd-order dynamics (``rate_gyro_omega_rad_s = 0`` is an ideal gyro)
    and a first-order attitude-reference lag (``attitude_lag_s = 0`` is ideal)."""

    rate_gyro_omega_rad_s: float = 0.0
    rate_gyro_damping_ratio: float = 0.7
    attitude_lag_s: float = 0.0


@dataclass(frozen=True)
class AutopilotParameters:
    """The PD autopilot of seed 000 Eq. 7 as numbers: ``K_p`` (rad/rad), ``K_d`` (s),
    the attitude sensor, the rate-gyro blend (weights, summing to 1 keeps the
    rigid rate) and optional filter JSON files (paths relative to the vehicle file)."""

    Kp: float
    Kd_s: float
    attitude_sensor: str
    rate_weights: dict
    attitude_filter: str | None = None
    rate_filter: str | None = None


@dataclass(frozen=True)
class Digital:
    """Digital autopilot: sample time (0 = analog autopilot), ZOH on the command,
    computation delay (command applied this long after the sample) and sensor delay."""

    sample_time_s: float = 0.0
    compute_delay_s: float = 0.0
    sensor_delay_s: float = 0.0

    @property
    def total_delay_s(self) -> float:
        return self.compute_delay_s + self.sensor_delay_s


@dataclass(frozen=True)
class FlightTime:
    """Everything about the vehicle at one frozen flight time."""

    name: str
    flight_time_s: float
    description: str
    rigid: RigidBody
    engine: Engine
    actuator: Actuator
    slosh: tuple[Slosh, ...]
    bending: tuple[BendingMode, ...]
    sensors: tuple[Sensor, ...]
    sensor_dynamics: SensorDynamics
    autopilot: AutopilotParameters
    digital: Digital
    criteria: dict
    slosh_bending_coupling: bool = False
    vehicle_name: str = ""
    source_path: str = ""

    def sensor(self, name: str) -> Sensor:
        for s in self.sensors:
            if s.name == name:
                return s
        raise KeyError(name)

    @property
    def rate_gyros(self) -> tuple[Sensor, ...]:
        return tuple(s for s in self.sensors if "rate_gyro" in s.kinds)

    @property
    def attitude_sensors(self) -> tuple[Sensor, ...]:
        return tuple(s for s in self.sensors if "attitude" in s.kinds)

    @property
    def mass_total_kg(self) -> float:
        return self.rigid.mass_reduced_kg + sum(s.mass_kg for s in self.slosh)

    @property
    def axial_aero_force_N(self) -> float:
        """``D = T_T - m_T a`` (docs/launch_vehicle_model.md 1.4), N."""
        return self.rigid.thrust_total_N - self.mass_total_kg * self.rigid.axial_accel_m_s2

    @property
    def twd_zero_rad_s(self) -> float:
        """Tail-wags-dog zero ``sqrt(T_c / (m_R l_R))`` (CR-826 eq. 86-87), rad/s (inf if no engine mass)."""
        mr = self.engine.mass_kg * self.engine.cg_aft_of_gimbal_m
        return math.inf if mr <= 0 else math.sqrt(self.rigid.thrust_gimballed_N / mr)

    def greensite_A(self, mode: int, sensor: str) -> float:
        """CR-826's ``A^(i) = 1 - T_c phi_i'(x_s) / (mu_c M_i)`` for a gyro at ``sensor``.

        ``A > 1``: phase-stabilizable (Case 1); ``0 < A < 1``: gain stabilization only
        (Case 2); ``A < 0``: unstable without a filter (Case 3) -- docs/launch_vehicle_model.md 1.5.
        """
        b = self.bending[mode]
        return 1.0 - self.rigid.thrust_gimballed_N * b.slope_at_sensor_rad_per_m[sensor] / (
            self.rigid.mu_c_per_s2 * b.generalized_mass_kg)

    def with_autopilot(self, **changes) -> FlightTime:
        """A copy with some autopilot numbers replaced (e.g. ``rate_weights``)."""
        return replace(self, autopilot=replace(self.autopilot, **changes))


@dataclass(frozen=True)
class Vehicle:
    """A vehicle file: its name, source and flight times by name."""

    name: str
    path: str
    times: dict
    default_time: str | None
    source: str = ""
    trajectory: Trajectory | None = None    # a trajectory file's table (docs/formats/vehicle-trajectory.md)

    def time(self, name: str | None = None) -> FlightTime:
        """The flight time ``name`` (default: ``meta.default_time``, or the only one)."""
        key = self.default_time if name is None else name
        if key is None:
            raise InputFileError(self.path, "trajectory.events", "the file names no flight time: give one in "
                                 "seconds (Vehicle.at, --time-s)")
        if key not in self.times:
            raise InputFileError(self.path, f"times.{key}",
                                 f"no such flight time (the file has {', '.join(self.times)})")
        return self.times[key]

    def at(self, time_s: float) -> FlightTime:
        """The vehicle at any flight time of its trajectory table, s (interpolated; at a
        tabulated time exactly the tabulated numbers): :meth:`Trajectory.flight_time`."""
        if self.trajectory is None:
            raise InputFileError(self.path, "trajectory", "the file has no trajectory table, only the named flight "
                                 f"times {', '.join(self.times)}")
        return self.trajectory.flight_time(time_s)

    def with_criteria(self, overrides: Mapping) -> Vehicle:
        """A copy whose every flight time, named or from :meth:`at`, judges its margins by its own
        ``[criteria]`` with ``overrides`` (``Criteria`` keys, e.g. a study's ``[criteria]``) on top, so
        that every consumer of the vehicle gives one verdict per margin."""
        if not overrides:
            return self
        over = dict(overrides)
        times = {k: _with_criteria(ft, over) for k, ft in self.times.items()}
        traj = self.trajectory
        if traj is not None:
            traj = replace(traj, build=partial(_build_with_criteria, traj.build, over))
        return replace(self, times=times, trajectory=traj)


def _with_criteria(ft: FlightTime, over: dict) -> FlightTime:
    return replace(ft, criteria={**ft.criteria, **over})


def _build_with_criteria(build, over: dict, name: str, table: dict) -> FlightTime:
    return _with_criteria(build(name, table), over)


# ---------------------------------------------------------------------- reading
def _array_of_tables(parent: _Table, k: str, required: bool) -> list[_Table]:
    v = parent.raw(k, ... if required else [])
    if not isinstance(v, list):
        raise parent.error(k, "must be an array of tables ([[...]])")
    return [_Table(item, parent.path, f"{parent.key(k)}[{i}]") for i, item in enumerate(v)]


def _rigid(t: _Table) -> RigidBody:
    rb = RigidBody(
        mass_reduced_kg=t.positive("mass_reduced_kg"),
        pitch_inertia_reduced_kg_m2=t.positive("pitch_inertia_reduced_kg_m2"),
        axial_accel_m_s2=t.positive("axial_accel_m_s2"),
        velocity_m_s=t.positive("velocity_m_s"),
        thrust_gimballed_N=t.positive("thrust_gimballed_N"),
        thrust_total_N=t.positive("thrust_total_N"),
        normal_force_slope_N_per_rad=t.number("normal_force_slope_N_per_rad", lo=0.0),
        x_cp_m=t.number("x_cp_m"),
        x_gimbal_m=t.number("x_gimbal_m", hi=0.0, hi_open=True),
        gravity_terms=t.boolean("gravity_terms", False),
        flight_path_angle_deg=t.number("flight_path_angle_deg", 90.0, lo=-90.0, hi=90.0),
    )
    if rb.thrust_gimballed_N > rb.thrust_total_N * (1 + 1e-12):
        raise t.error("thrust_gimballed_N", "must not exceed thrust_total_N")
    t.finish()
    return rb


def _engine(t: _Table) -> Engine:
    e = Engine(t.number("mass_kg", 0.0, lo=0.0), t.number("cg_aft_of_gimbal_m", 0.0),
               t.number("inertia_about_gimbal_kg_m2", 0.0, lo=0.0))
    t.finish()
    return e


def _actuator(t: _Table) -> Actuator:
    model = t.text("model", choices=_ACTUATOR_MODELS)
    if model == "ideal":
        a = Actuator(model)
    elif model == "second_order":
        a = Actuator(model, omega_rad_s=t.positive("omega_rad_s"),
                     damping_ratio=t.number("damping_ratio", lo=0.0, lo_open=True, hi=2.0))
    else:
        a = Actuator(model, K_c_per_s=t.positive("K_c_per_s"), omega_c_rad_s=t.positive("omega_c_rad_s"),
                     zeta_c=t.number("zeta_c", lo=0.0, lo_open=True, hi=2.0))
    t.finish()
    return a


def _slosh(t: _Table, axial_accel: float) -> Slosh:
    name = t.text("name")
    model = t.text("model", "pendulum", choices=("pendulum", "spring_mass"))
    mass = t.positive("mass_kg")
    zeta = t.damping("damping_ratio")
    if model == "pendulum":
        length = t.positive("pendulum_length_m")
        hinge = t.number("hinge_x_m")
        s = Slosh(name, mass, hinge - length, math.sqrt(axial_accel / length), zeta, model)
    else:
        s = Slosh(name, mass, t.number("x_m"), t.positive("frequency_rad_s"), zeta, model)
    t.finish()
    return s


def _frequency_rad_s(t: _Table) -> float:
    if t.has("frequency_rad_s") and t.has("frequency_hz"):
        raise t.error("frequency_hz", "give frequency_rad_s or frequency_hz, not both")
    if t.has("frequency_hz"):
        return 2 * math.pi * t.positive("frequency_hz")
    return t.positive("frequency_rad_s")


def _bending(t: _Table, index: int, sensor_names, tank_names) -> BendingMode:
    b = BendingMode(
        name=t.text("name", f"bending_{index + 1}"),
        frequency_rad_s=_frequency_rad_s(t),
        damping_ratio=t.damping("damping_ratio"),
        generalized_mass_kg=t.positive("generalized_mass_kg"),
        deflection_gimbal=t.number("deflection_gimbal"),
        slope_gimbal_rad_per_m=t.number("slope_gimbal_rad_per_m"),
        deflection_cp=t.number("deflection_cp", 0.0),
        slope_at_sensor_rad_per_m=t.number_map("slope_at_sensor_rad_per_m", sensor_names,
                                               complete=True, what="sensor"),
        deflection_at_sensor=t.number_map("deflection_at_sensor", sensor_names, {}, complete=False,
                                          what="sensor"),
        deflection_at_slosh=t.number_map("deflection_at_slosh", tank_names, {}, complete=False,
                                         what="slosh tank"),
    )
    t.raw("mode", None)   # an optional mode number, for the reader's eye
    t.finish()
    return b


def _sensor(t: _Table) -> Sensor:
    kinds = t.raw("kind")
    if isinstance(kinds, str):
        kinds = [kinds]
    if not isinstance(kinds, list) or not kinds or any(k not in _SENSOR_KINDS for k in kinds):
        raise t.error("kind", f"must be a list drawn from {', '.join(_SENSOR_KINDS)}; got {kinds!r}")
    s = Sensor(t.text("name"), t.number("x_m"), tuple(dict.fromkeys(kinds)))
    t.finish()
    return s


def _sensor_dynamics(t: _Table) -> SensorDynamics:
    d = SensorDynamics(t.number("rate_gyro_omega_rad_s", 0.0, lo=0.0),
                       t.number("rate_gyro_damping_ratio", 0.7, lo=0.0, lo_open=True, hi=2.0),
                       t.number("attitude_lag_s", 0.0, lo=0.0))
    t.finish()
    return d


def _autopilot(t: _Table, sensors: tuple[Sensor, ...]) -> AutopilotParameters:
    gyros = [s.name for s in sensors if "rate_gyro" in s.kinds]
    atts = [s.name for s in sensors if "attitude" in s.kinds]
    att = t.text("attitude_sensor")
    if att not in atts:
        raise t.error("attitude_sensor", f"no attitude sensor named {att!r} (have {', '.join(atts) or 'none'})")
    weights = t.number_map("rate_weights", gyros, complete=False, what="rate gyro")
    if not weights:
        raise t.error("rate_weights", "needs at least one rate gyro weight")
    total = sum(weights.values())
    if abs(total - 1.0) > 1e-6:
        raise t.error("rate_weights", f"weights must sum to 1 (keeps the rigid-body rate); they sum to {total:.6g}")
    a = AutopilotParameters(t.number("Kp"), t.number("Kd_s"), att, weights,
                            t.text("attitude_filter", None), t.text("rate_filter", None))
    t.finish()
    return a


def _digital(t: _Table) -> Digital:
    d = Digital(t.number("sample_time_s", 0.0, lo=0.0), t.number("compute_delay_s", 0.0, lo=0.0),
                t.number("sensor_delay_s", 0.0, lo=0.0))
    t.text("hold", "zoh", choices=("zoh",))      # the command goes through a zero-order hold
    t.finish()
    return d


def _criteria(t: _Table) -> dict:
    out = {}
    for k in t.data:
        if k in _TEXT_KEYS:
            continue
        out[k] = t.number(k, lo=0.0)
    return out


def _flight_time(root: _Table, name: str, tt: _Table, vehicle_name: str) -> FlightTime:
    def table(k, required=True):
        if tt.has(k):
            return tt.sub(k)
        if root.has(k):
            return root.sub(k)
        if required:
            raise tt.error(k, f"missing table (give it under [times.{name}] or at the top level)")
        return None

    def tables(k, required):
        src = tt if tt.has(k) else root
        if required and not src.has(k):
            raise tt.error(k, f"missing (give at least one [[{k}]] entry)")
        return _array_of_tables(src, k, False)

    for k in _SHARED_TABLES:   # mark them used in both places
        tt.used.add(k)
    rigid = _rigid(table("rigid_body"))
    sensors = tuple(_sensor(t) for t in tables("sensor", True))
    names = [s.name for s in sensors]
    if len(set(names)) != len(names):
        raise tt.error("sensor", f"duplicate sensor names {names}")
    if not sensors:
        raise tt.error("sensor", "needs at least one sensor")
    slosh = tuple(_slosh(t, rigid.axial_accel_m_s2) for t in tables("slosh", False))
    tanks = [s.name for s in slosh]
    if len(set(tanks)) != len(tanks):
        raise tt.error("slosh", f"duplicate slosh tank names {tanks}")
    bending = tuple(_bending(t, i, names, tanks) for i, t in enumerate(tables("bending", False)))
    opts = table("options", False)
    coupling = False
    if opts is not None:
        coupling = opts.boolean("slosh_bending_coupling", False)
        opts.finish()
    eng = table("engine", False)
    crit = table("criteria", False)
    ft = FlightTime(
        name=name,
        flight_time_s=tt.number("flight_time_s", lo=0.0),
        description=tt.text("description", ""),
        rigid=rigid,
        engine=_engine(eng) if eng is not None else Engine(),
        actuator=_actuator(table("actuator")),
        slosh=slosh,
        bending=bending,
        sensors=sensors,
        sensor_dynamics=_sensor_dynamics(table("sensor_dynamics", False) or _Table({}, root.path, "sensor_dynamics")),
        autopilot=_autopilot(table("autopilot"), sensors),
        digital=_digital(table("digital", False) or _Table({}, root.path, "digital")),
        criteria=_criteria(crit) if crit is not None else {},
        slosh_bending_coupling=coupling,
        vehicle_name=vehicle_name,
        source_path=root.path,
    )
    tt.finish()
    return ft


def read_vehicle(path) -> Vehicle:
    """Read and check a vehicle TOML file (keys in ``docs/launch_vehicle.md``).

    Parameters
    ----------
    path : str or os.PathLike
        The vehicle ``.toml``: per flight time the rigid-body coefficients, actuator,
        slosh and bending modes (frequencies in rad/s or Hz as the key says, damping
        ratios), sensors and their stations; optionally a trajectory table
        (``docs/formats/vehicle-trajectory.md``).

    Returns
    -------
    Vehicle
        Every flight time's model, by name, in file order, and the trajectory if any.

    Raises
    ------
    InputFileError
        Naming the file, the key and the fault for anything missing, unknown,
        non-physical (negative mass or frequency, damping outside [0, 1)) or
        inconsistent (a station that does not exist, blend weights that do not sum to 1).

    References
    ----------
    [CR-826] sections 3.2-3.3 and Appendix A (the flexible-body model,
    ``docs/launch_vehicle_model.md``); seed 000 [Orr] Eq. 7 (the PD autopilot loop the
    model closes); docs/references.md.

    Examples
    --------
    >>> import workbench
    >>> from workbench.io.resources import model_path
    >>> vehicle = workbench.read_vehicle(model_path("vehicles/large_booster_seed000.toml"))
    >>> list(vehicle.times)
    ['max_q', 'liftoff', 'booster_burnout']
    """
    p = Path(path)
    doc = read_toml(p)  # a regular file, bounded, UTF-8, 64-bit integers (io.limits)
    root = _Table(doc, str(p), "")
    meta = root.sub("meta")
    name = meta.text("name")
    source = meta.text("source", "")
    default = meta.text("default_time", None)
    meta.finish()
    if root.has("trajectory"):          # a trajectory file: workbench.launch_vehicle.trajectory
        return _trajectory_vehicle(root, name, source, default)
    times_t = root.sub("times")
    if not times_t.data:
        raise times_t.error(None, "needs at least one flight time")
    times = {}
    for tname in times_t.data:
        times[tname] = _flight_time(root, tname, times_t.sub(tname), name)
    if default is None:
        if len(times) > 1:
            raise meta.error("default_time", f"missing key (the file has several flight times: {', '.join(times)})")
        default = next(iter(times))
    elif default not in times:
        raise meta.error("default_time", f"no flight time named {default!r} (have {', '.join(times)})")
    # A shared table that every flight time replaces is never used: still read it (in the first
    # time's context), so that nothing in the file goes unchecked.
    overridden = [k for k in _SHARED_TABLES if root.has(k) and all(
        isinstance(t, dict) and k in t for t in times_t.data.values())]
    if overridden:
        first = next(iter(times_t.data))
        shadow = {k: v for k, v in times_t.data[first].items() if k not in overridden}
        _flight_time(root, first, _Table(shadow, str(p), f"times.{first}"), name)
    for k in _SHARED_TABLES:
        root.used.add(k)
    root.used.update(("meta", "times"))
    root.finish()
    return Vehicle(name, str(p), times, default, source)


def _trajectory_vehicle(root: _Table, name: str, source: str, default: str | None) -> Vehicle:
    """A vehicle file with a ``[trajectory]`` table (its named times are ``[trajectory.events]``)."""
    if root.has("times"):
        raise root.error("times", "a trajectory file names its flight times in [trajectory.events], not [times]")
    traj = read_trajectory(root.raw("trajectory"), root.path,
                           lambda tname, table: _flight_time(root, tname, _Table(table, root.path, "trajectory"), name))
    times = {k: traj.flight_time(t, k) for k, t in traj.events.items()}
    if default is None and len(times) == 1:
        default = next(iter(times))
    elif default is not None and default not in times:
        raise root.error("meta.default_time", f"no event named {default!r} in [trajectory.events]")
    root.used.update(_SHARED_TABLES + ("meta",))
    root.finish()
    return Vehicle(name, root.path, times, default, source, traj)


def load_flight_time(path, time: str | None = None) -> FlightTime:
    """``read_vehicle(path).time(time)``."""
    return read_vehicle(path).time(time)
