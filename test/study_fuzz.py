"""The study tool's part of the fuzz corpus (test_fuzz.py): specs, paths, peers, tampering.

Cases (each a ``shimmy_study`` job of the fuzz child):

* specification files: non-UTF-8, deep nesting, aliases (a billion laughs), a 4300-digit
  integer, duplicate keys, YAML 1.1 numbers (``0x10``, ``1:30``), a name that is a path,
  a grid of four axes of 65 536, a long time-domain run and many speeds under ``--check``
  (allocations bounded before they happen), one-value grids at the ends of the float range
  (compiled searches bounded), a 2 MB file, special files (FIFO, ``/dev/zero``, a
  directory);
* scheduler options: malformed addresses, an HTTP server, a listener that never answers, a
  closed port, malformed scheduler files, malformed batch-system options;
* a small study computed once with its chunks kept, then copies of it with a chunk forged
  (same schema, other values), a byte flipped, a chunk replaced by a FIFO or a link, its
  digest record removed or edited, the manifest tampered with or replaced, ``chunks/`` a
  link to a directory of bystander files: ``--resume`` either recomputes what does not
  verify and ends with the reference's results byte for byte, or refuses with one line;
  the bystander files are never touched.

Every case gets ``--quiet``, ``--no-figures`` where it computes, and a connect timeout of
1 s (the default is 5 s).
"""

import http.server
from pathlib import Path
import socket
import threading

SMALL = ('name: small\n'
         'grid: {parameters: {aircraft_mass_kg: {min: 900, max: 1300, count: 12}}}\n'
         'quantities: [critical_velocity, {spectral_abscissa: {speeds_m_s: [20.0]}}]\n'
         'elasticities: false\n')
#: A hang guard for the first cases that compute (numba compiles the searches on a cold
#: cache: about a minute on two loaded cores).
COMPILE_TIMEOUT_S = 300
#: Exit status 0 and results equal to the reference's (the damage is recomputed).
RECOVERS = 'recovers'
#: Exit status 2 with one line; the listed bystander files are untouched.
REFUSED = 'refused'


class Peers:
    """Things on 127.0.0.1 that are not Dask schedulers: HTTP, silence, a closed port."""

    def __init__(self):
        self.http = http.server.ThreadingHTTPServer(('127.0.0.1', 0),
                                                    http.server.BaseHTTPRequestHandler)
        threading.Thread(target=self.http.serve_forever, daemon=True).start()
        self.silent = socket.socket()
        self.silent.bind(('127.0.0.1', 0))
        self.silent.listen(8)                  # accepts (the backlog) and never answers
        closed = socket.socket()
        closed.bind(('127.0.0.1', 0))
        self.closed_port = closed.getsockname()[1]
        closed.close()

    @property
    def addresses(self):
        return [f'tcp://127.0.0.1:{self.http.server_address[1]}',
                f'tcp://127.0.0.1:{self.silent.getsockname()[1]}',
                f'tcp://127.0.0.1:{self.closed_port}',
                f'tls://127.0.0.1:{self.http.server_address[1]}']

    def close(self):
        self.http.shutdown()
        self.http.server_close()
        self.silent.close()


SPEC_NAMES = ('non_utf8', 'deep', 'laughs', 'digits', 'duplicate', 'hex', 'sexagesimal',
              'abs_name', 'up_name', 'long_name', 'four_axes', 'long_count', 'long_run',
              'fine_step', 'many_speeds', 'search_grid', 'tiny', 'huge', 'samples', 'big_file',
              'bad_cluster', 'empty', 'list')


def _spec_files(root: Path):
    grid1 = 'grid: {{parameters: {{aircraft_mass_kg: {{values: [{}]}}}}}}\n'
    tail = 'quantities: [critical_velocity]\nelasticities: false\n'
    mc = ('monte_carlo: {samples: 10, seed: 1, parameters: {aircraft_mass_kg: '
          '{distribution: uniform, tolerance: 10}}}\n')
    laughs = 'a: &a [x, x, x, x, x, x, x, x, x]\n' + ''.join(
        f'{c}: &{c} [*{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}]\n'
        for p, c in zip('abcdefgh', 'bcdefghi'))
    specs = {
        'non_utf8': b'name: x\xff\n',
        'deep': b'name: ' + b'[' * 5000 + b']' * 5000 + b'\n',
        'laughs': laughs.encode(),
        'digits': (grid1.format('1' * 4300) + tail).encode(),
        'duplicate': ('name: a\nname: b\n' + grid1.format('1000.0') + tail).encode(),
        'hex': (grid1.format('0x10') + tail).encode(),
        'sexagesimal': (grid1.format('1:30') + tail).encode(),
        'abs_name': ('name: /tmp/somewhere\n' + grid1.format('1000.0') + tail).encode(),
        'up_name': ('name: ../..\n' + grid1.format('1000.0') + tail).encode(),
        'long_name': ('name: ' + 'n' * 1_000_000 + '\n' + grid1.format('1000.0') +
                      tail).encode(),
        'four_axes': ('grid: {parameters: {' + ', '.join(
            f'{n}: {{min: 1.0, max: 2.0, count: 65536}}' for n in (
                'aircraft_mass_kg', 'caster_length_m', 'gear_length_m',
                'torsional_damping_nm_s_per_rad')) + '}}\n' + tail).encode(),
        'long_count': ('grid: {parameters: {aircraft_mass_kg: {min: 900, max: 1300, '
                       'count: 1000000000}}}\n' + tail).encode(),
        'long_run': (mc + 'quantities: [{time_domain: {duration_s: 1.0e7, '
                          'speed: {constant_m_s: 20}}}]\n').encode(),
        'fine_step': (mc + 'quantities: [{time_domain: {duration_s: 10, dt_s: 1.0e-300, '
                           'speed: {constant_m_s: 20}}}]\n').encode(),
        'many_speeds': (mc + 'quantities: [{spectral_abscissa: {speeds_m_s: [' + ', '.join(
            f'{1 + k * 0.01:.2f}' for k in range(20000)) + ']}}]\n').encode(),
        'search_grid': (grid1.format('1000.0') + 'grid_step_m_s: 1.0e-300\n' +
                        tail).encode(),
        'tiny': (grid1.format('1.0e-308') + tail).encode(),
        'huge': (grid1.format('1.7e308') + tail).encode(),
        'samples': ('monte_carlo: {samples: ' + '9' * 40 + ', seed: 1, parameters: '
                    '{aircraft_mass_kg: {distribution: uniform, tolerance: 10}}}\n' +
                    tail).encode(),
        'big_file': b'# padding\n' * 200_000 + (grid1.format('1000.0') + tail).encode(),
        'bad_cluster': (grid1.format('1000.0') + tail +
                        'cluster: {system: slurm, memory: "1; rm -rf /"}\n').encode(),
        'empty': b'',
        'list': b'- 1\n- 2\n',
    }
    assert tuple(specs) == SPEC_NAMES
    paths = {}
    for name, data in specs.items():
        paths[name] = root / f'study_{name}.yaml'
        paths[name].write_bytes(data)
    return paths


def cases(corpus, root: Path, peers: Peers) -> None:
    """Add the study tool's cases to ``corpus`` (jobs of the fuzz child)."""
    root = Path(root)
    out = root / 'study_out'
    quick = ['--quiet', '--no-figures', '--connect-timeout', '1']
    for name, path in _spec_files(root).items():
        corpus.add('shimmy_study', [path, '--check'], study=name)
        if name in ('tiny', 'huge', 'bad_cluster'):
            corpus.add('shimmy_study', [path, '-o', out / name, '--workers', '1'] + quick,
                       study=name, timeout=COMPILE_TIMEOUT_S)
    for path in (root / 'fifo', Path('/dev/zero'), root, root / 'absent.yaml',
                 Path('x' * 5000)):
        corpus.add('shimmy_study', [path, '--check'], study='special')
    small = root / 'study_small.yaml'
    small.write_text(SMALL)
    for address in ['foo', 'http://', 'tls://', 'tcp://127.0.0.1', '127.0.0.1:notaport',
                    'tcp://127.0.0.1:0', 'tcp://127.0.0.1:99999', 'tcp://a b:1',
                    'x' * 5000] + peers.addresses:
        corpus.add('shimmy_study', [small, '-o', out / 'peer', '--scheduler', address] +
                   quick, study='scheduler', expect=REFUSED)
    bad_file = root / 'scheduler_bad.json'
    bad_file.write_text('{"address": "tcp://127.0.0.1"}')
    not_json = root / 'scheduler_text.json'
    not_json.write_text('address: tcp://127.0.0.1:8786')
    for path in (bad_file, not_json, root / 'fifo', Path('/dev/zero'), root / 'absent.json'):
        corpus.add('shimmy_study', [small, '-o', out / 'peer', '--scheduler-file', path] +
                   quick, study='scheduler_file', expect=REFUSED)
    for extra in (['--cluster', 'condor'], ['--cluster', 'slurm', '--jobs', '0'],
                  ['--cluster', 'slurm', '--memory', '$(reboot)'],
                  ['--cluster', 'slurm', '--walltime', 'soon'], ['--chunk', '-1'],
                  ['--chunk', '99'], ['--chunk', 'x'], ['--chunk-size', '0'],
                  ['--connect-timeout', 'inf'], ['--workers', '0'],
                  ['--scheduler', 'tcp://127.0.0.1:1', '--workers', '2']):
        corpus.add('shimmy_study', [small, '-o', out / 'options'] + quick + extra,
                   study='options', expect=REFUSED)
    _tampering(corpus, root, small, quick)


def _tampering(corpus, root: Path, small: Path, quick) -> None:
    ref = root / 'study_ref'
    corpus.add('shimmy_study', [small, '-o', ref, '--workers', '1', '--keep-chunks',
                                '--chunk-size', '4'] + quick, study='reference',
               timeout=COMPILE_TIMEOUT_S,
               digests=[str(ref / 'results.parquet')])
    chunk = 'chunks/chunk-000000004-000000008.parquet'
    bystanders = root / 'bystanders'
    bystanders.mkdir()
    for k in range(3):
        (bystanders / f'chunk-00000000{k * 4}-00000000{k * 4 + 4}.parquet').write_text('mine')
    damage = {
        'forged': [['forge', chunk]],
        'flipped': [['flip', chunk, 200]],
        'flipped_end': [['flip', chunk, -3]],
        'truncated': [['write', chunk, 'PAR1']],
        'fifo_chunk': [['fifo', chunk]],
        'link_chunk': [['symlink', chunk, '/etc/hostname']],
        'no_record': [['remove', chunk + '.sha256']],
        'record_edited': [['write', chunk + '.sha256', '{"format": "x"}']],
        'record_fifo': [['fifo', chunk + '.sha256']],
        'tmp_left': [['write', chunk + '.123.tmp', 'half']],
        'results_flipped': [['flip', 'results.parquet', 100],
                            ['remove', 'chunks']],
    }
    refused = {
        'manifest_spec': [['json', 'manifest.json', 'spec', {'name': 'other'}]],
        'manifest_size': [['json', 'manifest.json', 'chunk_size', 'x']],
        'manifest_digest': [['json', 'manifest.json', 'spec_sha256', 'f' * 64]],
        'manifest_text': [['write', 'manifest.json', '{not json']],
        'manifest_list': [['write', 'manifest.json', '[1, 2]']],
        'manifest_fifo': [['fifo', 'manifest.json']],
        'manifest_link': [['symlink', 'manifest.json', '/etc/hostname']],
        'chunks_link': [['symlink', 'chunks', str(bystanders)]],
        'chunks_file': [['write', 'chunks', 'x']],
    }
    for kind, table in ((RECOVERS, damage), (REFUSED, refused)):
        for name, ops in table.items():
            case = root / f'study_case_{name}'
            before = [['copytree', str(ref), str(case)]] + [
                [op, str(case / path)] + rest for op, path, *rest in ops]
            corpus.add('shimmy_study', [small, '-o', case, '--resume', '--workers', '1'] +
                       quick, study=f'tamper_{name}', expect=kind, before=before,
                       digests=[str(case / 'results.parquet'), str(bystanders)] +
                       [str(p) for p in sorted(bystanders.iterdir())])
