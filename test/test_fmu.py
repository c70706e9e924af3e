"""The plant as an FMI 2.0 co-simulation FMU, loaded and run by fmpy (an independent importer).

The FMU's trajectories are compared with the Python model's (Simulator) within 1e-12 of
their size: the C sources are the same operations in the same order (on one machine the bits
agree; across compilers and CPUs only the tolerance is promised).
"""

import dataclasses
import math
import subprocess
import sys

from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu
import numpy as np
import pytest

from conftest import REPO
from shimmy_ros.core.fmu import build
from shimmy_ros.core.physics import model
from shimmy_ros.core.physics.integrate import Simulator
from shimmy_ros.core.physics.model import State
from shimmy_ros.core.physics.parameters import GearParameters, load_parameters

PARAMS = load_parameters()
STATES = [s.name.lower() for s in State]
#: The default gear has the saturating tire (magic_formula); this one the paper's cubic law
#: with both strut-axis nonlinearities (freeplay, dry friction) switched on.
NONLINEAR = PARAMS.replace(tire_law='paper_cubic', torsional_freeplay_rad=0.002,
                           torsional_friction_moment_nm=1.0)


@pytest.fixture(scope='module')
def fmus(tmp_path_factory):
    """{name: (fmu path, params)} for the default and the nonlinear gear."""
    d = tmp_path_factory.mktemp('fmu')
    return {name: (build.build_fmu(p, d / f'{name}.fmu', name), p)
            for name, p in (('default', PARAMS), ('nonlinear', NONLINEAR))}


def _close(a, b):
    scale = max(1.0, float(np.max(np.abs(b))))
    return float(np.max(np.abs(a - b))) <= 1e-12 * scale


@pytest.mark.parametrize('name', ['default', 'nonlinear'])
def test_fmu_validates_and_describes_its_variables_with_units(fmus, name):
    path, params = fmus[name]
    assert validate_fmu(str(path)) == []
    md = read_model_description(str(path), validate=True)
    assert md.fmiVersion == '2.0' and md.coSimulation is not None
    assert md.coSimulation.modelIdentifier == build.MODEL_IDENTIFIER
    variables = {v.name: v for v in md.modelVariables}
    inputs = {n for n, v in variables.items() if v.causality == 'input'}
    assert inputs == {'forward_speed', 'actuator_moment', 'runway_elevation',
                      'runway_elevation_rate'}
    outputs = {n for n, v in variables.items() if v.causality == 'output'}
    assert set(STATES) | {'lateral_force', 'gyro_yaw_rate', 'axle_lateral_acceleration',
                          'encoder_psi', 'diverged'} <= outputs
    for f in dataclasses.fields(GearParameters):
        v = variables[f.name]
        assert v.causality == 'parameter'
        value = getattr(params, f.name)
        if isinstance(value, bool):
            assert v.start in (value, str(value).lower())
        elif isinstance(value, float):
            assert float(v.start) == value
            assert v.unit                          # every real parameter has its unit
    assert variables['yaw_inertia_kg_m2'].unit == 'kg.m2'
    assert variables['lateral_force'].unit == 'N'
    with open(path, 'rb') as handle:
        import zipfile
        names = zipfile.ZipFile(handle).namelist()
    assert {'sources/fmu_gear.c', 'sources/gear_model.h', 'modelDescription.xml',
            f'binaries/linux64/{build.MODEL_IDENTIFIER}.so'} <= set(names)


def _python_run(params, speed, seconds, moments=None):
    sim = Simulator(params, dt_s=1e-3)
    sim.disturb(1e-3)
    n = int(round(seconds / 1e-3))
    return sim.advance_schedule(np.full(n, speed), record_every=1,
                                moments_nm=moments).states


@pytest.mark.parametrize('speed', [10.0, 17.0, 25.0])
def test_fmu_trajectory_equals_the_python_model(fmus, speed):
    path, params = fmus['default']
    res = simulate_fmu(str(path), stop_time=10.0, output_interval=1e-3,
                       start_values={'forward_speed': speed}, output=STATES)
    got = np.column_stack([res[s] for s in STATES])[1:]
    want = _python_run(params, speed, 10.0)
    assert got.shape == want.shape == (10000, 9)
    assert _close(got, want)
    assert np.max(np.abs(want[:, State.PSI])) > 1e-4        # a live trajectory, not zeros


def test_fmu_with_the_cubic_tire_and_strut_nonlinearities(fmus):
    path, params = fmus['nonlinear']
    res = simulate_fmu(str(path), stop_time=4.0, output_interval=1e-3,
                       start_values={'forward_speed': 22.0}, output=STATES + ['lateral_force'])
    got = np.column_stack([res[s] for s in STATES])[1:]
    want = _python_run(params, 22.0, 4.0)
    assert np.max(np.abs(want[:, State.PSI])) > 0.05         # well into the nonlinear range
    assert _close(got, want)
    force = np.array([model.outputs(x, 0.0, model.pack(params))[model.Output.LATERAL_FORCE]
                      for x in want[::250]])
    assert np.allclose(res['lateral_force'][1:][::250], force, rtol=1e-12, atol=1e-9)


class Slave:
    """The FMU through fmpy's FMU2Slave, stepped by hand."""

    def __init__(self, path, start=None):
        md = read_model_description(str(path))
        self.refs = {v.name: v.valueReference for v in md.modelVariables}
        self.types = {v.name: v.type for v in md.modelVariables}
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                             modelIdentifier=md.coSimulation.modelIdentifier,
                             instanceName='gear')
        self.fmu.instantiate()
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        for name, value in (start or {}).items():
            self.put(name, value)
        self.fmu.exitInitializationMode()
        self.time = 0.0

    def put(self, name, value):
        if self.types[name] == 'Boolean':
            self.fmu.setBoolean([self.refs[name]], [value])
        elif self.types[name] == 'Integer':
            self.fmu.setInteger([self.refs[name]], [value])
        else:
            self.fmu.setReal([self.refs[name]], [value])

    def get(self, name):
        if self.types[name] == 'Boolean':
            return self.fmu.getBoolean([self.refs[name]])[0]
        return self.fmu.getReal([self.refs[name]])[0]

    def step(self, h=1e-3):
        """doStep; returns the FMI status (fmpy raises for Discard and worse)."""
        try:
            self.fmu.doStep(self.time, h)
        except FMICallException as exc:
            return exc.status
        self.time += h
        return 0

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


def test_closed_loop_with_a_damper_in_fmpy_equals_the_python_loop(fmus):
    # M_a = -K psi_dot sampled each 1 ms communication step, held over the next (25 m/s is
    # past the open-loop onset: without the damper psi grows)
    path, params = fmus['default']
    gain, speed, n = 10.0, 25.0, 5000
    slave = Slave(path, {'forward_speed': speed})
    got = []
    for _ in range(n):
        slave.put('actuator_moment', -gain * slave.get('gyro_yaw_rate'))
        slave.step()
        got.append([slave.get(s) for s in STATES])
    slave.close()
    sim = Simulator(params, dt_s=1e-3)
    sim.disturb(1e-3)
    want = []
    for _ in range(n):
        moment = -gain * sim.state[State.PSI_DOT]
        sim.advance_schedule(np.array([speed]), moments_nm=np.array([moment]))
        want.append(sim.state.copy())
    got, want = np.array(got), np.array(want)
    assert _close(got, want)
    assert np.max(np.abs(want[-500:, State.PSI])) < 0.2e-3     # damped from 1 mrad


def test_sensor_outputs(fmus):
    path, params = fmus['default']
    slave = Slave(path, {'forward_speed': 15.0, 'gyro_bias_rad_s': 0.01,
                         'encoder_resolution_rad': 1e-4, 'accel_bias_m_s2': -0.5})
    for _ in range(37):
        slave.step()
    x = np.array([slave.get(s) for s in STATES])
    assert slave.get('gyro_yaw_rate') == pytest.approx(x[State.PSI_DOT] + 0.01, abs=1e-15)
    assert slave.get('encoder_psi') == pytest.approx(1e-4 * round(x[State.PSI] / 1e-4),
                                                     abs=1e-15)
    c = model.pack(params)
    dx = model.rhs(x, 15.0, 0.0, 0.0, c)
    accel = c[model.Coef.L_G] * dx[State.DELTA_DOT] - c[model.Coef.E] * dx[State.PSI_DOT]
    assert slave.get('axle_lateral_acceleration') == pytest.approx(accel - 0.5, rel=1e-12)
    assert slave.get('wheel_angle') == pytest.approx(15.0 * 0.037 / params.wheel_radius_m,
                                                     rel=1e-12)
    slave.close()


def test_a_diverging_gear_holds_its_last_state_and_says_so(fmus):
    path, _ = fmus['nonlinear']          # the cubic law runs away at 60 m/s (0.58 s here)
    slave = Slave(path, {'forward_speed': 60.0, 'initial_psi_rad': 0.05})
    status = 0
    for _ in range(20000):
        status = slave.step(1e-2)
        if status != 0:
            break
    assert status == 2                                       # fmi2Discard
    assert slave.get('diverged')
    values = [slave.get(s) for s in STATES + ['lateral_force', 'axle_lateral_acceleration']]
    assert all(math.isfinite(v) for v in values)
    assert abs(slave.get('psi')) <= math.pi / 2
    slave.close()


def test_bad_parameters_and_steps_are_refused(fmus):
    path, _ = fmus['default']
    md = read_model_description(str(path))
    refs = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                    modelIdentifier=build.MODEL_IDENTIFIER, instanceName='bad')
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.setReal([refs['aircraft_mass_kg']], [-1.0])
    with pytest.raises(FMICallException, match='status 3'):
        fmu.exitInitializationMode()
    fmu.freeInstance()
    slave = Slave(path)
    with pytest.raises(FMICallException, match='status 3'):
        slave.fmu.doStep(0.0, 1.5e-3)                       # not a whole number of steps
    with pytest.raises(FMICallException, match='status 3'):
        slave.put('forward_speed', float('nan'))
    with pytest.raises(FMICallException, match='status 3'):
        slave.put('aircraft_mass_kg', 900.0)                # fixed after initialisation
    assert slave.step() == 0
    slave.close()


def test_cli_writes_an_fmu_and_refuses_bad_input(tmp_path):
    out = tmp_path / 'gear.fmu'
    done = subprocess.run([sys.executable, '-m', 'shimmy_ros.tools.fmu_cli', '-o', str(out),
                           '--set', 'tire_law=magic_formula'], cwd=REPO,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert 'wrote' in done.stdout and out.exists()
    md = read_model_description(str(out))
    law = next(v for v in md.modelVariables if v.name == 'tire_law')
    assert int(law.start) == 1
    done = subprocess.run([sys.executable, '-m', 'shimmy_ros.tools.fmu_cli', '-o',
                           str(tmp_path / 'x.fmu'), '--set', 'aircraft_mass_kg=-3'],
                          cwd=REPO, capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert len(done.stderr.strip().splitlines()) == 1 and 'aircraft_mass_kg' in done.stderr
    assert 'Traceback' not in done.stderr and not (tmp_path / 'x.fmu').exists()
