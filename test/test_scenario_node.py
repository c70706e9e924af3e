"""gear_sim with a fault scenario over DDS: ~/events carries the faults, the run file too.

One batch run (as fast as possible, 1 s at 200 Hz, on localhost): the scenario's starts
and ends arrive on ~/events, are recorded, the scenario is in the run file's metadata, and
shimmy_resimulate of the node's file gives its gear_states byte for byte.
"""

import json

from rosutil import run, start_gear_sim  # noqa: F401  (run: the fixture)
from shimmy_ros.core.formats import messages as msgs
from shimmy_ros.core.formats.cdr import MessageLibrary
from shimmy_ros.core.formats.mcap_io import read_run
from shimmy_ros.tools import resimulate_cli

SCENARIO = """seed: 9
events:
  - name: gyro bias
    kind: sensor_bias
    sensor: gyro
    bias: 0.5
    trigger: {time_s: 0.3}
    duration_s: 0.2
  - name: bump
    kind: runway_bump
    height_m: 0.02
    length_m: 0.5
    trigger: {state: psi, abs_above: 0.0005}
"""


def test_fault_events_are_published_on_events_and_recorded(run, tmp_path):  # noqa: F811
    scenario = tmp_path / 'scenario.yaml'
    scenario.write_text(SCENARIO)
    node, probe = run('as_fast_as_possible:=true', 'duration_s:=1.0', 'publish_rate_hz:=200.0',
                      'wait_for_subscribers:=1', 'sensors.imu.enabled:=true',
                      'sensors.imu.rate_hz:=200.0', f'scenario_file:={scenario}')
    events = probe.subscribe('events')
    probe.subscribe('gear_states', msgs.Qos('reliable', 'volatile', 1000))
    probe.spin_until(lambda: node.proc.poll() is not None, 60.0, 'the end of the batch run')
    assert node.proc.returncode == 0, node.log()
    probe.spin_for(0.2)
    received = [json.loads(m['data']) for _, m in events]
    faults = [(e['event'], e['fault']) for e in received if e['event'].startswith('fault_')]
    # psi starts at 1 mrad: the bump comes at once and is crossed in 0.033 s at 15 m/s
    assert faults == [('fault_start', 'bump'), ('fault_end', 'bump'),
                      ('fault_start', 'gyro bias'), ('fault_end', 'gyro bias')], received
    assert 'scenario: gyro bias (sensor_bias) starts at t = 0.300 s' in node.log()
    path, = (tmp_path / 'runs').glob('*.mcap')
    recorded = read_run(path)
    codec = MessageLibrary().codec(msgs.STRING)
    topic = recorded.run_metadata['topics']['events']
    in_file = [json.loads(codec.decode(d)['data']) for _, d in
               recorded.channels[topic].messages]
    assert [(e['event'], e['fault']) for e in in_file if 'fault' in e] == faults
    assert recorded.run_metadata['scenario']['events'][0]['name'] == 'gyro bias'
    again = tmp_path / 'again.mcap'
    assert resimulate_cli.main([str(path), '-o', str(again), '--quiet']) == 0
    states = recorded.run_metadata['topics']['gear_states']
    assert read_run(again).channels[states].messages == recorded.channels[states].messages


def test_a_bad_scenario_file_stops_the_start_with_one_line(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('events: [{kind: sensor_melt, sensor: gyro, trigger: {time_s: 1}}]\n')
    node, _ = start_gear_sim(tmp_path, ('record:=false', f'scenario_file:={bad}'))
    try:
        node.proc.wait(60.0)
    finally:
        code = node.stop()
    lines = [line for line in node.log().splitlines() if 'sensor_melt' in line]
    assert code == 2 and len(lines) == 1 and str(bad) in lines[0], node.log()
