"""Figures of a study: stability map, tornado chart of elasticities, Monte Carlo distribution.

* :func:`stability_map`, grid studies: with one varied parameter, the plane of that
  parameter and the forward speed, each point stable or unstable with the unstable mode
  torsional or lateral (eigenvalues and participation at every point, so windows of
  instability show), and the critical-velocity curve; with two, the critical-velocity
  surface over the two parameters, the region that shimmies below the reference speed and
  the onset mode.
* :func:`tornado`: elasticities d ln V_c / d ln p of the base gear, largest first.
* :func:`global_indices`: Sobol' indices with their intervals, or Morris mu* and sigma
  (``global_sensitivity.png``, beside the tornado).
* :func:`distribution`: Monte Carlo histogram and empirical CDF of the critical velocity,
  with P(V_c < reference speed) and its confidence interval.

matplotlib is imported on first use, with the Agg backend.
"""

from pathlib import Path
import textwrap
from typing import List, Optional

import numpy as np

from shimmy_ros.core import plants
from shimmy_ros.core.analysis import fast_stability
from shimmy_ros.core.analysis.sensitivity import Elasticities
from shimmy_ros.core.study import results
from shimmy_ros.core.study.quantities import TORSIONAL_SHARE_THRESHOLD
from shimmy_ros.core.study.spec import GRID, MONTE_CARLO, StudySpec

KMH = 3.6
#: Speeds per column of the one-parameter map, and the most parameter values drawn.
MAP_SPEEDS = 120
MAP_MAX_VALUES = 400
COLOURS = {'stable': '#e8f1e4', 'torsional': '#d6604d', 'lateral': '#4393c3'}


def _plt():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    _plt().close(fig)
    return Path(path)


def _label(name: str, plant=None) -> str:
    unit = (plant or plants.get(plants.DEFAULT_PLANT)).parameters()[name].unit
    return f'{name} ({unit})' if unit not in ('-', '1') else name


def _column(table, name: str) -> np.ndarray:
    return np.asarray(table.column(name).to_numpy(zero_copy_only=False), dtype=float)


def stability_map(spec: StudySpec, table, path: Path) -> Optional[Path]:
    """The stability map of a grid study over one or two parameters (None otherwise)."""
    if spec.kind != GRID or 'critical_velocity_m_s' not in table.column_names:
        return None
    if len(spec.axes) == 1:
        return _map_speed(spec, table, path)
    if len(spec.axes) == 2:
        return _map_plane(spec, table, path)
    return None


def _map_speed(spec: StudySpec, table, path: Path) -> Path:
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch
    plt = _plt()
    name = spec.axes[0].name
    x = _column(table, name)
    vc = _column(table, 'critical_velocity_m_s')
    keep = np.unique(np.linspace(0, x.size - 1, min(x.size, MAP_MAX_VALUES)).astype(int))
    lo, hi = spec.speed_range_m_s
    top = hi
    if np.isfinite(vc).any():
        top = min(hi, 1.3 * np.nanmax(vc))
    speeds = np.linspace(lo, top, MAP_SPEEDS)
    coefs = spec.chunk(0, spec.samples).coefficients[keep]
    state = np.zeros((speeds.size, keep.size))
    for j in range(keep.size):
        cj = np.repeat(coefs[j:j + 1], speeds.size, axis=0)
        abscissa = fast_stability.spectral_abscissae(coefs[j:j + 1], speeds)[0]
        share = fast_stability.onset_modes(cj, speeds)[:, 1]
        state[:, j] = np.where(abscissa > 0.0,
                               np.where(share > TORSIONAL_SHARE_THRESHOLD, 1, 2), 0)
    fig, ax = plt.subplots(figsize=(8, 5))
    cmap = ListedColormap([COLOURS['stable'], COLOURS['torsional'], COLOURS['lateral']])
    ax.pcolormesh(x[keep], speeds * KMH, state, cmap=cmap, vmin=-0.5, vmax=2.5,
                  shading='nearest')
    ax.plot(x, vc * KMH, 'k.-', lw=1.2, ms=3, label='critical velocity (lowest onset)')
    handles = [Patch(color=COLOURS['stable'], label='stable'),
               Patch(color=COLOURS['torsional'], label='unstable, torsional mode'),
               Patch(color=COLOURS['lateral'], label='unstable, lateral mode')]
    if spec.reference_speed_m_s is not None:
        line = ax.axhline(spec.reference_speed_m_s * KMH, color='k', ls='--', lw=1,
                          label=f'reference speed {spec.reference_speed_m_s * KMH:.0f} km/h')
        handles.append(line)
    handles.insert(0, ax.lines[0])
    ax.legend(handles=handles, fontsize=8, loc='best')
    ax.set_xlabel(_label(name, spec.plant))
    ax.set_ylabel('forward speed (km/h)')
    ax.set_ylim(speeds[0] * KMH, speeds[-1] * KMH)
    ax.set_title(f'Stability of straight rolling: {spec.name}', fontsize=10)
    return _save(fig, path)


def _map_plane(spec: StudySpec, table, path: Path) -> Path:
    from matplotlib.patches import Patch
    plt = _plt()
    (ax_x, ax_y) = spec.axes
    shape = spec.grid_shape
    x = np.asarray(ax_x.values)
    y = np.asarray(ax_y.values)
    vc = _column(table, 'critical_velocity_m_s').reshape(shape).T * KMH
    mode = (np.array([m == 'lateral' for m in table.column('onset_mode').to_pylist()])
            .reshape(shape).T if 'onset_mode' in table.column_names else None)
    ref = spec.reference_speed_m_s
    panels = 2 if ref is not None else 1
    fig, axes = plt.subplots(1, panels, figsize=(6.5 * panels, 5), squeeze=False)
    ax = axes[0, 0]
    finite = np.isfinite(vc)
    if finite.sum() >= 1:
        levels = np.linspace(np.nanmin(vc), np.nanmax(vc) + 1e-9, 15)
        filled = ax.contourf(x, y, np.ma.masked_invalid(vc), levels=levels, cmap='viridis')
        fig.colorbar(filled, ax=ax, label='critical velocity (km/h)')
        if ref is not None and np.nanmin(vc) < ref * KMH < np.nanmax(vc):
            lines = ax.contour(x, y, np.ma.masked_invalid(vc), levels=[ref * KMH],
                               colors='w', linewidths=1.5)
            ax.clabel(lines, fmt=lambda v: f'{v:.0f} km/h', fontsize=8)
    if (~finite).any():
        ax.contourf(x, y, (~finite).astype(float), levels=[0.5, 1.5], colors=['#dddddd'])
    if mode is not None and mode.any() and (~mode & finite).any():
        ax.contour(x, y, mode.astype(float), levels=[0.5], colors='k', linewidths=1,
                   linestyles='--')
        ax.contourf(x, y, np.where(finite, mode, 0).astype(float), levels=[0.5, 1.5],
                    colors='none', hatches=['//'])
    ax.set_xlabel(_label(ax_x.name, spec.plant))
    ax.set_ylabel(_label(ax_y.name, spec.plant))
    ax.set_title('critical velocity; hatched: lateral onset, grey: no onset in range',
                 fontsize=9)
    if ref is not None:
        ax2 = axes[0, 1]
        region = np.where(np.nan_to_num(vc, nan=np.inf) < ref * KMH,
                          np.where(mode if mode is not None else False, 2, 1), 0)
        from matplotlib.colors import ListedColormap
        cmap = ListedColormap([COLOURS['stable'], COLOURS['torsional'], COLOURS['lateral']])
        ax2.pcolormesh(x, y, region, cmap=cmap, vmin=-0.5, vmax=2.5, shading='nearest')
        ax2.legend(handles=[Patch(color=COLOURS['stable'], label='stable up to reference'),
                            Patch(color=COLOURS['torsional'], label='shimmy below, torsional'),
                            Patch(color=COLOURS['lateral'], label='shimmy below, lateral')],
                   fontsize=8, loc='best')
        ax2.set_xlabel(_label(ax_x.name, spec.plant))
        ax2.set_ylabel(_label(ax_y.name, spec.plant))
        ax2.set_title(f'straight rolling up to {ref * KMH:.0f} km/h', fontsize=9)
    fig.suptitle(f'Stability map: {spec.name}', fontsize=11)
    return _save(fig, path)


def tornado_order(elasticities: Elasticities) -> list:
    """The bars of the tornado chart, top first: non-zero elasticities, largest |e| first."""
    return [e for e in elasticities.ranked() if e.elasticity != 0.0]


def tornado(elasticities: Elasticities, path: Path, title: str = '') -> Optional[Path]:
    """Horizontal bars of d ln V_c / d ln p, largest magnitude at the top."""
    if not elasticities.items:
        return None
    plt = _plt()
    ranked = tornado_order(elasticities)
    zero = [e.name for e in elasticities.items if e.elasticity == 0.0]
    fig, ax = plt.subplots(figsize=(8, 0.32 * len(ranked) + 1.8))
    values = np.array([e.elasticity for e in ranked])
    pos = np.arange(len(ranked))[::-1]
    ax.barh(pos, values, color=np.where(values > 0, '#1a9850', '#d73027'), height=0.7)
    ax.set_yticks(pos)
    ax.set_yticklabels([e.name for e in ranked], fontsize=8)
    span = np.abs(values).max() if values.size else 1.0
    for p, v in zip(pos, values):
        ax.text(v + (0.01 if v >= 0 else -0.01) * span, p, f'{v:+.3f}', va='center',
                ha='left' if v >= 0 else 'right', fontsize=7)
    ax.set_xlim(-1.25 * span, 1.25 * span)
    ax.axvline(0.0, color='k', lw=0.8)
    vc = elasticities.critical
    label = 'elasticity d ln V_c / d ln p  (% change of V_c per 1 % of the parameter)'
    if zero:      # parameters that do not enter the linearisation here (or are zero)
        label += '\n' + textwrap.fill('zero: ' + ', '.join(zero), 100)
    ax.set_xlabel(label, fontsize=8)
    ax.set_title(f'{title + ": " if title else ""}sensitivity of the critical velocity '
                 f'{vc.speed_km_h:.1f} km/h\ngreen raises V_c (more stable), red lowers it',
                 fontsize=9)
    ax.grid(axis='x', alpha=0.3)
    return _save(fig, path)


def distribution(spec: StudySpec, table, path: Path) -> Optional[Path]:
    """Histogram and CDF of the critical velocity of a Monte Carlo study."""
    if spec.kind != MONTE_CARLO or 'critical_velocity_m_s' not in table.column_names:
        return None
    plt = _plt()
    vc = _column(table, 'critical_velocity_m_s')
    found = np.sort(vc[np.isfinite(vc)]) * KMH
    fig, ax = plt.subplots(figsize=(8, 5))
    if found.size:
        ax.hist(found, bins=min(80, max(10, int(np.sqrt(found.size)))), color='#92c5de',
                edgecolor='#4393c3', lw=0.4)
    ax.set_xlabel('critical velocity (km/h)')
    ax.set_ylabel('samples')
    cdf = ax.twinx()
    if found.size:
        cdf.plot(found, np.arange(1, found.size + 1) / vc.size, 'k-', lw=1.2)
    cdf.set_ylim(0, 1)
    cdf.set_ylabel('P(V_c < speed) (empirical CDF)')
    none = int(np.sum(~np.isfinite(vc)))
    lines = [f'{vc.size} samples; {none} without onset up to '
             f'{spec.speed_range_m_s[1] * KMH:.0f} km/h']
    ref = spec.reference_speed_m_s
    if ref is not None:
        p = results.shimmy_probability(vc, ref)
        lo, hi = p['confidence_interval']
        ax.axvline(ref * KMH, color='#b2182b', ls='--', lw=1.2)
        cdf.errorbar([ref * KMH], [p['probability']],
                     yerr=[[p['probability'] - lo], [hi - p['probability']]], fmt='o',
                     color='#b2182b', ms=4, capsize=4)
        lines.append(f'P(shimmy below {ref * KMH:.0f} km/h) = {p["probability"]:.4f}, '
                     f'{100 * p["confidence"]:.0f} % CI [{lo:.4f}, {hi:.4f}]')
    ax.set_title(f'Monte Carlo: {spec.name}\n' + '\n'.join(lines), fontsize=9)
    ax.grid(alpha=0.3)
    return _save(fig, path)


def global_indices(indices: dict, path: Path, title: str = '') -> Optional[Path]:
    """Sobol' first-order and total indices with their intervals, or Morris mu* and sigma."""
    rows = indices.get('parameters') or []
    if not rows:
        return None
    plt = _plt()
    names = [r['name'] for r in rows]
    pos = np.arange(len(rows))[::-1]
    fig, ax = plt.subplots(figsize=(8, 0.42 * len(rows) + 1.9))
    if indices['method'] == 'sobol':
        h = 0.38
        for shift, key, colour, label in ((h / 2, 'first_order', '#4393c3', 'first order S_i'),
                                          (-h / 2, 'total', '#d6604d', 'total S_Ti')):
            ax.barh(pos + shift, [r[key] for r in rows], height=h, color=colour, label=label,
                    xerr=[r[key + '_conf'] for r in rows], error_kw={'lw': 0.8, 'capsize': 2})
        ax.set_xlabel(f'Sobol\' index of {indices["output"]} (share of its variance; bars: '
                      f'{100 * indices["confidence"]:.0f} % bootstrap interval)', fontsize=8)
        sub = (f'{indices["base_samples"]} base points, {indices["evaluations"]} evaluations; '
               f'sum of first-order indices {indices["first_order_sum"]:.3f}')
        ax.axvline(0.0, color='k', lw=0.8)
    else:
        ax.barh(pos + 0.19, [r['mu_star'] for r in rows], height=0.38, color='#4393c3',
                label='mu* (mean |effect|)', xerr=[r['mu_star_conf'] for r in rows],
                error_kw={'lw': 0.8, 'capsize': 2})
        ax.barh(pos - 0.19, [r['sigma'] for r in rows], height=0.38, color='#fdb863',
                label='sigma (nonlinearity, interactions)')
        ax.set_xlabel(f'Morris elementary effect on {indices["output"]} (its change when '
                      f'a parameter moves by half its quantile range)', fontsize=8)
        sub = f'{indices["trajectories"]} trajectories, {indices["evaluations"]} evaluations'
    ax.set_yticks(pos)
    ax.set_yticklabels(names, fontsize=8)
    ax.legend(fontsize=8, loc='lower right')
    ax.grid(axis='x', alpha=0.3)
    ax.set_title(f'{title + ": " if title else ""}global sensitivity '
                 f'({indices["method"]})\n{sub}', fontsize=9)
    return _save(fig, path)


def write_figures(spec: StudySpec, table, elasticities: Optional[Elasticities],
                  directory: Path, indices: Optional[dict] = None) -> List[Path]:
    """Every figure that applies to the study, written into ``directory``."""
    directory = Path(directory)
    out = [stability_map(spec, table, directory / 'stability_map.png'),
           distribution(spec, table, directory / 'critical_velocity_distribution.png')]
    if elasticities is not None:
        out.append(tornado(elasticities, directory / 'tornado.png', spec.name))
    if indices is not None:
        out.append(global_indices(indices, directory / 'global_sensitivity.png', spec.name))
    return [p for p in out if p is not None]
