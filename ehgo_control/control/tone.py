"""The frequency of a sinusoidal disturbance, estimated online from the lumped uncertainty's estimate.

The internal-model filter (control.kalman with tone_rate > 0) models sigma as a slow bias plus a
sinusoid of frequency omega (the internal-model principle; with the frequency estimated online, as in
Bodson & Douglas, Automatica 1997). Its frequency comes from the periodogram of the recent sigma_hat:
the peak within the band is the maximum-likelihood frequency of a single tone in white noise (Rife &
Boorstein, IEEE Trans. Inf. Theory 1974), refined between bins by a parabola through the log
magnitudes of the peak and its neighbours. The signal is averaged over blocks of `decimate` samples
first (a boxcar before the decimation), its linear trend removed (the slow part belongs to the bias)
and Hann-windowed. The filter's gains are then taken on a logarithmic grid of frequencies
(`tone_grid`), so that each grid point's Riccati equation is solved once.

Whether a tone is there at all is a detection test on the same periodogram: the peak's power against
the floor around it, in the spirit of Fisher's g test for a periodic component (Fisher, Proc. R. Soc. A
1929). The floor is the median power of the bins 3 to 8 natural resolutions (1 / the window) from the
peak: beyond the Hann window's main lobe, and local, because sigma_hat's noise is not white (a filter's
estimate of a derivative has a floor that rises with frequency, which a band-wide median would take for
a tone at the band's top). Where the largest bin of the band widened by a resolution lies more than a
quarter of one outside the band, the band holds the flank of something outside it (a slow trend, the
trajectory's own fundamental), not a tone: its prominence is 0. The tone is declared present when the
prominence reaches `gate`, and absent again when it falls below gate / 2 (the hysteresis keeps the
filter from chattering at the threshold). A gate <= 1 leaves the tone always in.

Once a gated tone is declared present, the estimator tracks it: each renewal looks for the peak only
within `track` natural resolutions of the last estimate (the acquisition and tracking phases of a
frequency estimator, as in a phase-locked loop's). A transient elsewhere in the band (the start-up
blend's, whose broad low-frequency hump can outgrow the tone for a while) then neither moves the
frequency nor counts in the detection test; only when the peak near the tone falls below gate / 2 is
the tone lost, and the whole band searched again. Where the band's peak lies within the tracking
window, the estimate is the one the whole band gives.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Vec = NDArray[np.float64]


@dataclass(frozen=True)
class ToneBand:
    """Where the disturbance's frequency is looked for, and how the estimate is made."""

    low_hz: float = 0.25
    high_hz: float = 5.0
    window_s: float = 4.0  # the periodogram's window (the longest history it looks at)
    first_s: float = 1.0  # history needed before the first estimate
    every_s: float = 0.1  # how often the estimate is renewed
    decimate: int = 10  # samples averaged into one before the periodogram
    grid_ratio: float = 1.02  # neighbouring frequencies of the gain grid
    gate: float = 0.0  # peak-to-floor power ratio at which a tone is declared present (<= 1: always)
    track: float = 3.0  # natural resolutions around a present gated tone searched at a renewal (0: the band)

    def __post_init__(self) -> None:
        for name in ("low_hz", "high_hz", "window_s", "first_s", "every_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"tone {name} must be finite and > 0, got {v}")
        if not self.low_hz < self.high_hz:
            raise ValueError(f"tone band must have low_hz < high_hz, got [{self.low_hz}, {self.high_hz}]")
        if not self.first_s <= self.window_s:
            raise ValueError(f"tone first_s must be <= window_s, got {self.first_s} > {self.window_s}")
        if not 1 <= self.decimate <= 100:
            raise ValueError(f"tone decimate must be within 1..100, got {self.decimate}")
        if not (math.isfinite(self.grid_ratio) and 1.0 < self.grid_ratio <= 1.5):
            raise ValueError(f"tone grid_ratio must be within (1, 1.5], got {self.grid_ratio}")
        if not (math.isfinite(self.gate) and 0.0 <= self.gate <= 1e6):
            raise ValueError(f"tone gate must be within 0..1e6, got {self.gate}")
        if not (math.isfinite(self.track) and 0.0 <= self.track <= 100.0):
            raise ValueError(f"tone track must be within 0..100 natural resolutions, got {self.track}")

    @property
    def gated(self) -> bool:
        """Whether the detection test can hold the tone out (gate > 1)."""
        return self.gate > 1.0


def tone_grid(band: ToneBand) -> Vec:
    """The frequencies (Hz) the filter's gains are computed at: low_hz .. high_hz in steps of grid_ratio."""
    n = math.ceil(math.log(band.high_hz / band.low_hz) / math.log(band.grid_ratio))
    return np.asarray(band.low_hz * band.grid_ratio ** np.arange(n + 1), dtype=float)


def grid_index(grid: Vec, f_hz: float) -> int:
    """The grid point nearest to f_hz on the logarithmic scale."""
    return int(np.argmin(np.abs(np.log(grid / f_hz))))


RING = (3.0, 8.0)  # the floor's bins: this many natural resolutions from the peak, beyond Hann's main lobe (2)


@dataclass(frozen=True)
class Peak:
    """The periodogram's peak within the band: its frequency and its power against its neighbourhood's median."""

    f_hz: float
    prominence: float


def peak_frequency(x: Vec, rate_hz: float, low_hz: float, high_hz: float) -> Peak | None:
    """The single tone's frequency in [low_hz, high_hz] from samples x at rate_hz: the Hann-windowed,
    detrended periodogram's peak, refined by a parabola in log magnitude, and its prominence (the peak's
    power over the median power of the bins RING natural resolutions away; 0 where the spectrum's peak
    over the band widened by a resolution lies more than a quarter of one outside it); None if the band is
    empty or the signal is flat."""
    n = len(x)
    if n < 8:
        return None
    t = np.arange(n, dtype=float)
    a = np.vstack([t, np.ones(n)]).T
    resid = x - a @ np.linalg.lstsq(a, x, rcond=None)[0]
    if not np.max(np.abs(resid)) > 1e-9 * (1.0 + float(np.max(np.abs(x)))):
        return None  # a line (or a constant) has no tone
    nfft = max(4096, 1 << (n - 1).bit_length())
    mag = np.abs(np.fft.rfft(resid * np.hanning(n), nfft))
    freqs = np.fft.rfftfreq(nfft, 1.0 / rate_hz)
    band = np.flatnonzero((freqs >= low_hz) & (freqs <= high_hz))
    if band.size == 0:
        return None
    i = int(band[np.argmax(mag[band])])
    f = float(freqs[i])
    if 0 < i < len(mag) - 1 and mag[i - 1] > 0.0 and mag[i + 1] > 0.0:
        lm, l0, lp = (math.log(float(mag[j])) for j in (i - 1, i, i + 1))
        den = lm - 2.0 * l0 + lp
        if den < 0.0:
            f += 0.5 * (lm - lp) / den * float(freqs[1] - freqs[0])
    res = rate_hz / n  # the natural resolution (1 / the window's length)
    near = np.abs(freqs - freqs[i]) / res
    ring = (near >= RING[0]) & (near <= RING[1]) & (freqs > 0.0)
    floor = float(np.median(mag[ring])) if ring.any() else 0.0
    prominence = (float(mag[i]) / floor) ** 2 if floor > 0.0 else math.inf
    wide = np.flatnonzero((freqs >= low_hz - res) & (freqs <= high_hz + res) & (freqs > 0.0))
    f_wide = float(freqs[wide[np.argmax(mag[wide])]])
    if not low_hz - 0.25 * res <= f_wide <= high_hz + 0.25 * res:
        prominence = 0.0  # the band's largest bin is the flank of a peak outside it: no tone within
    return Peak(min(max(f, low_hz), high_hz), prominence)


class ToneEstimator:
    """The running frequency estimate of one joint's sigma_hat, fed one sample per control period."""

    def __init__(self, band: ToneBand, period_s: float) -> None:
        self.band = band
        self.rate_hz = 1.0 / (period_s * band.decimate)
        self._keep = max(8, round(band.window_s * self.rate_hz))
        self._first = max(8, round(band.first_s * self.rate_hz))
        self._every = max(1, round(band.every_s * self.rate_hz))
        self.reset()

    def reset(self) -> None:
        self._blocks: deque[float] = deque(maxlen=self._keep)
        self._acc, self._count, self._since = 0.0, 0, 0
        self.f_hz: float | None = None
        self.prominence = 0.0  # the last estimate's (0 before the first)
        self.present = not self.band.gated  # the detection test's verdict, with its hysteresis

    def _search(self) -> tuple[float, float]:
        """Where the next peak is looked for: near a present gated tone (tracking), else the whole band."""
        low, high = self.band.low_hz, self.band.high_hz
        if self.band.gated and self.present and self.f_hz is not None and self.band.track > 0.0:
            w = self.band.track * self.rate_hz / len(self._blocks)  # natural resolutions of the window
            return max(low, self.f_hz - w), min(high, self.f_hz + w)
        return low, high

    def push(self, sigma_hat: float) -> float | None:
        """Take one sample; the estimate in Hz (renewed every every_s), None before first_s of history.
        `present` and `prominence` are renewed with it."""
        if not math.isfinite(sigma_hat):
            return self.f_hz
        self._acc += sigma_hat
        self._count += 1
        if self._count < self.band.decimate:
            return self.f_hz
        self._blocks.append(self._acc / self._count)
        self._acc, self._count = 0.0, 0
        self._since += 1
        if len(self._blocks) >= self._first and self._since >= self._every:
            self._since = 0
            peak = peak_frequency(np.fromiter(self._blocks, float), self.rate_hz, *self._search())
            if peak is not None:
                self.f_hz, self.prominence = peak.f_hz, peak.prominence
                if self.band.gated:
                    self.present = peak.prominence >= self.band.gate * (0.5 if self.present else 1.0)
        return self.f_hz
