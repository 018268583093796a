//! The windows that taper the ideal (sinc) impulse response, and Kaiser's β.

use crate::error::{Error, finite};

// Only the docs name it.
#[cfg(doc)]
use super::FirLowPass;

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
    pub(super) fn weight(&self, n: usize, len: usize) -> f64 {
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

    pub(super) fn validate(&self) -> crate::Result<()> {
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
pub(super) fn bessel_i0(x: f64) -> f64 {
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
