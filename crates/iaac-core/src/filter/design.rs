//! The windowed-sinc FIR low-pass design: its taps and what they achieve.

use super::checks::check_cutoff;
use super::fir::{FirFilter, FirFilter6};
use super::normalize::normalize_exactly;
use super::window::Window;
use crate::error::{Error, positive};

/// A linear-phase FIR low-pass designed by the windowed-sinc method, normalized to unit DC gain.
///
/// This is the design (taps and what they achieve); [`FirFilter`] and [`FirFilter6`] stream
/// samples through it.
#[derive(Debug, Clone, PartialEq)]
pub struct FirLowPass {
    taps: Vec<f64>,
    cutoff_hz: f64,
    sample_rate_hz: f64,
    window: Window,
    attenuation_db: f64,
}

impl FirLowPass {
    /// Designs a `taps`-long low-pass with its −6 dB point at `cutoff_hz`, sampled at
    /// `sample_rate_hz`, tapered by `window`.
    ///
    /// The taps are h\[n\] = 2fc/fs · sinc(2fc/fs · (n − (taps−1)/2)) · w\[n\], then divided by their
    /// sum so that the DC gain is one (a constant force passes unchanged), and moved by a few
    /// 1e-16 so that they sum to exactly 1.0 (see the tests for the grid where that was checked). They are computed
    /// for one half and mirrored, so they are exactly symmetric: linear phase, a group delay of
    /// (taps − 1)/2 samples at every frequency.
    ///
    /// # Errors
    /// `taps < 3` (a shorter filter has no stop band), `cutoff_hz` not in (0, sample_rate_hz / 2),
    /// `sample_rate_hz ≤ 0`, a non-finite value, a Kaiser attenuation outside 21–200 dB, or a
    /// stop-band edge (cutoff + half the transition width) at or past the Nyquist frequency.
    pub fn design(
        cutoff_hz: f64,
        sample_rate_hz: f64,
        taps: usize,
        window: Window,
    ) -> crate::Result<Self> {
        check_cutoff(cutoff_hz, sample_rate_hz)?;
        if taps < 3 {
            return Err(Error::OutOfRange {
                parameter: "taps",
                value: taps as f64,
                allowed: "an integer >= 3",
            });
        }
        window.validate()?;

        let wc = 2.0 * cutoff_hz / sample_rate_hz; // cutoff over Nyquist, in (0, 1)
        let center = (taps - 1) as f64 / 2.0;
        let mut h = vec![0.0; taps];
        for n in 0..taps.div_ceil(2) {
            let x = n as f64 - center;
            let sinc = if x == 0.0 {
                wc
            } else {
                (core::f64::consts::PI * wc * x).sin() / (core::f64::consts::PI * x)
            };
            let v = sinc * window.weight(n, taps);
            h[n] = v;
            h[taps - 1 - n] = v;
        }
        let sum: f64 = h.iter().sum();
        for v in &mut h {
            *v /= sum;
        }
        normalize_exactly(&mut h);
        let mut design = Self {
            taps: h,
            cutoff_hz,
            sample_rate_hz,
            window,
            attenuation_db: 0.0,
        };
        let edge = design.stopband_edge_hz();
        if edge >= 0.5 * sample_rate_hz {
            return Err(Error::Conflict {
                parameter: "taps",
                other: "cutoff_hz",
                reason: "the transition band reaches the Nyquist frequency, leaving no stop band: \
                         use more taps or a lower cutoff",
            });
        }
        // Measure, rather than quote, the attenuation: the textbook window figures are
        // asymptotic and short or nearly degenerate designs miss them by several dB. 64 points per
        // side-lobe width (fs / taps) put the sampled peak within a few hundredths of a dB.
        let points = (64 * taps).max(4096);
        let nyquist = 0.5 * sample_rate_hz;
        let worst = (0..=points)
            .map(|i| edge + (nyquist - edge) * i as f64 / points as f64)
            .map(|f| {
                design
                    .amplitude(2.0 * core::f64::consts::PI * f / sample_rate_hz)
                    .abs()
            })
            .fold(0.0f64, f64::max);
        design.attenuation_db = -20.0 * worst.log10();
        Ok(design)
    }

    /// The real amplitude A(ω) of the linear-phase response H(e^jω) = e^(−jω(taps−1)/2) A(ω),
    /// summed over the symmetric pairs with cos(kω) by the three-term (Chebyshev) recurrence, so
    /// that measuring the stop band at design time costs no trigonometric call per tap.
    fn amplitude(&self, w: f64) -> f64 {
        let h = &self.taps;
        let n = h.len();
        let two_cos = 2.0 * w.cos();
        if n % 2 == 1 {
            // A = h[c] + 2 Σ_{k≥1} h[c+k] cos(kω)
            let c = n / 2;
            let (mut prev, mut cur) = (w.cos(), 1.0); // cos(−ω), cos(0)
            let mut a = 0.0;
            for k in 0..=c {
                let weight = if k == 0 { 1.0 } else { 2.0 };
                a += weight * h[c + k] * cur;
                let next = two_cos * cur - prev;
                prev = cur;
                cur = next;
            }
            a
        } else {
            // A = 2 Σ_{k≥0} h[n/2+k] cos((k+½)ω)
            let c = n / 2;
            let half = (0.5 * w).cos();
            let (mut prev, mut cur) = (half, half); // cos(−ω/2), cos(ω/2)
            let mut a = 0.0;
            for k in 0..c {
                a += 2.0 * h[c + k] * cur;
                let next = two_cos * cur - prev;
                prev = cur;
                cur = next;
            }
            a
        }
    }

    /// The number of taps a Kaiser design needs to reach `attenuation_db` over a transition of
    /// `transition_hz` at `sample_rate_hz` (Kaiser's estimate, rounded up, at least 3).
    ///
    /// # Errors
    /// A non-positive or non-finite transition width or sample rate, or an attenuation outside
    /// 21–200 dB.
    pub fn kaiser_taps(
        attenuation_db: f64,
        transition_hz: f64,
        sample_rate_hz: f64,
    ) -> crate::Result<usize> {
        let window = Window::Kaiser { attenuation_db };
        window.validate()?;
        positive("transition_hz", transition_hz)?;
        positive("sample_rate_hz", sample_rate_hz)?;
        let order = window.transition_factor() * sample_rate_hz / transition_hz;
        Ok((order.ceil() as usize + 1).max(3))
    }

    /// The taps h\[0..taps\], h\[0\] applying to the newest sample. They sum to 1.0.
    pub fn taps(&self) -> &[f64] {
        &self.taps
    }

    /// The number of taps.
    pub fn len(&self) -> usize {
        self.taps.len()
    }

    /// Always false: a design has at least 3 taps. (Present because `len` is.)
    pub fn is_empty(&self) -> bool {
        self.taps.is_empty()
    }

    /// The cutoff the design was asked for, in Hz (the middle of the transition band).
    pub fn cutoff_hz(&self) -> f64 {
        self.cutoff_hz
    }

    /// The sample rate the design is for, in Hz.
    pub fn sample_rate_hz(&self) -> f64 {
        self.sample_rate_hz
    }

    /// The window of the design.
    pub fn window(&self) -> Window {
        self.window
    }

    /// The stop-band attenuation of this design in dB (positive): from
    /// [`stopband_edge_hz`](Self::stopband_edge_hz) to the Nyquist frequency the gain stays below
    /// −(this) dB relative to the DC gain of 1. Measured on the designed taps at construction, so
    /// it holds for this very filter; [`Window::nominal_attenuation_db`] is the textbook figure it
    /// approaches for long filters.
    pub fn stopband_attenuation_db(&self) -> f64 {
        self.attenuation_db
    }

    /// The designed transition width (pass-band edge to stop-band edge), in Hz, centered on the
    /// cutoff.
    pub fn transition_width_hz(&self) -> f64 {
        self.window.transition_factor() * self.sample_rate_hz / (self.taps.len() - 1) as f64
    }

    /// Where the designed stop band begins: cutoff + half the transition width, in Hz; always below
    /// the Nyquist frequency (the design refuses otherwise).
    pub fn stopband_edge_hz(&self) -> f64 {
        self.cutoff_hz + 0.5 * self.transition_width_hz()
    }

    /// The group delay, in samples: (taps − 1)/2 at every frequency, the taps being symmetric.
    pub fn group_delay_samples(&self) -> f64 {
        (self.taps.len() - 1) as f64 / 2.0
    }

    /// The magnitude of the frequency response at `freq_hz`: |Σ h\[n\] e^(−jωn)|, ω = 2π f / fs.
    pub fn gain_at(&self, freq_hz: f64) -> f64 {
        let w = 2.0 * core::f64::consts::PI * freq_hz / self.sample_rate_hz;
        let (mut re, mut im) = (0.0, 0.0);
        for (n, h) in self.taps.iter().enumerate() {
            let (s, c) = (w * n as f64).sin_cos();
            re += h * c;
            im -= h * s;
        }
        re.hypot(im)
    }

    /// A single-channel streaming filter with these taps, at rest.
    pub fn filter(&self) -> FirFilter {
        FirFilter::with_taps(&self.taps)
    }

    /// A six-channel streaming filter with these taps on every channel, at rest.
    pub fn filter6(&self) -> FirFilter6 {
        FirFilter6::with_taps(&self.taps)
    }
}
