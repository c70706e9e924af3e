"""The README's first commands and CI: the same test command, DDS kept on loopback."""

from conftest import REPO


def _commands():
    text = (REPO / 'README.md').read_text()
    block = text.split('```bash\n', 1)[1].split('```', 1)[0]
    return [line.split('#')[0].strip() for line in block.strip().splitlines()]


def test_readme_opens_with_a_main_job_and_a_test_command_on_loopback():
    main, tests = _commands()
    for command in (main, tests):
        assert command.startswith('bash scripts/setup.sh && '
                                  'ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST')
    assert main.endswith('.venv/bin/gear_sim') and 'pytest' in tests


def test_ci_runs_exactly_the_readme_test_command():
    _, tests = _commands()
    ci = (REPO / '.ci' / 'run').read_text().splitlines()
    assert tests in ci
    assert 'export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST' in ci
