"""The node's input decoders from CDR bytes agree with the general codec, and refuse early."""

import numpy as np
import pytest

from shimmy_ros.core.errors import ShimmyError
from shimmy_ros.core.formats import inputs
from shimmy_ros.core.formats import messages as msgs
from shimmy_ros.core.formats.cdr import MessageLibrary
from shimmy_ros.core.physics import runway

LIB = MessageLibrary()
PATH = LIB.codec(msgs.PATH)
TWIST = LIB.codec(msgs.TWIST_STAMPED)


def _general(data, max_points):
    try:
        return msgs.profile_from_path(PATH.decode(data), max_points), None
    except ShimmyError as exc:
        return None, exc.kind


def _fast(data, max_points):
    try:
        return inputs.profile_from_cdr(data, max_points), None
    except ShimmyError as exc:
        return None, exc.kind


def test_profiles_decode_as_the_general_codec_does():
    rng = np.random.default_rng(7)
    for n in (2, 3, 4, 17):
        s = np.cumsum(rng.uniform(0.1, 2.0, n))
        profile = runway.RunwayProfile(s, rng.normal(0.0, 0.01, n), {})
        data = PATH.encode(msgs.path_from_profile(123, profile))
        fast, general = _fast(data, 100)[0], _general(data, 100)[0]
        assert np.array_equal(fast.distance_m, general.distance_m)
        assert np.array_equal(fast.elevation_m, general.elevation_m)
        assert fast.source == general.source


def test_damaged_profiles_get_the_general_codecs_outcome():
    """Every cut and 2000 seeded bit flips: accepted with the same points, or refused."""
    profile = runway.cosine_bump(0.02, 1.0, 3.0)
    data = PATH.encode(msgs.path_from_profile(5, profile))
    cases = [data[:cut] for cut in range(0, len(data), 7)]
    rng = np.random.default_rng(11)
    for _ in range(2000):
        damaged = bytearray(data)
        damaged[rng.integers(len(data))] ^= 1 << int(rng.integers(8))
        cases.append(bytes(damaged))
    for case in cases:
        fast, fast_kind = _fast(case, 1000)
        general, general_kind = _general(case, 1000)
        assert (fast is None) == (general is None), (fast_kind, general_kind)
        if fast is not None:
            assert np.array_equal(fast.distance_m, general.distance_m)
            assert np.array_equal(fast.elevation_m, general.elevation_m)


def test_oversized_inputs_are_refused_from_their_length_or_count():
    big = runway.RunwayProfile(np.arange(2000.0), np.zeros(2000), {})
    data = PATH.encode(msgs.path_from_profile(0, big))
    error = inputs.check_path_size(len(data), data[:4096], 1000)
    assert error is not None and error.kind == 'profile_oversized' and '2000 poses' in str(error)
    assert inputs.check_path_size(len(data), data[:4096], 5000) is None
    huge = inputs.check_path_size(80_000_000, data[:64], 200_000)
    assert huge is not None and huge.kind == 'profile_oversized'
    with pytest.raises(ShimmyError, match='2000 poses, more than the limit of 1000'):
        inputs.profile_from_cdr(data, 1000)


def test_velocity_from_bytes_validated_and_sized():
    assert inputs.speed_from_cdr(TWIST.encode(msgs.twist(1, 12.5))) == 12.5
    for speed, kind in ((float('nan'), 'velocity_non_finite'), (-1.0, 'velocity_negative'),
                        (1e6, 'velocity_absurd')):
        with pytest.raises(ShimmyError) as caught:
            inputs.speed_from_cdr(TWIST.encode(msgs.twist(1, speed)))
        assert caught.value.kind == kind
    long_frame = msgs.twist(1, 3.0)
    long_frame['header']['frame_id'] = 'x' * 2000
    with pytest.raises(ShimmyError) as caught:
        inputs.speed_from_cdr(TWIST.encode(long_frame))
    assert caught.value.kind == 'velocity_oversized'
    data = TWIST.encode(msgs.twist(1, 3.0))
    for cut in range(len(data) - 3):
        with pytest.raises(ShimmyError):
            inputs.speed_from_cdr(data[:cut])
