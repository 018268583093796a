//! Force-signal filters: a windowed-sinc FIR low-pass (design, single-channel and six-channel
//! streaming, batch processing) and a first-order low-pass.
//!
//! The paper restores the noise-contaminated force through "a low-pass filter" in simulation
//! (section 4, Fig. 6) and "a finite impulse response FIR filter" on the arm (section 5); it gives
//! neither the cutoff nor the length, so both are parameters here and the design reports what it
//! achieves (stop-band attenuation, transition width, group delay) so that a caller can see what
//! delay it adds to the force loop.
//!
//! Every `step` works on buffers sized at construction: no allocation, no panic, no lock.

use crate::Vector6;
use crate::error::{Error, finite, positive};

/// The taper applied to the ideal (sinc) impulse response.
///
/// The attenuation and transition-width figures are the classic ones for windowed-sinc
/// low-pass designs (worst stop-band ripple relative to the pass band, and the width between the
/// pass-band and stop-band edges as a fraction of the sample rate over `taps − 1`). The design
/// takes its transition width from them and measures the attenuation it actually reaches.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Window {
    /// No taper: the truncated sinc. Narrowest transition, about 21 dB of stop-band attenuation.
    Rectangular,
    /// Hann (raised cosine): about 44 dB.
    Hann,
    /// Hamming: about 53 dB.
    Hamming,
    /// Blackman: about 74 dB, with a transition about 1.7 times wider than Hamming's.
    Blackman,
    /// Kaiser, its shape β chosen from the requested stop-band attenuation by Kaiser's empirical
    /// formula; trades transition width for attenuation continuously.
    Kaiser {
        /// The stop-band attenuation the design must reach, in dB (21 to 200).
        attenuation_db: f64,
    },
}

impl Window {
    /// The textbook stop-band attenuation of a windowed-sinc design with this window, in dB
    /// (positive: 53 means −53 dB); for Kaiser, the requested figure. Long designs come close to
    /// it; short ones can miss it by several dB, which is why [`FirLowPass`] measures its own.
    pub fn nominal_attenuation_db(&self) -> f64 {
        match *self {
            Window::Rectangular => 21.0,
            Window::Hann => 44.0,
            Window::Hamming => 53.0,
            Window::Blackman => 74.0,
            Window::Kaiser { attenuation_db } => attenuation_db,
        }
    }

    /// The transition width times `taps − 1`, as a fraction of the sample rate: the transition
    /// width of a `taps`-long design is this over `taps − 1`, times the sample rate.
    pub fn transition_factor(&self) -> f64 {
        match *self {
            Window::Rectangular => 0.9,
            Window::Hann => 3.1,
            Window::Hamming => 3.3,
            Window::Blackman => 5.5,
            // Kaiser (1974): taps − 1 = (A − 8) / (2.285 Δω), Δω in rad/sample; Δf/fs = Δω/(2π).
            Window::Kaiser { attenuation_db } => {
                (attenuation_db - 8.0) / (2.285 * 2.0 * core::f64::consts::PI)
            }
        }
    }

    /// The weight at index `n` of a `len`-long symmetric window (`len ≥ 2`, `n < len`).
    fn weight(&self, n: usize, len: usize) -> f64 {
        use core::f64::consts::PI;
        let m = (len - 1) as f64;
        let x = n as f64 / m;
        match *self {
            Window::Rectangular => 1.0,
            Window::Hann => 0.5 - 0.5 * (2.0 * PI * x).cos(),
            Window::Hamming => 0.54 - 0.46 * (2.0 * PI * x).cos(),
            Window::Blackman => 0.42 - 0.5 * (2.0 * PI * x).cos() + 0.08 * (4.0 * PI * x).cos(),
            Window::Kaiser { attenuation_db } => {
                let beta = kaiser_beta(attenuation_db);
                let r = 2.0 * x - 1.0;
                bessel_i0(beta * (1.0 - r * r).max(0.0).sqrt()) / bessel_i0(beta)
            }
        }
    }

    fn validate(&self) -> crate::Result<()> {
        if let Window::Kaiser { attenuation_db } = *self {
            let a = finite("attenuation_db", attenuation_db)?;
            if !(21.0..=200.0).contains(&a) {
                return Err(Error::OutOfRange {
                    parameter: "attenuation_db",
                    value: a,
                    allowed: "21 <= attenuation_db <= 200",
                });
            }
        }
        Ok(())
    }
}

/// Kaiser's β for a stop-band attenuation of `attenuation_db` (Kaiser 1974, as in Oppenheim &
/// Schafer, eq. 7.62): 0 below 21 dB (the rectangular window), a power law to 50 dB, linear above.
pub fn kaiser_beta(attenuation_db: f64) -> f64 {
    let a = attenuation_db;
    if a > 50.0 {
        0.1102 * (a - 8.7)
    } else if a >= 21.0 {
        0.5842 * (a - 21.0).powf(0.4) + 0.07886 * (a - 21.0)
    } else {
        0.0
    }
}

/// The modified Bessel function of the first kind, order 0, by its power series (converges for
/// every x; the Kaiser window needs x ≤ β ≈ 21).
fn bessel_i0(x: f64) -> f64 {
    let half = 0.5 * x;
    let mut term = 1.0;
    let mut sum = 1.0;
    let mut k = 1.0;
    while term > 1e-17 * sum {
        let t = half / k;
        term *= t * t;
        sum += term;
        k += 1.0;
    }
    sum
}

/// Refuses a cutoff outside (0, Nyquist) and a non-positive sample rate.
fn check_cutoff(cutoff_hz: f64, sample_rate_hz: f64) -> crate::Result<()> {
    positive("sample_rate_hz", sample_rate_hz)?;
    let fc = finite("cutoff_hz", cutoff_hz)?;
    if fc > 0.0 && fc < 0.5 * sample_rate_hz {
        Ok(())
    } else {
        Err(Error::OutOfRange {
            parameter: "cutoff_hz",
            value: fc,
            allowed: "0 < cutoff_hz < sample_rate_hz / 2 (the Nyquist frequency)",
        })
    }
}

/// Refuses input and output slices of different lengths.
fn check_lengths(input: usize, output: usize) -> crate::Result<()> {
    if input == output {
        Ok(())
    } else {
        Err(Error::Conflict {
            parameter: "output",
            other: "input",
            reason: "the output slice must have the input's length",
        })
    }
}

/// Dot product with eight independent accumulators, so that the compiler can keep several
/// multiply-adds in flight (a single running sum serializes on the add latency) and pack them
/// into SIMD registers. The streaming and the batch paths both call this on a full, oldest-first
/// window, so they round alike.
#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0f64; 8];
    let (ca, ra) = a.as_chunks::<8>();
    let (cb, rb) = b.as_chunks::<8>();
    for (x, y) in ca.iter().zip(cb) {
        for k in 0..8 {
            acc[k] += x[k] * y[k];
        }
    }
    let mut s = ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
    for (x, y) in ra.iter().zip(rb) {
        s += x * y;
    }
    s
}

/// Makes the symmetric taps `h` sum to exactly 1.0 (in sequential order, as `iter().sum()` adds)
/// while keeping them symmetric.
///
/// After dividing by the sum, the sum is still a few ulps off 1. The bulk of the residue goes to
/// the middle tap(s) (halving is exact); then symmetric pairs are moved in steps of an eighth of
/// an ulp of 1.0, one pair and then two pairs at a time, until the sum lands on 1.0. A single
/// pair can fail: its change is rounded at every later addition, so the sum can step over 1.0.
/// The taps move by at most a few 1e-16, far below anything the response could show.
fn normalize_exactly(h: &mut [f64]) {
    let n = h.len();
    let sum: f64 = h.iter().sum();
    for v in h.iter_mut() {
        *v /= sum;
    }
    let mid = (n - 1) / 2;
    for _ in 0..4 {
        let residue = 1.0 - h.iter().sum::<f64>();
        if n % 2 == 1 {
            h[mid] += residue;
        } else {
            h[mid] += 0.5 * residue;
            h[mid + 1] += 0.5 * residue;
        }
    }
    let exact = |h: &[f64]| h.iter().sum::<f64>() == 1.0;
    if exact(h) {
        return;
    }
    fn set(h: &mut [f64], k: usize, v: f64) {
        let n = h.len();
        h[k] = v;
        h[n - 1 - k] = v;
    }
    let delta = f64::EPSILON / 8.0;
    let offsets = (0..=32i32).map(|j| if j % 2 == 0 { j / 2 } else { -(j + 1) / 2 });
    // One pair at a time, outermost first (it is added last, so the final rounding sees it best).
    for k in 0..=mid {
        let base = h[k];
        for o in offsets.clone() {
            set(h, k, base + f64::from(o) * delta);
            if exact(h) {
                return;
            }
        }
        set(h, k, base);
    }
    // Two pairs at a time: the inner pair shifts where the outer pair's steps land.
    for k in 0..mid.min(4) {
        for k2 in (k + 1)..=mid.min(8) {
            let (b1, b2) = (h[k], h[k2]);
            for o1 in offsets.clone() {
                set(h, k, b1 + f64::from(o1) * delta);
                for o2 in offsets.clone() {
                    set(h, k2, b2 + f64::from(o2) * delta);
                    if exact(h) {
                        return;
                    }
                }
            }
            set(h, k, b1);
            set(h, k2, b2);
        }
    }
}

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

/// A one-sample-in, one-sample-out filter: what the simulator and the engine run the force
/// signal through.
pub trait Filter {
    /// Takes the newest input sample, returns the newest output sample. Never allocates.
    fn step(&mut self, x: f64) -> f64;
    /// Returns the filter to rest (all past inputs zero).
    fn reset(&mut self);
}

/// A six-channel [`Filter`], one independent channel per Cartesian axis.
pub trait Filter6 {
    /// Takes the newest input sample of all six channels, returns their outputs. Never allocates.
    fn step(&mut self, x: &Vector6) -> Vector6;
    /// Returns the filter to rest (all past inputs zero).
    fn reset(&mut self);
}

/// No filter: the output is the input. Lets the simulator run unfiltered through the same
/// monomorphized loop.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Passthrough;

impl Filter for Passthrough {
    #[inline]
    fn step(&mut self, x: f64) -> f64 {
        x
    }
    fn reset(&mut self) {}
}

impl Filter6 for Passthrough {
    #[inline]
    fn step(&mut self, x: &Vector6) -> Vector6 {
        *x
    }
    fn reset(&mut self) {}
}

/// A streaming single-channel FIR filter: y(n) = Σ h\[k\] x(n − k).
///
/// The past inputs live in a ring buffer of twice the tap count, each sample written at two
/// places, so that the last `taps` inputs are always one contiguous oldest-first slice and the
/// convolution is a straight dot product with no wrap-around test per tap.
#[derive(Debug, Clone, PartialEq)]
pub struct FirFilter {
    /// The taps in reverse order (oldest sample first), to match the window's order.
    reversed: Box<[f64]>,
    /// 2 × taps samples; the window ending at the newest sample is `ring[pos + 1..pos + 1 + taps]`.
    ring: Box<[f64]>,
    /// Where the newest sample sits (and again at `pos + taps`).
    pos: usize,
}

impl FirFilter {
    /// A streaming filter with arbitrary taps h\[0..\], h\[0\] applying to the newest sample.
    ///
    /// # Errors
    /// No taps, or a non-finite tap.
    pub fn from_taps(taps: &[f64]) -> crate::Result<Self> {
        if taps.is_empty() {
            return Err(Error::OutOfRange {
                parameter: "taps",
                value: 0.0,
                allowed: "at least one tap",
            });
        }
        for &h in taps {
            finite("taps", h)?;
        }
        Ok(Self::with_taps(taps))
    }

    fn with_taps(taps: &[f64]) -> Self {
        let n = taps.len();
        Self {
            reversed: taps.iter().rev().copied().collect(),
            ring: vec![0.0; 2 * n].into_boxed_slice(),
            pos: n - 1,
        }
    }

    /// The number of taps.
    pub fn len(&self) -> usize {
        self.reversed.len()
    }

    /// Always false: a filter has at least one tap. (Present because `len` is.)
    pub fn is_empty(&self) -> bool {
        self.reversed.is_empty()
    }

    /// Fills the past with `value`, as if the input had been `value` forever: with unit DC gain
    /// the next outputs start at `value` instead of rising from zero.
    pub fn reset_to(&mut self, value: f64) {
        self.ring.fill(value);
    }

    /// Filters `input` into `output`, continuing from the current state and leaving the state
    /// after the last sample, exactly as calling [`step`](Filter::step) on each sample would
    /// (bit for bit): the two paths round alike. Where the whole window lies inside `input` the
    /// dot product reads the slice directly instead of going through the ring.
    ///
    /// # Errors
    /// `output.len() != input.len()` (nothing is processed then).
    pub fn process(&mut self, input: &[f64], output: &mut [f64]) -> crate::Result<()> {
        check_lengths(input.len(), output.len())?;
        let n = self.reversed.len();
        // The first n − 1 outputs need samples from before `input`: go through the ring.
        let head = input.len().min(n - 1);
        for (x, y) in input[..head].iter().zip(&mut output[..head]) {
            *y = self.step(*x);
        }
        if input.len() > head {
            for (i, y) in output.iter_mut().enumerate().skip(head) {
                *y = dot(&self.reversed, &input[i + 1 - n..=i]);
            }
            // Leave the ring holding the last n − 1 samples (oldest first), as `step` would.
            for &x in &input[input.len() - (n - 1)..] {
                self.push(x);
            }
        }
        Ok(())
    }

    #[inline]
    fn push(&mut self, x: f64) {
        let n = self.reversed.len();
        self.pos = if self.pos + 1 == n { 0 } else { self.pos + 1 };
        self.ring[self.pos] = x;
        self.ring[self.pos + n] = x;
    }
}

impl Filter for FirFilter {
    #[inline]
    fn step(&mut self, x: f64) -> f64 {
        self.push(x);
        let n = self.reversed.len();
        let start = self.pos + 1;
        dot(&self.reversed, &self.ring[start..start + n])
    }

    fn reset(&mut self) {
        self.ring.fill(0.0);
    }
}

/// A streaming six-channel FIR filter: the same taps on each of the six axes, channels
/// independent. Same ring-buffer layout as [`FirFilter`], one `Vector6` per slot.
#[derive(Debug, Clone, PartialEq)]
pub struct FirFilter6 {
    reversed: Box<[f64]>,
    ring: Box<[Vector6]>,
    pos: usize,
}

impl FirFilter6 {
    /// A six-channel filter with arbitrary taps h\[0..\], h\[0\] applying to the newest sample.
    ///
    /// # Errors
    /// No taps, or a non-finite tap.
    pub fn from_taps(taps: &[f64]) -> crate::Result<Self> {
        FirFilter::from_taps(taps)?;
        Ok(Self::with_taps(taps))
    }

    fn with_taps(taps: &[f64]) -> Self {
        let n = taps.len();
        Self {
            reversed: taps.iter().rev().copied().collect(),
            ring: vec![Vector6::zeros(); 2 * n].into_boxed_slice(),
            pos: n - 1,
        }
    }

    /// The number of taps.
    pub fn len(&self) -> usize {
        self.reversed.len()
    }

    /// Always false: a filter has at least one tap. (Present because `len` is.)
    pub fn is_empty(&self) -> bool {
        self.reversed.is_empty()
    }

    /// Fills the past with `value` on each channel (see [`FirFilter::reset_to`]).
    pub fn reset_to(&mut self, value: &Vector6) {
        self.ring.fill(*value);
    }

    /// Filters `input` into `output` sample by sample, continuing from the current state.
    ///
    /// # Errors
    /// `output.len() != input.len()` (nothing is processed then).
    pub fn process(&mut self, input: &[Vector6], output: &mut [Vector6]) -> crate::Result<()> {
        check_lengths(input.len(), output.len())?;
        for (x, y) in input.iter().zip(output.iter_mut()) {
            *y = self.step(x);
        }
        Ok(())
    }
}

impl Filter6 for FirFilter6 {
    #[inline]
    fn step(&mut self, x: &Vector6) -> Vector6 {
        let n = self.reversed.len();
        self.pos = if self.pos + 1 == n { 0 } else { self.pos + 1 };
        self.ring[self.pos] = *x;
        self.ring[self.pos + n] = *x;
        let start = self.pos + 1;
        // Two accumulators: the six lanes already run in parallel, two rows hide the add latency.
        let mut acc = [Vector6::zeros(); 2];
        let window = &self.ring[start..start + n];
        let (pairs, rest) = self.reversed.as_chunks::<2>();
        for (h, v) in pairs.iter().zip(window.chunks_exact(2)) {
            acc[0] += v[0] * h[0];
            acc[1] += v[1] * h[1];
        }
        let mut y = acc[0] + acc[1];
        if let (Some(h), Some(v)) = (rest.first(), window.last()) {
            y += v * *h;
        }
        y
    }

    fn reset(&mut self) {
        self.ring.fill(Vector6::zeros());
    }
}

/// A first-order low-pass y(n) = y(n−1) + α (x(n) − y(n−1)), unit DC gain.
///
/// α = 1 − e^(−2π fc / fs) places the discrete pole at e^(−2π fc T), where the sampled RC filter
/// of time constant 1/(2π fc) has it (impulse invariance). Its delay at low frequency is about
/// 1/(2π fc) seconds, and it attenuates only 20 dB per decade: cheap, but no stop band.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FirstOrderLowPass {
    alpha: f64,
    y: f64,
}

impl FirstOrderLowPass {
    /// A first-order low-pass with cutoff `cutoff_hz` at `sample_rate_hz`, at rest.
    ///
    /// # Errors
    /// `cutoff_hz` not in (0, sample_rate_hz / 2), `sample_rate_hz ≤ 0`, or a non-finite value.
    pub fn new(cutoff_hz: f64, sample_rate_hz: f64) -> crate::Result<Self> {
        Ok(Self {
            alpha: first_order_alpha(cutoff_hz, sample_rate_hz)?,
            y: 0.0,
        })
    }

    /// The smoothing factor α in (0, 1).
    pub fn alpha(&self) -> f64 {
        self.alpha
    }

    /// Sets the output (the state) to `value`, as if the input had been `value` forever.
    pub fn reset_to(&mut self, value: f64) {
        self.y = value;
    }

    /// Filters `input` into `output` sample by sample, continuing from the current state.
    ///
    /// # Errors
    /// `output.len() != input.len()` (nothing is processed then).
    pub fn process(&mut self, input: &[f64], output: &mut [f64]) -> crate::Result<()> {
        check_lengths(input.len(), output.len())?;
        for (x, y) in input.iter().zip(output.iter_mut()) {
            *y = self.step(*x);
        }
        Ok(())
    }
}

impl Filter for FirstOrderLowPass {
    #[inline]
    fn step(&mut self, x: f64) -> f64 {
        self.y += self.alpha * (x - self.y);
        self.y
    }

    fn reset(&mut self) {
        self.y = 0.0;
    }
}

/// The six-channel [`FirstOrderLowPass`]: one cutoff, six independent channels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FirstOrderLowPass6 {
    alpha: f64,
    y: Vector6,
}

impl FirstOrderLowPass6 {
    /// A six-channel first-order low-pass with cutoff `cutoff_hz` at `sample_rate_hz`, at rest.
    ///
    /// # Errors
    /// As [`FirstOrderLowPass::new`].
    pub fn new(cutoff_hz: f64, sample_rate_hz: f64) -> crate::Result<Self> {
        Ok(Self {
            alpha: first_order_alpha(cutoff_hz, sample_rate_hz)?,
            y: Vector6::zeros(),
        })
    }

    /// The smoothing factor α in (0, 1).
    pub fn alpha(&self) -> f64 {
        self.alpha
    }

    /// Sets the output (the state) of each channel to `value`.
    pub fn reset_to(&mut self, value: &Vector6) {
        self.y = *value;
    }
}

impl Filter6 for FirstOrderLowPass6 {
    #[inline]
    fn step(&mut self, x: &Vector6) -> Vector6 {
        self.y += (x - self.y) * self.alpha;
        self.y
    }

    fn reset(&mut self) {
        self.y = Vector6::zeros();
    }
}

fn first_order_alpha(cutoff_hz: f64, sample_rate_hz: f64) -> crate::Result<f64> {
    check_cutoff(cutoff_hz, sample_rate_hz)?;
    Ok(-(-2.0 * core::f64::consts::PI * cutoff_hz / sample_rate_hz).exp_m1())
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const WINDOWS: [Window; 6] = [
        Window::Rectangular,
        Window::Hann,
        Window::Hamming,
        Window::Blackman,
        Window::Kaiser {
            attenuation_db: 40.0,
        },
        Window::Kaiser {
            attenuation_db: 90.0,
        },
    ];

    /// The textbook convolution, zero before the first sample.
    fn naive(taps: &[f64], x: &[f64]) -> Vec<f64> {
        (0..x.len())
            .map(|n| {
                (0..taps.len())
                    .filter(|&k| k <= n)
                    .map(|k| taps[k] * x[n - k])
                    .sum()
            })
            .collect()
    }

    #[test]
    fn taps_sum_to_exactly_one() {
        for w in WINDOWS {
            for taps in [3, 4, 11, 30, 31, 64, 101, 255] {
                for fc in [1.0, 7.5, 20.0, 100.0, 333.0, 480.0] {
                    let d = match FirLowPass::design(fc, 1000.0, taps, w) {
                        Ok(d) => d,
                        // No stop band left below Nyquist: refused, as documented.
                        Err(Error::Conflict {
                            parameter: "taps", ..
                        }) => continue,
                        Err(e) => panic!("{e}"),
                    };
                    let s: f64 = d.taps().iter().sum();
                    assert_eq!(s, 1.0, "{w:?} taps {taps} fc {fc}");
                    assert!((d.gain_at(0.0) - 1.0).abs() < 1e-14);
                }
            }
        }
    }

    #[test]
    fn a_constant_passes_unchanged_after_the_filter_fills() {
        let d = FirLowPass::design(20.0, 1000.0, 31, Window::Hamming).unwrap();
        let mut f = d.filter();
        let mut y = 0.0;
        for _ in 0..31 {
            y = f.step(-7.25);
        }
        assert!((y + 7.25).abs() < 1e-13, "{y}");
    }

    /// The worst gain (in dB) on a dense grid from `from_hz` up to Nyquist.
    fn worst_db(d: &FirLowPass, from_hz: f64) -> f64 {
        let nyq = 0.5 * d.sample_rate_hz();
        let points = 3_000;
        (0..=points)
            .map(|i| from_hz + (nyq - from_hz) * i as f64 / points as f64)
            .map(|f| 20.0 * d.gain_at(f).log10())
            .fold(f64::NEG_INFINITY, f64::max)
    }

    #[test]
    fn measured_attenuation_meets_the_reported_figure_past_the_stop_edge() {
        let mut checked = 0;
        for w in WINDOWS {
            for taps in [7, 15, 31, 51, 101, 201] {
                for fc in [10.0, 25.0, 50.0, 100.0, 200.0, 300.0, 400.0] {
                    let Ok(d) = FirLowPass::design(fc, 1000.0, taps, w) else {
                        continue;
                    };
                    // An independent, finer evaluation (the direct complex sum) from the stop-band
                    // edge, cutoff + half the transition width: stricter than from cutoff + width.
                    let worst = worst_db(&d, d.stopband_edge_hz());
                    assert!(
                        worst <= -d.stopband_attenuation_db() + 0.05,
                        "{w:?} taps {taps} fc {fc}: {worst:.2} dB vs {:.2}",
                        d.stopband_attenuation_db()
                    );
                    let past_width = d.cutoff_hz() + d.transition_width_hz();
                    if past_width < 500.0 {
                        assert!(worst_db(&d, past_width) <= -d.stopband_attenuation_db() + 0.05);
                    }
                    checked += 1;
                    // Long, well-posed designs come close to the textbook figure of their window.
                    if taps >= 101 && fc >= d.transition_width_hz() {
                        let nominal = w.nominal_attenuation_db();
                        let got = d.stopband_attenuation_db();
                        assert!(
                            got >= nominal - 2.0,
                            "{w:?} {taps} {fc}: {got:.2} vs {nominal}"
                        );
                    }
                }
            }
        }
        assert!(checked > 150, "{checked}");
    }

    #[test]
    fn passband_and_cutoff_gains() {
        // Inside the pass band (below cutoff − half the transition) the gain stays near 1, and at
        // the cutoff itself a windowed sinc is at about −6 dB (gain 1/2).
        let d = FirLowPass::design(50.0, 1000.0, 101, Window::Hamming).unwrap();
        let pass_edge = d.cutoff_hz() - 0.5 * d.transition_width_hz();
        for i in 0..=100 {
            let g = d.gain_at(pass_edge * i as f64 / 100.0);
            assert!((g - 1.0).abs() < 0.01, "{g}");
        }
        assert!((d.gain_at(50.0) - 0.5).abs() < 0.02);
    }

    #[test]
    fn linear_phase_symmetric_taps_and_group_delay() {
        for w in WINDOWS {
            for taps in [10, 31, 64] {
                let d = FirLowPass::design(40.0, 1000.0, taps, w).unwrap();
                let h = d.taps();
                for k in 0..taps {
                    assert_eq!(h[k], h[taps - 1 - k]);
                }
                assert_eq!(d.group_delay_samples(), (taps - 1) as f64 / 2.0);
                // H(e^jω) e^(jω(taps−1)/2) is real at every ω: the phase is −ω·(taps−1)/2.
                let c = d.group_delay_samples();
                for i in 1..50 {
                    let wn = core::f64::consts::PI * i as f64 / 50.0;
                    let im: f64 = h
                        .iter()
                        .enumerate()
                        .map(|(n, h)| h * (wn * (c - n as f64)).sin())
                        .sum();
                    assert!(im.abs() < 1e-14, "{im}");
                }
            }
        }
    }

    #[test]
    fn a_slow_sinusoid_comes_out_delayed_by_the_group_delay() {
        let d = FirLowPass::design(50.0, 1000.0, 41, Window::Blackman).unwrap();
        let mut f = d.filter();
        let x = |n: usize| (2.0 * core::f64::consts::PI * 2.0 * n as f64 / 1000.0).sin();
        let delay = d.group_delay_samples() as usize; // 20 samples
        for n in 0..2000 {
            let y = f.step(x(n));
            if n >= 40 {
                assert!((y - x(n - delay)).abs() < 1e-3, "n {n}");
            }
        }
    }

    #[test]
    fn kaiser_reaches_the_requested_attenuation_and_estimates_its_length() {
        for a in [30.0, 60.0, 100.0] {
            let taps = FirLowPass::kaiser_taps(a, 40.0, 1000.0).unwrap();
            let d = FirLowPass::design(100.0, 1000.0, taps, Window::Kaiser { attenuation_db: a })
                .unwrap();
            assert!(d.transition_width_hz() <= 40.0);
            let worst = worst_db(&d, 100.0 + d.transition_width_hz());
            assert!(worst <= -a, "{a}: {worst}");
        }
        assert!((kaiser_beta(60.0) - 5.65326).abs() < 1e-5);
        assert_eq!(kaiser_beta(20.0), 0.0);
        // Kaiser's β = 0 window is the rectangular one.
        let k = FirLowPass::design(
            100.0,
            1000.0,
            21,
            Window::Kaiser {
                attenuation_db: 21.0,
            },
        )
        .unwrap();
        let r = FirLowPass::design(100.0, 1000.0, 21, Window::Rectangular).unwrap();
        for (a, b) in k.taps().iter().zip(r.taps()) {
            assert!((a - b).abs() < 1e-15);
        }
    }

    #[test]
    fn bessel_i0_matches_known_values() {
        assert_eq!(bessel_i0(0.0), 1.0);
        assert!((bessel_i0(1.0) - 1.266_065_877_752_008_4).abs() < 1e-15);
        assert!((bessel_i0(10.0) / 2_815.716_628_466_254 - 1.0).abs() < 1e-14);
    }

    #[test]
    fn design_refuses_bad_parameters_by_name() {
        let e = |r: crate::Result<FirLowPass>| r.unwrap_err();
        assert!(matches!(
            e(FirLowPass::design(10.0, 1000.0, 0, Window::Hamming)),
            Error::OutOfRange {
                parameter: "taps",
                ..
            }
        ));
        assert!(matches!(
            e(FirLowPass::design(0.0, 1000.0, 31, Window::Hamming)),
            Error::OutOfRange {
                parameter: "cutoff_hz",
                ..
            }
        ));
        assert!(matches!(
            e(FirLowPass::design(-1.0, 1000.0, 31, Window::Hamming)),
            Error::OutOfRange {
                parameter: "cutoff_hz",
                ..
            }
        ));
        let nyquist = e(FirLowPass::design(500.0, 1000.0, 31, Window::Hamming));
        assert_eq!(
            nyquist.to_string(),
            "parameter `cutoff_hz` = 500 is out of range; allowed: 0 < cutoff_hz < sample_rate_hz / 2 (the Nyquist frequency)"
        );
        assert!(matches!(
            e(FirLowPass::design(f64::NAN, 1000.0, 31, Window::Hamming)),
            Error::NotFinite {
                parameter: "cutoff_hz",
                ..
            }
        ));
        assert!(matches!(
            e(FirLowPass::design(10.0, 0.0, 31, Window::Hamming)),
            Error::OutOfRange {
                parameter: "sample_rate_hz",
                ..
            }
        ));
        assert!(matches!(
            e(FirLowPass::design(10.0, f64::INFINITY, 31, Window::Hamming)),
            Error::NotFinite {
                parameter: "sample_rate_hz",
                ..
            }
        ));
        assert!(matches!(
            e(FirLowPass::design(
                10.0,
                1000.0,
                31,
                Window::Kaiser {
                    attenuation_db: 10.0
                }
            )),
            Error::OutOfRange {
                parameter: "attenuation_db",
                ..
            }
        ));
        assert!(matches!(
            FirFilter::from_taps(&[]).unwrap_err(),
            Error::OutOfRange {
                parameter: "taps",
                ..
            }
        ));
        assert!(matches!(
            FirFilter6::from_taps(&[1.0, f64::NAN]).unwrap_err(),
            Error::NotFinite {
                parameter: "taps",
                ..
            }
        ));
        assert!(matches!(
            FirstOrderLowPass::new(600.0, 1000.0).unwrap_err(),
            Error::OutOfRange {
                parameter: "cutoff_hz",
                ..
            }
        ));
        assert!(matches!(
            FirstOrderLowPass6::new(10.0, -1.0).unwrap_err(),
            Error::OutOfRange {
                parameter: "sample_rate_hz",
                ..
            }
        ));
        let mut f = FirFilter::from_taps(&[1.0]).unwrap();
        assert!(matches!(
            f.process(&[1.0, 2.0], &mut [0.0]).unwrap_err(),
            Error::Conflict {
                parameter: "output",
                ..
            }
        ));
    }

    #[test]
    fn reset_and_reset_to() {
        let d = FirLowPass::design(30.0, 1000.0, 21, Window::Hann).unwrap();
        let mut f = d.filter();
        let first: Vec<f64> = (0..30).map(|n| f.step(n as f64)).collect();
        f.reset();
        let again: Vec<f64> = (0..30).map(|n| f.step(n as f64)).collect();
        assert_eq!(first, again);
        f.reset_to(3.0);
        assert!((f.step(3.0) - 3.0).abs() < 1e-14);
        let mut f6 = d.filter6();
        f6.reset_to(&Vector6::repeat(-2.0));
        assert!((f6.step(&Vector6::repeat(-2.0)) - Vector6::repeat(-2.0)).norm() < 1e-13);
    }

    #[test]
    fn first_order_matches_its_closed_form() {
        let mut f = FirstOrderLowPass::new(5.0, 1000.0).unwrap();
        let a = f.alpha();
        assert!((a - (1.0 - (-2.0 * core::f64::consts::PI * 5.0 / 1000.0).exp())).abs() < 1e-16);
        // Step response: 1 − (1 − α)^(n+1).
        for n in 0..2000 {
            let y = f.step(1.0);
            let exact = 1.0 - (1.0 - a).powi(n + 1);
            assert!((y - exact).abs() < 1e-12);
        }
        // After 2 s (≈ 63 time constants) it has settled at the input: unit DC gain.
        assert!((f.step(1.0) - 1.0).abs() < 1e-12);
        let mut f6 = FirstOrderLowPass6::new(5.0, 1000.0).unwrap();
        let x = Vector6::new(1.0, -2.0, 3.0, 0.0, 0.5, -0.25);
        let mut g = FirstOrderLowPass::new(5.0, 1000.0).unwrap();
        for _ in 0..50 {
            let y6 = f6.step(&x);
            let y = g.step(-2.0);
            assert_eq!(y6[1], y);
        }
        f6.reset();
        assert_eq!(f6.step(&Vector6::zeros()), Vector6::zeros());
    }

    #[test]
    fn slice_processing_of_the_six_channel_and_first_order_filters_continues_the_stream() {
        let d = FirLowPass::design(60.0, 1000.0, 17, Window::Blackman).unwrap();
        let x: Vec<Vector6> = (0..100)
            .map(|n| Vector6::from_fn(|i, _| ((n * 7 + i * 3) % 11) as f64))
            .collect();
        let mut streamed = d.filter6();
        let expect: Vec<Vector6> = x.iter().map(|v| streamed.step(v)).collect();
        let mut batch = d.filter6();
        let mut got = vec![Vector6::zeros(); 100];
        batch.process(&x[..37], &mut got[..37]).unwrap();
        batch.process(&x[37..], &mut got[37..]).unwrap();
        assert_eq!(got, expect);
        assert!(batch.process(&x, &mut got[1..]).is_err());

        let mut lp = FirstOrderLowPass::new(10.0, 1000.0).unwrap();
        let xs: Vec<f64> = (0..50).map(|n| n as f64).collect();
        let expect: Vec<f64> = xs.iter().map(|&v| lp.step(v)).collect();
        let mut lp2 = FirstOrderLowPass::new(10.0, 1000.0).unwrap();
        let mut out = vec![0.0; 50];
        lp2.process(&xs[..20], &mut out[..20]).unwrap();
        lp2.process(&xs[20..], &mut out[20..]).unwrap();
        assert_eq!(out, expect);
    }

    #[test]
    fn six_channels_are_independent_and_match_the_single_channel() {
        let d = FirLowPass::design(60.0, 1000.0, 33, Window::Hamming).unwrap();
        let mut f6 = d.filter6();
        let mut singles: Vec<FirFilter> = (0..6).map(|_| d.filter()).collect();
        for n in 0..500 {
            let x = Vector6::from_fn(|i, _| ((n * (i + 3)) % 17) as f64 - 8.0 + i as f64 * 0.1);
            let y6 = f6.step(&x);
            for i in 0..6 {
                let y = singles[i].step(x[i]);
                assert!((y6[i] - y).abs() < 1e-12, "{n} {i}");
            }
        }
    }

    proptest! {
        #[test]
        fn streaming_equals_naive_convolution(
            taps in prop::collection::vec(-1.0f64..1.0, 1..40),
            x in prop::collection::vec(-100.0f64..100.0, 0..200),
        ) {
            let reference = naive(&taps, &x);
            let mut f = FirFilter::from_taps(&taps).unwrap();
            let mut f6 = FirFilter6::from_taps(&taps).unwrap();
            for (n, &xn) in x.iter().enumerate() {
                let y = f.step(xn);
                let y6 = f6.step(&Vector6::from_fn(|i, _| xn * i as f64));
                prop_assert!((y - reference[n]).abs() <= 1e-12 * (1.0 + reference[n].abs()) * 100.0);
                for i in 0..6 {
                    let r = reference[n] * i as f64;
                    prop_assert!((y6[i] - r).abs() <= 1e-10 * (1.0 + r.abs()));
                }
            }
        }

        #[test]
        fn streaming_equals_batch_bit_for_bit_in_any_chunking(
            taps in prop::collection::vec(-1.0f64..1.0, 1..40),
            x in prop::collection::vec(-100.0f64..100.0, 0..300),
            cuts in prop::collection::vec(0usize..300, 0..5),
        ) {
            let mut streamed = FirFilter::from_taps(&taps).unwrap();
            let expect: Vec<f64> = x.iter().map(|&v| streamed.step(v)).collect();
            let mut batch = FirFilter::from_taps(&taps).unwrap();
            let mut cuts: Vec<usize> = cuts.into_iter().map(|c| c.min(x.len())).collect();
            cuts.push(0);
            cuts.push(x.len());
            cuts.sort_unstable();
            let mut got = vec![0.0; x.len()];
            for w in cuts.windows(2) {
                batch.process(&x[w[0]..w[1]], &mut got[w[0]..w[1]]).unwrap();
            }
            prop_assert_eq!(&got, &expect);
            // The state after batch processing is the streamed state.
            prop_assert_eq!(batch.step(1.5), streamed.step(1.5));
        }
    }
}
