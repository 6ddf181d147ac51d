"""
Every node parameter, declared once: name, default, unit, range, description.

The nodes turn these into ROS parameter descriptors (with real
FloatingPointRange / IntegerRange); the offline tools use the same table to
read a ROS parameter YAML file, so a file means the same thing to both.
Builders turn a flat ``{dotted.name: value}`` dict into the core's
dataclasses, which carry the cross-parameter rules (T < T_V, lambda > 1,
...); a node's on-set callback calls the same builder to validate.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from pathlib import Path
from typing import Any, Mapping

from .actuators import ActuatorParams
from .adhesion import DRIVE_SEEK, SeekParams
from .controller import APPLY_BELOW_V, ControllerParams, LoopParams, SOFT_RETURN_V
from .creep import PolachParams
from .errors import ConfigError
from .vehicle import VehicleParams


@dataclass(frozen=True)
class ParamSpec:
    """One node parameter: name, default, description, unit, range, choices."""

    name: str
    default: Any
    description: str
    unit: str = ''
    lo: float | None = None
    hi: float | None = None
    read_only: bool = False
    choices: tuple = ()

    @property
    def type(self) -> type:  # noqa: A003 - the parameter's Python type
        """Return the parameter's Python class, that of its default."""
        return type(self.default)

    def check(self, value: Any, where: str) -> Any:
        """Return ``value`` if it fits the spec, else raise a ConfigError naming it."""
        t = self.type
        if t is float and isinstance(value, int) and not isinstance(value, bool):
            # rcl's parser makes `3` an integer: it means 3.0 (the nodes take it too,
            # :func:`sdbm_ros.nodes.base.floats_from_integers`, as `sdbm param set` does)
            value = float(value)
        if not isinstance(value, t) or (t is not bool and isinstance(value, bool)):
            raise ConfigError(
                f'{where}: parameter {self.name!r} must be {t.__name__}, got {value!r}'
            )
        if isinstance(value, list):
            for x in value:
                if not isinstance(x, float) or not math.isfinite(x) or x < 0.0:
                    raise ConfigError(
                        f'{where}: parameter {self.name!r} must be a list of distances >= 0 '
                        f'written as floats (0.0, not 0), got {value!r}'
                    )
        if t in (int, float):
            assert isinstance(value, (int, float))  # checked just above
            if not math.isfinite(value):
                raise ConfigError(
                    f'{where}: parameter {self.name!r} must be finite, got {value!r}'
                )
            if (self.lo is not None and value < self.lo) or (
                self.hi is not None and value > self.hi
            ):
                raise ConfigError(
                    f'{where}: parameter {self.name!r} = {value} is outside '
                    f'[{self.lo}, {self.hi}] {self.unit}'
                )
        if self.choices and value not in self.choices:
            raise ConfigError(
                f'{where}: parameter {self.name!r} must be one of {list(self.choices)}, got '
                f'{value!r}'
            )
        return value

    def doc(self) -> str:
        """Return the description with unit and range, as the docs and descriptors show it."""
        rng = f' [{self.lo}, {self.hi}]' if self.lo is not None or self.hi is not None else ''
        return f'{self.description} ({self.unit}{rng})' if self.unit or rng else self.description


def _rate(default: float = 200.0) -> ParamSpec:
    return ParamSpec(
        'rate_hz',
        default,
        "sample rate of the SDBM (the plant's tick; the other nodes answer it)",
        'Hz',
        1.0,
        2000.0,
        read_only=True,
    )


def _skew() -> ParamSpec:
    return ParamSpec(
        'max_stamp_skew',
        0.5,
        "wall time: inputs stamped further than this from the node's clock "
        'are rejected (a sender in the future or far in the past)',
        's',
        0.001,
        3600.0,
    )


def _lockstep() -> ParamSpec:
    return ParamSpec(
        'lockstep',
        False,
        'simulated time: compute tick k only once every input stamped t_k is in '
        '(reproducible runs); false: answer the newest samples (wall time)',
        read_only=True,
    )


def _seek(prefix: str, d, what: str, unit: str, rate_unit: str) -> list[ParamSpec]:
    """Return the specs of one loop's adhesion-seeking law (core/adhesion.py), defaults ``d``."""
    return [
        ParamSpec(f'{prefix}.enabled', d.enabled,
                  f'{what}: seek the creep-force peak (false: the fixed reference, the paper)'),
        ParamSpec(f'{prefix}.start', d.start, f'{what}: where the seeking starts', unit,
                  0.001, 50.0),
        ParamSpec(f'{prefix}.lo', d.lo, f'{what}: lowest reference', unit, 0.001, 50.0),
        ParamSpec(f'{prefix}.hi', d.hi, f'{what}: highest reference (also at most the fixed '
                  'reference s_ref, |v_s_ref|)', unit, 0.001, 50.0),
        ParamSpec(f'{prefix}.dither', d.dither,
                  f'{what}: dither amplitude, share of the reference', '', 0.0, 0.49),
        ParamSpec(f'{prefix}.dither_hz', d.dither_hz, f'{what}: dither frequency', 'Hz',
                  0.05, 20.0),
        ParamSpec(f'{prefix}.avg_periods', d.avg_periods,
                  f'{what}: averaging of the slope estimate, in dither periods', '', 0.5, 50.0),
        ParamSpec(f'{prefix}.gain', d.gain,
                  f'{what}: adaptation speed (relative change per second at elasticity 1)',
                  '1/s', 0.0, 100.0),
        ParamSpec(f'{prefix}.rate_max', d.rate_max, f'{what}: fastest change of the reference',
                  rate_unit, 1e-4, 100.0),
        ParamSpec(f'{prefix}.margin', d.margin,
                  f'{what}: stand where the elasticity s df/ds / f is -margin '
                  '(0 = the peak, > 0 past it)', '', -0.5, 0.9),
        ParamSpec(f'{prefix}.min_excitation', d.min_excitation,
                  f"{what}: least variance of the measured variable, share of the dither's, "
                  'for a slope estimate to count', '', 0.001, 1.0),
    ]


def _actuator(kind: str, tau: float, T_max: float, failsafe: str, what: str) -> list[ParamSpec]:
    return [
        _rate(),
        ParamSpec(
            'tau',
            tau,
            f'{what} time constant, eq. ({"20" if kind == "brake" else "19"})',
            's',
            0.0,
            5.0,
        ),
        ParamSpec(
            'T_max',
            T_max,
            f'largest {kind} torque; larger references are clipped',
            'N m',
            1.0,
            1e6,
        ),
        ParamSpec('rate_limit', 0.0, 'largest torque rate (0 = none)', 'N m/s', 0.0, 1e8),
        ParamSpec(
            'ref_timeout',
            0.05,
            'watchdog: without a valid reference for this long the actuator goes to '
            'its fail-safe torque',
            's',
            0.001,
            10.0,
        ),
        ParamSpec(
            'failsafe',
            failsafe,
            "fail-safe torque source: 'demand' (the driver's braking demand, as a "
            "brake whose WSP valves lose power) or 'fixed' (failsafe_torque)",
            choices=('demand', 'fixed'),
        ),
        ParamSpec(
            'failsafe_torque', 0.0, 'fail-safe torque with failsafe = fixed', 'N m', 0.0, 1e6
        ),
        _skew(),
        _lockstep(),
    ]


def _loop(
    prefix: str, K_R: float, T_V: float, T: float, T_I: float, schedule: str, what: str,
    T_F: float = 0.0,
) -> list[ParamSpec]:
    return [
        ParamSpec(
            f'{prefix}.K_R',
            K_R,
            f'{what}: lead compensator gain K_R, eq. (54) (at v_ref if scheduled)',
            'N m per unit error',
            1.0,
            1e7,
        ),
        ParamSpec(
            f'{prefix}.T_V',
            T_V,
            f'{what}: lead time constant T_V, eq. (54); must be > T',
            's',
            1e-4,
            10.0,
        ),
        ParamSpec(
            f'{prefix}.T',
            T,
            f'{what}: lag time constant T, eq. (54); 0 < T < T_V',
            's',
            1e-4,
            10.0,
        ),
        ParamSpec(
            f'{prefix}.T_I',
            T_I,
            f"{what}: integral time (0 = lead only, the paper's structure)",
            's',
            0.0,
            100.0,
        ),
        ParamSpec(
            f'{prefix}.T_F',
            T_F,
            f'{what}: measurement filter, time constant of each of its two first-order sections '
            '(0 = none, the paper); against sensor noise through the lead',
            's',
            0.0,
            1.0,
        ),
        ParamSpec(
            f'{prefix}.schedule',
            schedule,
            f"{what}: gain schedule: 'none' or 'speed' (K_R v / v_ref)",
            choices=('none', 'speed'),
        ),
        ParamSpec(
            f'{prefix}.v_ref',
            10.0,
            f'{what}: speed at which K_R applies when scheduled',
            'm/s',
            0.1,
            100.0,
        ),
        ParamSpec(
            f'{prefix}.v_sched_min',
            0.5,
            f'{what}: lowest speed used by the schedule',
            'm/s',
            0.01,
            100.0,
        ),
        ParamSpec(
            f'{prefix}.v_sched_max',
            150.0,
            f'{what}: highest speed used by the schedule (150 = none): above it the gain stays, '
            "so the sensor's noise through the lead does not grow with speed",
            'm/s',
            0.01,
            150.0,
        ),
        ParamSpec(
            f'{prefix}.v_sched_low',
            0.0,
            f'{what}: below this speed the scheduled gain falls with v^2 instead of v (0 = '
            "none): the wheel-speed encoder's reading comes once a tooth there",
            'm/s',
            0.0,
            100.0,
        ),
        ParamSpec(
            f'{prefix}.v_filter_low',
            0.0,
            f"{what}: below this speed the measurement filter's time constant grows with 1/v "
            "(0 = none), as the encoder's teeth's spacing in time",
            'm/s',
            0.0,
            100.0,
        ),
    ]


NODE_PARAMS: dict[str, list[ParamSpec]] = {
    'plant': [
        _rate(),
        ParamSpec('vehicle.M', 30000.0, 'vehicle mass M, eq. (1)', 'kg', 100.0, 1e6),
        ParamSpec('vehicle.n', 4, 'number of SDBMs n of the vehicle, eq. (1)', '', 1, 64),
        ParamSpec('vehicle.R', 0.46, 'nominal wheel radius R, eq. (2)', 'm', 0.1, 2.0),
        ParamSpec('vehicle.lam', 1.1, 'rotation factor lambda, eq. (9); > 1', '', 1.0001, 5.0),
        ParamSpec('vehicle.k', 1.0, 'normal-force factor k, eq. (2)', '', 0.1, 3.0),
        ParamSpec(
            'vehicle.v_reg', 0.01, 'creepage regularisation speed near v = 0', 'm/s', 1e-4, 1.0
        ),
        ParamSpec(
            'creep.mu0',
            0.1,
            'Polach mu0: friction at zero creep velocity, eq. (13)',
            '',
            0.001,
            2.0,
        ),
        ParamSpec('creep.A', 0.4, 'Polach A = mu_inf/mu0, eq. (14)', '', 0.0, 1.0),
        ParamSpec(
            'creep.B',
            0.6,
            'Polach B: friction decrease with creep velocity, eq. (13)',
            's/m',
            0.0,
            20.0,
        ),
        ParamSpec('creep.KA', 250.0, 'Polach K_A, eq. (12)', '', 0.1, 1e5),
        ParamSpec('creep.KS', 100.0, 'Polach K_S, eq. (12)', '', 0.1, 1e5),
        ParamSpec('initial_v', 0.0, 'initial vehicle speed (wheel rolling)', 'm/s', 0.0, 150.0),
        ParamSpec(
            'track',
            '',
            "rail conditions along the line: a track name or file (config/tracks/); '' = the "
            'creep set above everywhere',
            read_only=True,
        ),
        ParamSpec(
            'position_offset',
            0.0,
            "this wheel's distance behind the vehicle's front (with a track: a trailing wheel "
            'meets a patch later)',
            'm',
            0.0,
            1000.0,
            read_only=True,
        ),
        ParamSpec(
            'publish_clock',
            False,
            "simulated time: the plant is the clock (the lockstep's master) and publishes /clock",
            read_only=True,
        ),
        ParamSpec(
            'wait_for_recorder',
            False,
            'with publish_clock: start the clock only once a node named '
            "'recorder' subscribes to every topic of the SDBM (so a bag holds the run from t = 0)",
            read_only=True,
        ),
        ParamSpec(
            'real_time_factor',
            1.0,
            'simulated seconds per wall second when publishing /clock (0 = as fast as possible)',
            '',
            0.0,
            1000.0,
            read_only=True,
        ),
        ParamSpec(
            'torque_max',
            1e5,
            'torques above this are rejected as implausible (the last good one is kept)',
            'N m',
            1.0,
            1e7,
        ),
        ParamSpec(
            'torque_timeout',
            0.05,
            'watchdog: without torques for this long the plant reports it '
            '(and keeps the last ones)',
            's',
            0.001,
            10.0,
        ),
        _skew(),
    ],
    'brake': _actuator('brake', 0.07, 8000.0, 'demand', 'hydraulic brake T_Brake'),
    'drive': _actuator('drive', 0.008, 6000.0, 'fixed', 'SR drive T_Drive'),
    'controller': [
        _rate(),
        ParamSpec(
            's_ref', 0.3, 'creepage reference s_R for wheelslide protection (with s_seek.enabled: '
            'the highest reference the seeking may choose)', '', 0.01, 0.99
        ),
        ParamSpec(
            'v_s_ref',
            -3.0,
            'creep velocity reference v_s,R for wheelskid protection (< 0; with '
            'v_s_seek.enabled: |v_s_ref| is the highest |v_s,R| the seeking may choose)',
            'm/s',
            -50.0,
            -0.01,
        ),
        ParamSpec(
            'v_cutoff',
            3.0 / 3.6,
            'below this speed braking gets the full demand (UIC 541-05: 3 km/h); a wheel in '
            'slide protection only while the train slows by 0.1 m/s^2, else below half of it',
            'm/s',
            0.0,
            10.0,
        ),
        ParamSpec('v_cutoff_hyst', 0.5 / 3.6, 'hysteresis of the cut-off speed', 'm/s', 0.0, 5.0),
        ParamSpec(
            'speed_source',
            'plant',
            "what the loop measures: 'plant' = the simulator's true vehicle speed and creep (the "
            "paper), 'estimate' = the estimator's reference speed and the creep from the measured "
            'wheel speed (estimate/velocity, estimate/creep: a real WSP)',
            choices=('plant', 'estimate'),
            read_only=True,
        ),
        ParamSpec(
            'stale_timeout',
            0.05,
            'watchdog: measurements older than this select the fault mode '
            '(full brake demand, no drive)',
            's',
            0.001,
            10.0,
        ),
        ParamSpec(
            'demand_timeout',
            0.1,
            'watchdog: without a valid demand for this long the controller brakes '
            'with the last braking demand (at least failsafe_brake)',
            's',
            0.001,
            10.0,
        ),
        ParamSpec(
            'failsafe_brake',
            4000.0,
            'brake torque when the demand is lost and none was braking',
            'N m',
            0.0,
            1e6,
        ),
        ParamSpec(
            'v_max',
            150.0,
            'measured speeds beyond this (creep velocities beyond twice it) are implausible: '
            'rejected; none valid for stale_timeout is a fault',
            'm/s',
            1.0,
            1000.0,
        ),
        ParamSpec(
            'demand_max',
            50000.0,
            'demands beyond +-this are implausible: rejected; none valid for demand_timeout '
            'is a fault (fail-safe brake)',
            'N m',
            1.0,
            1e7,
        ),
        ParamSpec(
            'max_vent_time',
            7.0,
            'longest continuous brake release (reference below vent_fraction of the '
            'demand) before the full demand is given until the driver releases',
            's',
            0.1,
            600.0,
        ),
        ParamSpec(
            'vent_fraction',
            0.2,
            'the brake counts as vented below this share of the braking demand',
            '',
            0.01,
            0.99,
        ),
        ParamSpec(
            'slide_fraction',
            0.5,
            'release supervision: the wheel slides while its creepage exceeds this share of the '
            'active reference; venting while it does not is timed against max_vent_time',
            '',
            0.01,
            0.99,
        ),
        ParamSpec(
            'check_period',
            0.0,
            'reference-speed check with measured speeds: every this long in slide protection the '
            'brake is released for check_time so the wheel rolls up to the vehicle speed and the '
            'estimator sees it (0 = off; a vehicle launch with the estimator sets 6 s; below '
            f'{SOFT_RETURN_V:g} m/s the brake returns on a ramp)',
            's',
            0.0,
            600.0,
        ),
        ParamSpec(
            'check_time',
            0.45,
            'reference-speed check: how long the brake is released',
            's',
            0.01,
            10.0,
        ),
        ParamSpec(
            'held_band',
            0.1,
            'release supervision: venting also counts while the creepage stays more than this '
            'above the active reference (the venting does not bring the wheel back)',
            '',
            0.001,
            0.99,
        ),
        ParamSpec(
            'ref_rate',
            0.1,
            'fastest change of the active creepage reference (runtime changes, seeking)',
            '1/s',
            0.001,
            100.0,
        ),
        ParamSpec(
            'v_s_ref_rate',
            5.0,
            'fastest change of the active creep-velocity reference',
            'm/s^2',
            0.001,
            1000.0,
        ),
        ParamSpec(
            'brake_apply_rate',
            0.0,
            'fastest rise of the brake reference while slide protection limits it, within '
            "brake_apply_window (the valve's wear; release is never slowed); 0 = none",
            'N m/s',
            0.0,
            1.0e7,
        ),
        ParamSpec(
            'brake_apply_window',
            1.0,
            'brake_apply_rate applies in the first this many seconds of each episode of slide '
            f'protection (the catch) and below {APPLY_BELOW_V:g} m/s (the encoder teeth samples '
            'apart); '
            '0 = throughout (README: what 30000 N m/s gains and costs, measured)',
            's',
            0.0,
            3600.0,
        ),
        ParamSpec(
            'wheel.I_C',
            VehicleParams().I_C,
            "the SDBM's moment of inertia I_C, eq. (9), for the creep-force estimate "
            "(the plant's vehicle: (lam - 1) M R^2 / n)",
            'kg m^2',
            0.01,
            1e5,
        ),
        ParamSpec(
            'wheel.load',
            VehicleParams().creep_torque_gain,
            'the wheel torque per unit creep-force coefficient, R k M g / n, eq. (2), for the '
            'creep-force estimate',
            'N m',
            1.0,
            1e7,
        ),
        *_seek('s_seek', SeekParams(), 'adhesion-seeking creepage reference (braking)', '',
               '1/s'),
        *_seek('v_s_seek', DRIVE_SEEK, 'adhesion-seeking creep-velocity reference |v_s,R| '
               '(driving)', 'm/s', 'm/s^2'),
        _skew(),
        _lockstep(),
        *_loop(
            'wsp', 62000.0, 0.13, 0.0065, 0.5, 'speed', 'wheelslide protection (creepage loop)',
            T_F=0.0075,
        ),
        *_loop(
            'wkp', 9100.0, 0.021, 0.005, 0.5, 'none', 'wheelskid protection (creep-velocity loop)'
        ),
    ],
    'recorder': [
        ParamSpec(
            'output', '', 'bag directory to write (must not exist or be empty)', read_only=True
        ),
        ParamSpec(
            'topics', [], 'record only these topics (exact names; empty = all)', read_only=True
        ),
        ParamSpec(
            'regex',
            '',
            'record only topics matching this regular expression (empty = all)',
            read_only=True,
        ),
        ParamSpec(
            'discovery_period',
            0.2,
            'how often to look for new topics',
            's',
            0.01,
            10.0,
            read_only=True,
        ),
        ParamSpec(
            'flush_period',
            0.5,
            'write buffered messages to disk at least this often (SIGKILL loses at most this)',
            's',
            0.01,
            10.0,
            read_only=True,
        ),
        ParamSpec(
            'split_duration',
            0.0,
            'start a new file after this long (0 = never)',
            's',
            0.0,
            1e6,
            read_only=True,
        ),
        ParamSpec(
            'split_size_mib',
            0.0,
            'start a new file after this size (0 = never)',
            'MiB',
            0.0,
            1e6,
            read_only=True,
        ),
        ParamSpec(
            'compression',
            'none',
            'MCAP chunk compression',
            choices=('none', 'zstd', 'lz4'),
            read_only=True,
        ),
        ParamSpec(
            'log_time',
            'receive',
            "the bag's timeline (MCAP log time): 'receive' = the wall clock at "
            "reception (as ros2 bag record); 'stamp' = the messages' own stamps, so a "
            'simulated-time run '
            'shows its simulated clock in Foxglove or PlotJuggler (unstamped messages get the '
            'latest '
            'stamp seen in their namespace)',
            choices=('receive', 'stamp'),
            read_only=True,
        ),
    ],
    'driver': [
        _rate(),
        ParamSpec(
            'scenario', 'fig6', 'scenario name (shipped) or scenario YAML file', read_only=True
        ),
        ParamSpec(
            'plant',
            'plant',
            "the node that simulates this SDBM's wheel (its parameters hold the rail condition): "
            "'plant' in the SDBM's namespace, '/vehicle/vehicle' for a whole vehicle",
            read_only=True,
        ),
        ParamSpec(
            'start_delay',
            1.0,
            'wall time: wait this long after the graph is connected before t = 0 (the '
            'endpoints of a new graph keep matching for a while; a scenario that starts at once '
            'can meet '
            "the start-up's late samples, which the watchdogs answer with the fail-safe brake)",
            's',
            0.0,
            60.0,
            read_only=True,
        ),
        _skew(),
        _lockstep(),
    ],
}


#: the plant's parameters that describe the simulated vehicle: the vehicle simulator and the
#: estimator take them from the plant's section, so one file describes one vehicle
VEHICLE_SHARED = tuple(
    p.name
    for p in NODE_PARAMS['plant']
    if p.name.startswith(('vehicle.', 'creep.'))
    or p.name in ('rate_hz', 'torque_max', 'torque_timeout')
)


def _plant_spec(name: str) -> ParamSpec:
    return next(p for p in NODE_PARAMS['plant'] if p.name == name)


def _sdbms() -> ParamSpec:
    return ParamSpec(
        'sdbms',
        4,
        'SDBMs of the vehicle; they are the namespaces /sdbm1 ... /sdbmN (as sdbm launch names '
        'them); equals vehicle.n',
        '',
        1,
        64,
        read_only=True,
    )


NODE_PARAMS['vehicle'] = [
    p for p in NODE_PARAMS['plant'] if p.name not in ('position_offset',)
] + [
    _sdbms(),
    ParamSpec(
        'wheel_positions',
        [0.0],
        "each SDBM's distance behind the vehicle's front, SDBM 1 first (cycled when shorter)",
        'm',
        read_only=True,
    ),
    ParamSpec(
        'sensors.encoder.pulses_per_rev',
        100,
        'wheel-speed encoder: teeth per revolution (0 = an ideal sensor)',
        '',
        0,
        100000,
        read_only=True,
    ),
    ParamSpec(
        'sensors.encoder.window',
        1,
        'wheel-speed encoder: samples whose edges make one speed reading',
        '',
        1,
        1000,
        read_only=True,
    ),
    ParamSpec(
        'sensors.encoder.timer_us',
        1.0,
        'wheel-speed encoder: resolution of the edge timer',
        'us',
        0.0,
        1000.0,
        read_only=True,
    ),
    ParamSpec(
        'sensors.encoder.noise',
        0.005,
        'wheel-speed encoder: Gaussian noise',
        'rad/s',
        0.0,
        100.0,
        read_only=True,
    ),
    ParamSpec(
        'sensors.encoder.delay',
        1,
        'wheel-speed encoder: transport delay',
        'samples',
        0,
        100,
        read_only=True,
    ),
    ParamSpec('sensors.radar.enabled', False, 'a Doppler ground-speed radar', read_only=True),
    ParamSpec(
        'sensors.radar.noise', 0.05, 'radar: Gaussian noise', 'm/s', 0.0, 10.0, read_only=True
    ),
    ParamSpec(
        'sensors.radar.scale_error', 0.0, 'radar: scale error', '', -0.5, 0.5, read_only=True
    ),
    ParamSpec(
        'sensors.radar.dropout_rate',
        0.2,
        'radar: dropouts per second (each starts at random)',
        '1/s',
        0.0,
        100.0,
        read_only=True,
    ),
    ParamSpec(
        'sensors.radar.dropout_s',
        0.5,
        'radar: length of a dropout',
        's',
        0.0,
        60.0,
        read_only=True,
    ),
    ParamSpec(
        'sensors.seed',
        1,
        'seed of the sensor noise (a run is reproducible)',
        '',
        0,
        1000000,
        read_only=True,
    ),
]

NODE_PARAMS['estimator'] = [
    _rate(),
    _sdbms(),
    *(_plant_spec(n) for n in ('vehicle.M', 'vehicle.n', 'vehicle.R', 'vehicle.lam', 'vehicle.k')),
    ParamSpec(
        'estimator.decel_max',
        2.5,
        'the reference speed falls by at most this (above what the vehicle can brake)',
        'm/s^2',
        0.1,
        20.0,
    ),
    ParamSpec(
        'estimator.accel_max',
        1.5,
        'the reference speed rises by at most this',
        'm/s^2',
        0.1,
        20.0,
    ),
    ParamSpec(
        'estimator.radar_gain',
        5.0,
        'complementary correction towards the radar when it has a sample (0 = ignore it)',
        '1/s',
        0.0,
        1000.0,
    ),
    ParamSpec(
        'estimator.v_reg', 0.01, 'creepage regularisation speed near v = 0', 'm/s', 1e-4, 1.0
    ),
    ParamSpec(
        'estimator.free_torque', 50.0,
        'a wheel whose brake and drive torque are both below this is free (rolls at the '
        "vehicle's speed: the reference-speed check's wheel)", 'N m', 0.0, 5000.0,
    ),
    ParamSpec(
        'estimator.free_time', 0.05,
        'a free wheel corrects the estimate once it has been free this long', 's', 0.005, 5.0,
    ),
    ParamSpec(
        'estimator.free_gain', 20.0,
        "a free wheel's pull on the estimate, from both sides (0 = off)", '1/s', 0.0, 1000.0,
    ),
    ParamSpec(
        'estimator.free_rate', 0.5,
        'a free wheel pulls only while its speed falls no faster than this below the '
        "prediction's rate (braking; rises, when driving): a wheel still falling does not roll",
        'm/s^2', 0.0, 100.0,
    ),
    ParamSpec(
        'estimator.free_rise', 0.1,
        "... and rises no faster than this above the prediction's rate (braking; falls, when "
        'driving): a released wheel that the rail still pushes up slides',
        'm/s^2', 0.0, 100.0,
    ),
    ParamSpec(
        'estimator.bias_gain', 0.5,
        "share of the prediction's measured error taken into the learned acceleration offset "
        '(gradient, mass error) per correction (the first one that says at least 5 per mille: '
        'all of it, up to 20 per mille)', '', 0.0, 1.0,
    ),
    ParamSpec(
        'estimator.bias_gap', 0.5,
        'corrections closer than this to the previous ones teach the offset nothing (rolling '
        "wheels and their sensors' noise)", 's', 0.005, 60.0,
    ),
    ParamSpec(
        'estimator.bias_max', 0.5,
        'bound of the learned acceleration offset (0 = no learning; 0.2 m/s^2 is a 20 per '
        'mille gradient)', 'm/s^2', 0.0, 5.0,
    ),
    ParamSpec(
        'estimator.v_resolved', 1.0,
        'driving: while every wheel reads below this (a start from standstill, where the '
        "encoders' teeth are samples apart and their speeds lag the train) the prediction "
        'alone carries the reference speed, up to it',
        'm/s', 0.01, 5.0,
    ),
    ParamSpec(
        'estimator.corr_tau', 0.15,
        'the published reference speed follows the prediction at once and each correction '
        '(a wheel faster than the estimate when braking, a free wheel, the radar) through a '
        'first-order lag of this time constant (0 = at once): the lead turned a correction '
        'of every wheel at once into brake-reference steps',
        's', 0.0, 2.0,
    ),
    ParamSpec(
        'radar',
        False,
        'the vehicle has a radar (/vehicle/vehicle/sensor/radar): take it in (with lockstep: '
        'wait for its sample of every tick)',
        read_only=True,
    ),
    ParamSpec(
        'stale_timeout',
        0.05,
        'watchdog: wheel speeds older than this are reported (the controllers then see no '
        'estimate and brake in fault mode)',
        's',
        0.001,
        10.0,
    ),
    _skew(),
    _lockstep(),
]


def defaults(node: str) -> dict[str, Any]:
    """Return a node's parameters at their defaults."""
    return {p.name: p.default for p in NODE_PARAMS[node]}


def flatten(d: Mapping, prefix: str = '') -> dict[str, Any]:
    """Flatten nested mappings into dotted names (wsp: {K_R: ..} -> wsp.K_R)."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f'{prefix}{k}'
        if isinstance(v, Mapping):
            out.update(flatten(v, key + '.'))
        else:
            out[key] = v
    return out


def did_you_mean(name: str, candidates) -> str:
    """Return '; did you mean X?' for the names of ``candidates`` close to ``name``, else ''."""
    import difflib

    close = difflib.get_close_matches(name, list(candidates), n=3, cutoff=0.6)
    return f'; did you mean {" or ".join(repr(c) for c in close)}?' if close else ''


def unknown_overrides(given, known) -> list[str]:
    """
    Return the parameter names ``given`` (params file, ``-p``) that are not ``known``: typos.

    rclpy keeps an undeclared override without a word; its own ``qos_overrides.*`` are not
    declared as parameters.
    """
    known = set(known)
    return sorted(n for n in given if n not in known and not n.startswith('qos_overrides.'))


def node_values(node: str, overrides: Mapping[str, Any], *, where: str) -> dict[str, Any]:
    """Defaults of ``node`` updated with (flat) overrides, each checked against its spec."""
    specs = {p.name: p for p in NODE_PARAMS[node]}
    vals = defaults(node)
    for k, v in overrides.items():
        if k == 'use_sim_time':
            continue
        if k not in specs:
            raise ConfigError(
                f'{where}: {node} has no parameter {k!r}; known: {", ".join(sorted(specs))}'
            )
        vals[k] = specs[k].check(v, where)
    return vals


def _raw_sections(path: str | Path) -> dict[str, dict]:
    from .config import load_yaml

    data = load_yaml(path)
    if not isinstance(data, Mapping):
        raise ConfigError(f'{path}: expected a ROS 2 parameter file (node: ros__parameters: ...)')
    raw: dict[str, dict] = {}
    for sect, body in data.items():
        node = str(sect).rstrip('/').split('/')[-1]
        if not isinstance(body, Mapping) or 'ros__parameters' not in body:
            raise ConfigError(f"{path}: section {sect!r} needs a 'ros__parameters' mapping")
        if node not in NODE_PARAMS:
            raise ConfigError(
                f'{path}: section {sect!r} is for an unknown node {node!r}; nodes: '
                f'{", ".join(NODE_PARAMS)}'
            )
        raw.setdefault(node, {}).update(flatten(body['ros__parameters']))
    return raw


def read_params_file(path: str | Path) -> dict[str, dict[str, Any]]:
    """
    Read a ROS 2 parameter YAML file -> {node: checked flat values}.

    Sections ``/**/node``, ``node``, ``/ns/node`` are all mapped by the node's
    base name; later sections override earlier ones (as rcl does for ``/**``).
    """
    return read_params_files([path])


def read_params_files(paths) -> dict[str, dict[str, Any]]:
    """Several parameter files applied in order (later ones win), checked value by value."""
    raw: dict[str, dict] = {}
    for path in paths:
        for node, vals in _raw_sections(path).items():
            raw.setdefault(node, {}).update(vals)
    where = ', '.join(str(p) for p in paths)
    return {
        node: node_values(node, raw.get(node, {}), where=f'{where}: {node}')
        for node in NODE_PARAMS
    }


def check_node_configs(vals: Mapping[str, Mapping[str, Any]]) -> None:
    """Run every node's builder, so cross-parameter rules fail before any node starts."""
    vehicle_from(vals['plant'])
    creep_from(vals['plant'])
    actuator_from(vals['brake'], where='brake')
    actuator_from(vals['drive'], where='drive')
    controller_from(vals['controller'])


# ------------------------------------------------------------------ builders
def _sub(vals: Mapping[str, Any], prefix: str) -> dict[str, Any]:
    n = len(prefix) + 1
    return {k[n:]: v for k, v in vals.items() if k.startswith(prefix + '.')}


def vehicle_from(vals: Mapping[str, Any]) -> VehicleParams:
    """Build the VehicleParams from flat plant parameter values."""
    return VehicleParams.from_mapping(_sub(vals, 'vehicle'), where='vehicle')


def creep_from(vals: Mapping[str, Any]) -> PolachParams:
    """Build the PolachParams from flat plant parameter values."""
    return PolachParams.from_mapping(_sub(vals, 'creep'), where='creep')


def estimator_from(vals: Mapping[str, Any]):
    """Build the EstimatorParams from flat estimator parameter values."""
    from .estimator import EstimatorParams

    return EstimatorParams(**_sub(vals, 'estimator'))


def sensors_from(vals: Mapping[str, Any], Ts: float):
    """Build the vehicle's Sensors from flat vehicle-simulator parameter values."""
    from .sensors import EncoderParams, RadarParams, Sensors

    return Sensors(
        encoder=EncoderParams(**_sub(vals, 'sensors.encoder')),
        radar=RadarParams(**_sub(vals, 'sensors.radar')),
        seed=int(vals['sensors.seed']),
    )


def actuator_from(vals: Mapping[str, Any], *, where: str) -> ActuatorParams:
    """Build the ActuatorParams of the brake or the drive from flat values."""
    return ActuatorParams.from_mapping(
        {k: vals[k] for k in ('tau', 'T_max', 'rate_limit')}, where=where
    )


def controller_from(vals: Mapping[str, Any]) -> ControllerParams:
    """Build the ControllerParams from flat controller parameter values."""
    try:
        return ControllerParams(
            wsp=LoopParams.from_mapping(_sub(vals, 'wsp'), where='wsp'),
            wkp=LoopParams.from_mapping(_sub(vals, 'wkp'), where='wkp'),
            s_ref=vals['s_ref'],
            v_s_ref=vals['v_s_ref'],
            v_cutoff=vals['v_cutoff'],
            v_cutoff_hyst=vals['v_cutoff_hyst'],
            rate_hz=vals['rate_hz'],
            seek_b=SeekParams(**_sub(vals, 's_seek')) if 's_seek.enabled' in vals
            else SeekParams(enabled=False),
            seek_d=SeekParams(**_sub(vals, 'v_s_seek')) if 'v_s_seek.enabled' in vals
            else SeekParams(**{**DRIVE_SEEK.as_dict(), 'enabled': False}),
            **{
                k: vals[k]
                for k in (
                    'failsafe_brake',
                    'v_max',
                    'demand_max',
                    'max_vent_time',
                    'vent_fraction',
                    'slide_fraction',
                    'held_band',
                    'check_period',
                    'check_time',
                    'ref_rate',
                    'v_s_ref_rate',
                    'brake_apply_rate',
                    'brake_apply_window',
                )
                if k in vals
            },
            **({'wheel_inertia': vals['wheel.I_C']} if 'wheel.I_C' in vals else {}),
            **({'wheel_load': vals['wheel.load']} if 'wheel.load' in vals else {}),
        )
    except ConfigError:
        raise
    except (TypeError, KeyError) as exc:
        raise ConfigError(f'controller: {exc}') from None


def markdown() -> str:
    """
    Docs/parameters.md: every node's parameters from the table.

    (a test compares the file with this).
    """
    out = [
        '# sdbm_ros node parameters',
        '',
        'Generated from `sdbm_ros/core/param_specs.py` (the table the nodes declare from and the '
        'offline',
        'tools read); a test checks that this page matches it. Set them in a ROS 2 parameter file',
        '(`/**/node: ros__parameters:`, floats written as floats) or at runtime with',
        '`sdbm param set /sdbm1/<node> <name> <value>`; read-only ones only at start-up.',
        '',
    ]
    for node, specs in NODE_PARAMS.items():
        out += [
            f'## `{node}`',
            '',
            '| parameter | type | default | unit | range | description |',
            '|---|---|---|---|---|---|',
        ]
        for sp in specs:
            rng = '' if sp.lo is None and sp.hi is None else f'[{sp.lo:g}, {sp.hi:g}]'
            if sp.choices:
                rng = ', '.join(map(str, sp.choices))
            default = (
                f'{sp.default:g}'
                if isinstance(sp.default, float)
                else repr(sp.default)
                if isinstance(sp.default, str)
                else str(sp.default)
            )
            ro = ' (read-only)' if sp.read_only else ''
            out.append(
                f'| `{sp.name}` | {sp.type.__name__} | {default} | {sp.unit} | {rng} | '
                f'{sp.description}{ro} |'
            )
        out.append('')
    return '\n'.join(out)
