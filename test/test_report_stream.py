"""The report's reductions fed chunk by chunk (analysis/run_stream.py) and summarize_file.

The streamed report must give what the whole arrays give: the same peaks across chunk
boundaries (plateaus too), the same final stretch, envelope minimum and settled tail; and
``summarize_file`` (two passes, nothing per message kept) what ``summarize(load_series())``
gives, on constant-speed, ramp, rough-runway, closed-loop, diverged and truncated runs.
"""

import math
import warnings

import numpy as np
import pytest

from shimmy_ros.core.analysis import run_report
from shimmy_ros.core.analysis.run_stream import PeakStream
from shimmy_ros.core.formats.mcap_io import TruncatedRunWarning
from shimmy_ros.tools import simulate_cli


def _same(a, b):
    """Summaries equal: numbers within 1e-12 relative (sums are chunked), the rest exactly."""
    assert sorted(a) == sorted(b)
    for key, value in a.items():
        other = b[key]
        if isinstance(value, float) and isinstance(other, float):
            assert other == pytest.approx(value, rel=1e-12, abs=1e-300), key
        else:
            assert other == value, key


def _chunks(n, rng):
    """Random chunk bounds over n samples, with single-sample chunks among them."""
    cuts = np.unique(np.concatenate(([0, n], rng.integers(0, n, 40), np.arange(5, 20))))
    return list(zip(cuts[:-1], cuts[1:]))


def test_peaks_across_chunks_are_those_of_the_whole_signal():
    from scipy.signal import find_peaks
    rng = np.random.default_rng(3)
    y = np.abs(np.sin(np.linspace(0, 40, 3000)) + 0.05 * rng.standard_normal(3000))
    y[500:520] = y[499] + 1.0                  # a plateau peak (find_peaks: its middle)
    y[1000:1300] = 0.0                         # a plateau of zeros, never a peak
    y[2000:2004] = 7.0                         # a short plateau split by chunks below
    t = np.arange(y.size) * 1e-3
    stream = PeakStream()
    got = []
    for lo, hi in _chunks(y.size, rng) + [(2001, 2001)]:
        got.append(stream.feed(t[lo:hi], y[lo:hi], t[lo:hi])[0])
    want = t[find_peaks(y)[0]]
    assert np.array_equal(np.concatenate(got), want)
    assert want.size > 20 and t[509] in want and t[2001] in want


@pytest.mark.parametrize('case', ['decaying', 'ramp', 'limit_cycle'])
def test_summary_fed_in_chunks_equals_the_whole_arrays(case):
    t = np.arange(20000) * 1e-3
    if case == 'decaying':
        v = np.full(t.size, 15.0)
        psi = 1e-3 * np.exp(-0.5 * t) * np.sin(2 * math.pi * 9.6 * t)
    elif case == 'ramp':          # through onset: the envelope shrinks, then grows
        v = 10.0 + t
        psi = 1e-4 * np.exp(0.05 * (t - 10.0) ** 2) * np.sin(2 * math.pi * 9.6 * t)
    else:                         # speed changes, then a steady cycle at constant speed
        v = np.where(t < 8.0, 20.0 + t, 28.0)
        psi = 0.1 * np.tanh(t) * np.sin(2 * math.pi * 9.5 * t)
    series = run_report.RunSeries('x', t, psi, psi, v, 100 * psi, False, {})
    whole = run_report.summarize(series)
    from shimmy_ros.core.analysis.run_stream import RunReduction
    r, measured = run_report._reduction(v[-1])
    guess, guessed = run_report._reduction(None)
    rng = np.random.default_rng(1)
    for lo, hi in _chunks(t.size, rng):
        for reduction in (r, guess):
            reduction.states(t[lo:hi], psi[lo:hi], v[lo:hi])
            reduction.force(100 * psi[lo:hi])
    none = np.zeros(0)
    _same(whole, run_report._summary('x', r, False, {}, measured, none))
    # the report windows (the verdict's measurements, every second) as whole arrays give them
    ends = np.arange(t[0] + 1.0, t[-1] + 1e-9, 1.0)
    assert [m.time_s for m in measured] == pytest.approx(list(ends), abs=1e-12)
    for m in measured:
        last = (t > m.time_s - 1.0 - 1e-12) & (t <= m.time_s + 1e-12)
        assert m.amplitude_rad == np.max(np.abs(psi[last]))
    # without the final speed up front: the guessed final stretch holds for a run that
    # ends at a constant speed (and when it holds, it gives the same figures)
    assert guess.exact() or case == 'ramp'
    if guess.exact():
        _same(whole, run_report._summary('x', guess, False, {}, guessed, none))
    # a slow ramp whose final band spans chunks: the guess cannot tell, and says so
    slow = RunReduction(None, 0.01, 0.02, 0.5)
    for lo in range(0, t.size, 100):
        slow.states(t[lo:lo + 100], psi[lo:lo + 100], 10.0 + 0.01 * t[lo:lo + 100])
    assert not slow.exact()
    # and the figures are there: the estimate, the onset, the settled cycle of each signal
    if case == 'decaying':
        assert whole['growth_rate_per_s'] == pytest.approx(-0.5, rel=0.02)
    elif case == 'ramp':          # the envelope's minimum: at t = 10 s, 20 m/s
        assert r.onset()[1] == pytest.approx(run_report.onset_speed(t, v, psi), abs=1e-9)
        assert r.onset()[1] == pytest.approx(20.0, abs=0.2)
    else:
        assert whole['limit_cycle_amplitude_rad'] == pytest.approx(0.1, rel=1e-3)


def test_summarize_file_equals_summarize_of_the_series(tmp_path):
    files = []
    for name, args, status in (
            ('constant', ['--speed', '15', '--duration', '3'], 0),
            ('ramp', ['--ramp', '12:1:21', '--duration', '12'], 0),
            ('rough', ['--speed', '25', '--duration', '6', '--runway', 'iso8608:C:7'], 0),
            ('loop', ['--speed', '25', '--duration', '2', '--damper-gain', '10'], 0),
            ('diverging', ['--speed', '80', '--duration', '3', '--set',
                           'tire_law=paper_cubic'], 1)):
        path = tmp_path / f'{name}.mcap'
        assert simulate_cli.main(args + ['-o', str(path), '--quiet']) == status
        files.append(path)
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(files[1].read_bytes()[:files[1].stat().st_size // 2])
    files.append(cut)
    verdicts = []
    for path in files:
        with warnings.catch_warnings():
            warnings.simplefilter('ignore', TruncatedRunWarning)
            want = run_report.summarize(run_report.load_series(path))
            got = run_report.summarize_file(path)
        _same(want, got)
        verdicts.append(got['verdict'])
    assert verdicts[-2] == 'diverged' and 'commands' in run_report.summarize_file(files[3])


def test_report_windows_fed_in_chunks_are_those_of_the_whole_run():
    from shimmy_ros.core.analysis.run_stream import RunReduction
    rng = np.random.default_rng(7)
    t = np.cumsum(rng.uniform(0.5e-3, 1.5e-3, 9000))        # uneven, with a gap
    t[5000:] += 1.7
    psi, v = np.sin(40 * t), 10.0 + t
    want = []
    for end in np.searchsorted(t, np.arange(t[0] + 1.0, t[-1] + 1e-9, 1.0), 'right').tolist():
        lo = int(np.searchsorted(t, t[end - 1] - 2.0, 'left'))
        want.append((t[lo:end], psi[lo:end], v[lo:end]))
    got = []
    r = RunReduction(None, 0.01, 0.02, 0.5, on_window=lambda *w: got.append(w))
    for lo, hi in _chunks(t.size, rng):
        r.states(t[lo:hi], psi[lo:hi], v[lo:hi])
    r.finish()
    assert len(got) == len(want) > 8
    for a, b in zip(got, want):
        assert all(np.array_equal(x, y) for x, y in zip(a, b))
