"""A top view and a side view of the gear moving over a window of a run (GIF or MP4).

The drawing follows the model's geometry (the parameters recorded with the run, SI units;
x forward, y left, z up, REP-103). The strut hangs from its attachment at the origin along
its axis, raked by tau (its lower end forward); the axle sits the caster length e behind the
axis at the gear length l_g down it, so the wheel (radius R) trails the axis. The wheel
swivels by psi about the strut axis (right-handed about the axis pointing up: positive psi
turns the wheel to the left) and the whole gear bends laterally by delta about the x axis at
the attachment. The tire force F_R acts at the contact patch along the wheel's axle.

Shimmy angles are small (the paper's disturbance is 1 mrad), so both angles are drawn
exaggerated by a stated factor (``angle_scale``); with it, the top view's wheel heading is
the projection of the swivelled heading, ``atan2(sin(k psi) cos tau, cos(k psi) + (1 - cos(k
psi)) sin^2 tau)``: about ``k psi cos tau`` (the paper's theta = psi cos tau).

matplotlib is imported on first use, with the non-interactive Agg backend; a GIF is written
by its pillow writer, an MP4 only where ffmpeg is installed.
"""

import dataclasses
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Tuple

import numpy as np

from shimmy_ros.core.errors import ShimmyError

#: Most frames an animation may have (a GIF of them takes about a minute).
MAX_FRAMES = 2000
#: With an automatic scale, the window's largest |psi| is drawn as this angle, rad.
AUTO_PEAK_RAD = np.radians(15.0)
#: Formats by file suffix.
FORMATS = ('.gif', '.mp4')


class AnimationError(ShimmyError, ValueError):
    """An animation that cannot be made (a bad window, format or frame count)."""


@dataclasses.dataclass(frozen=True)
class GearGeometry:
    """The lengths and angle the drawing needs (from the gear parameters)."""

    wheel_radius_m: float
    caster_length_m: float
    rake_angle_rad: float
    gear_length_m: float

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any]) -> 'GearGeometry':
        """From a parameter mapping (a run's ``gear_parameters``, GearParameters.to_dict())."""
        return cls(float(values['wheel_radius_m']), float(values['caster_length_m']),
                   float(values['rake_angle_rad']), float(values['gear_length_m']))

    @property
    def strut_up(self) -> np.ndarray:
        """Unit vector along the strut axis, pointing up (its lower end is forward)."""
        tau = self.rake_angle_rad
        return np.array([-np.sin(tau), 0.0, np.cos(tau)])


def _rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation matrix about a unit axis (Rodrigues)."""
    x, y, z = axis
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * (k @ k)


def pose(geometry: GearGeometry, psi: float, delta: float) -> Dict[str, np.ndarray]:
    """The gear's points and directions at swivel psi and bending delta (drawn angles, rad).

    ``attachment``, ``pivot`` (on the strut axis at the gear length), ``axle`` (wheel centre),
    ``contact`` (lowest point of the wheel), and the wheel's ``heading``, ``axle_dir`` and
    ``wheel_up`` unit vectors.
    """
    up = geometry.strut_up
    tau = geometry.rake_angle_rad
    swivel = _rotation(up, psi)
    bend = _rotation(np.array([1.0, 0.0, 0.0]), delta)
    pivot = -geometry.gear_length_m * up
    aft = np.array([-np.cos(tau), 0.0, -np.sin(tau)])        # perpendicular to the axis, aft
    axle = pivot + geometry.caster_length_m * (swivel @ aft)
    heading = swivel @ np.array([1.0, 0.0, 0.0])
    axle_dir = swivel @ np.array([0.0, 1.0, 0.0])
    wheel_up = np.cross(heading, axle_dir)
    points = {'attachment': np.zeros(3), 'pivot': pivot, 'axle': axle,
              'contact': axle - geometry.wheel_radius_m * wheel_up}
    out = {name: bend @ p for name, p in points.items()}
    for name, v in (('heading', heading), ('axle_dir', axle_dir), ('wheel_up', wheel_up)):
        out[name] = bend @ v
    return out


@dataclasses.dataclass
class Frames:
    """What each frame shows: its time, the recorded psi, delta, F_R there, and the scale."""

    time_s: np.ndarray
    psi_rad: np.ndarray
    delta_rad: np.ndarray
    force_n: np.ndarray
    speed_m_s: np.ndarray
    angle_scale: float

    def __len__(self) -> int:
        return int(self.time_s.size)


def frame_times(t0: float, t1: float, fps: float, slow_motion: float) -> np.ndarray:
    """Frame k at ``t0 + k / (fps slow_motion)``, k = 0 ... floor((t1 - t0) fps slow_motion)."""
    if not (np.isfinite(t0) and np.isfinite(t1) and t1 > t0):
        raise AnimationError(f'the window must be T0:T1 with T1 > T0, got {t0:g}:{t1:g}')
    if not (fps > 0 and slow_motion > 0):
        raise AnimationError(f'fps and slow motion must be positive, got {fps:g}, '
                             f'{slow_motion:g}')
    count = int(np.floor((t1 - t0) * fps * slow_motion + 1e-9)) + 1
    if count > MAX_FRAMES:
        raise AnimationError(f'{count} frames: at most {MAX_FRAMES} (a shorter window, a lower '
                             f'fps or less slow motion)')
    if count < 2:
        raise AnimationError(f'the window {t0:g}:{t1:g} s gives {count} frame: it needs two')
    return t0 + np.arange(count) / (fps * slow_motion)


Window = Optional[Tuple[float, float]]


def prepare(time_s, psi_rad, delta_rad, force_n, speed_m_s, window: Window = None,
            fps: float = 20.0, slow_motion: float = 10.0, angle_scale: Optional[float] = None,
            default_window_s: float = 1.0) -> Frames:
    """The frames of a run's time series (time from its first state, s) over ``window``.

    The default window is the run's last ``default_window_s``; a window reaching past the
    run is cut to it; values are interpolated at the frame times. ``angle_scale`` None:
    psi's largest magnitude in the window is drawn as AUTO_PEAK_RAD (never less than 1x).
    """
    t = np.asarray(time_s, dtype=float)
    if t.size < 2:
        raise AnimationError(f'the run has {t.size} gear state(s): nothing to animate')
    if window is None:
        window = (max(float(t[0]), float(t[-1]) - default_window_s), float(t[-1]))
    t0, t1 = max(window[0], float(t[0])), min(window[1], float(t[-1]))   # within the run
    if not t1 > t0:
        raise AnimationError(f'the window {window[0]:g}:{window[1]:g} s is outside the run '
                             f'({t[0]:g} to {t[-1]:g} s)')
    times = frame_times(t0, t1, fps, slow_motion)

    def at(values):
        values = np.asarray(values, dtype=float)
        if values.size < t.size:                  # (no wrench recorded: zero force)
            values = np.concatenate([values, np.zeros(t.size - values.size)])
        return np.interp(times, t, values[:t.size])
    psi = at(psi_rad)
    if angle_scale is None:
        peak = float(np.max(np.abs(psi))) if psi.size else 0.0
        angle_scale = max(1.0, float(AUTO_PEAK_RAD / peak)) if peak > 0 else 1.0
    if not (np.isfinite(angle_scale) and angle_scale > 0):
        raise AnimationError(f'the angle scale must be positive, got {angle_scale!r}')
    return Frames(times, psi, at(delta_rad), at(force_n), at(speed_m_s), float(angle_scale))


def _plt():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def writer_for(path: Path, fps: float):
    """The matplotlib writer of ``path``'s format (AnimationError: none for it here)."""
    from matplotlib import animation
    suffix = Path(path).suffix.lower()
    if suffix == '.gif':
        return animation.PillowWriter(fps=fps)
    if suffix == '.mp4':
        if not animation.writers.is_available('ffmpeg'):
            raise AnimationError(f'{path}: an MP4 needs ffmpeg, which is not installed here '
                                 f'(install it, or write a .gif)')
        return animation.FFMpegWriter(fps=fps)
    raise AnimationError(f'{path}: the animation must be a .gif or an .mp4 file')


def write_animation(frames: Frames, geometry: GearGeometry, path: Path, fps: float = 20.0,
                    title: str = '', dpi: int = 80) -> List[Dict[str, np.ndarray]]:
    """Write the animation; returns per frame what was drawn (the artists' data).

    Each entry: ``wheel_top`` (2x2: the wheel's ends in the top view, x and y, m),
    ``arrow_top`` (the force arrow's base and tip in the top view), ``strut_side`` and
    ``wheel_side`` (x and z of the side view's strut line and wheel outline).
    """
    writer = writer_for(path, fps)
    plt = _plt()
    g = geometry
    r = g.wheel_radius_m
    fig, (top, side) = plt.subplots(1, 2, figsize=(8.0, 4.0))
    rest = pose(g, 0.0, 0.0)
    reach = g.gear_length_m + g.caster_length_m + 2 * r
    cx = rest['axle'][0]
    top.set_xlim(cx - 2.2 * r, cx + 2.2 * r)
    top.set_ylim(-2.2 * r, 2.2 * r)
    side.set_xlim(-0.3 * reach, 0.7 * reach)
    side.set_ylim(rest['contact'][2] - 0.1 * reach, 0.15 * reach)
    for ax, name, vertical in ((top, 'top view', 'y (m, left)'),
                               (side, 'side view', 'z (m, up)')):
        ax.set_aspect('equal')
        ax.set_title(name, fontsize=10)
        ax.set_xlabel('x (m, forward)')
        ax.set_ylabel(vertical)
        ax.grid(alpha=0.3)
    top.axhline(0.0, color='0.7', lw=0.8)
    side.axhline(rest['contact'][2], color='0.5', lw=1.0)         # the runway
    strut_top, = top.plot([], [], color='tab:gray', lw=3)
    wheel_top, = top.plot([], [], color='black', lw=6, solid_capstyle='butt')
    arrow_top, = top.plot([], [], color='tab:red', lw=2)
    tip_top, = top.plot([], [], 'v', color='tab:red', ms=6)
    strut_side, = side.plot([], [], color='tab:gray', lw=3)
    axis_side, = side.plot([], [], color='tab:gray', lw=0.8, ls='--')
    wheel_side, = side.plot([], [], color='black', lw=1.5)
    label = fig.text(0.5, 0.02, '', ha='center', fontsize=9)
    fig.suptitle(f'{title} (angles drawn x{frames.angle_scale:.3g})'.strip(), fontsize=10)
    peak_force = float(np.max(np.abs(frames.force_n))) if len(frames) else 0.0
    force_scale = 1.5 * r / peak_force if peak_force > 0 else 0.0
    theta = np.linspace(0.0, 2 * np.pi, 49)
    drawn: List[Dict[str, np.ndarray]] = []

    def draw(k: int) -> None:
        p = pose(g, frames.angle_scale * frames.psi_rad[k],
                 frames.angle_scale * frames.delta_rad[k])
        ends = np.array([p['axle'] - r * p['heading'], p['axle'] + r * p['heading']])
        wheel_top.set_data(ends[:, 0], ends[:, 1])
        strut_top.set_data([p['attachment'][0], p['pivot'][0], p['axle'][0]],
                           [p['attachment'][1], p['pivot'][1], p['axle'][1]])
        tip = p['contact'] + force_scale * frames.force_n[k] * p['axle_dir']
        arrow_top.set_data([p['contact'][0], tip[0]], [p['contact'][1], tip[1]])
        tip_top.set_data([tip[0]], [tip[1]])
        tip_top.set_marker('^' if tip[1] >= p['contact'][1] else 'v')
        strut_side.set_data([p['attachment'][0], p['pivot'][0], p['axle'][0]],
                            [p['attachment'][2], p['pivot'][2], p['axle'][2]])
        below = p['pivot'] - 0.3 * g.gear_length_m * g.strut_up
        axis_side.set_data([p['pivot'][0], below[0]], [p['pivot'][2], below[2]])
        rim = p['axle'][None, :] + r * (np.cos(theta)[:, None] * p['heading'][None, :]
                                        + np.sin(theta)[:, None] * p['wheel_up'][None, :])
        wheel_side.set_data(rim[:, 0], rim[:, 2])
        label.set_text(f't = {frames.time_s[k]:.3f} s   psi = {frames.psi_rad[k] * 1e3:+.3f} '
                       f'mrad   F_R = {frames.force_n[k]:+.1f} N   v = '
                       f'{frames.speed_m_s[k]:.1f} m/s')
        drawn.append({'wheel_top': np.array(wheel_top.get_xydata()).T,
                      'arrow_top': np.array(arrow_top.get_xydata()).T,
                      'strut_side': np.array(strut_side.get_xydata()).T,
                      'wheel_side': np.array(wheel_side.get_xydata()).T})
    fig.subplots_adjust(bottom=0.18, top=0.86, wspace=0.35)
    try:
        with writer.saving(fig, str(path), dpi):
            for k in range(len(frames)):
                draw(k)
                writer.grab_frame()
    finally:
        plt.close(fig)
    return drawn
