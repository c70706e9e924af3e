"""Scaffolding of the computing bench scripts: one thread, the source tree, timing, tolerances.

A bench script that computes imports this module before numpy, after putting bench/ on
sys.path (``runpy.run_path``, as test_docs runs a script, does not)::

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from common import REPO, timed  # noqa: E402 (before numpy: one thread per process)

On import it gives OpenMP, OpenBLAS and numba one thread each (a bench measures one core
against a peer on one core; a variable set beforehand wins) and puts the repository first on
sys.path, so that the script imports the source tree it stands in. The node benches, whose
nodes run as they run for a user, do not import it.
"""

import os
from pathlib import Path
import statistics
import sys
import time
from typing import Any, Callable, Tuple

import yaml

for _variable in ('OMP_NUM_THREADS', 'OPENBLAS_NUM_THREADS', 'NUMBA_NUM_THREADS'):
    os.environ.setdefault(_variable, '1')

#: The repository the bench scripts stand in.
REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
#: The shipped Monte Carlo study of the gear's tolerances: the study benches' distributions.
STUDY_TOLERANCES = REPO / 'config' / 'study_tolerances.yaml'


def timed(fn: Callable[[], Any], repeat: int) -> Tuple[float, float, Any]:
    """(min s, median s, last result) of ``repeat`` calls of fn after one warm-up call."""
    fn()
    times, result = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t0)
    return min(times), statistics.median(times), result


def tolerances(*names: str) -> dict:
    """The distributions of ``names`` (none: all, in its order) in config/study_tolerances.yaml."""
    table = yaml.safe_load(STUDY_TOLERANCES.read_text())['monte_carlo']['parameters']
    return {name: table[name] for name in names} if names else table
