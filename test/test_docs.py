"""The documents: README.md and docs/*.md build, their links resolve, their commands run.

- The Sphinx project in docs/ builds with warnings as errors (a broken cross-reference, a
  missing page in no toctree, a bad math block all fail it).
- Every relative link and image of README.md and docs/*.md names a file of the repository,
  and every ``#anchor`` a heading of the page it names (GitHub's and myst's slugs).
- Every command of a ```bash block is checked in the way the HTML comment
  ``<!-- commands: MODE -->`` just before the block says (docs/writing_docs.md):
  ``run`` (the default) runs the block for real from a scratch copy of the repository root,
  where ``.venv/bin/*`` run this tree's code; ``parse`` gives each command's arguments to the
  program's own argparse parser, in this process, and stops the program there (a script's or
  module's top level runs up to its parse_args; the files it names need not exist), and a
  node's --ros-args to its parameter declarations; ``jazzy`` (needs ROS 2 from apt) checks
  that what ``ros2 run``, ``ros2 launch``, ``ros2 topic``, ``ros2 service`` and ``ros2 param``
  name exists here, with its arguments (colcon build itself is test/test_ros2_run.py);
  ``ci`` is the README's first block: both lines start with scripts/setup.sh, the test line
  is .ci/run's own, and the node line is started as written (on this test's domain) and
  stopped with Ctrl-C.
"""

import argparse
import importlib
import os
from pathlib import Path
import re
import runpy
import shlex
import shutil
import signal
import subprocess
import sys

import pytest
import yaml

from conftest import console_scripts, REPO
from rosutil import wait_for_output
from shimmy_ros import entry
from shimmy_ros.core.control.damper import DAMPER_PARAMS
from shimmy_ros.core.formats import messages as msgs
from shimmy_ros.core.physics.parameters import field_names
from shimmy_ros.core.run.settings import NODE_PARAMS

PAGES = [REPO / 'README.md'] + sorted((REPO / 'docs').glob('*.md'))
MODES = ('run', 'parse', 'jazzy', 'ci')
MODE_LINE = re.compile(r'^<!--\s*commands:\s*([\w-]+)\s*-->$')
LINK = re.compile(r'!?\[(?:[^\]\[]|\[[^\]]*\])*\]\(\s*<?([^)\s>]+)>?(?:\s+"[^"]*")?\s*\)')
#: seconds a ``run`` block may take (a command that runs longer belongs in ``parse``)
RUN_TIMEOUT_S = 300.0
#: trees a command may read from the repository root (the scratch root links to them)
SHARED_TREES = ('config', 'scripts', 'launch', 'bench', 'test', 'shimmy_ros', 'setup.py',
                'package.xml', 'rosdep.yaml', 'rosdoc2.yaml', 'README.md')


# -- reading the pages ------------------------------------------------------------------------

def _outside_code(text: str):
    """Yield (line number, line) of a page outside fenced code blocks."""
    fence = None
    for number, line in enumerate(text.splitlines(), 1):
        stripped = line.lstrip()
        if fence is None and stripped.startswith(('```', '~~~')):
            fence = stripped[:3]
        elif fence is not None and stripped.startswith(fence):
            fence = None
        elif fence is None:
            yield number, line


def bash_blocks(page: Path):
    """Return (mode, first line number, command lines) of each ```bash block of a page."""
    blocks, lines = [], page.read_text().splitlines()
    i = 0
    while i < len(lines):
        if lines[i].strip() == '```bash':
            before = next((lines[j].strip() for j in range(i - 1, -1, -1) if lines[j].strip()),
                          '')
            match = MODE_LINE.match(before)
            mode = match.group(1) if match else 'run'
            assert mode in MODES, f'{page.name}:{i + 1}: unknown commands mode {mode!r}'
            start, body = i + 1, []
            i += 1
            while lines[i].strip() != '```':
                body.append(lines[i])
                i += 1
            blocks.append((mode, start + 1, body))
        i += 1
    return blocks


def commands(body):
    """The block's commands: continuation lines joined, comment-only and empty lines left out."""
    out, pending = [], ''
    for line in body:
        if line.rstrip().endswith('\\'):
            pending += line.rstrip()[:-1] + ' '
            continue
        line, pending = pending + line, ''
        if line.strip() and not line.strip().startswith('#'):
            out.append(line.strip())
    return out


def slug(heading: str) -> str:
    """The anchor of a heading, as GitHub and myst-parser make it."""
    text = re.sub(r'`([^`]*)`', r'\1', heading)
    text = re.sub(r'\[([^\]]*)\]\([^)]*\)', r'\1', text)
    text = re.sub(r'[*_]{1,2}([^*_]+)[*_]{1,2}', r'\1', text)
    return re.sub(r'[^\w\- ]', '', text.strip().lower()).replace(' ', '-')


def anchors(page: Path) -> set:
    return {slug(line.lstrip('#')) for _, line in _outside_code(page.read_text())
            if re.match(r'^#{1,6} ', line)}


# -- the build and the links --------------------------------------------------------------------

def _readme_docs_block():
    """The README's block that builds the documents (a ``run`` block of its own)."""
    (block,) = [(line, body) for mode, line, body in bash_blocks(REPO / 'README.md')
                if mode == 'run' and any('-m sphinx' in c for c in commands(body))]
    return block


def test_the_docs_build_with_sphinx_with_warnings_as_errors(tmp_path):
    # the README's own command, run as written from a scratch copy of the repository root
    line, body = _readme_docs_block()
    (command,) = commands(body)
    assert ' -W ' in command and command.split('#')[0].split()[-1] == 'docs/_build/html'
    root = _scratch_root(tmp_path)
    result = subprocess.run(['bash', '-c', 'set -euo pipefail\n' + command], cwd=root,
                            capture_output=True, text=True, timeout=RUN_TIMEOUT_S)
    assert result.returncode == 0, result.stdout + result.stderr
    out = root / 'docs' / '_build' / 'html'
    html = {p.stem for p in out.glob('*.html')}
    # every page is built, and the index's glob toctree lists every page
    assert {p.stem for p in PAGES[1:]} <= html
    index = (out / 'index.html').read_text()
    for page in PAGES[1:]:
        if page.stem != 'index':
            assert f'href="{page.stem}.html"' in index, page.name
    # the equations came out as math, not as dollar signs
    assert 'class="math' in (out / 'model.html').read_text()


def test_rosdoc2_finds_the_sphinx_project_in_docs():
    package = (REPO / 'package.xml').read_text()
    assert '<rosdoc2>rosdoc2.yaml</rosdoc2>' in package
    attic, config = yaml.safe_load_all((REPO / 'rosdoc2.yaml').read_text())
    assert attic == {'type': 'rosdoc2 config', 'version': 1}
    (builder,) = config['builders']
    assert (REPO / builder['sphinx']['sphinx_sourcedir'] / 'conf.py').is_file()


def broken_links(pages, root=REPO):
    """Return (links checked, the broken ones) of the pages' relative links and anchors."""
    broken, checked = [], 0
    for page in pages:
        for number, line in _outside_code(page.read_text()):
            for target in LINK.findall(re.sub(r'`[^`]*`', '', line)):
                if re.match(r'^[a-z][a-z0-9+.-]*:', target):     # http:, https:, mailto:
                    continue
                checked += 1
                path, _, anchor = target.partition('#')
                file = (page.parent / path).resolve() if path else page
                where = f'{page.relative_to(root)}:{number}: {target}'
                if not file.exists() or root not in file.parents:
                    broken.append(f'{where} (no such file in the repository)')
                elif anchor and (file.suffix != '.md' or anchor not in anchors(file)):
                    broken.append(f'{where} (no heading with that anchor)')
    return checked, broken


def test_every_relative_link_and_anchor_resolves():
    checked, broken = broken_links(PAGES)
    assert not broken, '\n'.join(broken)
    assert checked >= 20


def test_the_link_check_finds_a_missing_file_and_a_missing_anchor(tmp_path):
    assert slug('The node: `gear_sim`') == 'the-node-gear_sim'
    assert slug('Closing the loop: actuator, sensors and `shimmy_damper`') == \
        'closing-the-loop-actuator-sensors-and-shimmy_damper'
    (tmp_path / 'a.md').write_text('# A page\n\n## Its part\n\n[ok](b.md#b-page) [ok](#its-part)'
                                   ' [bad](b.md#nowhere) [bad](c.md) [bad](../outside.md)\n'
                                   '```bash\n[not a link](d.md)\n```\n')
    (tmp_path / 'b.md').write_text('# B page\n')
    (tmp_path.parent / 'outside.md').write_text('# Outside\n')
    checked, broken = broken_links([tmp_path / 'a.md'], root=tmp_path)
    assert checked == 5 and len(broken) == 3, broken


def test_the_readme_figures_are_pngs_in_docs_drawn_by_the_repository():
    # each is drawn by a script the README names, or by a command of the README itself
    readme = (REPO / 'README.md').read_text()
    images = re.findall(r'!\[[^\]]*\]\(([^)]+)\)', readme)
    assert len(images) >= 2
    scripts = re.findall(r'`(scripts/[\w.]+\.py)` draws this figure', readme)
    assert scripts
    drawn_by = ''.join((REPO / script).read_text() for script in scripts)
    commands = '\n'.join(re.findall(r'```bash\n(.*?)```', readme, re.S))
    for image in images:
        assert image.startswith('docs/') and image.endswith('.png'), image
        assert (REPO / image).read_bytes()[:8] == b'\x89PNG\r\n\x1a\n', image
        name = Path(image).name
        assert name in drawn_by or f'--chart-file {name}' in commands, image


def test_no_page_points_outside_the_package():
    # a user who clones the repository has no shared/ folder: nothing may send them there
    for page in PAGES:
        assert 'shared/' not in page.read_text(), page.name


# -- the commands -------------------------------------------------------------------------------

SCRIPTS = console_scripts()
NODE_TABLES = {
    'gear_sim': {p.name for p in NODE_PARAMS} | {f'gear.{n}' for n in field_names()}
    | {'use_sim_time'},
    'shimmy_damper': {p.name for p in DAMPER_PARAMS} | {'use_sim_time'},
}


def _check_ros_args(program: str, args, root: Path):
    """--ros-args of a node: remaps, log level, and declared parameters with readable values."""
    assert args[:1] == ['--ros-args'], f'{program}: expected --ros-args, got {args[:1]}'
    declared, i = NODE_TABLES[program], 1
    while i < len(args):
        flag, value = args[i], args[i + 1]
        if flag == '-p':
            name, sep, text = value.partition(':=')
            assert sep and name in declared, f'{program}: no parameter {name!r}'
            yaml.safe_load(text)
        elif flag == '--params-file':
            path = root / value
            assert path.is_file(), f'{program}: no parameters file {value}'
            (section,) = yaml.safe_load(path.read_text()).values()
            for name in _flatten(section['ros__parameters']):
                assert name in declared, f'{value}: no parameter {name!r} in {program}'
        else:
            assert flag in ('-r', '--remap', '--log-level'), f'{program}: option {flag}'
        i += 2


def _flatten(table, prefix=''):
    for key, value in table.items():
        if isinstance(value, dict):
            yield from _flatten(value, f'{prefix}{key}.')
        else:
            yield f'{prefix}{key}'


class _Parsed(Exception):
    """Raised by the patched parse_args: the arguments were accepted, nothing else ran."""


def _parse_only(run, argv0: str, argv):
    """Call ``run()`` (a program's main) with argv; stop it as soon as argparse accepted it."""
    original = argparse.ArgumentParser.parse_args

    def parse_args(self, args=None, namespace=None):
        raise _Parsed(original(self, args, namespace))

    saved = sys.argv
    sys.argv = [argv0] + list(argv)
    argparse.ArgumentParser.parse_args = parse_args
    try:
        run()
    except _Parsed:
        return
    except SystemExit as exc:
        raise AssertionError(f'{argv0} {shlex.join(argv)}: refused (exit {exc.code})')
    finally:
        argparse.ArgumentParser.parse_args = original
        sys.argv = saved
    raise AssertionError(f'{argv0}: reached no argument parser')


def _parse_console_script(name: str, argv):
    """Give argv to the tool's own parser (nothing runs); nodes' --ros-args are checked."""
    if name in NODE_TABLES:
        _check_ros_args(name, argv, REPO)
        return
    # what each tool's main does first (run_tool would catch the stop below)
    target = SCRIPTS[name]
    module = importlib.import_module(entry.MODULES[name] if target.startswith('shimmy_ros.entry:')
                                     else target.split(':')[0])
    ros = argv.index('--ros-args') if '--ros-args' in argv else len(argv)
    _parse_only(lambda: module.build_parser().parse_args(argv[:ros]), name, argv[:ros])


def _simple_commands(command: str):
    """The words of each simple command of a line (split at ;, &&, ||, |, &; no comment)."""
    lexer = shlex.shlex(command, posix=True, punctuation_chars=True)
    lexer.whitespace_split = True
    words = []
    for token in lexer:
        if token and set(token) <= set(';&|'):
            yield words
            words = []
        else:
            words.append(token)
    yield words


def _parse(command: str, where: str):
    """Check one command without running it."""
    for words in _simple_commands(command):
        while words and re.match(r'^[A-Z_][A-Z0-9_]*=', words[0]):
            words.pop(0)
        if not words or words[0] == 'export':
            continue
        program, args = words[0], words[1:]
        if program in ('python', 'python3'):      # the environment's (first on PATH in run)
            program = '.venv/bin/python'
        if program.startswith('.venv/bin/'):
            program = program[len('.venv/bin/'):]
            if program in SCRIPTS:
                _parse_console_script(program, args)
                continue
            assert (Path(sys.executable).parent / program).exists(), f'{where}: no {program}'
            if program == 'python' and args[:1] == ['-m']:
                assert importlib.util.find_spec(args[1]), f'{where}: no module {args[1]}'
                if args[1].startswith('shimmy_ros.'):        # ours: its parser too
                    _parse_only(lambda: runpy.run_module(args[1], run_name='__main__'),
                                args[1], args[2:])
                continue
            if program == 'python':
                script = REPO / args[0]
                assert script.is_file(), f'{where}: no script {args[0]}'
                _parse_only(lambda: runpy.run_path(str(script), run_name='__main__'),
                            args[0], args[1:])
                continue
        elif (Path(sys.executable).parent / program).exists():
            continue                                      # a program of the environment
        else:
            assert shutil.which(program), f'{where}: no program {program!r}'


def _check_jazzy(command: str, where: str):
    """What ros2 run / ros2 launch name exists here (they need ROS 2 from apt to run)."""
    words = shlex.split(command, comments=True)
    if words[:2] == ['ros2', 'run']:
        assert words[2] == 'shimmy_ros' and words[3] in SCRIPTS, where
        args = [a.replace('src/shimmy_ros/', '', 1) for a in words[4:]]
        if words[3] in NODE_TABLES and args:
            _check_ros_args(words[3], args, REPO)
    elif words[:2] == ['ros2', 'launch']:
        assert words[2] == 'shimmy_ros' and (REPO / 'launch' / words[3]).is_file(), where
        declared = re.findall(r"DeclareLaunchArgument\(\s*'(\w+)'",
                              (REPO / 'launch' / words[3]).read_text())
        for argument in words[4:]:
            assert argument.split(':=')[0] in declared, f'{where}: no launch argument'
    elif words[:2] == ['ros2', 'topic']:
        topics = {t.name.replace('~/', '/gear_sim/').lstrip('/'): t.type_name
                  for t in msgs.TOPICS.values()}
        name = next(w for w in words[3:] if not w.startswith('-')).lstrip('/')
        assert name in topics, f'{where}: gear_sim has no topic {words[3]}'
        if words[2] == 'pub':
            typed = [w for w in words[4:] if '/msg/' in w]
            assert typed == [topics[name]], f'{where}: {words[3]} is a {topics[name]}'
    elif words[:3] == ['ros2', 'service', 'call']:
        source = (REPO / 'shimmy_ros' / 'ros' / 'gear_sim.py').read_text()
        service = words[3].replace('/gear_sim/', '~/')
        match = re.search(r"create_service\((\w+), '" + re.escape(service) + "'", source)
        assert match and words[4].endswith('/' + match.group(1)), f'{where}: {words[3]}'
    elif words[:2] == ['ros2', 'param']:
        assert words[3] == '/gear_sim' and words[4] in NODE_TABLES['gear_sim'], where
    elif 'colcon build' in command:
        assert 'colcon' in (REPO / 'test' / 'test_ros2_run.py').read_text(), where
    elif 'rosdep.yaml' in command:
        assert (REPO / 'rosdep.yaml').is_file(), where


def _scratch_root(tmp_path: Path) -> Path:
    """A directory laid out like the repository root whose .venv/bin/* run this tree's code."""
    root = tmp_path / 'root'
    (root / '.venv' / 'bin').mkdir(parents=True)
    for name in SHARED_TREES:
        (root / name).symlink_to(REPO / name)
    shutil.copytree(REPO / 'docs', root / 'docs', ignore=shutil.ignore_patterns('_build'))
    python = shlex.quote(sys.executable)
    wrappers = {'python': f'exec {python} "$@"'}
    for name, target in SCRIPTS.items():
        module, function = target.split(':')
        wrappers[name] = (f'exec {python} -c "import sys; from {module} import {function}; '
                          f'sys.exit({function}())" "$@"')
    for name in os.listdir(Path(sys.executable).parent):
        wrappers.setdefault(name, f'exec {shlex.quote(str(Path(sys.executable).parent / name))}'
                                  f' "$@"')
    for name, body in wrappers.items():
        path = root / '.venv' / 'bin' / name
        path.write_text(f'#!/bin/bash\nexport PYTHONPATH={shlex.quote(str(REPO))}\n{body}\n')
        path.chmod(0o755)
    return root


def _all_blocks():
    return [(page, mode, line, body) for page in PAGES
            for mode, line, body in bash_blocks(page)]


def _where(page, line):
    return f'{page.relative_to(REPO)}:{line}'


def test_every_block_of_commands_has_a_known_mode_and_commands():
    blocks = _all_blocks()
    assert len(blocks) >= 10
    for page, mode, line, body in blocks:
        assert commands(body), f'{_where(page, line)}: an empty bash block'
    # the README opens with the CI block, and Jazzy's commands are marked as such
    first = bash_blocks(REPO / 'README.md')[0]
    assert first[0] == 'ci'
    assert all(mode == 'jazzy' for page, mode, line, body in blocks
               if any(c.startswith(('ros2 ', 'colcon ')) for c in commands(body)))


def test_every_parse_and_jazzy_command_is_accepted_by_its_program():
    count = 0
    for page, mode, line, body in _all_blocks():
        for command in commands(body):
            if mode == 'parse':
                _parse(command, _where(page, line))
                count += 1
            elif mode == 'jazzy':
                _check_jazzy(command, _where(page, line))
                count += 1
    assert count >= 20


def test_the_parse_check_refuses_what_the_programs_refuse():
    # the check is only worth something if it fails where the program would
    for command in ('.venv/bin/shimmy_stability --no-such-option',
                    '.venv/bin/shimmy_simulate --step 1e-12',
                    '.venv/bin/gear_sim --ros-args -p publish_rate:=200.0',
                    '.venv/bin/python scripts/identify_parameters.py --frobnicate',
                    '.venv/bin/no_such_tool'):
        with pytest.raises(AssertionError):
            _parse(command, 'test')
    for command in ('ros2 launch shimmy_ros closed_loop.launch.py gian:=2.0',
                    'ros2 run shimmy_ros gear_sim --ros-args -p velocity.constant:=3.0',
                    'ros2 topic echo /gear_state',
                    'ros2 topic pub /velocity geometry_msgs/msg/Twist "{}"',
                    'ros2 service call /gear_sim/disturb std_srvs/srv/SetBool',
                    'ros2 param set /gear_sim velocity.constant 20.0'):
        with pytest.raises(AssertionError):
            _check_jazzy(command, 'test')


RUN_BLOCKS = [(page, line, body) for page, mode, line, body in _all_blocks() if mode == 'run'
              and (page.name, line) != ('README.md', _readme_docs_block()[0])]  # built above


@pytest.mark.parametrize('page,line,body', RUN_BLOCKS,
                         ids=[_where(p, n) for p, n, _ in RUN_BLOCKS])
def test_every_run_block_runs_from_the_repository_root(tmp_path, page, line, body):
    root = _scratch_root(tmp_path)
    script = 'set -euo pipefail\n' + '\n'.join(commands(body)) + '\n'
    env = dict(os.environ, MPLBACKEND='Agg',
               PATH=f'{root / ".venv" / "bin"}{os.pathsep}{os.environ["PATH"]}')
    result = subprocess.run(['bash', '-c', script], cwd=root, env=env, capture_output=True,
                            text=True, timeout=RUN_TIMEOUT_S, stdin=subprocess.DEVNULL)
    assert result.returncode == 0, (f'{_where(page, line)} exit {result.returncode}\n'
                                    + result.stdout[-3000:] + result.stderr[-3000:])


def test_the_readme_first_block_sets_up_then_runs_the_node_and_the_ci_suite(tmp_path):
    (mode, _, body), = [b for b in bash_blocks(REPO / 'README.md') if b[0] == 'ci']
    setup = 'bash scripts/setup.sh && '
    main, tests = commands(body)
    assert main.startswith(setup) and tests.startswith(setup)
    assert tests.split('#')[0].strip() in (REPO / '.ci' / 'run').read_text().splitlines()
    # the node, as written after the set-up (which CI runs), on this test's own domain
    node = main[len(setup):].split('#')[0].strip()
    assert 'ROS_DOMAIN_ID=42 ' in node
    node = node.replace('ROS_DOMAIN_ID=42', f'ROS_DOMAIN_ID={os.environ["ROS_DOMAIN_ID"]}')
    root = _scratch_root(tmp_path)
    proc = subprocess.Popen(['bash', '-c', f'exec env {node}'], cwd=root,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            stdin=subprocess.DEVNULL, start_new_session=True)
    try:
        started = wait_for_output(proc, '5-DOF nose gear', timeout=90)
    finally:
        os.killpg(proc.pid, signal.SIGINT)
        out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 0, started + out.decode(errors='replace')
    assert 'recording finalised' in out.decode(errors='replace')
    files = list((root / 'shimmy_runs').glob('*.mcap'))
    assert len(files) == 1 and files[0].stat().st_size > 0
