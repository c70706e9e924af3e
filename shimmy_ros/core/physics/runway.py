"""Runway profiles: elevation as a function of distance along the runway.

Every profile is held as one table of (distance_m, elevation_m) points, strictly increasing
in distance, linearly interpolated; before the first and after the last point the
elevation is held (slope zero). The compiled integrator samples the same table, so the
model gets q = profile(s) and q_dot = v dprofile/ds at the contact point from the distance
travelled s.

Constructors: :func:`flat` (the paper's smooth runway), :func:`cosine_bump` (a discrete
1-cosine event), :func:`iso8608` (random roughness of class A to H from a seed) and
:func:`from_csv` / :func:`from_points` (a tabulated profile).
"""

import csv
import dataclasses
import io
import math
from pathlib import Path
from typing import Any, Dict, Optional, Tuple

import numpy as np

from shimmy_ros.core.errors import brief, ProfileError

#: ISO 8608 reference spatial frequency n0, cycles/m.
ISO8608_N0_CYCLES_PER_M = 0.1
#: ISO 8608 class geometric means of G_d(n0), m^3 (classes A to H).
ISO8608_CLASS_GD_N0_M3 = {
    cls: 16e-6 * 4.0 ** i for i, cls in enumerate('ABCDEFGH')}
#: ISO 8608 spatial frequency band in which the PSD law applies, cycles/m.
ISO8608_BAND_CYCLES_PER_M = (0.011, 2.83)
#: Largest table accepted (points): about 1.6 MB of doubles per column.
MAX_PROFILE_POINTS = 200_000


@dataclasses.dataclass(frozen=True)
class RunwayProfile:
    """A runway elevation table; ``source`` records how it was made (for metadata)."""

    distance_m: np.ndarray
    elevation_m: np.ndarray
    source: Dict[str, Any]

    def __post_init__(self):
        s = np.ascontiguousarray(self.distance_m, dtype=float)
        z = np.ascontiguousarray(self.elevation_m, dtype=float)
        _validate_table(s, z)
        s.setflags(write=False)
        z.setflags(write=False)
        object.__setattr__(self, 'distance_m', s)
        object.__setattr__(self, 'elevation_m', z)

    def elevation(self, distance_m) -> np.ndarray:
        """Elevation q at the given distances, m (held constant outside the table)."""
        return np.interp(distance_m, self.distance_m, self.elevation_m)

    def slope(self, distance_m) -> np.ndarray:
        """dq/ds at the given distances (zero outside the table)."""
        s = np.atleast_1d(np.asarray(distance_m, dtype=float))
        seg = np.searchsorted(self.distance_m, s, side='right') - 1
        inside = (seg >= 0) & (seg < len(self.distance_m) - 1)
        seg = np.clip(seg, 0, max(len(self.distance_m) - 2, 0))
        ds = np.diff(self.distance_m)
        dz = np.diff(self.elevation_m)
        out = np.where(inside, dz[seg] / ds[seg], 0.0)
        return out if np.ndim(distance_m) else float(out[0])

    @property
    def length_m(self) -> float:
        """Distance covered by the table, m."""
        return float(self.distance_m[-1] - self.distance_m[0])


def _validate_table(s: np.ndarray, z: np.ndarray) -> None:
    if s.ndim != 1 or z.ndim != 1:
        raise ProfileError(f'profile columns must be 1-D, got shapes {s.shape} and {z.shape}',
                           'profile_malformed')
    if s.size != z.size:
        raise ProfileError(f'profile has {s.size} distances but {z.size} elevations',
                           'profile_malformed')
    if s.size < 2:
        raise ProfileError(f'profile needs at least 2 points, got {s.size}', 'profile_empty')
    if s.size > MAX_PROFILE_POINTS:
        raise ProfileError(f'profile has {s.size} points, more than the limit of '
                           f'{MAX_PROFILE_POINTS}', 'profile_oversized')
    bad = np.flatnonzero(~np.isfinite(s) | ~np.isfinite(z))
    if bad.size:
        i = int(bad[0])
        raise ProfileError(f'profile point {i} is not finite: distance {float(s[i])!r} m, '
                           f'elevation {float(z[i])!r} m', 'profile_non_finite')
    steps = np.diff(s)
    if np.any(steps <= 0.0):
        i = int(np.flatnonzero(steps <= 0.0)[0])
        raise ProfileError(f'profile distances must increase strictly: point {i + 1} at '
                           f'{float(s[i + 1])!r} m follows {float(s[i])!r} m',
                           'profile_non_monotonic')


def from_points(distance_m, elevation_m, source: Optional[Dict[str, Any]] = None
                ) -> RunwayProfile:
    """Make a tabulated profile from distance and elevation sequences (metres)."""
    return RunwayProfile(np.asarray(distance_m, dtype=float),
                         np.asarray(elevation_m, dtype=float),
                         source or {'kind': 'table', 'points': int(np.size(distance_m))})


def flat() -> RunwayProfile:
    """The seed paper's case: a smooth, flat runway."""
    return RunwayProfile(np.array([0.0, 1.0]), np.zeros(2), {'kind': 'flat'})


def cosine_bump(height_m: float, length_m: float, start_m: float = 0.0,
                points: int = 201) -> RunwayProfile:
    """A 1-cosine bump h/2 (1 - cos(2 pi x / L)) over start <= s <= start + L."""
    for name, value in (('height_m', height_m), ('length_m', length_m), ('start_m', start_m)):
        if not math.isfinite(value):
            raise ProfileError(f'bump {name} must be finite, got {value!r}')
    if length_m <= 0.0:
        raise ProfileError(f'bump length_m must be positive, got {length_m!r}')
    x = np.linspace(0.0, length_m, points)
    z = 0.5 * height_m * (1.0 - np.cos(2.0 * math.pi * x / length_m))
    return RunwayProfile(start_m + x, z, {'kind': 'bump', 'height_m': height_m,
                                          'length_m': length_m, 'start_m': start_m})


def iso8608(road_class: str, seed: int, length_m: float = 2000.0, spacing_m: float = 0.05
            ) -> RunwayProfile:
    """ISO 8608 random roughness of class A to H, generated from ``seed``.

    The displacement PSD is G_d(n) = G_d(n0) (n / n0)^-2 (one-sided, m^3, n in cycles/m),
    with G_d(n0) the class geometric mean, over the standard band 0.011-2.83 cycles/m.
    The profile is a sum of harmonics at the FFT frequencies k / (N dx) with amplitudes
    sqrt(2 G_d(n_k) dn) and uniformly random phases, evaluated by an inverse real FFT.
    """
    cls = str(road_class).upper()
    if cls not in ISO8608_CLASS_GD_N0_M3:
        raise ProfileError(f'ISO 8608 class must be one of A-H, got {road_class!r}')
    if not (math.isfinite(length_m) and length_m > 0.0):
        raise ProfileError(f'ISO 8608 length_m must be positive, got {length_m!r}')
    if not (math.isfinite(spacing_m) and spacing_m > 0.0):
        raise ProfileError(f'ISO 8608 spacing_m must be positive, got {spacing_m!r}')
    n_points = int(round(length_m / spacing_m)) + 1
    if n_points > MAX_PROFILE_POINTS:
        raise ProfileError(f'ISO 8608 profile of {length_m} m at {spacing_m} m spacing has '
                           f'{n_points} points, more than the limit of {MAX_PROFILE_POINTS}')
    n_fft = n_points if n_points % 2 == 0 else n_points + 1
    freqs = np.fft.rfftfreq(n_fft, d=spacing_m)
    dn = freqs[1] - freqs[0]
    psd = iso8608_psd(cls, freqs)
    amplitude = np.sqrt(2.0 * psd * dn)
    rng = np.random.default_rng(seed)
    phase = rng.uniform(0.0, 2.0 * math.pi, size=freqs.size)
    # z(x_j) = sum_k A_k cos(2 pi n_k x_j + phi_k) = Re sum_k A_k e^{i phi_k} e^{2 pi i k j/N}
    spectrum = amplitude * np.exp(1j * phase) * (n_fft / 2.0)
    z = np.fft.irfft(spectrum, n=n_fft)[:n_points]
    s = np.arange(n_points) * spacing_m
    return RunwayProfile(s, z, {'kind': 'iso8608', 'class': cls, 'seed': int(seed),
                                'length_m': length_m, 'spacing_m': spacing_m})


def iso8608_psd(road_class: str, n_cycles_per_m) -> np.ndarray:
    """The ISO 8608 displacement PSD of a class, m^3, zero outside the standard band."""
    g0 = ISO8608_CLASS_GD_N0_M3[str(road_class).upper()]
    n = np.asarray(n_cycles_per_m, dtype=float)
    lo, hi = ISO8608_BAND_CYCLES_PER_M
    with np.errstate(divide='ignore'):
        law = g0 * (n / ISO8608_N0_CYCLES_PER_M) ** -2.0
    return np.where((n >= lo) & (n <= hi), law, 0.0)


#: Largest profile CSV accepted, bytes (200 000 rows of two 60-character numbers).
MAX_CSV_BYTES = 32 * 1024 * 1024
#: Longest number accepted in a profile CSV, characters.
MAX_NUMBER_CHARS = 64


def from_csv(path: Path) -> RunwayProfile:
    """Read a tabulated profile from a CSV file with columns ``distance_m, elevation_m``.

    A header row naming the two columns is required; blank lines and lines starting with
    ``#`` are skipped. The file must be a regular UTF-8 file (a byte-order mark is
    accepted) of at most MAX_CSV_BYTES with at most MAX_PROFILE_POINTS rows: larger ones
    are refused before they are read, or as soon as the row count passes the limit.
    """
    from shimmy_ros.core.formats.text import read_text
    path = Path(path)
    shown = brief(str(path), 200)
    text = read_text(path, MAX_CSV_BYTES, 'profile CSV', ProfileError)
    reader = csv.reader(io.StringIO(text, newline=''))
    header = None
    s, z = [], []
    try:
        for row in reader:
            if not row or row[0].lstrip().startswith('#'):
                continue
            if header is None:
                header = [h.strip() for h in row]
                if header[:2] != ['distance_m', 'elevation_m']:
                    raise ProfileError(f'{shown}: the header must be "distance_m,elevation_m" '
                                       f'(line {reader.line_num})')
                continue
            if len(s) >= MAX_PROFILE_POINTS:
                raise ProfileError(f'{shown}: more than {MAX_PROFILE_POINTS} rows, the limit '
                                   f'of a profile', 'profile_oversized')
            line = reader.line_num
            if len(row) < 2 or max(len(row[0]), len(row[1])) > MAX_NUMBER_CHARS:
                raise ProfileError(f'{shown}: row {line} is not two numbers')
            try:
                s.append(float(row[0]))
                z.append(float(row[1]))
            except ValueError:
                raise ProfileError(f'{shown}: row {line} is not two numbers') from None
    except csv.Error as exc:
        raise ProfileError(f'{shown}: line {reader.line_num} is not CSV '
                           f'({type(exc).__name__})') from None
    if header is None:
        raise ProfileError(f'{shown}: the profile CSV is empty')
    try:
        return RunwayProfile(np.array(s), np.array(z), {'kind': 'csv', 'path': str(path)})
    except ProfileError as exc:
        raise ProfileError(f'{shown}: {exc}', exc.kind) from None


def welch_psd(profile: RunwayProfile, segment_m: float = 200.0) -> Tuple[np.ndarray, np.ndarray]:
    """Estimate the one-sided displacement PSD of a uniformly spaced profile (Welch, Hann).

    Returns spatial frequencies (cycles/m) and PSD (m^3).
    """
    from scipy.signal import welch
    spacing = float(np.mean(np.diff(profile.distance_m)))
    nperseg = min(int(round(segment_m / spacing)), profile.distance_m.size)
    return welch(profile.elevation_m, fs=1.0 / spacing, nperseg=nperseg, detrend='constant')


def from_settings(settings: Dict[str, Any]) -> RunwayProfile:
    """The built-in profile chosen by ``runway.*`` settings (the node's parameter names)."""
    kind = settings['runway.kind']
    if kind == 'flat':
        return flat()
    if kind == 'bump':
        return cosine_bump(settings['runway.bump_height_m'], settings['runway.bump_length_m'],
                           settings['runway.bump_start_m'])
    if kind == 'iso8608':
        return iso8608(settings['runway.iso_class'], settings['runway.seed'],
                       settings['runway.length_m'])
    if kind == 'csv':
        if not settings.get('runway.csv_file'):
            raise ProfileError("runway.kind is 'csv' but runway.csv_file is empty",
                               'profile_settings')
        return from_csv(Path(settings['runway.csv_file']))
    raise ProfileError(f'runway.kind must be flat, bump, iso8608 or csv, got {kind!r}',
                       'profile_settings')
