#!/usr/bin/env python3
"""Run AUTO-07p on the 5-DOF gear (auto/dsj2023/) and write its results as an oracle.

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

    python scripts/run_auto.py              # print the results (JSON)
    python scripts/run_auto.py --write      # also write auto/dsj2023/auto_output.json and
                                            # the constants files auto/dsj2023/c.*

Needs the Debian packages auto-07p and gfortran (``AUTO_DIR`` overrides /usr/lib/auto-07p).
"""

import argparse
import datetime
import hashlib
import json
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
         9: 'EP', -9: 'MX'}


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


def constants_text(values: dict) -> str:
    """An AUTO-07p constants file (keyword form) with these values."""
    lines = ["e = 'dsj2023'"] + [f'{key} = {_format(val)}' for key, val in values.items()]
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
        row.update(branch=abs(br), point=abs(pt), type=TYPES.get(ty, str(ty)), label=lab,
                   stable=pt < 0)
        rows.append(row)
    return rows


def _link(build: Path) -> Path:
    shutil.copy(EQUATIONS, build / 'dsj2023.f90')
    flags = ['-O2', '-std=legacy', '-fopenmp']
    subprocess.run(['gfortran', *flags, '-c', 'dsj2023.f90', '-o', 'dsj2023.o'], cwd=build,
                   check=True, capture_output=True)
    objs = sorted(str(p) for p in (auto_dir() / 'lib').glob('*.o'))
    subprocess.run(['gfortran', '-fopenmp', 'dsj2023.o', *objs, '-o', 'dsj2023.exe'],
                   cwd=build, check=True, capture_output=True)
    return build / 'dsj2023.exe'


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

    def point(r):
        return {'speed_m_s': r['PAR(1)'], 'psi_amplitude_rad': _amplitude(r),
                'psi_max_rad': r['PAR(5)'], 'psi_min_rad': r['PAR(6)'],
                'period_s': r['PERIOD'], 'frequency_hz': 1.0 / r['PERIOD'],
                'stable': r['stable']}

    out['folds'] = [point(r) for r in rows if r['type'] == 'LP']
    out['torus'] = [point(r) for r in rows if r['type'] == 'TR']
    out['period_doubling'] = [point(r) for r in rows if r['type'] == 'PD']
    listed = CASES[name]['speeds_m_s']        # not the stop at the end of the branch
    out['cycles'] = [point(r) for r in rows if r['type'] == 'UZ'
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
            'generator': 'scripts/run_auto.py',
            'auto_version': auto_version(),
            'gfortran': _command_output(['gfortran', '--version']).splitlines()[0]
            if shutil.which('gfortran') else None,
            'date_utc': datetime.datetime.now(datetime.timezone.utc).isoformat(
                timespec='seconds'),
            'equations': str(EQUATIONS.relative_to(REPO)),
            'equations_sha256': hashlib.sha256(EQUATIONS.read_bytes()).hexdigest(),
            'gear_file': str(gear_file.relative_to(REPO)) if gear_file.is_relative_to(REPO)
            else str(gear_file),
            'gear_sha256': hashlib.sha256(gear_text).hexdigest(),
            'compile_time_s': t_link,
            'amplitude': 'half peak-to-peak psi over the collocation mesh (GETP MAX/MIN)',
        },
        'cases': results,
    }


def main(argv=None) -> int:
    """Entry point: run AUTO, print or write its results."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--write', action='store_true',
                        help=f'write {OUTPUT.relative_to(REPO)} and the constants files')
    parser.add_argument('--case', action='append', choices=sorted(CASES),
                        help='run only this case (repeatable; default: all)')
    args = parser.parse_args(argv)
    if not available():
        print(f'run_auto: AUTO-07p (at {auto_dir()}) or gfortran is not installed: '
              'apt-get install -y auto-07p gfortran', file=sys.stderr)
        return 2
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
