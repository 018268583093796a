"""Force filters from Python: (e) the FIR's unit DC gain and designed stop-band attenuation."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import iaac


def response(taps: np.ndarray, freqs: np.ndarray, fs: float) -> np.ndarray:
    """|H(f)| evaluated directly from the taps (independent of the core's own gain())."""
    n = np.arange(taps.size)
    return np.abs(np.exp(-2j * np.pi * np.outer(freqs / fs, n)) @ taps)


@settings(max_examples=60, deadline=None)
@given(
    fs=st.sampled_from([1000.0, 4000.0, 8000.0]),
    cutoff_fraction=st.floats(0.01, 0.3),
    taps=st.integers(11, 201),
    window=st.sampled_from(["hamming", "blackman", "hann"]),
)
def test_fir_has_unit_dc_gain_and_its_stopband_attenuation(fs, cutoff_fraction, taps, window):
    cutoff = cutoff_fraction * fs
    try:
        fir = iaac.FirFilter(cutoff, fs, taps, window=window)
    except ValueError as e:  # a stop band past Nyquist is refused by design: say so, by name
        assert "filter" in str(e) or "taps" in str(e) or "cutoff" in str(e)
        return
    h = fir.taps
    assert h.size == taps
    assert abs(np.sum(h) - 1.0) < 1e-14
    np.testing.assert_array_equal(h, h[::-1])  # linear phase
    freqs = np.linspace(fir.stopband_edge_hz, fs / 2, 2000)
    worst_db = 20 * np.log10(np.max(response(h, freqs, fs)))
    # the reported figure is the design's own measurement (on its grid): agree to 0.001 dB
    assert worst_db <= -fir.stopband_attenuation_db + 1e-3
    # and, for designs of 51 taps or more, the figure is of the window's class (measured minima
    # over cutoffs 10–300 Hz at 1 kHz: hann 35.2, hamming 42.0, blackman 61.7 dB)
    if taps >= 51:
        assert fir.stopband_attenuation_db > {"hann": 33, "hamming": 40, "blackman": 58}[window]


def test_fir_streaming_equals_batch_and_settles_on_a_constant():
    rng = np.random.default_rng(5)
    x = rng.normal(size=(500, 6))
    a, b = iaac.FirFilter(50.0, 1000.0, 41), iaac.FirFilter(50.0, 1000.0, 41)
    batch = a.filter(x)
    stream = np.array([b.step(row) for row in x])
    np.testing.assert_allclose(stream, batch, rtol=0, atol=1e-15)
    a.reset()
    out = a.filter(np.full((100, 6), 3.0))
    np.testing.assert_allclose(out[-1], 3.0, rtol=1e-14)


def test_kaiser_trades_length_for_attenuation():
    """Kaiser's β follows the requested attenuation: asking for more gives more (at a fixed
    length the request is approached, not guaranteed: 121 taps for 80 dB reach 78.2 dB)."""
    lo = iaac.FirFilter(40.0, 1000.0, 121, window="kaiser", attenuation_db=50.0)
    hi = iaac.FirFilter(40.0, 1000.0, 121, window="kaiser", attenuation_db=80.0)
    assert hi.stopband_attenuation_db > lo.stopband_attenuation_db + 20
    assert hi.stopband_attenuation_db > 75.0
    freqs = np.linspace(hi.stopband_edge_hz, 500.0, 1000)
    assert (
        20 * np.log10(np.max(response(hi.taps, freqs, 1000.0)))
        <= -hi.stopband_attenuation_db + 1e-3
    )


def test_first_order_low_pass_matches_its_closed_form():
    lp = iaac.FirstOrderLowPass(10.0, 1000.0)
    y = lp.filter(np.ones((200, 6)))[:, 0]
    alpha = 1 - np.exp(-2 * np.pi * 10.0 / 1000.0)
    np.testing.assert_allclose(y, 1 - (1 - alpha) ** np.arange(1, 201), rtol=1e-12)


@pytest.mark.parametrize(
    ("args", "kwargs", "match"),
    [
        ((50.0, 1000.0, 0), {}, "taps"),
        ((50.0, 1000.0, -3), {}, "taps"),
        ((600.0, 1000.0, 31), {}, "cutoff"),
        ((0.0, 1000.0, 31), {}, "cutoff"),
        ((50.0, 0.0, 31), {}, "sample_rate"),
        ((float("nan"), 1000.0, 31), {}, "cutoff"),
        ((50.0, 1000.0, 31), {"window": "triangle"}, "window"),
        ((50.0, 1000.0, 31), {"window": "kaiser"}, "attenuation_db"),
    ],
)
def test_bad_designs_are_refused_by_name(args, kwargs, match):
    with pytest.raises(ValueError, match=match):
        iaac.FirFilter(*args, **kwargs)
    with pytest.raises(ValueError, match="x"):
        iaac.FirFilter(50.0, 1000.0, 31).filter(np.ones((3, 4)))
