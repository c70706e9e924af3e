"""The (V, p) stability chart: regions, the Hopf curves bounding them, codim-2 points.

Regions of straight rolling by unstable mode family, the Hopf curves that bound them and the
codimension-two points on those curves. The regions are the eigenvalues of the linearisation on
a grid (stable; otherwise the families of the unstable complex modes, by
:meth:`Plant.mode_weights`, joined with '+'; 'divergence' for an unstable real eigenvalue). The
curves are exact (continued, see :mod:`.hopf`); the grid only colours between them.
"""

import dataclasses
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Tuple

import numpy as np

from shimmy_ros.core.analysis.continuation import hopf
from shimmy_ros.core.plants.base import Plant


@dataclasses.dataclass
class Chart:
    """A computed chart: curves, region grid and labels."""

    plant: str
    parameter: str
    unit: str
    speed_range: Tuple[float, float]
    parameter_range: Tuple[float, float]
    curves: List[hopf.HopfCurve]
    speeds: np.ndarray
    values: np.ndarray
    region: np.ndarray                 #: index into ``labels`` per (parameter, speed)
    labels: List[str]
    #: Fold-of-cycles curves (:func:`fold_curves`), each from a Bautin point.
    fold_curves: List[list] = dataclasses.field(default_factory=list)

    def codim2(self):
        """The codimension-two points of all curves, each once.

        A Hopf-Hopf point lies on two Hopf curves (one per mode) and is found on both.
        """
        out = []
        for point in (c for curve in self.curves for c in curve.codim2):
            if not any(point.kind == o.kind and abs(point.speed_m_s - o.speed_m_s) <= 1e-6 * (
                    1.0 + abs(o.speed_m_s)) and abs(point.parameter - o.parameter) <= 1e-6 * (
                    1.0 + abs(o.parameter)) for o in out):
                out.append(point)
        return out

    def table(self, every: int = 1) -> List[Dict[str, Any]]:
        """Rows (curve, speed, parameter, frequency, l_1, kind, mode) of the curves."""
        rows = []
        for i, curve in enumerate(self.curves):
            for point in curve.points[::every]:
                rows.append(dict(point.to_dict(), curve=i))
        return rows

    def to_dict(self) -> Dict[str, Any]:
        """JSON-ready."""
        return {'plant': self.plant, 'parameter': self.parameter, 'unit': self.unit,
                'speed_range_m_s': list(self.speed_range),
                'parameter_range': list(self.parameter_range),
                'curves': [c.to_dict() for c in self.curves],
                'codim2': [c.to_dict() for c in self.codim2()],
                'fold_curves': [[f.to_dict() for f in curve] for curve in self.fold_curves],
                'regions': sorted({self.labels[i] for i in self.region.ravel()})}


def region_grid(system: hopf.HopfSystem, speeds: np.ndarray, values: np.ndarray):
    """(region index array (len(values), len(speeds)), labels) from the eigenvalues."""
    labels = ['stable']
    index = {'stable': 0}
    region = np.zeros((values.size, speeds.size), dtype=int)
    for i, p in enumerate(values):
        for j, v in enumerate(speeds):
            vals, vecs = np.linalg.eig(system.matrix(float(v), float(p)))
            fams = set()
            for k in np.flatnonzero(vals.real > 0.0):
                if abs(vals[k].imag) <= hopf.OMEGA_MIN_RAD_S:
                    fams.add('divergence')
                elif vals[k].imag > 0.0:
                    fams.add(system.mode_of(vecs[:, k]))
            name = '+'.join(sorted(fams)) if fams else 'stable'
            if name not in index:
                index[name] = len(labels)
                labels.append(name)
            region[i, j] = index[name]
    return region, labels


def compute(plant: Plant, values: Mapping[str, Any], parameter: str,
            parameter_range: Tuple[float, float], speed_range: Tuple[float, float],
            grid: Tuple[int, int] = (60, 40), seed_count: int = 3,
            max_points: int = 400, ds_max: float = hopf.DS_MAX) -> Chart:
    """Curves and regions of the chart over the box."""
    curves = hopf.hopf_curves(plant, values, parameter, parameter_range, speed_range,
                              seed_count=seed_count, max_points=max_points, ds_max=ds_max)
    system = hopf.HopfSystem(plant, values, parameter)
    speeds = np.linspace(speed_range[0], speed_range[1], grid[0])
    pvals = np.linspace(parameter_range[0], parameter_range[1], grid[1])
    region, labels = region_grid(system, speeds, pvals)
    unit = plant.parameters()[parameter].unit
    return Chart(plant.name, parameter, unit, tuple(speed_range), tuple(parameter_range),
                 curves, speeds, pvals, region, labels)


def fold_curves(chart: Chart, plant: Plant, values: Mapping[str, Any],
                count: int, max_points: int = 60) -> List[list]:
    """Fold-of-cycles curves from each Bautin (GH) point of the chart, ``count`` points each.

    From a GH point the Hopf bifurcation is subcritical on one side (the neighbouring curve
    point with Re c_1 > 0): there, at ``count`` parameter values spaced over a tenth of the
    chart's range, the fold of the cycles born at the Hopf point near the GH point's speed
    (:func:`.cycles.fold_curve`). The curve starts at the GH point itself.
    """
    from shimmy_ros.core.analysis.continuation import cycles
    out = []
    span = 0.1 * (chart.parameter_range[1] - chart.parameter_range[0])
    for curve in chart.curves:
        arr = curve.arrays()
        for point in (c for c in curve.codim2 if c.kind == 'GH'):
            i = int(np.argmin(np.hypot(arr[0] - point.speed_m_s,
                                       (arr[1] - point.parameter) / span)))
            neighbours = [j for j in (i - 1, i, i + 1) if 0 <= j < len(arr[3])
                          and arr[3][j] > 0.0 and arr[1][j] != point.parameter]
            if not neighbours:
                continue
            side = float(np.sign(arr[1][neighbours[0]] - point.parameter))
            ps = [point.parameter + side * span * k / count for k in range(1, count + 1)]
            ps = [p for p in ps if chart.parameter_range[0] <= p <= chart.parameter_range[1]]
            start = cycles.FoldPoint(point.parameter, point.speed_m_s, point.speed_m_s, 0.0)
            found = cycles.fold_curve(plant, values, chart.parameter, ps, chart.speed_range,
                                      max_points, hopf_speed_m_s=point.speed_m_s)
            out.append([start] + [f for f in found if f.speed_m_s is not None])
    return out


_COLOURS = {'stable': '#ffffff', 'torsional': '#f4b6b6', 'lateral': '#b6c8f4',
            'lateral+torsional': '#d6b6f4', 'vertical': '#c8f4b6', 'divergence': '#dddddd'}


def figure(chart: Chart, path: Path, title: Optional[str] = None) -> Path:
    """Write the chart as a PNG.

    Regions, Hopf curves (solid: supercritical, dashed: subcritical) and labelled
    codimension-two points.
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    fig, ax = plt.subplots(figsize=(8.0, 5.5))
    colours = [_COLOURS.get(label, '#f4e6b6') for label in chart.labels]
    ax.pcolormesh(chart.speeds, chart.values, chart.region, cmap=ListedColormap(colours),
                  vmin=-0.5, vmax=len(colours) - 0.5, shading='nearest')
    for curve in chart.curves:
        v, p, _, l1 = curve.arrays()
        for sub, style in ((l1 < 0.0, '-'), (l1 >= 0.0, '--')):
            vv = np.where(sub, v, np.nan)
            ax.plot(vv, np.where(sub, p, np.nan), 'k' + style, lw=1.4)
    for k, fold in enumerate(chart.fold_curves):
        ax.plot([f.speed_m_s for f in fold], [f.parameter for f in fold], 'm:o', ms=3, lw=1.6,
                label='fold of cycles' if k == 0 else None)
    for point in chart.codim2():
        ax.plot(point.speed_m_s, point.parameter, 'ko', ms=6, mfc='yellow')
        ax.annotate(point.label(), (point.speed_m_s, point.parameter),
                    textcoords='offset points', xytext=(6, 6), fontsize=10, weight='bold')
    handles = [Patch(facecolor=colours[i], edgecolor='k', label=label)
               for i, label in enumerate(chart.labels)]
    handles += [plt.Line2D([], [], color='k', label='Hopf, supercritical'),
                plt.Line2D([], [], color='k', ls='--', label='Hopf, subcritical')]
    if chart.fold_curves:
        handles.append(plt.Line2D([], [], color='m', ls=':', marker='o', ms=3,
                                  label='fold of cycles'))
    ax.legend(handles=handles, loc='best', fontsize=8, framealpha=0.9)
    ax.set_xlim(*chart.speed_range)
    ax.set_ylim(*chart.parameter_range)
    ax.set_xlabel('forward speed V, m/s')
    ax.set_ylabel(f'{chart.parameter}, {chart.unit}')
    ax.set_title(title or f'{chart.plant}: stability of straight rolling in (V, '
                          f'{chart.parameter})\nHopf curves; GH Bautin, HH Hopf-Hopf, '
                          'ZH zero-Hopf', fontsize=10)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
