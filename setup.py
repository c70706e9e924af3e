"""ament_python package setup of shimmy_ros."""

from glob import glob
import os
import subprocess
import sys

from setuptools import find_packages, setup
from setuptools.command.install import install

PACKAGE = 'shimmy_ros'


class InstallAndCompile(install):
    """install (what colcon build runs), then compile the model ahead for every user.

    The compiled code is cached per installed source file, so this runs against the
    installed copy, into the package (``--ship``: shimmy_ros/_compiled, readable by all),
    from which each user's first import seeds their own cache: the first start of the
    installed node is then a warm one for any user. Set SHIMMY_ROS_NO_PRECOMPILE=1 to skip
    it; a failure only warns.
    """

    def run(self):
        super().run()
        if os.environ.get('SHIMMY_ROS_NO_PRECOMPILE'):
            return
        env = dict(os.environ)
        env['PYTHONPATH'] = os.pathsep.join(
            [os.path.abspath(self.install_lib)] + [p for p in env.get('PYTHONPATH', '')
                                                   .split(os.pathsep) if p])
        # the gear file installed with this copy (not whichever an older install shares)
        gear = os.path.join(os.path.abspath(self.install_data), 'share', PACKAGE, 'config',
                            'light_aircraft_nose_gear.yaml')
        command = [sys.executable, '-P', '-m', 'shimmy_ros.core.precompile', '--ship']
        if os.path.isfile(gear):
            command += ['--gear-file', gear]
        try:
            done = subprocess.run(command, env=env, timeout=900, check=False)
            if done.returncode != 0:
                print('shimmy_ros: compiling ahead failed; the first start compiles instead')
        except (OSError, subprocess.TimeoutExpired) as exc:
            print(f'shimmy_ros: compiling ahead skipped ({exc}); the first start compiles')


setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    package_data={PACKAGE: ['core/fmu/c/*.c', 'core/fmu/c/*.h',
                            'core/formats/definitions/share/*/msg/*']},
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml', 'README.md', 'rosdep.yaml']),
        (f'share/{PACKAGE}/config', glob('config/*.yaml') + glob('config/*.csv')
         + glob('config/*.xml') + glob('config/*.json') + glob('config/*.rviz')),
        (f'share/{PACKAGE}/launch', glob('launch/*.launch.py')),
        (f'share/{PACKAGE}/urdf', glob('urdf/*.urdf')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='shimmy_ros developers',
    maintainer_email='shimmy_ros@example.com',
    description='Real-time 5-DOF nose-landing-gear shimmy simulation for ROS 2',
    license='Apache-2.0',
    tests_require=['pytest'],
    cmdclass={'install': InstallAndCompile},
    entry_points={
        'console_scripts': [
            'gear_sim = shimmy_ros.entry:gear_sim',
            'shimmy_damper = shimmy_ros.entry:shimmy_damper',
            'shimmy_stability = shimmy_ros.entry:shimmy_stability',
            'shimmy_simulate = shimmy_ros.entry:shimmy_simulate',
            'shimmy_resimulate = shimmy_ros.entry:shimmy_resimulate',
            'shimmy_report = shimmy_ros.entry:shimmy_report',
            'shimmy_study = shimmy_ros.entry:shimmy_study',
            'shimmy_play = shimmy_ros.entry:shimmy_play',
            'shimmy_repair = shimmy_ros.entry:shimmy_repair',
            'shimmy_fmu = shimmy_ros.entry:shimmy_fmu',
            'shimmy_urdf = shimmy_ros.entry:shimmy_urdf',
        ],
    },
)
