"""The `ros2 run shimmy_ros gear_sim` contract after `colcon build` (checked without ros2cli).

`ros2 run PKG EXE` finds PKG in the ament index on AMENT_PREFIX_PATH and runs the executable
<prefix>/lib/PKG/EXE; `source install/setup.bash` is what puts the prefix there.
"""

import os
from pathlib import Path
import signal
import subprocess
import sys

from conftest import REPO
from rosutil import wait_for_output


def _bash(tmp_path, command, **kwargs):
    return subprocess.run(['bash', '-c', f'source install/setup.bash && {command}'],
                          cwd=tmp_path, capture_output=True, text=True, **kwargs)


def test_colcon_build_installs_an_executable_that_ros2_run_finds_and_starts(tmp_path):
    colcon = Path(sys.executable).with_name('colcon')
    build = subprocess.run([str(colcon), '--log-base', 'log', 'build', '--base-paths', str(REPO),
                            '--build-base', 'build', '--install-base', 'install'],
                           cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert build.returncode == 0, build.stdout + build.stderr
    found = _bash(tmp_path, f'{sys.executable} -c "from ament_index_python.packages import '
                            f'get_package_prefix; print(get_package_prefix(\'shimmy_ros\'))"',
                  timeout=60)
    prefix = Path(found.stdout.strip())
    assert prefix == tmp_path / 'install' / 'shimmy_ros', found.stderr
    exe = prefix / 'lib' / 'shimmy_ros' / 'gear_sim'
    assert exe.is_file() and os.access(exe, os.X_OK)
    assert (prefix / 'share' / 'shimmy_ros' / 'config' / 'light_aircraft_nose_gear.yaml').is_file()
    assert (prefix / 'share' / 'shimmy_ros' / 'launch' / 'closed_loop.launch.py').is_file()
    damper = prefix / 'lib' / 'shimmy_ros' / 'shimmy_damper'     # ros2 run shimmy_ros ...
    assert damper.is_file() and os.access(damper, os.X_OK)
    proc = subprocess.Popen(['bash', '-c', f'source install/setup.bash && exec {damper} '
                             '--ros-args -r __ns:=/colcon_contract'],
                            cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        assert 'shimmy damper M_a = -K r' in wait_for_output(proc, 'commands on')
        proc.send_signal(signal.SIGINT)
        assert proc.wait(30) == 0
    finally:
        if proc.poll() is None:
            proc.kill()

    proc = subprocess.Popen(['bash', '-c', f'source install/setup.bash && exec {exe} '
                             '--ros-args -r __ns:=/colcon_contract -p record:=false'],
                            cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        text = wait_for_output(proc, ' km/h')       # the critical velocity, when ready
        proc.send_signal(signal.SIGINT)
        assert proc.wait(30) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
    assert 'critical velocity 16.944 m/s = 61.00 km/h' in text   # the shipped gear's V_c
    assert 'compiling it now' not in text         # colcon build compiled the model ahead
    assert str(prefix / 'share' / 'shimmy_ros' / 'config') in _bash(
        tmp_path, f'{sys.executable} -c "from shimmy_ros.core.physics.parameters import '
                  f'default_parameter_file as f; print(f())"', timeout=60).stdout
    # the installed nodes name the installed Fast DDS writer profile
    profile = prefix / 'share' / 'shimmy_ros' / 'config' / 'fastdds_profile.xml'
    assert profile.is_file()
    chosen = _bash(tmp_path, f'{sys.executable} -c "from shimmy_ros.ros import middleware; '
                             f'env = {{}}; print(middleware.use_shipped_profile(env)[0])"',
                   timeout=60)
    assert chosen.stdout.strip() == str(profile), chosen.stdout + chosen.stderr
