"""shimmy_stability --chart: the two-parameter chart of any plant, printed and drawn."""

import json

import pytest

from shimmy_ros.core.plants import towed_wheel
from shimmy_ros.tools import stability_cli


def test_chart_json_matches_the_closed_form_and_the_png_is_written(tmp_path, capsys):
    png = tmp_path / 'chart.png'
    assert stability_cli.main(['--model', 'towed_wheel', '--json', '--chart',
                               'torsional_stiffness_nm_per_rad:2000:30000', '--chart-speeds',
                               '0.5:20', '--chart-file', str(png)]) == 0
    result = json.loads(capsys.readouterr().out)
    assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and result['figure'] == str(png)
    assert result['regions'] == ['stable', 'torsional'] and result['codim2'] == []
    values = towed_wheel.TowedWheel().defaults()
    points = result['curves'][0]['points']
    assert len(points) > 20
    for p in points:
        assert p['parameter'] == pytest.approx(
            towed_wheel.boundary_stiffness(values, p['speed_m_s']), rel=1e-6)


@pytest.mark.parametrize('argv, text', [
    (['--chart', 'nope:1:2'], "'nope' is not a numeric parameter"),
    (['--chart', 'tire_law:1:2'], "'tire_law' is not a numeric parameter"),
    (['--chart', 'caster_length_m:2:1'], 'MIN < MAX'),
    (['--model', 'thota2009', '--damper-gain', '2'],
     "--damper-gain: model 'thota2009' has no rig"),
    (['--model', 'towed_wheel', '--chart', 'caster_length_m:-1:1'],
     "--chart caster_length_m:-1:1: parameter 'caster_length_m' = -1.0 m is outside"),
    (['--chart', 'torsional_damping_nm_s_per_rad:-1:5'], 'must be non-negative'),
    (['--model', 'nope', '--chart', 'caster_length_m:0:1'], "invalid choice: 'nope'"),
    (['--model', 'towed_wheel', '--chart', 'caster_length_m:0:1', '--set', 'bogus=1'],
     "unknown parameter 'bogus'"),
    (['--chart', 'caster_length_m:0:1', '--chart-folds', '-1'], '--chart-folds = -1 is outside'),
    (['--chart', 'caster_length_m:0:1', '--chart-folds', '2.5'], '--chart-folds must be an '
     'integer'),
])
def test_bad_chart_input_is_one_line_and_status_2(argv, text, capsys):
    assert stability_cli.main(argv) == 2
    err = capsys.readouterr().err
    assert text in err and len(err.strip().splitlines()) == 1


def test_text_chart_of_a_thota_box_lists_curves_and_hopf_hopf_points(tmp_path, capsys):
    assert stability_cli.main(['--model', 'thota2009', '--chart', 'vertical_force_n:1.2e5:1.7e5',
                               '--chart-speeds', '3:15', '--chart-file',
                               str(tmp_path / 't.png')]) == 0
    out = capsys.readouterr().out
    assert out.startswith('thota2009: ') and 'Hopf curve 1' in out
    assert '  HH  V = ' in out and 'second mode' in out
