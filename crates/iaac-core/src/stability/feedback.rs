//! What the law sees of the measured force: the filter in the feedback path, as a rational
//! function of the bilinear variable.

use super::MAX_TAPS;
use super::poly::Poly;
use crate::error::{Error, finite};

/// The force filter between the sensor and the law, G(z), as the engine runs it.
///
/// Held as G(p) = Ng(p)/Dg(p) in the bilinear variable p = (z − 1)/(z + 1), i.e. with
/// z⁻¹ = (1 − p)/(1 + p), so that the loop's characteristic polynomial is formed in p directly
/// (see [`super::SampledLoop`]):
///
/// - [`Feedback::DIRECT`]: no filter, G = 1;
/// - [`Feedback::fir`]: G(z) = Σ g_i z⁻ⁱ, `g_0` applying to the newest sample (the convention of
///   [`crate::filter::FirLowPass::taps`]), so Ng = Σ g_i (1 − p)ⁱ (1 + p)ᴺ⁻¹⁻ⁱ, Dg = (1 + p)ᴺ⁻¹;
/// - [`Feedback::first_order`]: y(n) = y(n−1) + α (x(n) − y(n−1)), the recursion of
///   [`crate::filter::FirstOrderLowPass`], G(z) = α z/(z − (1 − α)), so
///   Ng = α (1 + p), Dg = α + (2 − α) p.
///
/// Both polynomials have degree N − 1 (FIR) or 1 (first order); Dg's top coefficient is positive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Feedback {
    pub(crate) num: Poly,
    pub(crate) den: Poly,
}

impl Feedback {
    /// No filter: the law acts on the measured force itself.
    pub const DIRECT: Self = Self {
        num: Poly::ONE,
        den: Poly::ONE,
    };

    /// An FIR filter with these taps (`taps[0]` on the newest sample).
    ///
    /// # Errors
    /// [`Error::Empty`] without taps, [`Error::OutOfRange`] with more than [`MAX_TAPS`] or with
    /// taps that are all zero (no signal reaches the law), [`Error::NotFinite`] for a NaN or
    /// infinite tap; each names `taps`.
    pub fn fir(taps: &[f64]) -> crate::Result<Self> {
        if taps.is_empty() {
            return Err(Error::Empty { parameter: "taps" });
        }
        if taps.len() > MAX_TAPS {
            return Err(Error::OutOfRange {
                parameter: "taps",
                value: taps.len() as f64,
                allowed: "at most 64 taps (stability::MAX_TAPS)",
            });
        }
        for &g in taps {
            finite("taps", g)?;
        }
        if taps.iter().all(|&g| g == 0.0) {
            return Err(Error::OutOfRange {
                parameter: "taps",
                value: 0.0,
                allowed: "taps not all zero",
            });
        }
        let mut den = Poly::ONE;
        for _ in 1..taps.len() {
            den.mul_linear(1.0, 1.0);
        }
        Ok(Self {
            num: Poly::homogeneous(taps, (1.0, -1.0), (1.0, 1.0)),
            den,
        })
    }

    /// The first-order low-pass y(n) = y(n−1) + α (x(n) − y(n−1)), with its smoothing factor α
    /// ([`crate::filter::FirstOrderLowPass::alpha`]).
    ///
    /// # Errors
    /// [`Error::OutOfRange`] unless 0 < α ≤ 1 (α = 1 is no filter), [`Error::NotFinite`]; both
    /// name `first_order_alpha`.
    pub fn first_order(alpha: f64) -> crate::Result<Self> {
        let alpha = finite("first_order_alpha", alpha)?;
        if !(alpha > 0.0 && alpha <= 1.0) {
            return Err(Error::OutOfRange {
                parameter: "first_order_alpha",
                value: alpha,
                allowed: "0 < first_order_alpha <= 1",
            });
        }
        let mut num = Poly::constant(alpha);
        num.mul_linear(1.0, 1.0);
        let mut den = Poly::ONE;
        den.mul_linear(alpha, 2.0 - alpha);
        Ok(Self { num, den })
    }

    /// The degree the filter adds to the loop: N − 1 for N taps, 1 for the first order, 0 direct.
    pub fn order(&self) -> usize {
        self.den.degree()
    }
}
