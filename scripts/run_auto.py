#!/usr/bin/env python3
"""Run AUTO-07p on the gear models (auto/<plant>/) and write its results as an oracle.

AUTO-07p is an independent continuation code (collocation for periodic orbits, its own
detection and location of Hopf, fold and torus points). Its equation file
``auto/dsj2023/dsj2023.f90`` is written from the paper's equations, not from the Python
model; the gear's values come from the gear YAML file (plain YAML, read here without the
project's loader) into AUTO's parameters PAR(15..45).

Per case (a tire law, a dry friction moment): AUTO continues straight rolling in speed
from 1 m/s (IPS=1) to its Hopf point, then the branch of periodic orbits from there
(IPS=2) with the folds (LP), torus (TR) and period-doubling (PD) points it detects and
locates, and the orbit at each listed speed (UZ points). The shimmy amplitude is half the
peak-to-peak psi over the orbit's mesh (AUTO's GETP MAX/MIN in PVLS).

AUTO's own Python command line (0.9.2) breaks under numpy 2, so this script drives AUTO's
Fortran directly: it links the equation file with AUTO's library objects by gfortran and
feeds the executable its constants on stdin (what AUTO's ``@r`` does), reading the b- and
s-files (fort.7, fort.8) it writes.

The other plants (``PLANTS``: towed_wheel, somieski1997, thota2009, a Thota case at
168 kN and thota2009_hopfdata) have their own equation files ``auto/<plant>/<plant>.f90``,
the plant's declared values in PAR(15..); per case AUTO also continues the Hopf curve
through the started Hopf point in two parameters (ISW=2, codim-2 points detected) and, where
asked, the fold of cycles at a list of parameter values.

    python scripts/run_auto.py              # print the results of every plant (JSON)
    python scripts/run_auto.py --write      # also write auto/<plant>/auto_output*.json and
                                            # the constants files auto/<plant>/c.*
    python scripts/run_auto.py --plant thota2009 --write     # one plant (or case) only

Needs the Debian packages auto-07p and gfortran (``AUTO_DIR`` overrides /usr/lib/auto-07p).
"""

import argparse
import datetime
import hashlib
import json
import math
import os
from pathlib import Path
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time

import yaml

REPO = Path(__file__).resolve().parent.parent
AUTO_MODEL_DIR = REPO / 'auto' / 'dsj2023'
EQUATIONS = AUTO_MODEL_DIR / 'dsj2023.f90'
OUTPUT = AUTO_MODEL_DIR / 'auto_output.json'
GEAR_FILE = REPO / 'config' / 'light_aircraft_nose_gear.yaml'
#: how the oracle's orbit amplitudes are measured
AMPLITUDE = 'half peak-to-peak psi over the collocation mesh (GETP MAX/MIN)'
DEFAULT_AUTO_DIR = Path('/usr/lib/auto-07p')

#: The gear's values in PAR(15), PAR(16), ... (keys of the gear YAML file); the gyroscopic
#: switches become 1.0 / 0.0.
GEAR_NAMES = (
    'aircraft_mass_kg', 'nose_gear_load_fraction', 'unsprung_mass_kg', 'wheel_radius_m',
    'tire_vertical_stiffness_n_per_m', 'tire_vertical_damping_n_s_per_m',
    'strut_stiffness_n_per_m', 'strut_damping_n_s_per_m', 'relaxation_length_m',
    'contact_patch_length_m', 'caster_length_m', 'rake_angle_rad', 'gear_length_m',
    'attachment_vertical_arm_m', 'attachment_lateral_arm_m', 'yaw_inertia_kg_m2',
    'bending_inertia_kg_m2', 'torsional_stiffness_nm_per_rad',
    'torsional_damping_nm_s_per_rad', 'bending_stiffness_nm_per_rad',
    'bending_damping_nm_s_per_rad', 'wheel_polar_inertia_kg_m2', 'tire_polar_inertia_kg_m2',
    'tire_c1_n_per_rad', 'tire_c2_per_rad', 'tire_c3_n_per_rad3', 'tire_friction_coefficient',
    'tire_shape_factor', 'gyroscopic_tilting', 'gyroscopic_swivelling', 'gyroscopic_vertical')
FIRST_GEAR_PAR = 15
TIRE_LAWS = {'paper_cubic': 0.0, 'magic_formula': 1.0}

#: The compared cases: overrides of the gear file, the top speed of the periodic branch
#: (m/s) and the speeds at which AUTO reports the orbits (UZ points), m/s.
CASES = {
    'paper_cubic': {
        'overrides': {'tire_law': 'paper_cubic'}, 'speed_limit_m_s': 40.0,
        'speeds_m_s': [17.28, 18.0, 19.0, 20.0, 22.0, 25.0, 30.0]},
    'magic_formula': {
        'overrides': {'tire_law': 'magic_formula'}, 'speed_limit_m_s': 40.0,
        'speeds_m_s': [17.28, 18.0, 20.0, 22.0, 25.0, 30.0, 35.0]},
    'dry_friction_1nm': {
        'overrides': {'tire_law': 'magic_formula', 'torsional_friction_moment_nm': 1.0},
        'speed_limit_m_s': 40.0, 'speeds_m_s': [17.755, 18.0, 20.0, 25.0, 30.0]},
    'dry_friction_3nm': {
        'overrides': {'tire_law': 'magic_formula', 'torsional_friction_moment_nm': 3.0},
        'speed_limit_m_s': 80.0, 'speeds_m_s': [19.0, 20.0, 25.0, 30.0, 40.0, 60.0]},
}

#: AUTO's constants common to both runs (see the AUTO-07p manual, chapter 10).
COMMON = {
    'NDIM': 9, 'NBC': 0, 'NINT': 0, 'JAC': 0, 'NCOL': 4, 'IAD': 3, 'ISW': 1, 'IPLT': 0,
    'MXBF': 10, 'IID': 2, 'ITMX': 20, 'ITNW': 10, 'NWTN': 3, 'NPR': 1000,
    'EPSL': 1e-10, 'EPSU': 1e-10, 'EPSS': 1e-7, 'DSMIN': 1e-5, 'IADS': 1, 'NPAR': 45,
}
#: straight rolling from 1 m/s up to 150 m/s, Hopf points detected (ISP=1)
EQUILIBRIUM = {'IPS': 1, 'IRS': 0, 'ILP': 0, 'ISP': 1, 'ICP': [1], 'NTST': 20, 'NMX': 2000,
               'DS': 0.05, 'DSMAX': 1.0, 'UZSTOP': {1: 150.0}}
#: the periodic orbits from the Hopf point, folds, torus and period-doubling points located
PERIODIC = {'IPS': 2, 'ILP': 1, 'ISP': 2, 'ICP': [1, 11, 5, 6], 'NTST': 40, 'NMX': 400,
            'DS': 0.05, 'DSMAX': 1.0}
#: AUTO's type codes in the b-file
TYPES = {1: 'BP', 2: 'LP', 3: 'HB', 4: 'RG', -4: 'UZ', 5: 'LP', 6: 'BP', 7: 'PD', 8: 'TR',
         9: 'EP', -9: 'MX', -1: 'BT', -2: 'CP', -3: 'ZH', -32: 'GH', -33: 'HH', -31: 'BT',
         -23: 'ZH'}


def auto_dir() -> Path:
    """AUTO's installation directory (``AUTO_DIR``, else the Debian package's)."""
    return Path(os.environ.get('AUTO_DIR', DEFAULT_AUTO_DIR))


def available() -> bool:
    """True when AUTO's library objects and gfortran are installed."""
    return bool(list((auto_dir() / 'lib').glob('*.o'))) and shutil.which('gfortran') is not None


def _command_output(cmd) -> str:
    try:
        return subprocess.run(cmd, capture_output=True, text=True, check=False).stdout.strip()
    except OSError:
        return ''


def auto_version() -> str:
    """The installed AUTO-07p's version (Debian package version when there is one)."""
    version = _command_output(['dpkg-query', '-W', '-f', '${Version}', 'auto-07p'])
    return f'AUTO-07p {version}' if version else f'AUTO-07p at {auto_dir()}'


def _format(value) -> str:
    if isinstance(value, dict):
        return '{' + ', '.join(f'{k}: {_format(v)}' for k, v in value.items()) + '}'
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(_format(v) for v in value) + ']'
    if isinstance(value, float):
        return repr(value)
    return str(value)


def constants_text(values: dict, equations: str = 'dsj2023') -> str:
    """An AUTO-07p constants file (keyword form) with these values."""
    lines = [f"e = '{equations}'"] + [f'{key} = {_format(val)}' for key, val in values.items()]
    return '\n'.join(lines) + '\n'


def gear_values(gear_file: Path, overrides: dict) -> dict:
    """The gear's YAML values with the case's overrides (plain YAML, no project code)."""
    with open(gear_file, encoding='utf-8') as f:
        gear = yaml.safe_load(f)
    gear.update(overrides)
    return gear


def case_constants(name: str, gear_file: Path = GEAR_FILE):
    """(equilibrium constants, periodic constants) of a case, as dicts."""
    case = CASES[name]
    gear = gear_values(gear_file, case['overrides'])
    par = {1: 1.0, 2: TIRE_LAWS[gear['tire_law']],
           3: float(gear['torsional_friction_moment_nm']),
           4: float(gear['torsional_friction_smoothing_rad_s'])}
    for i, key in enumerate(GEAR_NAMES):
        par[FIRST_GEAR_PAR + i] = float(gear[key])
    eq = dict(COMMON, **EQUILIBRIUM, PAR=par)
    # restarted from the Hopf point (IRS set when it is known): the gear comes with it
    po = dict(COMMON, **PERIODIC, IRS=0,
              UZR={1: [float(v) for v in case['speeds_m_s']]},
              UZSTOP={1: [2.0, float(case['speed_limit_m_s'])]})
    return eq, po


def _read_b(path: Path):
    """Rows of an AUTO b-file (fort.7), as dicts.

    Each row: branch, point, type (HB, LP, TR, ...), label, stable (AUTO's sign of the point
    number) and the columns by their header names.
    """
    rows, names = [], None
    for line in path.read_text().splitlines():
        parts = line.split()
        if not parts:
            continue
        if parts[0] == '0':
            if len(parts) > 3 and parts[1] == 'PT':
                names = re.findall(r'(?:MAX|MIN|INT) U\(\d+\)|\S+', line.split('LAB', 1)[1])
            continue
        br, pt, ty, lab = (int(p) for p in parts[:4])
        vals = [float(p) for p in parts[4:]]
        row = dict(zip(names, vals))
        # on a two-parameter Hopf curve AUTO writes 30 + the type (-32 GH, -33 HH, 34 RG)
        name = TYPES.get(ty) or TYPES.get(int(math.copysign(abs(ty) % 10, ty)), str(ty))
        row.update(branch=abs(br), point=abs(pt), type=name, label=lab,
                   stable=pt < 0)
        rows.append(row)
    return rows


def _link(build: Path, equations: Path = EQUATIONS) -> Path:
    stem = equations.stem
    shutil.copy(equations, build / equations.name)
    flags = ['-O2', '-std=legacy', '-fopenmp']
    subprocess.run(['gfortran', *flags, '-c', equations.name, '-o', f'{stem}.o'], cwd=build,
                   check=True, capture_output=True)
    objs = sorted(str(p) for p in (auto_dir() / 'lib').glob('*.o'))
    subprocess.run(['gfortran', '-fopenmp', f'{stem}.o', *objs, '-o', f'{stem}.exe'],
                   cwd=build, check=True, capture_output=True)
    return build / f'{stem}.exe'


def _run(exe: Path, work: Path, constants: str, restart: Path = None):
    for f in ('fort.3', 'fort.7', 'fort.8', 'fort.9'):
        (work / f).unlink(missing_ok=True)
    if restart is not None:
        shutil.copy(restart, work / 'fort.3')
    env = dict(os.environ, OMP_NUM_THREADS='1')
    t0, cpu0 = time.perf_counter(), _children_cpu_s()
    proc = subprocess.run([str(exe)], input=constants, cwd=work, capture_output=True,
                          text=True, env=env, check=False)
    elapsed = (time.perf_counter() - t0, _children_cpu_s() - cpu0)
    if proc.returncode != 0 or not (work / 'fort.7').exists():
        raise RuntimeError(f'AUTO failed (exit {proc.returncode}): {proc.stderr[-500:]}')
    return _read_b(work / 'fort.7'), elapsed


def _children_cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _amplitude(row) -> float:
    return 0.5 * (row['PAR(5)'] - row['PAR(6)'])


def _orbit(row) -> dict:
    """A periodic orbit of AUTO's branch (a row of fort.7) in the oracle's names and units."""
    return {'speed_m_s': row['PAR(1)'], 'psi_amplitude_rad': _amplitude(row),
            'psi_max_rad': row['PAR(5)'], 'psi_min_rad': row['PAR(6)'],
            'period_s': row['PERIOD'], 'frequency_hz': 1.0 / row['PERIOD'],
            'stable': row['stable']}


def _provenance(equations: Path) -> dict:
    """What produced an oracle's results: this script, AUTO, gfortran, the date, the equations."""
    return {
        'generator': 'scripts/run_auto.py',
        'auto_version': auto_version(),
        'gfortran': _command_output(['gfortran', '--version']).splitlines()[0]
        if shutil.which('gfortran') else None,
        'date_utc': datetime.datetime.now(datetime.timezone.utc).isoformat(timespec='seconds'),
        'equations': str(equations.relative_to(REPO)),
        'equations_sha256': hashlib.sha256(equations.read_bytes()).hexdigest(),
    }


def run_case(name: str, exe: Path, work: Path, gear_file: Path = GEAR_FILE) -> dict:
    """AUTO's results of one case (JSON-ready), with the constants it ran with."""
    eq, po = case_constants(name, gear_file)
    eq_text = constants_text(eq)
    rows, t_eq = _run(exe, work, eq_text)
    hopfs = [r for r in rows if r['type'] == 'HB']
    out = {'case': name, 'overrides': CASES[name]['overrides'],
           'constants_equilibrium': eq_text}
    if not hopfs:
        out.update(hopf=None, time_s=t_eq[0], cpu_s=t_eq[1])
        return out
    shutil.copy(work / 'fort.8', work / 's.eq')
    po['IRS'] = hopfs[0]['label']
    del po['IPS']
    po = {'IPS': 2, **po}
    po_text = constants_text(po)
    rows, t_po = _run(exe, work, po_text, restart=work / 's.eq')
    first = rows[0]
    out['constants_periodic'] = po_text
    out['hopf'] = {'speed_m_s': hopfs[0]['PAR(1)'], 'period_s': first['PERIOD'],
                   'frequency_hz': 1.0 / first['PERIOD']}

    out['folds'] = [_orbit(r) for r in rows if r['type'] == 'LP']
    out['torus'] = [_orbit(r) for r in rows if r['type'] == 'TR']
    out['period_doubling'] = [_orbit(r) for r in rows if r['type'] == 'PD']
    listed = CASES[name]['speeds_m_s']        # not the stop at the end of the branch
    out['cycles'] = [_orbit(r) for r in rows if r['type'] == 'UZ'
                     and min(abs(r['PAR(1)'] - v) for v in listed) < 1e-6]
    out['branch_points'] = len(rows)
    out['end_speed_m_s'] = rows[-1]['PAR(1)']
    out['time_s'] = t_eq[0] + t_po[0]             # wall clock, s
    out['cpu_s'] = t_eq[1] + t_po[1]              # CPU time of AUTO's processes, s
    return out


def run_all(cases=None, gear_file: Path = GEAR_FILE) -> dict:
    """Compile the equations, run every case; the oracle's results with provenance."""
    cases = list(CASES) if cases is None else list(cases)
    with tempfile.TemporaryDirectory(prefix='shimmy_auto_') as tmp:
        work = Path(tmp)
        t0 = time.perf_counter()
        exe = _link(work)
        t_link = time.perf_counter() - t0
        results = {name: run_case(name, exe, work, gear_file) for name in cases}
    gear_text = gear_file.read_bytes()
    return {
        'provenance': {
            **_provenance(EQUATIONS),
            'gear_file': str(gear_file.relative_to(REPO)) if gear_file.is_relative_to(REPO)
            else str(gear_file),
            'gear_sha256': hashlib.sha256(gear_text).hexdigest(),
            'compile_time_s': t_link,
            'amplitude': AMPLITUDE,
        },
        'cases': results,
    }


# --------------------------------------------------------------------------- the other plants

#: The other plants (issue 22): each with its own equation file auto/<plant>/<plant>.f90,
#: the plant's shipped values in PAR(15), PAR(16), ... (in the order of the plant's
#: parameters), the range of straight rolling continued in speed, which Hopf point (index in
#: speed order) starts the periodic branch, how far in speed that branch is continued, the
#: speeds the orbits are reported at, and the
#: chart parameter of the two-parameter Hopf continuation with its box.
PLANTS = {
    'towed_wheel': {
        'speed_range_m_s': (1.0, 300.0), 'hopf_index': 0, 'branch_limit_m_s': 300.0,
        'speeds_m_s': [5.0, 10.0, 20.0, 50.0, 100.0, 200.0],
        'chart': {'parameter': 'torsional_stiffness_nm_per_rad', 'range': (2000.0, 30000.0),
                  'speed_range_m_s': (0.5, 300.0)}},
    'somieski1997': {
        'speed_range_m_s': (1.0, 300.0), 'hopf_index': 0, 'branch_limit_m_s': 120.0,
        'speeds_m_s': [12.0, 15.0, 20.0, 30.0, 50.0, 100.0],
        'chart': {'parameter': 'vertical_force_n', 'range': (5000.0, 200000.0),
                  'speed_range_m_s': (0.5, 300.0)}},
    'thota2009': {
        'speed_range_m_s': (0.5, 200.0), 'hopf_index': 1, 'branch_limit_m_s': 60.0,
        'speeds_m_s': [10.0, 15.0, 20.0, 30.0, 40.0, 50.0],
        'chart': {'parameter': 'vertical_force_n', 'range': (5000.0, 200000.0),
                  'speed_range_m_s': (0.5, 200.0)}},
    # on the subcritical arc of the torsional Hopf loop (between its two GH points): a fold of
    # cycles, continued in (V, F_z) as the fold-of-cycles curve (it ends at the GH points)
    'thota2009_fz168kn': {
        'plant': 'thota2009', 'overrides': {'vertical_force_n': 168000.0},
        'speed_range_m_s': (0.5, 200.0), 'hopf_index': 0, 'branch_limit_m_s': 90.0,
        'speeds_m_s': [9.32, 9.34, 12.0, 15.0, 30.0, 60.0],
        'chart': {'parameter': 'vertical_force_n', 'range': (5000.0, 200000.0),
                  'speed_range_m_s': (0.5, 200.0)},
        'fold_curve': [164500.0, 166000.0, 170000.0]},
    # the variant behind the Toolbox's hopfdata.m: 7 states, straight rolling bent (beta != 0);
    # the torsional Hopf point at 20 kN starts the branch, its Hopf curve is the closed loop of
    # hopfdata.m's data2; the lateral mode is at about 790 Hz (NTST of the orbits raised).
    # AUTO's Hopf test function is the real part of the complex eigenvalue nearest the axis:
    # here always the beta pair (-0.0167 +- 364.9i, c_beta / 2 I_y), so no HB point would be
    # flagged. The speed run alone overdamps beta (its pair becomes real): at straight
    # rolling the Jacobian is block-diagonal (beta apart, F_y = 0 there), so neither the
    # equilibria nor the Hopf points depend on c_beta; the orbits and the Hopf curve (its
    # Lyapunov coefficient does) run with the plant's c_beta, restored by PAR.
    'thota2009_hopfdata': {
        'speed_range_m_s': (0.5, 400.0), 'hopf_index': 0, 'branch_limit_m_s': 27.7,
        'speeds_m_s': [27.0, 27.3, 27.6], 'ntst': 80, 'bent_start': True,
        'detection_overrides': {'longitudinal_damping_nm_s_per_rad': 1.0e6},
        'chart': {'parameter': 'vertical_force_n', 'range': (2000.0, 65000.0),
                  'speed_range_m_s': (0.5, 400.0)}},
}
#: Two-parameter continuation of a Hopf point (ISW=2): codim-2 points detected (ISP=2),
#: steps up to 1 % of the parameter's range (AUTO's arclength is in raw units, (V, p)).
HOPF_CURVE = {'IPS': 1, 'ISW': 2, 'ILP': 0, 'ISP': 2, 'NTST': 20, 'NMX': 500}


def case_plant(case: str) -> str:
    """The plant of a case of PLANTS (its own name unless it says ``plant``)."""
    return PLANTS[case].get('plant', case)


def plant_dir(case: str) -> Path:
    """auto/<plant>/."""
    return REPO / 'auto' / case_plant(case)


def plant_equations(case: str) -> Path:
    """auto/<plant>/<plant>.f90."""
    return plant_dir(case) / f'{case_plant(case)}.f90'


def plant_output(case: str) -> Path:
    """auto/<plant>/auto_output.json (auto_output.<case>.json for a further case)."""
    name = 'auto_output.json' if case == case_plant(case) else f'auto_output.{case}.json'
    return plant_dir(case) / name


def plant_values(case: str) -> dict:
    """The plant's shipped values with the case's overrides, in the order of its parameters."""
    sys.path.insert(0, str(REPO))
    from shimmy_ros.core.plants import get
    values = {k: float(v) for k, v in get(case_plant(case)).defaults().items()}
    values.update(PLANTS[case].get('overrides', {}))
    return values


def values_sha256(values: dict) -> str:
    """SHA-256 of the values as sorted JSON (the provenance of an output)."""
    return hashlib.sha256(json.dumps(values, sort_keys=True).encode()).hexdigest()


def bent_strut(values: dict) -> float:
    """Straight rolling's longitudinal bending beta: k_beta beta = F_z L sin(tau + beta).

    The starting equilibrium of the 7-state Thota variant (psi = delta = lambda = 0 there),
    by Newton; AUTO calls STPNT before it sets the constants file's PAR, so the start is given
    to AUTO as ``U`` (AUTO corrects the later points itself).
    """
    fz, length = values['vertical_force_n'], values['gear_length_m']
    rake, k = values['rake_angle_rad'], values['longitudinal_stiffness_nm_per_rad']
    beta = fz * length * math.sin(rake) / k
    for _ in range(50):
        step = (fz * length * math.sin(rake + beta) - k * beta) / (
            fz * length * math.cos(rake + beta) - k)
        beta -= step
        if abs(step) < 1e-18:
            break
    return beta


def plant_constants(plant: str, values: dict = None):
    """(equilibrium, periodic, Hopf-curve) constants of a plant, as dicts (IRS unset)."""
    spec = PLANTS[plant]
    values = plant_values(plant) if values is None else values
    names = list(values)
    lo, hi = spec['speed_range_m_s']
    par = {1: float(lo)}
    detect = dict(values, **spec.get('detection_overrides', {}))
    for i, key in enumerate(names):
        par[FIRST_GEAR_PAR + i] = float(detect[key])
    restore = {FIRST_GEAR_PAR + names.index(key): float(values[key])
               for key in spec.get('detection_overrides', {})}
    ndim = {'towed_wheel': 3, 'somieski1997': 3, 'thota2009': 5,
            'thota2009_hopfdata': 7}[case_plant(plant)]
    common = dict(COMMON, NDIM=ndim, NPAR=FIRST_GEAR_PAR + len(names))
    eq = dict(common, **EQUILIBRIUM, PAR=par)
    if spec.get('bent_start'):
        eq['U'] = {5: bent_strut(values)}
    eq['UZSTOP'] = {1: float(hi)}
    eq['DS'] = 0.02
    po = dict(common, **PERIODIC, IRS=0, UZR={1: [float(v) for v in spec['speeds_m_s']]},
              UZSTOP={1: [float(lo), float(spec['branch_limit_m_s'])]})
    po['NMX'] = 600
    if 'ntst' in spec:
        po['NTST'] = int(spec['ntst'])
    if restore:
        po['PAR'] = restore
    chart = spec['chart']
    index = FIRST_GEAR_PAR + names.index(chart['parameter'])
    (clo, chi), (vlo, vhi) = chart['range'], chart['speed_range_m_s']
    hb = dict(common, **HOPF_CURVE, IRS=0, ICP=[1, index], DS=(chi - clo) / 2000.0,
              DSMAX=(chi - clo) / 100.0, THL={11: 0.0},
              UZSTOP={1: [float(vlo), float(vhi)], index: [float(clo), float(chi)]})
    if restore:
        hb['PAR'] = restore
    return eq, po, hb


def _dedupe(points, keys=('speed_m_s', 'parameter')):
    out = []
    for p in points:
        if not any(p['kind'] == o['kind'] and all(
                abs(p[k] - o[k]) <= 1e-5 * (1.0 + abs(o[k])) for k in keys) for o in out):
            out.append(p)
    return out


def _once(points):
    """Orbits of a branch that passes them again (back from a Hopf point) kept once."""
    out = []
    for p in points:
        if not any(abs(p['speed_m_s'] - o['speed_m_s']) < 1e-6 and abs(
                p['psi_amplitude_rad'] - o['psi_amplitude_rad']) < 1e-3 * o['psi_amplitude_rad']
                for o in out):
            out.append(p)
    return out


def run_plant(plant: str, exe: Path, work: Path, values: dict = None) -> dict:
    """AUTO's results for one plant (JSON-ready), with the constants it ran with."""
    values = plant_values(plant) if values is None else values
    spec = PLANTS[plant]
    names = list(values)
    eq, po, hb = plant_constants(plant, values)
    out = {'plant': case_plant(plant), 'case': plant}
    eq_text = constants_text(eq, case_plant(plant))
    rows, t_eq = _run(exe, work, eq_text)
    out['constants_equilibrium'] = eq_text
    hopfs = [r for r in rows if r['type'] == 'HB']
    out['hopf_points'] = [{'speed_m_s': r['PAR(1)'], 'label': r['label']} for r in hopfs]
    shutil.copy(work / 'fort.8', work / 's.eq')
    # the Hopf frequencies: AUTO's s-file of each HB point carries its period in PAR(11)
    start = hopfs[spec['hopf_index']]
    po['IRS'] = start['label']
    po_text = constants_text({'IPS': 2, **{k: v for k, v in po.items() if k != 'IPS'}},
                             case_plant(plant))
    prow, t_po = _run(exe, work, po_text, restart=work / 's.eq')
    shutil.copy(work / 'fort.8', work / 'fort.8.po')
    out['constants_periodic'] = po_text
    first = prow[0]
    out['hopf'] = {'speed_m_s': start['PAR(1)'], 'period_s': first['PERIOD'],
                   'frequency_hz': 1.0 / first['PERIOD']}

    # a branch that reaches another Hopf point turns back there along the same orbits (an
    # LP of zero amplitude): each orbit is kept once, the zero-amplitude LP is not a fold
    top = max(_amplitude(r) for r in prow)
    out['folds'] = _once([_orbit(r) for r in prow if r['type'] == 'LP'
                          and _amplitude(r) > 1e-4 * top])
    out['torus'] = _once([_orbit(r) for r in prow if r['type'] == 'TR'])
    out['period_doubling'] = _once([_orbit(r) for r in prow if r['type'] == 'PD'])
    out['cycles'] = _once([_orbit(r) for r in prow if r['type'] == 'UZ'
                           and min(abs(r['PAR(1)'] - v) for v in spec['speeds_m_s']) < 1e-6])
    out['branch_points'] = len(prow)
    out['end_speed_m_s'] = prow[-1]['PAR(1)']
    # the Hopf curve through the start point, both ways, with AUTO's codim-2 points
    chart = spec['chart']
    column = f'PAR({FIRST_GEAR_PAR + names.index(chart["parameter"])})'
    hb['IRS'] = start['label']
    curve, codim2, t_hb = [], [], [0.0, 0.0]
    texts = []
    for sign in (1.0, -1.0):
        text = constants_text(dict(hb, DS=sign * hb['DS']), case_plant(plant))
        texts.append(text)
        hrows, t = _run(exe, work, text, restart=work / 's.eq')
        t_hb = [t_hb[0] + t[0], t_hb[1] + t[1]]
        part = [{'speed_m_s': r['PAR(1)'], 'parameter': r[column],
                 'frequency_hz': 1.0 / r['PAR(11)'] if r.get('PAR(11)') else None}
                for r in hrows]
        curve.append(part)
        for r in hrows:
            if r['type'] in ('GH', 'HH', 'ZH', 'BT') and r['point'] > 1:
                codim2.append({'kind': r['type'], 'speed_m_s': r['PAR(1)'],
                               'parameter': r[column]})
    out['constants_hopf_curve'] = texts
    if spec.get('fold_curve'):
        # the fold-of-cycles curve in (V, p), point by point: at each listed p, straight
        # rolling continued in speed, the periodic branch from its first Hopf point, and the
        # fold (LP) AUTO locates on it (AUTO's own two-parameter LP continuation of these
        # orbits stalls at the start: its Newton iterations do not converge)
        index = FIRST_GEAR_PAR + names.index(chart['parameter'])
        fold_curve = []
        for value in spec['fold_curve']:
            eq_p = dict(eq, PAR={**eq['PAR'], index: float(value)})
            erows, _ = _run(exe, work, constants_text(eq_p, case_plant(plant)))
            first_hb = [r for r in erows if r['type'] == 'HB'][0]
            shutil.copy(work / 'fort.8', work / 's.fold')
            po_p = dict(po, IRS=first_hb['label'], UZR={}, NMX=200)
            frows, _ = _run(exe, work, constants_text(
                {'IPS': 2, **{k: v for k, v in po_p.items() if k != 'IPS'}}, case_plant(plant)),
                restart=work / 's.fold')
            lps = [r for r in frows if r['type'] == 'LP' and _amplitude(r) > 1e-6]
            fold_curve.append({'parameter': float(value), 'hopf_speed_m_s': first_hb['PAR(1)'],
                               'fold_speed_m_s': lps[0]['PAR(1)'] if lps else None,
                               'psi_amplitude_rad': _amplitude(lps[0]) if lps else None})
        out['fold_curve'] = {'parameter': chart['parameter'], 'points': fold_curve}
    out['hopf_curve'] = {'parameter': chart['parameter'], 'forward': curve[0],
                         'backward': curve[1], 'points': len(curve[0]) + len(curve[1])}
    out['codim2'] = _dedupe(codim2)
    out['time_s'] = t_eq[0] + t_po[0]
    out['cpu_s'] = t_eq[1] + t_po[1]
    out['hopf_curve_time_s'] = t_hb[0]
    out['hopf_curve_cpu_s'] = t_hb[1]
    return out


def run_plant_all(plant: str) -> dict:
    """Compile the plant's equations and run it; the oracle's results with provenance."""
    equations = plant_equations(plant)
    values = plant_values(plant)
    with tempfile.TemporaryDirectory(prefix='shimmy_auto_') as tmp:
        work = Path(tmp)
        exe = _link(work, equations)
        result = run_plant(plant, exe, work, values)
    return {
        'provenance': {
            **_provenance(equations),
            'values': values,
            'values_sha256': values_sha256(values),
            'amplitude': AMPLITUDE,
        },
        'result': result,
    }


def write_plant(plant: str, result: dict) -> None:
    """Write auto/<plant>/auto_output.json and its constants files."""
    plant_output(plant).write_text(json.dumps(result, indent=1) + '\n')
    case = result['result']
    d = plant_dir(plant)
    (d / f'c.{plant}.eq').write_text(case['constants_equilibrium'])
    (d / f'c.{plant}.po').write_text(case['constants_periodic'])
    for i, text in enumerate(case['constants_hopf_curve']):
        (d / f'c.{plant}.hb{i + 1}').write_text(text)


def main(argv=None) -> int:
    """Entry point: run AUTO, print or write its results."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--write', action='store_true',
                        help='write auto/<plant>/auto_output*.json and the constants files')
    parser.add_argument('--case', action='append', choices=sorted(CASES),
                        help='run only this dsj2023 case (repeatable; default: all)')
    parser.add_argument('--plant', action='append', choices=['dsj2023', *sorted(PLANTS)],
                        help='run only this plant (repeatable; default: all)')
    args = parser.parse_args(argv)
    if not available():
        print(f'run_auto: AUTO-07p (at {auto_dir()}) or gfortran is not installed: '
              'apt-get install -y auto-07p gfortran', file=sys.stderr)
        return 2
    plants = args.plant or (['dsj2023'] if args.case else ['dsj2023', *PLANTS])
    for plant in plants:
        if plant == 'dsj2023':
            continue
        other = run_plant_all(plant)
        if args.write:
            write_plant(plant, other)
            print(f'wrote {plant_output(plant).relative_to(REPO)}', file=sys.stderr)
        else:
            print(json.dumps(other, indent=1))
    if 'dsj2023' not in plants:
        return 0
    result = run_all(args.case)
    text = json.dumps(result, indent=1) + '\n'
    if args.write:
        OUTPUT.write_text(text)
        for name, case in result['cases'].items():
            (AUTO_MODEL_DIR / f'c.{name}.eq').write_text(case['constants_equilibrium'])
            if 'constants_periodic' in case:
                (AUTO_MODEL_DIR / f'c.{name}.po').write_text(case['constants_periodic'])
        print(f'wrote {OUTPUT.relative_to(REPO)}', file=sys.stderr)
    else:
        print(text, end='')
    return 0


if __name__ == '__main__':
    sys.exit(main())
