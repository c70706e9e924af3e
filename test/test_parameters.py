"""Gear parameters: loading, validation with named errors, derived values, provenance."""

import dataclasses
import math

import pytest
import yaml

from shimmy_ros.core.errors import ParameterError
from shimmy_ros.core.physics.parameters import (
    apply_overrides, default_parameter_file, field_names, from_mapping, GearParameters,
    load_parameters, outside_plausible_range, parse_override)


@pytest.fixture(scope='module')
def default_values():
    return yaml.safe_load(default_parameter_file().read_text())


def test_default_file_loads_every_field(default_values):
    params = load_parameters()
    assert set(default_values) == set(field_names())
    for name in field_names():
        assert getattr(params, name) == default_values[name]


def test_derived_values_follow_section_2_and_eqs_10_13():
    p = load_parameters()
    # section 2: the nose gear carries 20 % of the take-off weight as sprung mass
    assert p.sprung_mass_kg == pytest.approx(0.2 * p.aircraft_mass_kg)
    assert p.nominal_tire_load_n == pytest.approx(0.2 * p.aircraft_mass_kg * 9.80665)
    # eq (10): K1 = c1 + c2 Fz0
    assert p.cornering_stiffness_n_per_rad == pytest.approx(
        p.tire_c1_n_per_rad + p.tire_c2_per_rad * 0.2 * p.aircraft_mass_kg * 9.80665)
    # eq (13) by hand for e = 0.05, R = 0.18, tau = 10 deg
    q = p.replace(caster_length_m=0.05, wheel_radius_m=0.18, rake_angle_rad=math.radians(10))
    assert q.effective_caster_m == pytest.approx(
        0.05 * 0.984807753 + (0.18 + 0.05 * 0.173648178) * 0.176326981, rel=1e-8)


def test_parameters_are_frozen():
    p = load_parameters()
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.aircraft_mass_kg = 2.0


def test_default_set_inside_plausible_ranges():
    assert outside_plausible_range(load_parameters()) == []


def test_every_default_value_carries_its_provenance():
    for line in default_parameter_file().read_text().splitlines():
        if not line.strip() or line.startswith('#'):
            continue
        name, rest = line.split(':', 1)
        assert '#' in rest, f'{name} has no provenance comment'
        comment = rest.split('#', 1)[1]
        assert any(word in comment for word in ('estimate', 'identified', 'paper')), name


@pytest.mark.parametrize('key,value,fragment', [
    ('aircraft_mass_kg', -1000.0, 'must be positive'),
    ('unsprung_mass_kg', 0.0, 'must be positive'),
    ('relaxation_length_m', 0.0, 'must be positive'),
    ('tire_vertical_stiffness_n_per_m', float('nan'), 'must be finite'),
    ('yaw_inertia_kg_m2', float('inf'), 'must be finite'),
    ('torsional_damping_nm_s_per_rad', -1.0, 'must be non-negative'),
    ('tire_c3_n_per_rad3', 1e5, 'must be non-positive'),
    ('rake_angle_rad', 2.0, 'in [0, pi/2)'),
    ('nose_gear_load_fraction', 1.5, 'in (0, 1]'),
    ('nose_gear_load_fraction', 0.0, 'in (0, 1]'),
    ('wheel_radius_m', '0.18', 'must be a number'),
    ('gear_length_m', True, 'must be a number'),
    ('gyroscopic_tilting', 1.0, 'must be true or false'),
])
def test_bad_value_is_rejected_naming_key_and_value(default_values, key, value, fragment):
    values = dict(default_values, **{key: value})
    with pytest.raises(ParameterError) as err:
        from_mapping(values, source='test.yaml')
    text = str(err.value)
    assert key in text and fragment in text and 'test.yaml' in text
    assert repr(value) in text or str(value) in text


def test_unknown_key_is_rejected(default_values):
    with pytest.raises(ParameterError, match="unknown gear parameter 'wheel_mass' "
                                             r'\(did you mean wheel_radius_m\?\)'):
        from_mapping(dict(default_values, wheel_mass=3))


def test_missing_key_is_rejected(default_values):
    values = dict(default_values)
    del values['caster_length_m']
    with pytest.raises(ParameterError, match="missing gear parameter 'caster_length_m'"):
        from_mapping(values)


def test_integer_values_are_accepted_as_floats(default_values):
    p = from_mapping(dict(default_values, aircraft_mass_kg=1200))
    assert isinstance(p.aircraft_mass_kg, float) and p.aircraft_mass_kg == 1200.0


def test_file_errors_name_the_file(tmp_path):
    with pytest.raises(ParameterError, match='cannot read gear parameter file'):
        load_parameters(tmp_path / 'absent.yaml')
    bad = tmp_path / 'bad.yaml'
    bad.write_text('a: [1, 2\n')
    with pytest.raises(ParameterError, match='not valid YAML'):
        load_parameters(bad)
    listing = tmp_path / 'list.yaml'
    listing.write_text('- 1\n- 2\n')
    with pytest.raises(ParameterError, match='expected a mapping'):
        load_parameters(listing)


def test_overrides_parse_and_validate():
    p = load_parameters()
    q = apply_overrides(p, ['aircraft_mass_kg=1300', 'gyroscopic_tilting=off'])
    assert q.aircraft_mass_kg == 1300.0 and q.gyroscopic_tilting is False
    assert parse_override(' gear_length_m = 0.7 ') == ('gear_length_m', 0.7)
    with pytest.raises(ParameterError, match="unknown gear parameter 'nope'"):
        apply_overrides(p, ['nope=1'])
    with pytest.raises(ParameterError, match="'gear_length_m' must be a number.*'long'"):
        apply_overrides(p, ['gear_length_m=long'])
    with pytest.raises(ParameterError, match='name=value'):
        apply_overrides(p, ['gear_length_m'])
    with pytest.raises(ParameterError, match="'aircraft_mass_kg' must be positive"):
        apply_overrides(p, ['aircraft_mass_kg=-3'])


def test_gyroscopic_switches_all_and_each():
    p = load_parameters()
    off = p.with_gyroscopic(False)
    assert not (off.gyroscopic_tilting or off.gyroscopic_swivelling or off.gyroscopic_vertical)
    assert not off.any_gyroscopic
    one = off.replace(gyroscopic_vertical=True)
    assert one.any_gyroscopic and not one.gyroscopic_tilting


def test_replace_rejects_unknown_names():
    with pytest.raises(ParameterError, match='unknown gear parameter'):
        load_parameters().replace(wheel_mass=3.0)


def test_constructor_has_no_hidden_defaults():
    with pytest.raises(TypeError):
        GearParameters()
