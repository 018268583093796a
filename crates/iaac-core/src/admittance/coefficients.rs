//! The Tustin (bilinear) coefficients of eq. (13).

use super::params::{AxisParams, check_dt};

/// The discrete transfer function H(z) = Ex(z)/Ef(z) of eq. (13): the Tustin image of
/// H(s) = (s + ki) / (s (m s² + b s + k)) (eq. (12)) at period T.
///
/// Holds the paper's raw coefficients b0..b3, a0..a3 and the normalized form used by a
/// difference equation: `num()` = T²/(2 a0)·[b0, b1, b2, b3], `den()` = [1, a1/a0, a2/a0, a3/a0]
/// (the convention of `scipy.signal.cont2discrete(([1, ki], [m, b, k, 0]), T, "bilinear")`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coefficients {
    b: [f64; 4],
    a: [f64; 4],
    num: [f64; 4],
    den: [f64; 4],
    dt: f64,
}

impl Coefficients {
    /// Eq. (13) for m > 0, b ≥ 0, k ≥ 0, ki ≥ 0 and T = `dt` > 0 (all finite).
    pub fn tustin(m: f64, b: f64, k: f64, ki: f64, dt: f64) -> crate::Result<Self> {
        let p = AxisParams::new(m, b, k, ki)?;
        Self::of(&p, check_dt(dt)?)
    }

    /// Eq. (13) for a parameter set (its `u_max` plays no part: (13) is the linear law).
    pub fn from_params(p: &AxisParams, dt: f64) -> crate::Result<Self> {
        p.validate()?;
        Self::of(p, check_dt(dt)?)
    }

    /// Eq. (13) for parameters already validated.
    pub(crate) fn of(p: &AxisParams, t: f64) -> crate::Result<Self> {
        let (m, b, k, ki) = (p.m, p.b, p.k, p.ki);
        let tki = t * ki;
        let bt = 2.0 * b * t;
        let kt2 = k * t * t;
        // Eq. (13), numerator and denominator as printed.
        let bn = [2.0 + tki, 2.0 + 3.0 * tki, 3.0 * tki - 2.0, tki - 2.0];
        let a = [
            4.0 * m + bt + kt2,
            -12.0 * m - bt + kt2,
            12.0 * m - bt - kt2,
            -4.0 * m + bt - kt2,
        ];
        let gain = t * t / (2.0 * a[0]);
        let num = bn.map(|bi| gain * bi);
        let den = [1.0, a[1] / a[0], a[2] / a[0], a[3] / a[0]];
        // a0 > 0 for every valid set; a product that overflows (absurd but finite inputs) is
        // refused rather than stepped.
        for (i, v) in num.iter().chain(den.iter()).enumerate() {
            crate::error::finite(if i < 4 { "num" } else { "den" }, *v)?;
        }
        Ok(Self {
            b: bn,
            a,
            num,
            den,
            dt: t,
        })
    }

    /// The paper's b0..b3 of eq. (13) (before the factor T²/(2 a0)).
    pub fn b(&self) -> [f64; 4] {
        self.b
    }

    /// The paper's a0..a3 of eq. (13).
    pub fn a(&self) -> [f64; 4] {
        self.a
    }

    /// Normalized numerator T²/(2 a0)·[b0, b1, b2, b3], in powers of z⁻¹.
    pub fn num(&self) -> [f64; 4] {
        self.num
    }

    /// Normalized denominator [1, a1/a0, a2/a0, a3/a0], in powers of z⁻¹.
    pub fn den(&self) -> [f64; 4] {
        self.den
    }

    /// The sample period T the coefficients were computed for.
    pub fn dt(&self) -> f64 {
        self.dt
    }
}
