"""Fuzzing the tools with hostile run files and inputs: one clear outcome, bounded, always.

Every case runs a tool's ``main`` in a child process (fuzz_child.py, many cases in one
process) and must end with exit status 0 (its stderr lines, if any, ``<tool>: warning: ...``)
or 2 (exactly one ``<tool>: error: ...`` line), never a traceback, an internal error or an
out-of-memory, each line at most the message limit, within a generous wall-time bound (a
hang guard, not a timing assertion), with the child's peak resident memory under 512 MB.
A report that succeeds on a damaged file is a correct partial result: no more samples and
no larger peak than the intact file's.

The corpus (seeded): run files cut at every record boundary and at random bytes, with
flipped bytes, zstd bombs and huge declared lengths, crafted metadata values of every
wrong type, size and value (top-level keys, node parameters, start state, profile points),
crafted log times, non-MCAP and foreign MCAP files, special paths (FIFO, /dev/zero, a
directory); YAML, CSV and command-line inputs like those of issue 8 for every tool; tiny
run files of millions of empty messages (the reader's message and work limits); and the
study tool's cases (study_fuzz.py: specifications, special files, scheduler peers, options,
tampered chunks and manifests).

Size: about 2500 cases, under a minute on two loaded cores. A larger corpus by hand:
``SHIMMY_FUZZ_SCALE=20 SHIMMY_FUZZ_SEED=7 python -m pytest test/test_fuzz.py`` (the random
cuts and flips scale with SHIMMY_FUZZ_SCALE; any seed).
"""

import json
import os
from pathlib import Path
import random
import resource
import struct
import subprocess
import sys

from mcap.writer import CompressionType, Writer
import pytest
import study_fuzz
import zstandard

from conftest import REPO
from runfiles import make_run, record_offsets, rewrite
from shimmy_ros.core.errors import MAX_MESSAGE_CHARS
from shimmy_ros.core.formats import mcap_io
from shimmy_ros.core.formats.mcap_read import MAGIC
from shimmy_ros.core.run.settings import NODE_PARAMS
from shimmy_ros.tools import simulate_cli

SCALE = int(os.environ.get('SHIMMY_FUZZ_SCALE', '1'))
SEED = int(os.environ.get('SHIMMY_FUZZ_SEED', '20260815'))
PEAK_RSS_MB = 512
CASE_TIMEOUT_S = 60
#: Wrong values of every type, size and kind, for metadata entries.
WRONG = [None, True, False, 0, -1, 0.0, 1e308, -1e308, 2 ** 62, 2 ** 64 + 1, 10 ** 400,
         '', 'x' * 100_000, '/etc/passwd', [], [1, 2, 3], {}, {'a': {'b': {'c': []}}},
         [[[[[[[[[[[[[[[[]]]]]]]]]]]]]]]]]


def _json_safe(value):
    try:
        json.dumps(value)
        return True
    except ValueError:
        return False


class Corpus:
    """Files and jobs, and what a correct partial result may be."""

    def __init__(self, root: Path):
        self.root = root
        self.jobs = []
        self.limits = {}               # job index -> (samples, peak) of the intact file
        self.rng = random.Random(SEED)
        self.count = 0

    def file(self, data: bytes, name: str = 'case') -> Path:
        self.count += 1
        path = self.root / f'{self.count:05d}_{name}.mcap'
        path.write_bytes(data)
        return path

    def add(self, tool, argv, outputs=(), limit=None, timeout=CASE_TIMEOUT_S, **extra):
        if limit is not None:
            self.limits[len(self.jobs)] = limit
        self.jobs.append(dict({'tool': tool, 'argv': [str(a) for a in argv],
                               'timeout': timeout, 'cleanup': [str(p) for p in outputs]},
                              **extra))

    def run_file_tools(self, path: Path, limit=None, play=False):
        out = self.root / 'out.mcap'
        self.add('shimmy_report', [path, '--json', '-'], limit=limit)
        self.add('shimmy_resimulate', [path, '-o', out, '--quiet'], [out])
        self.add('shimmy_repair', [path, '-o', out], [out])
        if play:
            self.add('shimmy_play', [path, '--rate', '1000', '--hold', '0'])


@pytest.fixture(scope='module')
def results(tmp_path_factory):
    root = tmp_path_factory.mktemp('fuzz')
    corpus = Corpus(root)
    base = make_run(root / 'base.mcap')
    data = base.read_bytes()
    full = _intact_summary(base)
    _truncations(corpus, data, base, full)
    _flips(corpus, data, full)
    _bombs(corpus, data, base)
    _floods(corpus, data, base)
    _crafted_metadata(corpus, base)
    _crafted_messages(corpus, base)
    _not_run_files(corpus, root)
    _cli_inputs(corpus, root)
    peers = study_fuzz.Peers()
    study_fuzz.cases(corpus, root, peers)
    jobs = root / 'jobs.json'
    jobs.write_text(json.dumps(corpus.jobs))
    out = root / 'results.json'

    def guard():                    # a runaway allocation fails fast instead of swapping
        resource.setrlimit(resource.RLIMIT_AS, (6 << 30, 6 << 30))
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(REPO)] + [p for p in os.environ.get('PYTHONPATH', '').split(os.pathsep) if p]))
    proc = subprocess.run([sys.executable, str(REPO / 'test' / 'fuzz_child.py'), str(jobs),
                           str(out)], cwd=REPO, capture_output=True, text=True, env=env,
                          timeout=1800, preexec_fn=guard)
    peers.close()
    assert proc.returncode == 0, proc.stderr[-3000:]
    return corpus, json.loads(out.read_text())


def _intact_summary(path: Path):
    from shimmy_ros.core.analysis import run_report
    summary = run_report.summarize(run_report.load_series(path))
    return summary['samples'], summary['peak_shimmy_angle_rad']


def _truncations(corpus, data, base, full):
    offsets = record_offsets(base)
    cuts = set(offsets) | {offsets[-1] + k for k in (1, 4, 8)}
    cuts |= {corpus.rng.randrange(len(data)) for _ in range(120 * SCALE)}
    cuts |= set(range(0, 40))                       # inside the magic and the header
    cuts.add(len(data) * 3 // 5)
    for cut in sorted(cuts):
        path = corpus.file(data[:cut], f'cut{cut}')
        corpus.run_file_tools(path, limit=full, play=cut in (offsets[-2], len(data) * 3 // 5))
    corpus.add('shimmy_play', [base, '--rate', '1000', '--hold', '0'])


def _flips(corpus, data, full):
    for k in range(200 * SCALE):
        buf = bytearray(data)
        spots = 1 if k % 4 else corpus.rng.randint(2, 16)
        for _ in range(spots):
            at = corpus.rng.randrange(2048) if k % 2 else corpus.rng.randrange(len(buf))
            buf[at] ^= corpus.rng.randint(1, 255)
        path = corpus.file(bytes(buf), f'flip{k}')
        corpus.run_file_tools(path, limit=full, play=k % 30 == 0)


def _bombs(corpus, data, base):
    from mcap.reader import make_reader
    with open(base, 'rb') as handle:
        summary = make_reader(handle).get_summary()
    first = summary.chunk_indexes[0]
    body = first.chunk_start_offset + 9
    for size in (3 << 30, (64 << 20) + 1, 2 ** 64 - 1, 0):      # declared uncompressed size
        buf = bytearray(data)
        buf[body + 16:body + 24] = struct.pack('<Q', size)
        corpus.run_file_tools(corpus.file(bytes(buf), 'usize'))
    for length in (2 ** 60, 2 ** 64 - 1, 2 ** 31, 0):           # declared record length
        buf = bytearray(data)
        buf[first.chunk_start_offset + 1:first.chunk_start_offset + 9] = struct.pack('<Q', length)
        corpus.run_file_tools(corpus.file(bytes(buf), 'length'))
    # a real zstd bomb: 60 MiB of zeros (within the chunk limit) and one above it
    head = bytes(data[:first.chunk_start_offset])
    for size in (60 << 20, 200 << 20):
        zeros = zstandard.ZstdCompressor(level=19).compress(b'\0' * size)
        body = struct.pack('<QQQI', 0, 0, size, 0) + struct.pack('<I', 4) + b'zstd' + \
            struct.pack('<Q', len(zeros)) + zeros
        chunk = struct.pack('<BQ', 0x06, len(body)) + body
        corpus.run_file_tools(corpus.file(head + chunk, 'zbomb'))
    # a metadata record whose map declares 4 GiB, a string declaring 2^32 - 1 bytes
    for field in (struct.pack('<I', 10) + b'shimmy_ros' + struct.pack('<I', 2 ** 32 - 1),
                  struct.pack('<I', 2 ** 32 - 1) + b'shimmy_ros'):
        record = struct.pack('<BQ', 0x0C, len(field)) + field
        header_end = record_offsets(base)[1]
        corpus.run_file_tools(corpus.file(data[:header_end] + record + data[header_end:],
                                          'mapbomb'))


def _floods(corpus, data, base):
    """Tiny files with millions of empty messages: the reader's message and work limits."""
    from mcap.reader import make_reader
    with open(base, 'rb') as handle:
        summary = make_reader(handle).get_summary()
    first = summary.chunk_indexes[0]
    head = bytes(data[:first.chunk_start_offset + first.chunk_length])   # schemas, channels
    by_topic = {c.topic: cid for cid, c in summary.channels.items()}
    count = 2_000_000 * SCALE
    for topic, chunks in (('/gear_states', 8), ('/clock', 8), ('/velocity', 2)):
        record = struct.pack('<BQHIQQ', 0x05, 22, by_topic[topic], 1, 10 ** 9, 10 ** 9)
        raw = record * count
        packed = zstandard.ZstdCompressor(level=3).compress(raw)
        body = struct.pack('<QQQI', 0, 10 ** 9, len(raw), 0) + struct.pack('<I', 4) + \
            b'zstd' + struct.pack('<Q', len(packed)) + packed
        chunk = struct.pack('<BQ', 0x06, len(body)) + body
        path = corpus.file(head + chunk * chunks, f'flood{topic.replace("/", "_")}')
        corpus.run_file_tools(path, play=True)


def _crafted_metadata(corpus, base):
    meta = mcap_io.read_run(base).run_metadata

    def craft(change):
        def edit(name, values):
            if name != 'shimmy_ros':
                return values
            new = dict(meta)
            change(new)
            return mcap_io.encode_metadata(new)
        return edit
    out = corpus.root / 'out.mcap'

    def case(change, name):
        path = corpus.root / f'{corpus.count + 1:05d}_{name}.mcap'
        corpus.count += 1
        rewrite(base, path, metadata=craft(change))
        corpus.add('shimmy_resimulate', [path, '-o', out, '--quiet'], [out])
        corpus.add('shimmy_report', [path, '--json', '-'])
    for key in sorted(meta):
        case(lambda m, key=key: m.pop(key), f'drop_{key}')
        for k, value in enumerate(WRONG):
            if _json_safe(value):
                case(lambda m, key=key, value=value: m.__setitem__(key, value), f'{key}{k}')
    for p in NODE_PARAMS:
        for k, value in enumerate((None, 'x' * 5000, -1e300, [], True, 10 ** 30)):
            def change(m, name=p.name, value=value):
                m['node_parameters'] = dict(m['node_parameters'], **{name: value})
            case(change, f'node_{p.name}{k}')
    for key in sorted(meta['start']):
        for k, value in enumerate((None, -1, 1e300, 'OK', [0.0] * 8, {'kind': 'x'})):
            def change(m, key=key, value=value):
                m['start'] = dict(m['start'], **{key: value})
            case(change, f'start_{key}{k}')
    for k, value in enumerate(({'encoding': 'float64le-base64', 'points': 3,
                                'distance_m': 'AAAA', 'elevation_m': 'AAAA'},
                               {'encoding': 'float64le-base64', 'points': 2 ** 40},
                               {'encoding': 'float64le-base64', 'points': 2,
                                'distance_m': '!' * 24, 'elevation_m': '!' * 24})):
        case(lambda m, value=value: m.__setitem__('runway_points', value), f'points{k}')
    # the time-base record of a lockstep run, crafted
    for k, value in enumerate(('-1', 'x', str(2 ** 70), '[]')):
        path = corpus.root / f'{corpus.count + 1:05d}_timebase{k}.mcap'
        corpus.count += 1
        rewrite(base, path, metadata=lambda name, values, value=value: values)
        _append_timebase(path, value)
        corpus.add('shimmy_resimulate', [path, '-o', out, '--quiet'], [out])


def _append_timebase(path: Path, value: str) -> None:
    data = path.read_bytes()
    first_chunk = data.index(b'\x06', record_offsets(path)[2])
    values = mcap_io.encode_metadata({'epoch_ns': value})
    values.pop(mcap_io.METADATA_CRC_KEY)
    body = b''.join(struct.pack('<I', len(k)) + k.encode() + struct.pack('<I', len(v))
                    + v.encode() for k, v in values.items())
    name = mcap_io.TIMEBASE_METADATA.encode()
    record_body = struct.pack('<I', len(name)) + name + struct.pack('<I', len(body)) + body
    record = struct.pack('<BQ', 0x0C, len(record_body)) + record_body
    path.write_bytes(data[:first_chunk] + record + data[first_chunk:])


def _crafted_messages(corpus, base):
    out = corpus.root / 'out.mcap'
    cases = {
        'late': lambda c, s, log, p, d: (c, s, 2 ** 62 if s == 500 else log, p, d),
        'early': lambda c, s, log, p, d: (c, s, 0 if s == 500 else log, p, d),
        'max': lambda c, s, log, p, d: (c, s, 2 ** 64 - 1 if s % 97 == 0 else log, p, d),
        'shuffled': lambda c, s, log, p, d: (c, (s * 7919) % 1000, log, p, d),
        'short': lambda c, s, log, p, d: (c, s, log, p, d[:len(d) // 2] if s % 50 == 0 else d),
        'empty': lambda c, s, log, p, d: (c, s, log, p, b'' if s % 60 == 0 else d),
        'stranger': lambda c, s, log, p, d: (99 if s % 40 == 0 else c, s, log, p, d),
        'nan': lambda c, s, log, p, d: (c, s, log, p, d[:-8] + b'\xff' * 8
                                        if len(d) == 208 else d),
    }
    for name, change in cases.items():
        path = corpus.root / f'{corpus.count + 1:05d}_{name}.mcap'
        corpus.count += 1
        rewrite(base, path, message=change)
        corpus.run_file_tools(path)
        corpus.add('shimmy_resimulate', [path, '-o', out, '--quiet'], [out])


def _not_run_files(corpus, root):
    fifo = root / 'fifo'
    os.mkfifo(fifo)
    foreign = root / 'foreign.mcap'
    with open(foreign, 'wb') as handle:
        writer = Writer(handle, compression=CompressionType.LZ4)
        writer.start(profile='', library='elsewhere')
        schema = writer.register_schema('thing', 'jsonschema', b'{}')
        channel = writer.register_channel('/things', 'json', schema)
        for k in range(200):
            writer.add_message(channel, k, json.dumps({'k': k}).encode(), k)
        writer.finish()
    unchunked = root / 'unchunked.mcap'
    with open(unchunked, 'wb') as handle:
        writer = Writer(handle, use_chunking=False)
        writer.start(profile='ros2', library='elsewhere')
        writer.add_metadata('shimmy_ros', {'topics': '{"gear_states": "/gear_states"}'})
        writer.finish()
    paths = [corpus.file(b'', 'empty'), corpus.file(b'hello, world\n' * 100, 'text'),
             corpus.file(bytes(corpus.rng.randrange(256) for _ in range(5000)), 'random'),
             corpus.file(MAGIC, 'magic'), corpus.file(MAGIC * 3, 'magics'),
             corpus.file(MAGIC + b'\x01' + b'\xff' * 8, 'header'),
             foreign, unchunked, fifo, Path('/dev/zero'), root, root / 'absent.mcap',
             Path('/proc/self/environ'), Path('x' * 5000)]
    for path in paths:
        corpus.run_file_tools(path, play=True)


def _cli_inputs(corpus, root):
    yamls = {
        'non_utf8': b'aircraft_mass_kg: 1100\xff\xfe\n',
        'digits': b'aircraft_mass_kg: ' + b'1' * 100_000 + b'\n',
        'float_digits': b'aircraft_mass_kg: 1.' + b'1' * 100_000 + b'\n',
        'deep': b'aircraft_mass_kg: ' + b'[' * 5000 + b']' * 5000 + b'\n',
        'laughs': b'a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]\n' + b''.join(
            f'{c}: &{c} [*{p},*{p},*{p},*{p},*{p},*{p},*{p},*{p},*{p}]\n'.encode()
            for p, c in zip('abcdefgh', 'bcdefghi')) + b'aircraft_mass_kg: *i\n',
        'list': b'- 1\n- 2\n', 'scalar': b'7\n', 'date': b'aircraft_mass_kg: 2001-12-14\n',
        'long_key': b'k' * 100_000 + b': 1\n', 'huge': b'# x\n' * 400_000,
        'broken': b'a: [1, 2\n', 'nul': b'aircraft_mass_kg: 1\x00\n',
    }
    good = Path(REPO / 'config' / 'light_aircraft_nose_gear.yaml').read_bytes()
    yamls['bom'] = b'\xef\xbb\xbf' + good                       # accepted: exit 0
    rows = b'\n'.join(b'%d,0' % k for k in range(300_000))
    csvs = {
        'non_utf8': b'distance_m,elevation_m\n0,0\n1,\xff\n',
        'bom': b'\xef\xbb\xbfdistance_m,elevation_m\n0,0\n10,0.01\n',      # accepted
        'digits': b'distance_m,elevation_m\n0,0\n' + b'1' * 100_000 + b',0\n',
        'rows': b'distance_m,elevation_m\n' + rows,
        'nul': b'distance_m,elevation_m\n0,0\x00\n',
        'nan': b'distance_m,elevation_m\n0,0\nnan,1\n', 'inf': b'distance_m,elevation_m\n0,inf\n',
        'backwards': b'distance_m,elevation_m\n5,0\n1,0\n', 'headless': b'0,0\n1,0\n',
        'one': b'distance_m,elevation_m\n0,0\n', 'field': b'distance_m,elevation_m\n0,"' +
        b'x' * 200_000 + b'"\n',
    }
    big = root / 'ten_million.csv'
    with open(big, 'wb') as handle:
        handle.write(b'distance_m,elevation_m\n')
        handle.write(b'1,0\n' * 10_000_000)
    special = [root / 'fifo', Path('/dev/zero'), root, root / 'absent']
    yaml_paths = [root / f'gear_{k}.yaml' for k in yamls] + special
    for path, (_, text) in zip(yaml_paths, yamls.items()):
        path.write_bytes(text)
    csv_paths = [root / f'profile_{k}.csv' for k in csvs] + [big] + special
    for path, (_, text) in zip(csv_paths, csvs.items()):
        path.write_bytes(text)
    out = root / 'sim.mcap'
    short = ['--duration', '0.2', '--quiet', '-o', out]
    for path in yaml_paths:
        corpus.add('shimmy_simulate', ['--params', path] + short, [out])
        corpus.add('shimmy_stability', [path, '--speeds', '10:20:10'])
    for path in csv_paths:
        corpus.add('shimmy_simulate', ['--runway', f'csv:{path}'] + short, [out])
    run = root / 'base.mcap'
    for path in csv_paths[:3]:
        corpus.add('shimmy_resimulate', [run, '-o', out, '--quiet', '--runway-csv', path], [out])
    arguments = [['--rate', '0'], ['--rate', '-5'], ['--rate', 'nan'], ['--rate', '1e400'],
                 ['--step', '0'], ['--step', 'nan'], ['--step', '1e-12'], ['--step', 'inf'],
                 ['--duration', '1e9'], ['--duration', '0'], ['--duration', '-1'],
                 ['--duration', '1' * 100_000], ['--speed', 'inf'], ['--speed', '1e9'],
                 ['--ramp', '1:2'], ['--ramp', 'a:b:c'], ['--ramp', '0:1e9:10'],
                 ['--runway', 'iso8608:C:-1'], ['--runway', 'iso8608:Z:1'],
                 ['--runway', 'iso8608:C:' + '9' * 100_000], ['--runway', 'iso8608:C:1:1e9'],
                 ['--runway', 'bump:1:0:0'], ['--runway', 'csv:'], ['--runway', 'x' * 10_000],
                 ['--set', 'aircraft_mass_kg=' + '1' * 100_000], ['--set', 'k' * 100_000 + '=1'],
                 ['--set', 'aircraft_mass_kg=nan'], ['--set', 'nothing'],
                 ['--disturbance', '1e308'], ['--rate', '300'], ['--out-dir', '/dev/null/x'],
                 ['--bogus'], ['-o', '/dev/null/x.mcap']]
    for extra in arguments:
        argv = ['--duration', '0.2', '--quiet', '-o', out] + extra
        if extra[0] in ('--out-dir', '-o'):
            argv = ['--duration', '0.2', '--quiet'] + extra
        corpus.add('shimmy_simulate', argv, [out])
    for extra in (['--speeds', '1:1e6:1e-3'], ['--speeds', '1:100:1e-9'], ['--max-speed', '1e9'],
                  ['--max-speed', 'nan'], ['--speeds', '0:10:1'], ['--speeds', '9' * 100_000],
                  ['--set', 'aircraft_mass_kg=-1'], ['--set', 'x' * 50_000 + '=2']):
        corpus.add('shimmy_stability', extra)
    for tool, extra in (('shimmy_report', ['--compare', run]),
                        ('shimmy_report', [run, '--csv', '/dev/null/x']),
                        ('shimmy_resimulate', [run]), ('shimmy_repair', [run, '-o', run]),
                        ('shimmy_play', [run, '--rate', '0']),
                        ('shimmy_play', [run, '--hold', 'inf']),
                        ('shimmy_play', [run, '--topics', '/nothing'])):
        corpus.add(tool, extra)


def _problems(job, result, limit):
    prog = job['tool']
    problems = []
    if result['escaped']:
        problems.append(f'escaped main: {result["escaped"][-400:]}')
    code = result['code']
    if code not in (0, 2):
        problems.append(f'exit status {code}')
    lines = [line for line in result['stderr'].splitlines() if line.strip()]
    errors = [line for line in lines if line.startswith(f'{prog}: error: ')]
    other = [line for line in lines if not line.startswith((f'{prog}: error: ',
                                                            f'{prog}: warning: '))]
    if other:
        problems.append(f'unprefixed stderr: {other[0][:300]}')
    if code == 2 and len(errors) != 1:
        problems.append(f'{len(errors)} error lines with exit status 2')
    if code == 0 and errors:
        problems.append('an error line with exit status 0')
    for line in lines:
        if len(line) > len(prog) + 12 + MAX_MESSAGE_CHARS:
            problems.append(f'a line of {len(line)} characters')
        for bad in ('Traceback', 'internal error', 'out of memory', 'np.float64'):
            if bad in line:
                problems.append(f'{bad!r} in: {line[:300]}')
    if result['wall_s'] > job['timeout']:
        problems.append(f'took {result["wall_s"]:.1f} s')
    if limit is not None and code == 0 and prog == 'shimmy_report':
        report = json.loads(result['stdout'])['runs'][0]
        samples, peak = limit
        if report['samples'] > samples:
            problems.append(f'{report["samples"]} samples from a damaged file of {samples}')
        if report['peak_shimmy_angle_rad'] is not None and \
                report['peak_shimmy_angle_rad'] > peak * (1 + 1e-12):
            problems.append(f'peak psi {report["peak_shimmy_angle_rad"]!r} > intact {peak!r}')
    return problems


def test_every_hostile_case_gets_one_clear_outcome(results):
    corpus, got = results
    assert len(got) == len(corpus.jobs) > 600 * min(SCALE, 1)
    failures = []
    for k, (job, result) in enumerate(zip(corpus.jobs, got)):
        for problem in _problems(job, result, corpus.limits.get(k)):
            failures.append(f'{job["tool"]} {" ".join(a[:80] for a in job["argv"])}: {problem}')
    assert not failures, f'{len(failures)} failures:\n' + '\n'.join(failures[:25])


def test_every_case_stays_under_the_memory_bound(results):
    _, got = results
    peak_mb = max(r['maxrss_kb'] for r in got) / 1024
    assert peak_mb < PEAK_RSS_MB, f'peak resident memory {peak_mb:.0f} MB'


def test_refusals_name_what_was_refused(results):
    corpus, got = results
    outcomes = {}
    for job, result in zip(corpus.jobs, got):
        key = (job['tool'], tuple(job['argv']))
        outcomes[key] = (result['code'], result['stderr'])
    root = corpus.root

    def err(tool, *argv):
        code, text = outcomes[(tool, tuple(str(a) for a in argv))]
        return code, text
    out = root / 'sim.mcap'
    short = ('--duration', '0.2', '--quiet', '-o', out)
    assert err('shimmy_simulate', *short, '--rate', '0') == (
        2, 'shimmy_simulate: error: argument --rate: --rate = 0.0 is outside [1, 1000] '
           '(see --help)\n')
    assert '--step = 1e-12 is outside' in err('shimmy_simulate', *short, '--step', '1e-12')[1]
    assert 'SEED = -1 is outside' in err('shimmy_simulate', *short, '--runway',
                                         'iso8608:C:-1')[1]
    code, text = err('shimmy_simulate', '--params', root / 'gear_laughs.yaml', *short)
    assert code == 2 and 'line 1, column 4: an anchor (&name) is not accepted here' in text
    assert err('shimmy_simulate', '--params', root / 'gear_bom.yaml', *short)[0] == 0
    assert err('shimmy_simulate', '--runway', f'csv:{root / "profile_bom.csv"}', *short)[0] == 0
    code, text = err('shimmy_simulate', '--runway', f'csv:{root / "ten_million.csv"}', *short)
    assert code == 2 and 'more than the limit of' in text
    assert 'more than 200000 rows' in err('shimmy_simulate', '--runway',
                                          f'csv:{root / "profile_rows.csv"}', *short)[1]
    assert 'is not a regular file' in err('shimmy_simulate', '--params', root / 'fifo',
                                          *short)[1]
    assert 'not UTF-8' in err('shimmy_stability', root / 'gear_non_utf8.yaml', '--speeds',
                              '10:20:10')[1]
    assert 'more than the limit of 10000' in err('shimmy_stability', '--speeds',
                                                 '1:100:1e-9')[1]
    floods = list(root.glob('*_flood_*.mcap'))
    assert len(floods) == 3
    for path in floods:
        code, text = err('shimmy_resimulate', path, '-o', root / 'out.mcap', '--quiet')
        assert code in (0, 2) and 'a flood of tiny messages?' in text, text


def test_simulate_refuses_before_allocating_much(tmp_path, capsys):
    """The refusals above come before any large allocation (checked in this process)."""
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    assert simulate_cli.main(['--step', '1e-12', '--duration', '1e9', '-o',
                              str(tmp_path / 'x.mcap')]) == 2
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before < 50_000
    assert capsys.readouterr().err.count('\n') == 1


def test_study_cases_end_as_their_kind_says(results):
    """Spec and option mistakes are refused; damage to a study is recomputed or refused."""
    import hashlib
    corpus, got = results
    outcome = {}
    ref = None
    mine = hashlib.sha256(b'mine').hexdigest()
    failures = []
    for job, result in zip(corpus.jobs, got):
        kind = job.get('study')
        if kind is None:
            continue
        outcome.setdefault(kind, []).append(result['code'])
        if kind == 'reference':
            ref = next(iter(result['digests'].values()))
            assert result['code'] == 0 and ref, result['stderr']
            continue
        expect = job.get('expect')
        shown = f'{kind} {" ".join(a[:60] for a in job["argv"][1:])}'
        if expect == study_fuzz.RECOVERS:
            digest = result['digests'][job['digests'][0]]
            if result['code'] != 0 or digest != ref:
                failures.append(f'{shown}: exit {result["code"]}, results '
                                f'{"equal" if digest == ref else "differ"}: '
                                f'{result["stderr"][-300:]}')
        elif expect == study_fuzz.REFUSED or '--check' not in job['argv']:
            if result['code'] != 2 and kind not in ('tiny', 'huge'):
                failures.append(f'{shown}: exit {result["code"]}, not 2')
        if expect is not None and kind.startswith('tamper_'):
            files = {p: d for p, d in result['digests'].items() if p != job['digests'][0]}
            listing = files.pop(job['digests'][1])
            if len(listing) != 3 or any(d != mine for d in files.values()):
                failures.append(f'{shown}: the files in the target of chunks/ changed')
    assert ref is not None
    assert not failures, '\n'.join(failures)
    # the limits of the specification are checked before work or allocation
    checks = {k: v[0] for k, v in outcome.items()}
    assert checks['tiny'] == checks['huge'] == 0                  # --check: a valid spec
    assert outcome['tiny'][1] == outcome['huge'][1] == 2          # computing: refused
    refused = [k for k in study_fuzz.SPEC_NAMES if k not in ('tiny', 'huge')]
    assert all(checks[k] == 2 for k in refused), {k: checks[k] for k in refused}


def test_study_refusals_name_what_was_refused(results):
    corpus, got = results
    lines = {}
    for job, result in zip(corpus.jobs, got):
        if job.get('study'):
            lines.setdefault(job['study'], []).append(result['stderr'].strip())
    assert 'line 2, column 1: a key given twice' in lines['duplicate'][0]
    assert "must be a number, got '0x10'" in lines['hex'][0]
    assert "must be a number, got '1:30'" in lines['sexagesimal'][0]
    assert 'an integer of 4300 digits' in lines['digits'][0]
    assert 'an anchor (&name) is not accepted' in lines['laughs'][0]
    assert 'name: must be a name of 1-64 letters' in lines['up_name'][0]
    assert 'this axis can have at most 15258' in lines['four_axes'][0]
    assert 'more than the limit of 1000000 steps' in lines['long_run'][0]
    assert 'speeds, more than the limit of 256' in lines['many_speeds'][0]
    assert 'not UTF-8 text (byte 0xff at offset 7)' in lines['non_utf8'][0]
    assert 'the range the model is analysed over' in lines['tiny'][1]
    peer = lines['scheduler']
    assert peer[0] == ("shimmy_study: error: --scheduler: 'foo' has no port (expected "
                       'tcp://HOST:PORT, e.g. tcp://127.0.0.1:8786)')
    assert "port 'notaport' of '127.0.0.1:notaport' is not a number" in peer[4]
    assert 'is not a Dask scheduler: no Dask handshake within 1 s (an HTTP server?' in \
        peer[-4]
    assert 'is not a Dask scheduler: no Dask handshake within 1 s' in peer[-3]
    assert 'Connection refused' in peer[-2]
    assert 'holds a study of another specification' in lines['tamper_manifest_digest'][0]
    assert 'was changed after it was written' in lines['tamper_manifest_spec'][0]
    assert 'is not a directory (a link or a file)' in lines['tamper_chunks_link'][0]
