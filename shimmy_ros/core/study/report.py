"""The end of a study: statistics, elasticities at the base gear, figures and summary.json."""

from pathlib import Path
import platform
import time
from typing import Any, Dict, Optional

from shimmy_ros import __version__
from shimmy_ros.core.analysis import sensitivity
from shimmy_ros.core.study import execution, results
from shimmy_ros.core.study.spec import GRID, MONTE_CARLO, StudySpec


def code_paths() -> Dict[str, Any]:
    """What the last bits of this process's numbers depend on, beside the code and the spec.

    numpy chooses its SIMD kernels (``numpy_simd``: the dispatch targets in use) and numba
    compiles for a CPU (``numba_cpu``) by the machine: results are identical to the byte
    between machines where these, the machine type and both versions agree (docs/
    reproducibility.md), and within a tolerance elsewhere.
    """
    import numba
    import numpy as np
    try:
        from numpy._core import _multiarray_umath as umath
    except ImportError:                              # numpy 1.x
        from numpy.core import _multiarray_umath as umath
    features = getattr(umath, '__cpu_features__', {})
    simd = [t for t in getattr(umath, '__cpu_dispatch__', ()) if features.get(t)]
    try:
        import llvmlite.binding as llvm
        host = llvm.get_host_cpu_name()
    except (ImportError, RuntimeError):
        host = None
    return {'machine': platform.machine(), 'numpy': np.__version__, 'numba': numba.__version__,
            'numpy_simd': simd, 'numba_cpu': numba.config.CPU_NAME or host}


def _columns(spec: StudySpec) -> Optional[list]:
    """The result columns the figures read: not all of a large study."""
    if spec.kind == GRID:
        return None                                  # the maps read the varied values too
    names = {c.name for c in spec.columns()}
    wanted = ['critical_velocity_m_s', 'onset_status']
    if spec.design is not None:
        wanted.append(spec.design.output)
    return sorted({n for n in wanted if n in names})


def finish(spec: StudySpec, report: execution.RunReport, started: float,
           figures: bool = True, command: Optional[list] = None) -> Dict[str, Any]:
    """Write summary.json (and the figures) of a study whose results file is complete.

    ``started`` is the ``time.perf_counter()`` at the start of the whole study.
    """
    directory = Path(report.directory)
    names = {c.name for c in spec.columns()}
    summary: Dict[str, Any] = {
        'format': 'shimmy_ros.study.summary/1',
        'name': spec.name, 'kind': spec.kind, 'package_version': __version__,
        'python': platform.python_version(), 'command': command, 'code_paths': code_paths(),
        'spec_sha256': spec.sha256(), 'spec': spec.normalized, 'base_file': spec.base_file,
        'samples': spec.samples, 'varied': spec.varied,
        'results_file': str(directory / results.RESULTS),
        'columns': [{'name': c.name, 'unit': c.unit, 'description': c.description}
                    for c in spec.columns()],
        'chunks': {'size': report.chunk_size, 'total': report.chunks_total,
                   'computed': report.chunks_computed, 'reused': report.chunks_reused},
        'executor': {'kind': report.executor, 'workers': report.executor_workers,
                     'address': report.address, 'chunks_per_worker': report.workers},
        'critical_velocity_fallbacks': report.fallbacks,
    }
    # (the summary reads the columns it needs one at a time, a row group at a time: a
    # 10^6-sample study's client holds 8 MB of critical velocities, not a table of them)
    v = None
    if 'critical_velocity_m_s' in names:
        v = results.read_column(directory, 'critical_velocity_m_s')
        summary['critical_velocity'] = results.critical_statistics(
            v, results.count_values(directory, 'onset_status'))
        if spec.reference_speed_m_s is not None and spec.design is None:
            # (a sensitivity design's rows are not independent draws: no binomial interval)
            summary['shimmy_below_reference_speed'] = results.shimmy_probability(
                v, spec.reference_speed_m_s)
    elastic = None
    t0 = time.perf_counter()
    indices = None
    if spec.design is not None:
        from shimmy_ros.core.study import global_sensitivity
        y = results.read_column(directory, spec.design.output)
        indices = global_sensitivity.analyze(spec.design, y)
        summary['global_sensitivity'] = indices
    if spec.rare_event is not None:
        from shimmy_ros.core.study import rare_event
        summary['rare_event'] = rare_event.gear_estimate(spec)
        if v is not None:
            summary['rare_event']['plain_monte_carlo'] = results.shimmy_probability(
                v, spec.rare_event.speed_m_s)
    if spec.elasticities:
        elastic = sensitivity.elasticities(spec.base, speed_range_m_s=spec.speed_range_m_s,
                                           grid_step_m_s=spec.grid_step_m_s)
        summary['elasticities'] = elastic.to_dict()
        if not elastic.items:
            summary['elasticities']['note'] = ('the base gear has no critical velocity in '
                                               'the search range: no elasticities')
    written = []
    if figures:
        from shimmy_ros.core.study import figures as study_figures
        table = results.read_results(directory, _columns(spec))
        written = study_figures.write_figures(spec, table, elastic, directory, indices)
    summary['figures'] = [str(p) for p in written]
    timings = execution.timing_summary(report)
    timings['report_s'] = time.perf_counter() - t0
    timings['total_s'] = time.perf_counter() - started
    summary['timings'] = timings
    if spec.kind == MONTE_CARLO:
        summary['seed'] = spec.seed
    results.write_json_atomic(summary, directory / results.SUMMARY)
    return summary
