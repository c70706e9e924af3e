"""PNG figures that mirror the paper's: Figs 2(a), 2(b), 3, 4(a), 4(b), and the stability boundary.

Figs 2(b), 4(a) and 4(b) are also drawn over the ranges of findings 4-6 (``*_trend.png``).

matplotlib is imported on first use, with the non-interactive Agg backend.
"""

from pathlib import Path
from typing import Dict, List

import numpy as np

from shimmy_ros.core.analysis import paper, stability
from shimmy_ros.core.physics.integrate import simulate_response
from shimmy_ros.core.physics.parameters import GearParameters

FIGURE_DURATION_S = 2.0


def _plt():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def _save(fig, path: Path, dpi: int = 120) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    _plt().close(fig)
    return Path(path)


def _response_panel(ax, runs, title):
    for label, params, speed in runs:
        r = simulate_response(params, speed, FIGURE_DURATION_S)
        ax.plot(r.time_s, np.degrees(r.psi), lw=0.9, label=label)
    ax.set_title(title, fontsize=10)
    ax.set_xlabel('time (s)')
    ax.set_ylabel('shimmy angle psi (deg)')
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)


def figure_velocity(params: GearParameters, path: Path, speeds=None) -> None:
    """Fig 2(a): late shimmy amplitude of a 0.001 rad disturbance against speed."""
    plt = _plt()
    speeds = np.linspace(2.0, 40.0, 39) if speeds is None else np.asarray(speeds)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for gyro, label in ((True, 'with gyroscopic couples'), (False, 'without')):
        p = params.with_gyroscopic(gyro)
        amp = []
        for v in speeds:
            r = simulate_response(p, float(v), FIGURE_DURATION_S)
            # a run that left the model's limits ends early: plot its largest angle
            late = r.time_s >= min(FIGURE_DURATION_S, r.time_s[-1]) - 0.5
            amp.append(np.max(np.abs(r.psi[late])))
        ax.semilogy(speeds * stability.MS_TO_KMH, np.degrees(amp), 'o-', ms=3, label=label)
    vc = stability.critical_velocity(params.with_gyroscopic(True))
    if vc.found:
        ax.axvline(vc.speed_km_h, color='k', ls=':', lw=1)
        ax.annotate(f'V_c = {vc.speed_km_h:.1f} km/h', (vc.speed_km_h, 0.98),
                    xycoords=('data', 'axes fraction'), ha='left', va='top', fontsize=8)
    ax.axhline(np.degrees(1e-3), color='grey', lw=0.8, ls='--')
    ax.set_xlabel('forward speed (km/h)')
    ax.set_ylabel(f'peak |psi| in the last 0.5 s of {FIGURE_DURATION_S:g} s (deg)')
    ax.set_title('Effect of velocity (cf. paper Fig. 2a); dashed: initial disturbance',
                 fontsize=10)
    ax.grid(alpha=0.3, which='both')
    ax.legend(fontsize=8)
    _save(fig, path)


def _abscissa_panel(ax, variants: List, speeds: np.ndarray, title: str):
    for label, p in variants:
        ax.plot(speeds * stability.MS_TO_KMH, stability.spectral_abscissa(p, speeds), label=label)
        vc = stability.critical_velocity(p)
        if vc.found:
            ax.plot([vc.speed_km_h], [0.0], 'ko', ms=4)
    ax.axhline(0.0, color='k', lw=0.8)
    ax.set_xlabel('forward speed (km/h)')
    ax.set_ylabel('max real part of eigenvalues (1/s)')
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)


def figure_mass(params: GearParameters, path: Path) -> None:
    """Fig 2(b): stability against speed for a lighter, the nominal and a heavier aircraft."""
    plt = _plt()
    speeds = np.linspace(0.5, 45.0, 180)
    base = params.with_gyroscopic(True)
    factors = (1 / paper.MASS_FACTOR, 1.0, paper.MASS_FACTOR)
    variants = [(f'MTOW {base.aircraft_mass_kg * f:.0f} kg',
                 base.replace(aircraft_mass_kg=base.aircraft_mass_kg * f)) for f in factors]
    fig, ax = plt.subplots(figsize=(7, 4.5))
    _abscissa_panel(ax, variants, speeds, 'Effect of mass (cf. paper Fig. 2b); dots: V_c')
    _save(fig, path)


def figure_gyroscopic(params: GearParameters, path: Path) -> None:
    """Fig 3: responses at a stable and an unstable speed, with and without the couples."""
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for ax, speed, tag in ((axes[0], paper.STABLE_SPEED_M_S, '(a) stable'),
                           (axes[1], paper.UNSTABLE_SPEED_M_S, '(b) unstable')):
        _response_panel(ax, [('with gyroscopic couples', params.with_gyroscopic(True), speed),
                             ('without', params.with_gyroscopic(False), speed)],
                        f'{tag}: {speed:g} m/s = {speed * 3.6:g} km/h')
    fig.suptitle('Effect of the gyroscopic couples (cf. paper Fig. 3)', fontsize=11)
    _save(fig, path)


def _variation_figure(path: Path, title: str, runs) -> None:
    fig, ax = _plt().subplots(figsize=(7, 4.5))
    _response_panel(ax, runs, title)
    _save(fig, path)


def figure_wheel_inertia(params: GearParameters, path: Path) -> None:
    """Fig 4(a): response at 30 m/s for a lighter and the nominal wheel."""
    base = params.with_gyroscopic(True)
    speed = paper.UNSTABLE_SPEED_M_S
    ipw = base.wheel_polar_inertia_kg_m2
    _variation_figure(path, f'Effect of wheel inertia at {speed:g} m/s (cf. paper Fig. 4a)', [
        (f'I_pw = {ipw * f:.3g} kg m^2', base.replace(wheel_polar_inertia_kg_m2=ipw * f), speed)
        for f in (paper.WHEEL_INERTIA_FACTOR, 1.0)])


def figure_gear_length(params: GearParameters, path: Path) -> None:
    """Fig 4(b): response at 30 m/s for the nominal and a longer gear."""
    base = params.with_gyroscopic(True)
    speed = paper.GEAR_LENGTH_STUDY_SPEED_M_S
    lg = base.gear_length_m
    _variation_figure(path, f'Effect of gear length at {speed:g} m/s (cf. paper Fig. 4b)', [
        (f'l_g = {x:.2f} m', base.replace(gear_length_m=x), speed)
        for x in (lg, lg + paper.GEAR_LENGTH_INCREASE_M)])


def figure_stability_boundary(params: GearParameters, path: Path,
                              speeds=None) -> None:
    """Max real part and frequency of the least stable mode against speed."""
    plt = _plt()
    speeds = np.linspace(0.5, 80.0, 320) if speeds is None else np.asarray(speeds)
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 6.5), sharex=True)
    variants = [('with gyroscopic couples', params.with_gyroscopic(True)),
                ('without', params.with_gyroscopic(False))]
    _abscissa_panel(ax1, variants, speeds, 'Stability boundary of straight rolling')
    ax1.set_xlabel('')
    for label, p in variants:
        sw = stability.sweep(p, speeds)
        ax2.plot(speeds * stability.MS_TO_KMH, [e.frequency_hz for e in sw.eigen], label=label)
    ax2.set_xlabel('forward speed (km/h)')
    ax2.set_ylabel('least stable mode frequency (Hz)')
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=8)
    _save(fig, path)


def _log_response_panel(ax, runs, title):
    """|psi| of 0.001 rad disturbance responses on a log scale: decay and growth both show."""
    for label, params, speed in runs:
        r = simulate_response(params, speed, FIGURE_DURATION_S)
        ax.semilogy(r.time_s, np.degrees(np.abs(r.psi)) + 1e-12, lw=0.7, label=label)
    ax.axhline(np.degrees(1e-3), color='grey', lw=0.8, ls='--')
    ax.set_ylim(1e-4, 1e2)
    ax.set_title(f'{title}; dashed: initial disturbance', fontsize=10)
    ax.set_xlabel('time (s)')
    ax.set_ylabel('|shimmy angle psi| (deg)')
    ax.grid(alpha=0.3, which='both')
    ax.legend(fontsize=8, loc='upper left')


def _trend_panel(ax, trend, nominal: float) -> None:
    """The curve of one of findings 4-6 over its range, the set's own value marked."""
    y = np.asarray(trend.y, dtype=float)
    ax.plot(trend.x, np.where(np.isfinite(y), y, np.nan), 'o-', ms=4)
    ax.axvline(nominal, color='k', ls=':', lw=1)
    verdict = 'monotonic' if trend.monotonic else 'NOT monotonic'
    ax.set_title(f'{trend.claim}: {verdict}', fontsize=9)
    ax.set_xlabel(trend.x_label)
    ax.set_ylabel(trend.y_label)
    ax.grid(alpha=0.3)


def figure_mass_trend(params: GearParameters, path: Path) -> None:
    """Fig 2(b) over MTOW x0.7-x1.5: stability against speed per mass, V_c against mass."""
    plt = _plt()
    base = params.with_gyroscopic(True)
    trend = paper.mass_trend(base)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.2))
    speeds = np.linspace(0.5, 45.0, 180)
    masses = np.linspace(trend.x[0], trend.x[-1], 5)
    _abscissa_panel(ax1, [(f'MTOW {m:.0f} kg', base.replace(aircraft_mass_kg=float(m)))
                          for m in masses], speeds, 'Stability against speed; dots: V_c')
    _trend_panel(ax2, trend, base.aircraft_mass_kg)
    fig.suptitle(f'Effect of mass over MTOW x{paper.MASS_TREND_FACTORS[0]:g}-'
                 f'x{paper.MASS_TREND_FACTORS[1]:g} (cf. paper Fig. 2b); dotted: this set',
                 fontsize=11)
    _save(fig, path)


def figure_wheel_inertia_trend(params: GearParameters, path: Path) -> None:
    """Fig 4(a) over I_pw x0.25-x1.5: responses at 25 m/s per inertia, V_c against inertia."""
    plt = _plt()
    base = params.with_gyroscopic(True)
    trend = paper.wheel_inertia_trend(base)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.2))
    speed = 25.0
    inertias = np.linspace(trend.x[0], trend.x[-1], 4)
    _log_response_panel(ax1, [(f'I_pw = {i:.3g} kg m^2', base.replace(
        wheel_polar_inertia_kg_m2=float(i)), speed) for i in inertias],
        f'response at {speed:g} m/s')
    _trend_panel(ax2, trend, base.wheel_polar_inertia_kg_m2)
    fig.suptitle(f'Effect of wheel inertia over I_pw x{paper.WHEEL_INERTIA_TREND_FACTORS[0]:g}-'
                 f'x{paper.WHEEL_INERTIA_TREND_FACTORS[1]:g} (cf. paper Fig. 4a); '
                 'dotted: this set', fontsize=11)
    _save(fig, path)


def figure_gear_length_trend(params: GearParameters, path: Path) -> None:
    """Fig 4(b) over l_g 0.4-1.0 m: responses at 30 m/s per length, growth against length."""
    plt = _plt()
    base = params.with_gyroscopic(True)
    trend = paper.gear_length_trend(base)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.2))
    speed = paper.GEAR_LENGTH_STUDY_SPEED_M_S
    lengths = np.linspace(trend.x[0], trend.x[-1], 4)
    _log_response_panel(ax1, [(f'l_g = {x:.2f} m', base.replace(gear_length_m=float(x)), speed)
                              for x in lengths], f'response at {speed:g} m/s')
    _trend_panel(ax2, trend, base.gear_length_m)
    lo, hi = paper.GEAR_LENGTH_TREND_RANGE_M
    fig.suptitle(f'Effect of gear length over l_g {lo:g}-{hi:g} m (cf. paper Fig. 4b); '
                 'dotted: this set', fontsize=11)
    _save(fig, path)


def figure_bifurcation(params: GearParameters, path: Path, branch=None, sweeps=None,
                       sweep_speeds=None) -> None:
    """Bifurcation diagram: psi amplitude of the limit cycles against speed.

    The continued branch (stable solid, unstable dashed) with the Hopf point, folds and
    other stability changes marked; straight rolling on the axis (stable solid, unstable
    dashed); the settled amplitudes of brute-force up- and down-sweeps overlaid.
    """
    from shimmy_ros.core.analysis import limit_cycles
    plt = _plt()
    if branch is None:
        branch = limit_cycles.continue_branch(params)
    top = branch.speed_limit_m_s
    if sweeps is None:
        speeds = (np.linspace(4.0, top, 59) if sweep_speeds is None
                  else np.asarray(sweep_speeds, dtype=float))
        sweeps = limit_cycles.up_down_sweeps(params, speeds)
    fig, ax = plt.subplots(figsize=(8, 5))
    # straight rolling: stable where every eigenvalue has a negative real part
    grid = np.linspace(stability.DEFAULT_SPEED_RANGE_M_S[0], top, 600)
    stable_eq = stability.spectral_abscissa(params, grid) < 0.0
    for mask, style in ((stable_eq, '-'), (~stable_eq, '--')):
        ax.plot(np.where(mask, grid, np.nan), np.zeros_like(grid), style, color='k', lw=1.5)
    ax.plot([], [], '-', color='k', lw=1.5, label='straight rolling (stable / unstable)')
    if branch.cycles:
        v = branch.speeds_m_s
        amp = np.degrees(branch.amplitudes_rad)
        st = branch.stable
        for k in range(len(v) - 1):   # each segment in the style of its end points
            both = st[k] and st[k + 1]
            ax.plot(v[k:k + 2], amp[k:k + 2], '-' if both else '--', color='C0', lw=2.0)
        ax.plot([], [], '-', color='C0', lw=2.0, label='limit cycles, stable')
        ax.plot([], [], '--', color='C0', lw=2.0, label='limit cycles, unstable')
    if branch.hopf is not None:
        h = branch.hopf
        ax.plot([h.speed_m_s], [0.0], '*', color='C3', ms=14, zorder=5,
                label=f'Hopf {h.speed_m_s:.2f} m/s ({h.kind}), {h.frequency_hz:.2f} Hz')
    for i, f in enumerate(branch.folds):
        ax.plot([f.speed_m_s], [np.degrees(f.psi_amplitude_rad)], 'D', color='C2', ms=8,
                zorder=5, label=f'fold {f.speed_m_s:.2f} m/s' if i == 0 else None)
    for i, c in enumerate(s for s in branch.changes if s.kind != 'fold'):
        ax.plot([c.speed_m_s], [np.degrees(c.psi_amplitude_rad)], 'X', color='C4', ms=9,
                zorder=5, label=f'{c.kind} {c.speed_m_s:.2f} m/s' if i == 0 else None)
    markers = {'up': ('^', 'C1', 'sweep up (time simulation)'),
               'down': ('v', 'C5', 'sweep down (time simulation)')}
    for sw in sweeps:
        marker, color, label = markers[sw.direction]
        ax.plot(sw.speeds_m_s, np.degrees(sw.amplitudes_rad), marker, color=color, ms=6,
                mfc='none', mew=1.2, label=label, zorder=4)
    ax.set_xlim(0.0, top * 1.02)
    ax.set_ylim(bottom=-0.03 * max(1.0, ax.get_ylim()[1]))
    ax.set_xlabel('forward speed (m/s)')
    ax.set_ylabel('shimmy amplitude, half peak-to-peak psi (deg)')
    ax.set_title(f'Bifurcation diagram: shimmy limit cycles (tire law {params.tire_law}, '
                 f'flat runway)', fontsize=10, pad=10)
    top_ax = ax.secondary_xaxis('top', functions=(lambda x: x * stability.MS_TO_KMH,
                                                  lambda x: x / stability.MS_TO_KMH))
    top_ax.tick_params(labelsize=8)
    top_ax.set_xlabel('forward speed (km/h)', fontsize=8)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc='upper left')
    _save(fig, path)


FIGURES = {
    'fig2a_velocity.png': figure_velocity,
    'fig2b_mass.png': figure_mass,
    'fig3_gyroscopic.png': figure_gyroscopic,
    'fig4a_wheel_inertia.png': figure_wheel_inertia,
    'fig4b_gear_length.png': figure_gear_length,
    'stability_boundary.png': figure_stability_boundary,
    'fig2b_mass_trend.png': figure_mass_trend,
    'fig4a_wheel_inertia_trend.png': figure_wheel_inertia_trend,
    'fig4b_gear_length_trend.png': figure_gear_length_trend,
    'bifurcation.png': figure_bifurcation,
}


def write_all(params: GearParameters, directory: Path) -> Dict[str, Path]:
    """Write every figure into ``directory`` (created if missing); return name -> path."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    written = {}
    for name, make in FIGURES.items():
        make(params, directory / name)
        written[name] = directory / name
    return written


def figure_closed_loop(params: GearParameters, path: Path, loop,
                       max_speed_m_s: float = 150.0) -> None:
    """Critical velocity against the damper gain, for the loop's delay and others.

    A loop unstable at every speed (too much delay for the gain) is drawn at zero.
    """
    from shimmy_ros.core.analysis import closed_loop
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 4.5))
    top = max(4.0 * loop.gain_nm_s_per_rad, 10.0)
    gains = np.linspace(0.0, top, 41)
    open_loop = stability.critical_velocity(params, (0.5, max_speed_m_s)).speed_m_s
    delays = sorted({0.0, loop.delay_s, 0.01, 0.02, 0.03})
    for delay in delays:
        speeds = []
        for gain in gains:
            cv = closed_loop.critical_velocity(
                params, closed_loop.DamperLoop(float(gain), delay, loop.pade_order),
                (0.5, max_speed_m_s))
            speeds.append(cv.speed_m_s if cv.found else 0.0 if cv.unstable_from_start
                          else np.nan)
        style = '-' if delay == loop.delay_s else '--'
        ax.plot(gains, np.array(speeds) * 3.6, style, label=f'loop delay {delay * 1e3:g} ms')
    if open_loop is not None:
        ax.axhline(open_loop * 3.6, color='k', lw=0.8, ls=':', label='open loop')
    ax.axvline(loop.gain_nm_s_per_rad, color='grey', lw=0.8)
    _decorate(ax, 'damper gain K (N m s/rad)', 'critical velocity (km/h)',
              'Shimmy onset with the damper M_a = -K psi_dot in the loop')
    _save(fig, path)


def figure_delay_chart(params: GearParameters, path: Path, loop, speed_m_s: float) -> None:
    """Stability chart of the damper loop in (K, loop delay) at one speed (exact delay).

    Shaded: the rightmost root's real part on a grid (blue stable, red unstable); lines: the
    D-subdivision curves where a root sits on the imaginary axis; the loop's point marked.
    """
    from shimmy_ros.core.analysis import delay
    plt = _plt()
    top_k = max(4.0 * loop.gain_nm_s_per_rad, 10.0)
    top_t = max(2.0 * loop.delay_s, 0.05)
    chart = delay.stability_chart(params, speed_m_s, np.linspace(0.0, top_k, 41),
                                  np.linspace(0.0, top_t, 31))
    fig, ax = plt.subplots(figsize=(8, 4.5))
    bound = max(float(np.nanmax(np.abs(chart.abscissa))), 1e-9)
    mesh = ax.pcolormesh(chart.gains, chart.delays_s * 1e3, chart.abscissa, cmap='coolwarm',
                         vmin=-bound, vmax=bound, shading='nearest')
    fig.colorbar(mesh, ax=ax, label='rightmost root real part (1/s)')
    for i, curve in enumerate(chart.curves):
        ax.plot(curve[:, 0], curve[:, 1] * 1e3, 'k-', lw=1.0,
                label='root on the imaginary axis' if i == 0 else None)
    ax.plot([loop.gain_nm_s_per_rad], [loop.delay_s * 1e3], 'k*', ms=10, label='this loop')
    ax.set_xlim(0.0, top_k)
    ax.set_ylim(0.0, top_t * 1e3)
    _decorate(ax, 'damper gain K (N m s/rad)', 'loop delay (ms)',
              f'Damper loop stability at {speed_m_s:g} m/s (exact delay)')
    _save(fig, path)


def figure_onset_against_delay(params: GearParameters, path: Path, loop,
                               max_speed_m_s: float = 150.0) -> None:
    """Closed-loop critical velocity against loop delay at the loop's gain: exact and Pade."""
    from shimmy_ros.core.analysis import closed_loop, delay
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 4.5))
    delays = np.linspace(0.0, max(2.0 * loop.delay_s, 0.05), 26)
    k = loop.gain_nm_s_per_rad

    def onset(cv):
        return cv.speed_m_s if cv.found else 0.0 if cv.unstable_from_start else np.nan
    exact = [onset(delay.critical_velocity(params, k, float(t), (0.5, max_speed_m_s)))
             for t in delays]
    ax.plot(delays * 1e3, np.array(exact) * 3.6, 'k-', lw=1.6, label='exact delay')
    for order in sorted({1, loop.pade_order}):
        approx = [onset(closed_loop.critical_velocity(
            params, closed_loop.DamperLoop(k, float(t), order), (0.5, max_speed_m_s)))
            for t in delays]
        ax.plot(delays * 1e3, np.array(approx) * 3.6, '--', label=f'Pade order {order}')
    ax.axvline(loop.delay_s * 1e3, color='grey', lw=0.8)
    _decorate(ax, 'loop delay (ms)', 'critical velocity (km/h)',
              f'Shimmy onset against loop delay, damper K = {k:g} N m s/rad')
    _save(fig, path)


def run_label(series) -> str:
    """A run's legend: its file, gear, runway and mode (from its metadata)."""
    from shimmy_ros.core.text import MODE_NAMES, runway_phrase
    meta = series.meta or {}
    parts = []
    gear = meta.get('gear_file')
    if isinstance(gear, str) and gear:
        parts.append(Path(gear).stem)
    runway = meta.get('runway_profile')
    if isinstance(runway, dict):
        parts.append(runway_phrase(runway).split(' ', 1)[1])        # without the article
    mode = meta.get('mode')
    if isinstance(mode, str):
        parts.append(MODE_NAMES.get(mode, mode))
    if isinstance(meta.get('damper'), dict):
        parts.append(f'damper K = {meta["damper"].get("gain_nm_s_per_rad", "?")} N m s/rad')
    return series.name + (f' ({", ".join(parts)})' if parts else '')


def run_critical_speed(series):
    """(critical speed m/s or None, 'open loop' | 'closed loop') of a run's gear and loop.

    The analysis shimmy_report gives the run (:func:`run_report.linear_analysis`: the
    recorded gear, closed loop when the run's controller closed it). None when the metadata
    cannot say.
    """
    from shimmy_ros.core.analysis.run_report import linear_analysis
    linear = linear_analysis(series.meta or {})
    if linear is None:
        return None, 'open loop'
    return linear.critical_velocity().speed_m_s, 'closed loop' if linear.closed else 'open loop'


def _fault_spans(axes, series) -> None:
    """Shade each run's fault intervals on every time axis, labelled on the first."""
    colours = ('tab:red', 'tab:orange', 'tab:purple', 'tab:brown', 'tab:pink', 'tab:olive')
    k = 0
    for s in series:
        end_of_run = float(s.time_s[-1]) if s.time_s.size else 0.0
        for name, start, end in getattr(s, 'fault_spans', ()):
            stop = end_of_run if end is None else end
            colour = colours[k % len(colours)]
            k += 1
            for ax in axes:
                ax.axvspan(start, max(stop, start), color=colour, alpha=0.15, lw=0)
            label = name if len(series) == 1 else f'{s.name}: {name}'
            axes[0].annotate(label, (start, 1.0 - 0.06 * (k % 5)), xycoords=(
                'data', 'axes fraction'), fontsize=7, va='top', color=colour)


def write_run_plots(series, directory: Path) -> List[Path]:
    """Write PNG plots of runs (run_report.RunSeries, overlaid).

    Time histories (psi, the actuator's commanded and applied moment when the run has
    them, speed, with each run's critical speed), the envelope against speed (with the
    critical speeds), the spectrum of psi. Each run is named by :func:`run_label`.
    """
    from shimmy_ros.core.analysis.run_report import envelope, spectrum
    plt = _plt()
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    rig = any(s.command_nm.size or s.applied_nm.size for s in series)
    labels = [run_label(s) for s in series]
    criticals = {}
    for label, s in zip(labels, series):
        speed, loop = run_critical_speed(s)
        if speed is not None:
            criticals.setdefault((round(speed, 6), loop), []).append(label)
    fig, axes = plt.subplots(3 if rig else 2, 1, figsize=(9, 8 if rig else 6), sharex=True)
    ax1, ax2 = axes[0], axes[-1]
    for (speed, loop), _ in sorted(criticals.items()):
        ax2.axhline(speed * 3.6, color='k', lw=0.8, ls=':',
                    label=f'critical speed, {loop}: {speed * 3.6:.1f} km/h')
    for label, s in zip(labels, series):
        ax1.plot(s.time_s, np.degrees(s.psi_rad), lw=0.7, label=label)
        ax2.plot(s.time_s, s.speed_m_s * 3.6, label=label)
        if rig and s.command_nm.size:
            axes[1].step(s.command_time_s, s.command_nm, where='post', lw=0.7,
                         label=f'{s.name}: commanded')
        if rig and s.applied_nm.size:
            axes[1].plot(s.applied_time_s, s.applied_nm, lw=0.7, ls='--',
                         label=f'{s.name}: applied')
    _fault_spans(axes, series)
    ax1.set_ylabel('shimmy angle psi (deg)')
    if rig:
        axes[1].set_ylabel('strut-axis moment (N m)')
    ax2.set_ylabel('speed (km/h)')
    ax2.set_xlabel('time (s)')
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    written = [_save(fig, directory / 'time_histories.png', 110)]

    fig, ax = plt.subplots(figsize=(8, 4.5))
    for (speed, loop), _ in sorted(criticals.items()):
        ax.axvline(speed * 3.6, color='k', lw=0.8, ls=':',
                   label=f'critical speed, {loop}: {speed * 3.6:.1f} km/h')
    for label, s in zip(labels, series):
        te, ye = envelope(s.time_s, s.psi_rad)
        if ye.size:
            ax.semilogy(np.interp(te, s.time_s, s.speed_m_s) * 3.6, np.degrees(ye), '.',
                        ms=2, label=label)
    _decorate(ax, 'speed (km/h)', 'envelope of |psi| (deg)', 'Shimmy envelope against speed')
    written.append(_save(fig, directory / 'envelope_vs_speed.png', 110))

    fig, ax = plt.subplots(figsize=(8, 4.5))
    for label, s in zip(labels, series):
        f, a = spectrum(s)
        if f.size:
            ax.semilogy(f, np.degrees(a) + 1e-30, lw=0.8, label=label)
    ax.set_xlim(0, 50)
    _decorate(ax, 'frequency (Hz)', 'amplitude of psi (deg)', 'Spectrum of the shimmy angle')
    written.append(_save(fig, directory / 'spectrum.png', 110))
    return written


def _decorate(ax, xlabel: str, ylabel: str, title: str) -> None:
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3, which='both')
    ax.legend(fontsize=7)
