"""The project's continuation against AUTO-07p, an independent oracle (auto/dsj2023/).

AUTO-07p continues the same gear from its own equation file (``auto/dsj2023/dsj2023.f90``,
written from the paper's equations, sharing no code with the Python model) by orthogonal
collocation, and detects and locates Hopf, fold and torus points itself. Where AUTO is
installed (Debian packages auto-07p and gfortran, as ``.ci/run`` installs them) this runs it
live through ``scripts/run_auto.py``; elsewhere it compares with AUTO's committed output
``auto/dsj2023/auto_output.json`` (written by ``python scripts/run_auto.py --write``, with
its provenance). ``SHIMMY_AUTO_ORACLE=committed`` forces the committed output.

Tolerances (issue 22): Hopf speed and frequency 0.1 %, cycle amplitudes at five or more
speeds 1 %, folds and torus points 0.5 %.
"""

import hashlib
import io
import json
import os

import numpy as np
import pytest

from conftest import load_script
from shimmy_ros.core.analysis import limit_cycles as lc
from shimmy_ros.core.physics.parameters import load_parameters
from shimmy_ros.tools import stability_cli

HOPF_TOL = 1e-3
AMPLITUDE_TOL = 1e-2
SPECIAL_POINT_TOL = 5e-3

RUNNER = load_script('scripts/run_auto.py')


@pytest.fixture(scope='module')
def oracle():
    """AUTO's results: live when AUTO is installed, else the committed output."""
    mode = os.environ.get('SHIMMY_AUTO_ORACLE', 'live' if RUNNER.available() else 'committed')
    if mode == 'live':
        data = RUNNER.run_all()
    else:
        data = json.loads(RUNNER.OUTPUT.read_text())
    data['mode'] = mode
    return data


@pytest.fixture(scope='module')
def gear():
    return load_parameters()


def _case_params(gear, name):
    return gear.replace(**RUNNER.CASES[name]['overrides'])


_BRANCHES = {}


def _branch(gear, name):
    """The project's branch of the case, up to the speed AUTO's stops at (cached)."""
    if name not in _BRANCHES:
        _BRANCHES[name] = lc.continue_branch(_case_params(gear, name),
                                             RUNNER.CASES[name]['speed_limit_m_s'])
    return _BRANCHES[name]


def _rel(ours, theirs):
    return abs(ours - theirs) / abs(theirs)


def test_the_oracle_is_of_this_gear_and_these_equations(oracle):
    prov = oracle['provenance']
    gear_sha = hashlib.sha256(RUNNER.GEAR_FILE.read_bytes()).hexdigest()
    eq_sha = hashlib.sha256(RUNNER.EQUATIONS.read_bytes()).hexdigest()
    assert prov['gear_sha256'] == gear_sha, 'gear file changed: python scripts/run_auto.py ' \
                                            '--write'
    assert prov['equations_sha256'] == eq_sha
    assert prov['auto_version'].startswith('AUTO-07p')
    assert set(oracle['cases']) == set(RUNNER.CASES)
    committed = json.loads(RUNNER.OUTPUT.read_text())
    for name, case in committed['cases'].items():     # the constants files in the repository
        for run in ('eq', 'po'):
            kept = (RUNNER.AUTO_MODEL_DIR / f'c.{name}.{run}').read_text()
            key = 'constants_equilibrium' if run == 'eq' else 'constants_periodic'
            assert kept == case[key] == oracle['cases'][name][key]
    if oracle['mode'] == 'committed':
        return
    for name, case in oracle['cases'].items():       # live: the committed output is up to date
        old = committed['cases'][name]
        assert case['hopf']['speed_m_s'] == pytest.approx(old['hopf']['speed_m_s'], rel=1e-6)
        assert [c['psi_amplitude_rad'] for c in case['cycles']] == pytest.approx(
            [c['psi_amplitude_rad'] for c in old['cycles']], rel=1e-5)


@pytest.mark.parametrize('name', sorted(RUNNER.CASES))
def test_hopf_speed_and_frequency_agree_with_auto(oracle, gear, name):
    auto = oracle['cases'][name]['hopf']
    hopf = _branch(gear, name).hopf
    assert _rel(hopf.speed_m_s, auto['speed_m_s']) <= HOPF_TOL
    assert _rel(hopf.frequency_hz, auto['frequency_hz']) <= HOPF_TOL


def _matching(ours, theirs):
    """Our cycle at AUTO's cycle's speed: same stability, nearest amplitude."""
    same = [c for c in ours if c.stable == theirs['stable']] or ours
    return min(same, key=lambda c: abs(c.psi_amplitude_rad - theirs['psi_amplitude_rad']))


@pytest.mark.parametrize('name', sorted(RUNNER.CASES))
def test_cycle_amplitudes_agree_with_auto_at_five_or_more_speeds(oracle, gear, name):
    auto = oracle['cases'][name]['cycles']
    params = _case_params(gear, name)
    branch = _branch(gear, name)
    speeds = sorted({round(c['speed_m_s'], 6) for c in auto})
    assert len(speeds) >= 5
    compared = 0
    for cyc in auto:
        ours = lc.cycles_at(params, branch, [cyc['speed_m_s']])
        assert ours, f'{name}: no cycle at {cyc["speed_m_s"]} m/s where AUTO has one'
        mine = _matching(ours, cyc)
        assert _rel(mine.psi_amplitude_rad, cyc['psi_amplitude_rad']) <= AMPLITUDE_TOL, \
            (name, cyc['speed_m_s'], mine.psi_amplitude_rad, cyc['psi_amplitude_rad'])
        assert _rel(mine.frequency_hz, cyc['frequency_hz']) <= HOPF_TOL
        assert mine.stable == cyc['stable'], (name, cyc['speed_m_s'])
        compared += 1
    assert compared >= 5


@pytest.mark.parametrize('name', ['dry_friction_1nm', 'dry_friction_3nm'])
def test_dry_friction_fold_agrees_with_auto_and_sustained_shimmy_starts_there(
        oracle, gear, name):
    auto = oracle['cases'][name]['folds']
    branch = _branch(gear, name)
    assert len(auto) == len(branch.folds) == 1
    fold = branch.folds[0]
    assert _rel(fold.speed_m_s, auto[0]['speed_m_s']) <= SPECIAL_POINT_TOL
    assert _rel(fold.psi_amplitude_rad, auto[0]['psi_amplitude_rad']) <= AMPLITUDE_TOL
    # sustained shimmy (the stable part of the branch) begins at the fold, not at the first
    # stable branch point above it (issue 22: 18.996 printed against the fold at 18.743)
    low = branch.lowest_stable_speed_m_s
    assert _rel(low, auto[0]['speed_m_s']) <= SPECIAL_POINT_TOL
    regular = [c.speed_m_s for c in branch.cycles if c.stable]
    assert low <= min(regular)
    change = [c for c in branch.changes if c.kind == 'fold']
    assert len(change) == 1 and change[0].located and change[0].bounds_stable


def test_torus_point_agrees_with_auto_and_is_located_on_the_branch(oracle, gear):
    auto = oracle['cases']['paper_cubic']['torus']
    branch = _branch(gear, 'paper_cubic')
    torus = [c for c in branch.changes if c.kind == 'torus']
    assert len(auto) == len(torus) == 1
    assert _rel(torus[0].speed_m_s, auto[0]['speed_m_s']) <= SPECIAL_POINT_TOL
    assert _rel(torus[0].psi_amplitude_rad, auto[0]['psi_amplitude_rad']) <= AMPLITUDE_TOL
    # located, not interpolated: the reported multiplier is on the unit circle (it was
    # |mu| = 1.13 between branch points 1.3 m/s apart) and the cycle there is on the branch
    assert torus[0].located
    assert abs(torus[0].multiplier) == pytest.approx(1.0, abs=1e-4)
    assert min(abs(c.speed_m_s - torus[0].speed_m_s) for c in branch.cycles) < 1e-9


def test_a_table_just_above_the_fold_has_the_stable_cycles_auto_finds(oracle, gear):
    # issue 22: --table-speeds 17.75:17.76:... with M_f = 1 N m came out empty
    name = 'dry_friction_1nm'
    params = _case_params(gear, name)
    branch = _branch(gear, name)
    fold = oracle['cases'][name]['folds'][0]['speed_m_s']
    speeds = np.arange(17.75, 17.76 + 1e-9, 0.005)
    assert speeds[0] > fold
    result, _ = stability_cli.limit_cycle_analysis(params, RUNNER.CASES[name]['speed_limit_m_s'],
                                                   speeds, branch=branch)
    table = result['table']
    for v in speeds:             # a stable and an unstable cycle at each speed
        at = [c for c in table if c['speed_m_s'] == pytest.approx(v)]
        assert sorted(c['stable'] for c in at) == [False, True], (v, at)
    auto = [c for c in oracle['cases'][name]['cycles']
            if abs(c['speed_m_s'] - 17.755) < 1e-6]
    assert len(auto) == 2
    for cyc in auto:
        mine = [c for c in table if c['speed_m_s'] == pytest.approx(17.755)
                and c['stable'] == cyc['stable']]
        assert _rel(mine[0]['psi_amplitude_rad'], cyc['psi_amplitude_rad']) <= AMPLITUDE_TOL
    out = io.StringIO()
    result['tire_law'] = params.tire_law
    stability_cli.print_limit_cycles(result, out)
    text = out.getvalue()
    line = [x for x in text.splitlines() if 'sustained shimmy' in x][0]
    assert f'{fold:.3f} m/s' in line, line
