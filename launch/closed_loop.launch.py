"""The closed loop on a ROS 2 Jazzy machine: gear_sim (plant, actuator, IMU) and shimmy_damper.

    ros2 launch shimmy_ros closed_loop.launch.py                      # real time, 1 kHz
    ros2 launch shimmy_ros closed_loop.launch.py gain:=2.0 speed:=20.0
    ros2 launch shimmy_ros closed_loop.launch.py lockstep:=true duration:=10.0

Two processes in the namespace ``/hil``: the plant publishes ``sensors/imu`` (yaw-rate gyro)
and takes ``actuator/command`` (the moment about the strut axis); the damper answers every
IMU sample with M_a = -K psi_dot. With ``lockstep:=true`` the plant runs as fast as possible
and waits for each command: a deterministic co-simulation (the same run every time).
``shimmy_stability --damper-gain K --loop-delay S`` gives the onset to expect (the loop
delay of this pair is half the IMU sample interval plus the IMU latency); the plant is
given the damper's gain too, so that its diagnostics (critical velocity, verdict) are
those of the closed loop.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    arguments = [
        DeclareLaunchArgument('gain', default_value='10.0',
                              description='damper gain K, N m s/rad'),
        DeclareLaunchArgument('speed', default_value='25.0',
                              description='forward speed, m/s (open loop unstable above '
                                          '16.9 m/s with the shipped gear)'),
        DeclareLaunchArgument('rate', default_value='1000.0',
                              description='publish and IMU rate, Hz'),
        DeclareLaunchArgument('lockstep', default_value='false',
                              description='deterministic co-simulation, as fast as possible'),
        DeclareLaunchArgument('duration', default_value='0.0',
                              description='simulated seconds, then the plant exits (0: run on)'),
    ]
    plant = Node(
        package='shimmy_ros', executable='gear_sim', name='gear_sim', namespace='hil',
        output='screen',
        parameters=[{
            'publish_rate_hz': LaunchConfiguration('rate'),
            'velocity.constant_m_s': LaunchConfiguration('speed'),
            'duration_s': LaunchConfiguration('duration'),
            'as_fast_as_possible': LaunchConfiguration('lockstep'),
            'actuator.enabled': True,
            'actuator.controller_gain_nm_s_per_rad': LaunchConfiguration('gain'),
            'actuator.lockstep': LaunchConfiguration('lockstep'),
            'actuator.command_answers': 'imu',
            'actuator.max_torque_nm': 50.0,
            'actuator.timeout_s': 0.05,
            'sensors.imu.enabled': True,
            'sensors.imu.rate_hz': LaunchConfiguration('rate'),
            'sensors.seed': 1,
        }])
    damper = Node(
        package='shimmy_ros', executable='shimmy_damper', name='shimmy_damper',
        namespace='hil', output='screen',
        parameters=[{
            'gain_nm_s_per_rad': LaunchConfiguration('gain'),
            'torque_limit_nm': 50.0,
            'input_topic': 'sensors/imu',
            'input_type': 'imu',
            'command_topic': 'actuator/command',
            'exit_with_plant': True,
        }])
    # the pair ends with the plant's run (duration:=...): the damper leaves when its input
    # topic has lost its publisher, and the plant's exit shuts the launch down
    end = RegisterEventHandler(OnProcessExit(
        target_action=plant,
        on_exit=[EmitEvent(event=Shutdown(reason='gear_sim ended its run'))]))
    return LaunchDescription(arguments + [plant, damper, end])
