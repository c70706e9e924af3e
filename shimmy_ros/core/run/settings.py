"""The settings of a gear run, as the node's ROS parameters name them (no ROS here).

The ROS layer declares them (:mod:`shimmy_ros.ros.node_params`); offline runs and replays
use the same names and defaults, so every run file's metadata has one shape.
"""

import dataclasses
import math
from typing import Any, Dict, Optional, Tuple


@dataclasses.dataclass(frozen=True)
class NodeParam:
    """One declared parameter."""

    name: str
    default: Any
    description: str
    read_only: bool = True
    limits: Optional[Tuple[float, float]] = None
    choices: Optional[Tuple[str, ...]] = None


NODE_PARAMS = [
    NodeParam('gear_file', '', 'gear parameter YAML; empty: the shipped light-aircraft set'),
    NodeParam('publish_rate_hz', 200.0, 'rate of gear_states / tire_wrench, Hz',
              limits=(1.0, 1000.0)),
    NodeParam('model_step_s', 0.001, 'fixed RK4 step, s; the publish period must be a '
              'whole number of steps', limits=(1e-4, 0.01)),
    NodeParam('as_fast_as_possible', False, 'batch mode: run faster than real time and '
              'publish /clock (ignored when use_sim_time is true)'),
    NodeParam('publish_clock', False, 'publish /clock in real-time mode too'),
    NodeParam('wait_for_subscribers', 0, 'as fast as possible: start once gear_states has this '
              'many subscribers, and pace the run by their acknowledgements (so a batch '
              'consumer misses nothing)', limits=(0, 100)),
    NodeParam('duration_s', 0.0, 'end the run after this much simulated time, s (0: never); '
              'a run with a duration (a batch run) ends with exit status 1 if it diverges',
              limits=(0.0, 1e7)),
    NodeParam('max_catch_up_s', 1.0, 'a backlog up to this long (a late node, a forward '
              '/clock jump) is caught up period by period; a longer one is skipped, counted '
              'and logged, s', limits=(0.001, 60.0)),
    NodeParam('real_time_factor_tolerance', 0.05, 'diagnostics warn when the real-time '
              'factor of a report window is off by more than this (at least two periods of '
              'the window)', read_only=False, limits=(0.0001, 1.0)),
    NodeParam('velocity_source', 'constant', "the node's own speed until a velocity message "
              "arrives: 'constant' or 'ramp' (setting it drops the external speed)",
              read_only=False, choices=('constant', 'ramp')),
    NodeParam('velocity.constant_m_s', 15.0, 'constant forward speed, m/s', read_only=False,
              limits=(0.0, 150.0)),
    NodeParam('velocity.ramp_start_m_s', 0.0, 'take-off roll: start speed, m/s',
              read_only=False, limits=(0.0, 150.0)),
    NodeParam('velocity.ramp_rate_m_s2', 1.0, 'take-off roll: acceleration, m/s^2',
              read_only=False, limits=(0.0, 20.0)),
    NodeParam('velocity.ramp_end_m_s', 30.0, 'take-off roll: final speed, m/s',
              read_only=False, limits=(0.0, 150.0)),
    NodeParam('velocity_timeout_s', 0.5, 'an external velocity older than this is stale: '
              'it is held, and diagnostics warn', read_only=False, limits=(0.001, 3600.0)),
    NodeParam('max_input_speed_m_s', 150.0, 'velocity messages above this are rejected, m/s',
              read_only=False, limits=(1.0, 1000.0)),
    NodeParam('initial_disturbance_rad', 0.001, 'shimmy-angle disturbance at start (paper: '
              '0.001 rad)', limits=(-0.5, 0.5)),
    NodeParam('disturbance_rad', 0.001, 'shimmy-angle disturbance applied by ~/disturb, rad',
              read_only=False, limits=(-0.5, 0.5)),
    NodeParam('runway.kind', 'flat', 'built-in profile (a runway_profile message replaces it)',
              choices=('flat', 'bump', 'iso8608', 'csv')),
    NodeParam('runway.bump_height_m', 0.03, '1-cosine bump height, m', limits=(-1.0, 1.0)),
    NodeParam('runway.bump_length_m', 1.0, '1-cosine bump length, m', limits=(0.01, 1000.0)),
    NodeParam('runway.bump_start_m', 20.0, '1-cosine bump start distance, m',
              limits=(0.0, 1e6)),
    NodeParam('runway.iso_class', 'C', 'ISO 8608 roughness class A-H',
              choices=tuple('ABCDEFGH')),
    NodeParam('runway.seed', 1, 'ISO 8608 random seed', limits=(0, 2 ** 31 - 1)),
    NodeParam('runway.length_m', 5000.0, 'ISO 8608 profile length, m', limits=(1.0, 10000.0)),
    NodeParam('runway.csv_file', '', 'CSV profile (distance_m,elevation_m)'),
    NodeParam('runway.max_points', 200_000, 'runway_profile messages with more poses are '
              'rejected', read_only=False, limits=(2, 200_000)),
    NodeParam('scenario_file', '', 'fault scenario YAML (docs/faults.md): sensor, actuator '
              'and runway events triggered by time, speed or state, published on ~/events; '
              'empty: none'),
    NodeParam('record', True, 'record the run to MCAP from the start (~/record toggles it)'),
    NodeParam('record_dir', 'shimmy_runs', 'directory for run files (created if missing)'),
    NodeParam('record_flush_interval_s', 1.0, 'close a chunk and sync the file at least this '
              'often, s: the most a crash can lose', limits=(0.05, 60.0)),
    NodeParam('foxglove_port', 0, 'serve what the node publishes and records live on a '
              'Foxglove WebSocket server on 127.0.0.1 at this port (0: off)',
              limits=(0, 65535)),
    # the rig's interface (issue 10): an actuator on the strut axis, and sensors
    NodeParam('actuator.enabled', False, 'take moment commands about the strut axis on '
              'actuator/command (eq 8: M_a), publish actuator/applied'),
    NodeParam('actuator.max_torque_nm', 50.0, 'saturation of the applied moment, N m',
              limits=(1e-6, 1e6)),
    NodeParam('actuator.max_rate_nm_s', 1e5, 'slew-rate limit of the applied moment, N m/s',
              limits=(1e-6, 1e12)),
    NodeParam('actuator.timeout_s', 0.05, 'a command older than this (simulated time since it '
              'took effect) drops to zero moment, s', limits=(1e-4, 3600.0)),
    NodeParam('actuator.delay_steps', 0, 'transport delay of a command, whole model steps '
              '(it takes effect this many steps after the next period starts)',
              limits=(0, 10_000)),
    NodeParam('actuator.max_command_nm', 1e4, 'commands beyond this magnitude are rejected '
              '(commands between max_torque_nm and it are saturated), N m',
              limits=(1e-6, 1e9)),
    NodeParam('actuator.command_answers', 'imu', 'the published message whose stamp a '
              'command carries (header.stamp): loop latency is measured from it, and in '
              'lockstep the node waits for the answer to it',
              choices=('imu', 'yaw_encoder', 'gear_states')),
    NodeParam('actuator.controller_gain_nm_s_per_rad', 0.0, 'the velocity-feedback gain K '
              'of the controller closing the loop (shimmy_damper gain_nm_s_per_rad), N m '
              's/rad: with the actuator enabled and K > 0 the critical velocity and the verdict '
              'are those of the closed loop (its delay from the sensor and actuator settings); '
              '0: analysed open loop', read_only=False, limits=(0.0, 1e6)),
    NodeParam('actuator.lockstep', False, 'as fast as possible: after each period that '
              'publishes the message named by actuator.command_answers, wait for the command '
              'answering it: a deterministic co-simulation'),
    NodeParam('actuator.lockstep_timeout_s', 1.0, 'lockstep: wait at most this long (wall '
              'time) for a command, then go on without it (counted, logged, an event), s',
              limits=(0.001, 3600.0)),
    NodeParam('sensors.seed', 0, 'seed of the sensor noise (same seed: same noise, in every '
              'time mode)', limits=(0, 2 ** 31 - 1)),
    NodeParam('sensors.imu.enabled', False, 'publish sensors/imu: yaw-rate gyro and lateral '
              'acceleration at the axle'),
    NodeParam('sensors.imu.rate_hz', 200.0, 'IMU sample rate, Hz (must divide '
              'publish_rate_hz)', limits=(0.001, 1000.0)),
    NodeParam('sensors.imu.latency_s', 0.0, 'IMU latency from sample to message, s (whole '
              'publish periods)', limits=(0.0, 10.0)),
    NodeParam('sensors.imu.frame_id', 'nose_gear_imu', 'frame of the IMU messages (on the '
              'axle; x forward, y left, z along the strut axis)'),
    NodeParam('sensors.imu.gyro_noise_density_rad_s_sqrt_hz', 1e-4, 'gyro white-noise '
              'density, rad/s/sqrt(Hz)', limits=(0.0, 10.0)),
    NodeParam('sensors.imu.gyro_bias_rad_s', 0.0, 'gyro bias, rad/s', limits=(-10.0, 10.0)),
    NodeParam('sensors.imu.accel_noise_density_m_s2_sqrt_hz', 1e-3, 'accelerometer '
              'white-noise density, m/s^2/sqrt(Hz)', limits=(0.0, 100.0)),
    NodeParam('sensors.imu.accel_bias_m_s2', 0.0, 'accelerometer bias, m/s^2',
              limits=(-100.0, 100.0)),
    NodeParam('sensors.encoder.enabled', False, 'publish sensors/yaw_encoder: psi quantised '
              'to the encoder resolution'),
    NodeParam('sensors.encoder.rate_hz', 200.0, 'encoder sample rate, Hz (must divide '
              'publish_rate_hz)', limits=(0.001, 1000.0)),
    NodeParam('sensors.encoder.latency_s', 0.0, 'encoder latency from sample to message, s '
              '(whole publish periods)', limits=(0.0, 10.0)),
    NodeParam('sensors.encoder.resolution_rad', 2.0 * math.pi / 16384, 'one encoder count, '
              'rad (default: 14 bits a turn)', limits=(1e-9, 0.1)),
    NodeParam('tf.enabled', True, "publish and record /robot_description (the gear's URDF), "
              '/tf_static and /tf, as robot_state_publisher would from gear_states'),
    NodeParam('tf.rate_hz', 0.0, '/tf rate, Hz (0: every period; else rounded to a whole '
              'number of periods)', limits=(0.0, 1000.0)),
    NodeParam('markers.enabled', False, 'publish ~/markers (visualization_msgs/MarkerArray): '
              'lateral tire force arrow, contact-patch trace, runway profile (not recorded)'),
    NodeParam('markers.rate_hz', 20.0, 'markers rate, Hz (rounded to a whole number of '
              'periods)', limits=(0.1, 1000.0)),
    NodeParam('markers.force_scale_m_per_n', 1e-4, 'length of the tire force arrow per '
              'newton, m/N', limits=(1e-9, 1.0)),
    NodeParam('markers.trace_points', 500, 'points of the contact-patch trace kept',
              limits=(2, 100_000)),
]


def choices_of(name: str) -> Optional[Tuple[str, ...]]:
    """Allowed values of a string setting (None when free)."""
    for p in NODE_PARAMS:
        if p.name == name:
            return p.choices
    return None


def defaults() -> Dict[str, Any]:
    """{name: default} of every run setting."""
    return {p.name: p.default for p in NODE_PARAMS}
