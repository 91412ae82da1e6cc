"""Time-synchronous average (TSA) over the pinion revolution, by angle-domain resampling.

The shaft angle is known at the start of every revolution, either from a once-per-revolution tachometer (rising
edges of a pulse train) or from a constant shaft speed. Between two revolution starts the angle is interpolated
linearly in time (constant speed within a revolution). Each revolution is resampled to ``m_in`` equally spaced
angles, ``m_in`` the smallest power of two ≥ the samples per revolution (so the resampling never decimates and
cannot alias), and the revolutions are averaged. The resampling is vectorised over blocks of revolutions of
about 8k angle samples (a few blocks per record); there is no Python loop over samples.

The resampling is in two stages, because plain linear interpolation of the record is not good enough near the
Nyquist frequency: it attenuates a tone at 0.2·fs by up to 19 %, and the attenuation changes from one angle sample
to the next with the fractional sample position, which modulates every mesh harmonic and the noise, creates
spurious sidebands and biases the kurtosis of noise above 3 (measured: FM4 = 4.1 for a healthy signal at 50 Hz
shaft speed, 20 kHz). Here the record is first interpolated 2x with a 24-tap Kaiser-windowed sinc (flat to
0.1 % up to 0.4·fs), then read at the angle samples by 4-point cubic (Catmull-Rom) interpolation; the amplitude
error is below 3 % up to 0.41·fs and FM4 of noise stays at 3 (``docs/features.md``). The filter needs
:data:`EDGE_SAMPLES` samples beyond each revolution, so that many samples at each end of a record are not used.

The average is then band-limited in the order domain to the recording's Nyquist order ``fs·T_min/2`` (``T_min``
the shortest revolution) and brought to the requested ``points_per_rev`` by zero-padding its order spectrum
(exact band-limited interpolation), which costs much less than resampling at ``points_per_rev`` directly when
that is larger than the samples per revolution."""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
from scipy.interpolate import CubicSpline

from .exceptions import InvalidSignal

__all__ = [
    "TSA",
    "EDGE_SAMPLES",
    "tacho_pulse_times",
    "upsample2",
    "revolution_times",
    "points_per_revolution",
    "time_synchronous_average",
]


@dataclass(frozen=True)
class TSA:
    """The time-synchronous average of a signal over one shaft revolution.

    Attributes
    ----------
    average : ndarray, shape (points_per_rev,)
        The band-limited average over one revolution, in the unit of the signal, sampled at angles
        ``2π·j/points_per_rev`` (rad) from the first revolution start.
    spectrum : ndarray of complex, shape (points_per_rev // 2 + 1,)
        ``numpy.fft.rfft(average)``; bin ``k`` is shaft order ``k``. Bins above ``max_order`` are zero.
    n_revolutions : int
        Number of complete revolutions averaged.
    nyquist_order : float
        Nyquist frequency of the recording in shaft orders, ``fs·T_min/2``, with ``T_min`` the shortest
        revolution (s).
    max_order : int
        Highest shaft order kept in ``spectrum``: ``min(floor(nyquist_order), points_per_rev // 2)``.
    shaft_hz : float
        Mean shaft speed over the averaged revolutions (Hz).
    """

    average: np.ndarray
    spectrum: np.ndarray
    n_revolutions: int
    nyquist_order: float
    max_order: int
    shaft_hz: float

    @property
    def points_per_rev(self) -> int:
        return self.average.shape[0]


def tacho_pulse_times(tacho: np.ndarray, sample_rate_hz: float) -> np.ndarray:
    """Times of the rising edges of a once-per-revolution pulse train.

    An edge is where the signal crosses the mid level ``(min + max)/2`` upwards; its time is interpolated
    linearly between the two samples around the crossing. A pulse already high at the first sample is not an
    edge.

    Parameters
    ----------
    tacho : ndarray, shape (n_samples,)
        Tachometer samples (any unit, e.g. V).
    sample_rate_hz : float
        Sample rate (Hz).

    Returns
    -------
    ndarray, shape (n_pulses,)
        Edge times (s) from the first sample, increasing.
    """
    lo, hi = float(tacho.min()), float(tacho.max())
    if not hi > lo:
        return np.empty(0)
    level = 0.5 * (lo + hi)
    above = tacho >= level
    idx = np.flatnonzero(~above[:-1] & above[1:]) + 1
    a = tacho[idx - 1]
    b = tacho[idx]
    return (idx - 1 + (level - a) / (b - a)) / sample_rate_hz


def _half_sample_filter(half_taps: int = 12, beta: float = 7.0) -> np.ndarray:
    """Kaiser-windowed sinc that interpolates a signal half-way between its samples.

    Taps at offsets ±0.5, ±1.5, ..., ±(half_taps − 0.5) samples, normalised to unit gain at 0 Hz. Its gain is
    within 0.1 % of 1 up to 0.4·fs and 0.87 at 0.45·fs.
    """
    offsets = np.arange(-half_taps, half_taps) + 0.5
    window = np.i0(beta * np.sqrt(1.0 - (offsets / (half_taps + 0.5)) ** 2)) / np.i0(beta)
    taps = np.sinc(offsets) * window
    return taps / taps.sum()


_HALF_TAPS = 12
_HALF_SAMPLE = _half_sample_filter(_HALF_TAPS)
_BLOCK_POINTS = 8192
#: Samples at each end of a record that the 2x interpolation filter cannot use (they need samples outside it).
EDGE_SAMPLES = _HALF_TAPS


def upsample2(x: np.ndarray) -> np.ndarray:
    """Band-limited 2x interpolation: the samples, with the half-way values in between.

    Parameters
    ----------
    x : ndarray, shape (n,)

    Returns
    -------
    ndarray, shape (2n,)
        ``y[2i] = x[i]``, ``y[2i+1] ≈ x(i + 1/2)``. The half-way values within :data:`EDGE_SAMPLES` of either end
        are computed with zeros beyond the record and are not to be used.
    """
    n = x.shape[0]
    y = np.empty(2 * n)
    y[0::2] = x
    y[1::2] = np.convolve(x, _HALF_SAMPLE, "full")[_HALF_TAPS : _HALF_TAPS + n]
    return y


@numba.njit(cache=True)
def _catmull_rom_sum(y, pos, total):
    """Add to ``total[j]`` the values of ``y`` at the fractional sample positions ``pos[r, j]`` (clipped to
    [1, len(y) − 3]), read by Catmull-Rom interpolation, summed over the rows r."""
    hi = y.shape[0] - 3
    for r in range(pos.shape[0]):
        for j in range(pos.shape[1]):
            p = pos[r, j]
            i0 = int(p)
            if i0 < 1:
                i0 = 1
            elif i0 > hi:
                i0 = hi
            w = p - i0
            w2 = w * w
            w3 = w2 * w
            total[j] += (
                y[i0 - 1] * (w2 - 0.5 * (w3 + w))
                + y[i0] * (1.5 * w3 - 2.5 * w2 + 1.0)
                + y[i0 + 1] * (2.0 * w2 + 0.5 * (w - 3.0 * w3))
                + y[i0 + 2] * (0.5 * (w3 - w2))
            )


def revolution_times(
    n_samples: int,
    sample_rate_hz: float,
    *,
    shaft_hz: float | None = None,
    tacho: np.ndarray | None = None,
    edge_samples: int = 0,
) -> np.ndarray:
    """Start times of the complete revolutions in a record, plus the end time of the last one.

    Parameters
    ----------
    n_samples : int
        Number of samples in the record.
    sample_rate_hz : float
        Sample rate (Hz), > 0.
    shaft_hz : float, optional
        Constant shaft speed (Hz); used when ``tacho`` is not given. Revolutions then start at
        ``edge_samples / sample_rate_hz`` (s).
    tacho : ndarray, shape (n_samples,), optional
        Once-per-revolution tachometer channel; takes precedence over ``shaft_hz``.
    edge_samples : int
        Samples at each end of the record that no revolution may use.

    Returns
    -------
    ndarray, shape (n_revolutions + 1,)
        Times (s) from the first sample, increasing, within ``[e, (n_samples − 1)/fs − e]``,
        ``e = edge_samples/fs``.

    Raises
    ------
    InvalidSignal
        Neither ``shaft_hz`` nor ``tacho``, a non-positive or non-finite shaft speed, a tacho of the wrong length
        or with fewer than 2 pulses, or a record shorter than one revolution.
    """
    fs = float(sample_rate_hz)
    duration_s = (n_samples - 1) / fs
    lo_s = edge_samples / fs
    hi_s = (n_samples - 1 - edge_samples) / fs
    if tacho is not None:
        tacho = np.asarray(tacho, dtype=np.float64)
        if tacho.ndim != 1 or tacho.shape[0] != n_samples:
            raise InvalidSignal(f"tacho has shape {tacho.shape}, expected ({n_samples},) like the signal")
        if not np.all(np.isfinite(tacho)):
            raise InvalidSignal(f"tacho contains {int(np.sum(~np.isfinite(tacho)))} NaN or Inf samples")
        pulses = tacho_pulse_times(tacho, fs)
        n_all = pulses.shape[0]
        pulses = pulses[(pulses >= lo_s) & (pulses <= hi_s)]
        if pulses.shape[0] < 2:
            raise InvalidSignal(
                f"tacho has {n_all} rising edges in {n_samples} samples ({duration_s:.4g} s at {fs:g} Hz), "
                f"{pulses.shape[0]} of them more than {edge_samples} samples from either end; at least 2 "
                "once-per-revolution pulses are needed for one revolution"
            )
        return pulses
    if shaft_hz is None:
        raise InvalidSignal("the TSA needs the shaft speed: give shaft_hz or a tacho channel")
    try:
        fr = float(shaft_hz)
    except (TypeError, ValueError):
        raise InvalidSignal(f"shaft_hz must be a number, got {shaft_hz!r}") from None
    if not (np.isfinite(fr) and fr > 0):
        raise InvalidSignal(f"shaft_hz must be a finite number > 0, got {shaft_hz!r}")
    n_rev = int(np.floor((hi_s - lo_s) * fr + 1e-9))
    if n_rev < 1:
        need = int(np.ceil(fs / fr)) + 1 + 2 * edge_samples
        raise InvalidSignal(
            f"signal has {n_samples} samples ({duration_s:.4g} s at {fs:g} Hz), shorter than one pinion "
            f"revolution ({1.0 / fr:.4g} s at shaft_hz={fr:g}): {need} samples are needed, including "
            f"{edge_samples} at each end for the resampling filter"
        )
    return lo_s + np.arange(n_rev + 1) / fr


def points_per_revolution(min_points: int, samples_per_rev: float) -> int:
    """The smallest power of two ≥ both ``min_points`` and the samples in one revolution (and ≥ 8)."""
    n = max(int(min_points), int(np.ceil(samples_per_rev - 1e-9)), 8)
    return 1 << (n - 1).bit_length()


def time_synchronous_average(
    x: np.ndarray,
    sample_rate_hz: float,
    *,
    shaft_hz: float | None = None,
    tacho: np.ndarray | None = None,
    points_per_rev: int | None = None,
    min_points_per_rev: int = 1024,
) -> TSA:
    """Time-synchronous average of ``x`` over the revolutions of the shaft.

    Parameters
    ----------
    x : ndarray, shape (n_samples,)
        Signal samples (any unit), finite.
    sample_rate_hz : float
        Sample rate (Hz), > 0.
    shaft_hz : float, optional
        Constant shaft speed (Hz), used when ``tacho`` is not given.
    tacho : ndarray, shape (n_samples,), optional
        Once-per-revolution tachometer channel (rising edges mark revolution starts).
    points_per_rev : int, optional
        Angle samples per revolution of the result, a power of two ≥ 8. Default: :func:`points_per_revolution`
        of ``min_points_per_rev`` and the samples in the longest revolution.
    min_points_per_rev : int
        Lower bound for the default ``points_per_rev``.

    Returns
    -------
    TSA

    Raises
    ------
    InvalidSignal
        See :func:`revolution_times`; also a ``points_per_rev`` that is not a power of two.
    """
    x = np.asarray(x, dtype=np.float64)
    fs = float(sample_rate_hz)
    if x.ndim != 1 or x.shape[0] < 2 * EDGE_SAMPLES + 2:
        raise InvalidSignal(f"signal must be 1-D with more than {2 * EDGE_SAMPLES + 1} samples, got shape {x.shape}")
    if not (np.isfinite(fs) and fs > 0):
        raise InvalidSignal(f"sample_rate_hz must be a finite number > 0, got {sample_rate_hz!r}")
    if not np.all(np.isfinite(x)):
        raise InvalidSignal(f"signal contains {int(np.sum(~np.isfinite(x)))} NaN or Inf samples")
    starts = revolution_times(x.shape[0], fs, shaft_hz=shaft_hz, tacho=tacho, edge_samples=EDGE_SAMPLES)
    periods = np.diff(starts)
    n_rev = periods.shape[0]
    spr_max = float(periods.max()) * fs
    if points_per_rev is None:
        m_out = points_per_revolution(min_points_per_rev, spr_max)
    else:
        m_out = int(points_per_rev)
        if m_out < 8 or m_out & (m_out - 1):
            raise InvalidSignal(f"points_per_rev must be a power of two >= 8, got {points_per_rev!r}")
    # Angle samples per revolution for the resampling itself: at least the samples per revolution, so that it
    # never decimates; the result is brought to m_out points afterwards in the order domain.
    m_in = min(points_per_revolution(8, spr_max), m_out)

    # Time of every angle sample: linear in the angle for a constant speed; for a tacho with 4 pulses or more, a
    # cubic spline through the pulse times (smooth speed), which follows a speed ramp without the within-revolution
    # phase error that a piecewise-constant speed would give (see docs/features.md).
    spline = CubicSpline(np.arange(n_rev + 1), starts) if tacho is not None and n_rev >= 3 else None
    # Cubic interpolation of the 2x-interpolated record at those times, in blocks of revolutions of ~8k angle
    # samples: the temporaries stay in cache, and the peak memory (which the allocator returns to the system and
    # page-faults back on the next call) stays small.
    x2 = upsample2(x)
    fs2 = 2.0 * fs
    frac = np.arange(m_in) / m_in
    total = np.zeros(m_in)
    step = max(1, _BLOCK_POINTS // m_in)
    for r in range(0, n_rev, step):
        stop = min(r + step, n_rev)
        if spline is None:
            pos = (starts[r:stop] * fs2)[:, None] + (periods[r:stop] * fs2)[:, None] * frac[None, :]
        else:
            pos = spline(np.arange(r, stop)[:, None] + frac[None, :]) * fs2
        _catmull_rom_sum(x2, np.ascontiguousarray(pos), total)
    average = total / n_rev

    # Band-limit to the recording's Nyquist order, then interpolate to m_out points by zero-padding the orders.
    nyquist_order = 0.5 * fs * float(periods.min())
    max_order = min(int(np.floor(nyquist_order + 1e-9)), m_in // 2 if m_in == m_out else m_in // 2 - 1)
    spectrum = np.zeros(m_out // 2 + 1, dtype=np.complex128)
    spectrum[: max_order + 1] = np.fft.rfft(average)[: max_order + 1] * (m_out / m_in)
    return TSA(
        average=np.fft.irfft(spectrum, m_out),
        spectrum=spectrum,
        n_revolutions=n_rev,
        nyquist_order=nyquist_order,
        max_order=max_order,
        shaft_hz=n_rev / float(starts[-1] - starts[0]),
    )
