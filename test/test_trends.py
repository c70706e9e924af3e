"""Findings 4-6 as trends over a range on the shipped set, and how the set was identified.

The ranges are the paper module's (``paper.*_TREND_*``, issue 12): MTOW x0.7-x1.5, I_pw
x0.25-x1.5, l_g 0.4-1.0 m. Each curve is checked here at more points than the CLI prints.
"""

import math
import subprocess
import sys

import numpy as np
import pytest

from conftest import load_script, REPO
from shimmy_ros.core.analysis import paper, stability
from shimmy_ros.core.physics.parameters import (
    DEFAULT_GEAR_FILE_NAME, field_names, load_parameters, PACKAGE_CONFIG_DIR)

SHIPPED = PACKAGE_CONFIG_DIR / DEFAULT_GEAR_FILE_NAME


@pytest.fixture(scope='module')
def gear():
    return load_parameters().with_gyroscopic(True)


@pytest.fixture(scope='module')
def identification():
    return load_script('scripts/identify_parameters.py')


def test_critical_velocity_falls_monotonically_with_mass_x07_to_x15(gear):
    trend = paper.mass_trend(gear, points=17)
    assert trend.x[0] == pytest.approx(0.7 * gear.aircraft_mass_kg)
    assert trend.x[-1] == pytest.approx(1.5 * gear.aircraft_mass_kg)
    assert all(math.isfinite(v) for v in trend.y)
    assert np.all(np.diff(trend.y) < 0.0), trend.y
    assert trend.monotonic


def test_critical_velocity_rises_monotonically_as_wheel_inertia_falls_x025_to_x15(gear):
    trend = paper.wheel_inertia_trend(gear, points=11)
    assert trend.x[0] == pytest.approx(0.25 * gear.wheel_polar_inertia_kg_m2)
    assert trend.x[-1] == pytest.approx(1.5 * gear.wheel_polar_inertia_kg_m2)
    assert all(math.isfinite(v) for v in trend.y)     # an onset at every inertia
    assert np.all(np.diff(trend.y) < 0.0), trend.y
    assert trend.monotonic


def test_growth_at_30_m_s_falls_monotonically_with_gear_length_04_to_10_m(gear):
    trend = paper.gear_length_trend(gear, points=25)
    assert (trend.x[0], trend.x[-1]) == pytest.approx((0.4, 1.0))
    assert np.all(np.diff(trend.y) < 0.0), trend.y
    assert trend.monotonic
    # the curve is the least stable eigenvalue's real part, computed independently here
    direct = [stability.least_stable(gear.replace(gear_length_m=x), 30.0).real
              for x in (0.4, 0.7, 1.0)]
    assert direct == pytest.approx([trend.y[0], trend.y[12], trend.y[24]], abs=1e-9)


def test_gear_length_trend_does_not_reach_down_to_03_m(gear):
    # the documented limit (docs/default_gear.md, paper.GEAR_LENGTH_TREND_RANGE_M): below the
    # plausible range the growth rate at 30 m/s rises with gear length, so the stated range
    # starts at 0.4
    growth = [stability.least_stable(gear.replace(gear_length_m=x), 30.0).real
              for x in (0.3, 0.4)]
    assert growth[0] < growth[1]


def test_trend_monotonic_verdict():
    def trend(y, falls=True):
        return paper.Trend(4, 'claim', 'aircraft_mass_kg', 'x', tuple(range(len(y))), 'y',
                           tuple(y), falls)
    assert trend([3.0, 2.0, 1.0]).monotonic
    assert not trend([3.0, 3.0, 1.0]).monotonic
    assert not trend([1.0, 2.0, 3.0]).monotonic and trend([1.0, 2.0, 3.0], False).monotonic
    assert trend([math.inf, 2.0, 1.0]).monotonic        # stable at the first point only
    assert not trend([math.inf, math.inf, 1.0]).monotonic
    assert trend([math.inf, 2.0]).to_dict()['y'] == [None, 2.0]


def test_check_trends_prints_a_curve_per_trend(gear):
    trends = paper.check_trends(gear)
    assert [t.number for t in trends] == [4, 5, 6]
    for t in trends:
        lines = t.lines()
        assert len(lines) == 3 and lines[2].startswith('monotonic over')
        assert len(lines[1].split()) >= paper.TREND_POINTS[t.number] + 2


def test_inertia_split_and_lateral_arm_are_the_stated_estimates(gear, identification):
    i_pw, i_pt, parts = identification.polar_inertias()
    assert gear.wheel_polar_inertia_kg_m2 == pytest.approx(i_pw, abs=5e-4)
    assert gear.tire_polar_inertia_kg_m2 == pytest.approx(i_pt, abs=5e-4)
    # I_pt (casing and tube) is a part of I_pw (everything spinning on the axle)
    assert i_pt < i_pw and i_pw == pytest.approx(i_pt + parts['wheel'])
    # a usual radius of gyration for a wheel and tire: about 0.7 of the rolling radius
    assert 0.6 < parts['radius_of_gyration_m'] / gear.wheel_radius_m < 0.75
    assert gear.attachment_lateral_arm_m == 0.0


def test_every_value_has_its_provenance(identification):
    provenance = identification.read_provenance(SHIPPED)
    assert sorted(provenance) == sorted(field_names())
    for name in identification.IDENTIFIED:
        assert provenance[name].startswith('identified: ')
        assert 'trends of 4-6' in provenance[name] or name == identification.TUNED
    assert 'tuned by root finding' in provenance[identification.TUNED]
    for name in ('wheel_polar_inertia_kg_m2', 'tire_polar_inertia_kg_m2',
                 'attachment_lateral_arm_m'):
        assert provenance[name].startswith('estimate: ')
    assert 'not an addition' in provenance['tire_polar_inertia_kg_m2']


def test_rewriting_the_shipped_set_reproduces_the_file(identification, tmp_path):
    # fields the script does not own keep their value and provenance from the shipped file
    out = tmp_path / 'again.yaml'
    identification.write_yaml(load_parameters(SHIPPED), {}, out)
    assert out.read_text() == SHIPPED.read_text()


def test_identification_reruns_and_reproduces_the_shipped_values(tmp_path):
    # the local stage from the recorded global optimum, then the tuning, from this checkout;
    # the global stage (seeded, about 10 min) is the by-hand command in docs/default_gear.md
    out = tmp_path / 'identified.yaml'
    result = subprocess.run(
        [sys.executable, 'scripts/identify_parameters.py', '--local', '--output', str(out)],
        cwd=REPO, capture_output=True, text=True, timeout=900)
    assert result.returncode == 0, result.stdout + result.stderr
    assert out.read_text() == SHIPPED.read_text()
    assert result.stdout.count('[PASS]') == 9 and '[FAIL]' not in result.stdout


def test_docs_parameter_table_shows_the_shipped_values(identification):
    shipped = load_parameters()
    text = (REPO / 'docs' / 'model.md').read_text()
    table = text.split('Gear parameters (`config/', 1)[1].split('\n\n', 2)[1]
    checked = set()
    for row in table.splitlines()[2:]:
        cells = [c.strip() for c in row.strip('|').split('|')]
        names = [n.strip(' `') for n in cells[1].split(',')]
        defaults = [d.strip() for d in cells[4].split(',')]
        if len(defaults) == 1:
            defaults = defaults * len(names)
        for name, default in zip(names, defaults):
            value = getattr(shipped, name)
            if isinstance(value, bool):
                assert default == str(value).lower(), name
            elif isinstance(value, str):
                assert default.strip('`') == value, name
            else:
                assert float(default) == value, (name, default, value)
            checked.add(name)
    owned = set(identification.IDENTIFIED) | set(identification.ESTIMATES)
    assert owned | {identification.DERIVED} <= checked
