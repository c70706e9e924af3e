"""The progress bar of long work: fraction, amounts, rate, ETA; a log gets lines, a tty redraws."""

import io

from shimmy_ros.core.progress import duration_text, Progress


class _Tty(io.StringIO):
    def isatty(self):
        return True


def test_the_line_tells_fraction_amount_rate_and_time_left():
    bar = Progress(1000, 'study', 'samples', lambda n: f'{n:.0f}', lambda r: f'{r:.1f}/s',
                   done=200, stream=io.StringIO())
    bar.add(300)                                   # 300 done in this run, 500 left
    line = bar.line(now=bar.t0 + 3.0)
    assert line.startswith('study [' + '#' * 15 + ' ' * 15 + ']  50.0% 500/1000 samples')
    assert '100.0/s' in line and '3 s elapsed' in line and 'ETA 5 s' in line
    bar.add(500)
    assert bar.line(now=bar.t0 + 8.0).endswith('done')


def test_a_log_gets_whole_lines_and_a_terminal_one_redrawn_line():
    log, tty = io.StringIO(), _Tty()
    for stream in (log, tty):
        bar = Progress.simulated(10.0, 'simulating', stream=stream)
        bar.update(2.5, force=True)
        bar.update(10.0, force=True)
        bar.close()
    assert log.getvalue().count('\n') == 3 and '\r' not in log.getvalue()
    assert tty.getvalue().count('\r') == 3 and tty.getvalue().endswith('\n')
    assert '10.00/10.00 s simulated' in tty.getvalue() and 'x real time' in tty.getvalue()


def test_durations_read_as_people_write_them():
    assert [duration_text(s) for s in (42, 185, 7620)] == ['42 s', '3 min 05 s', '2 h 07 min']
