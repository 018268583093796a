//! The loop's frequency response from fd to the measured force, and its bandwidth: how fast a
//! desired-force profile the loop can follow. Also the loop without integral action (the
//! classical admittance, ki = 0, where the integrator's pole cancels).

use nalgebra::Complex;

use super::poly::Poly;
use super::sampled_loop::SampledLoop;
use crate::admittance::AxisParams;
use crate::error::{Error, positive};

/// Frequencies the bandwidth scan looks at, log-spaced from 1 mHz to the Nyquist rate.
const BANDWIDTH_POINTS: usize = 2000;

fn eval(poly: &Poly, p: Complex<f64>) -> Complex<f64> {
    poly.coefficients()
        .iter()
        .rev()
        .fold(Complex::new(0.0, 0.0), |acc, &c| acc * p + c)
}

impl SampledLoop {
    /// The characteristic polynomial of the loop without integral action: the admittance
    /// 1/(m s² + b s + k) alone, the IAAC polynomial at ki = 0 divided by its root p = 0.
    fn polynomial_without_integral(&self, m: f64, b: f64, k: f64) -> Poly {
        let full = self.polynomial(m, b, k, 0.0);
        Poly::from_fn(self.degree(), |i| full.get(i + 1))
    }

    /// Whether the loop of the classical admittance 1/(m s² + b s + k) (no integral: ki is not
    /// used) is asymptotically stable.
    ///
    /// # Errors
    /// As [`SampledLoop::is_stable`].
    pub fn is_stable_without_integral(&self, gains: &AxisParams) -> crate::Result<bool> {
        gains.validate()?;
        let p = self.polynomial_without_integral(gains.m, gains.b, gains.k);
        Ok(super::hurwitz::is_hurwitz(p.coefficients()))
    }

    /// |F/Fd| at `freq_hz`: the gain from the desired force to the measured force of the
    /// sampled loop, F/Fd = L/(1 + L G), evaluated at z = e^{jωT}, i.e. p = j tan(ωT/2). With
    /// integral action (ki > 0) it is 1/G(1) at DC, 1 for a unity-gain filter.
    ///
    /// # Errors
    /// As [`SampledLoop::is_stable`]; a frequency that is not in (0, Nyquist).
    pub fn force_gain(&self, gains: &AxisParams, freq_hz: f64) -> crate::Result<f64> {
        gains.validate()?;
        let f = positive("freq_hz", freq_hz)?;
        if f >= 0.5 / self.dt() {
            return Err(Error::OutOfRange {
                parameter: "freq_hz",
                value: f,
                allowed: "below the Nyquist rate",
            });
        }
        Ok(self.gain_at(gains, f))
    }

    fn gain_at(&self, gains: &AxisParams, freq_hz: f64) -> f64 {
        let h = 0.5 * self.dt();
        let p = Complex::new(0.0, (core::f64::consts::PI * freq_hz * self.dt()).tan());
        let one = Complex::new(1.0, 0.0);
        let common =
            (one - p).powu(self.delay() as u32) * eval(&self.feedback.den, p) * (self.ke() * h * h);
        let (num, den) = if gains.ki > 0.0 {
            let poly = self.polynomial(gains.m, gains.b, gains.k, gains.ki);
            (common * (p + gains.ki * h), eval(&poly, p))
        } else {
            let poly = self.polynomial_without_integral(gains.m, gains.b, gains.k);
            (common, eval(&poly, p))
        };
        (num / den).norm()
    }

    /// The −3 dB bandwidth of F/Fd, Hz: the lowest frequency at which the measured force
    /// follows fd with at most 1/√2 of its gain at DC. Scanned on 2000 log-spaced frequencies
    /// from 1 mHz to the Nyquist rate and interpolated linearly between the two around the
    /// crossing; the Nyquist rate when the gain never falls that far.
    ///
    /// # Errors
    /// As [`SampledLoop::is_stable`].
    pub fn force_bandwidth_hz(&self, gains: &AxisParams) -> crate::Result<f64> {
        gains.validate()?;
        let nyquist = 0.5 / self.dt();
        let lo = (1e-3f64).min(nyquist / 10.0);
        let dc = self.gain_at(gains, lo * 1e-3);
        let target = dc / core::f64::consts::SQRT_2;
        let ratio = (nyquist / lo).powf(1.0 / (BANDWIDTH_POINTS - 1) as f64);
        let (mut f_prev, mut g_prev) = (lo, self.gain_at(gains, lo));
        if g_prev < target {
            return Ok(lo);
        }
        for i in 1..BANDWIDTH_POINTS {
            // The last point just below Nyquist (tan(π/2) is the pole of the map).
            let f = (lo * ratio.powi(i as i32)).min(nyquist * (1.0 - 1e-9));
            let g = self.gain_at(gains, f);
            if g < target {
                return Ok(f_prev + (f - f_prev) * (g_prev - target) / (g_prev - g));
            }
            (f_prev, g_prev) = (f, g);
        }
        Ok(nyquist)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stability::Feedback;

    fn paper() -> AxisParams {
        AxisParams::new(1.0, 300.0, 0.0, 5.0).unwrap()
    }

    #[test]
    fn the_force_loop_follows_slow_profiles_and_not_fast_ones() {
        let lp = SampledLoop::new(27_000.0, 1e-3, 1, &Feedback::DIRECT).unwrap();
        // DC gain 1 with integral action.
        assert!((lp.force_gain(&paper(), 1e-4).unwrap() - 1.0).abs() < 1e-6);
        let bw = lp.force_bandwidth_hz(&paper()).unwrap();
        // The continuous loop (17) has 19.9 Hz (python-control's bandwidth of
        // iaac.analysis.force_tf); the sampled loop with its delay peaks a little and reaches
        // 22.44 Hz (iaac.analysis.discrete_force_bandwidth_hz, an independent numpy evaluation
        // in z, agrees to 1e-9).
        assert!((bw - 22.437_387).abs() < 1e-4, "{bw}");
        assert!(lp.force_gain(&paper(), 100.0).unwrap() < 0.3);
        // The gain at the bandwidth is 1/√2 of DC.
        let g = lp.force_gain(&paper(), bw).unwrap();
        assert!((g - core::f64::consts::FRAC_1_SQRT_2).abs() < 1e-3, "{g}");
    }

    #[test]
    fn without_integral_the_loop_is_the_classical_admittance() {
        let lp = SampledLoop::new(27_000.0, 1e-3, 1, &Feedback::DIRECT).unwrap();
        let classical = AxisParams::new(1.0, 300.0, 1000.0, 0.0).unwrap();
        assert!(lp.is_stable_without_integral(&classical).unwrap());
        // With ki = 0 the IAAC verdict counts the uncancelled integrator: not asymptotically
        // stable; the classical one does not have it.
        assert!(!lp.is_stable(&classical).unwrap());
        // Its DC gain is the spring's share: ke / (k + ke).
        let dc = lp.force_gain(&classical, 1e-4).unwrap();
        assert!((dc - 27_000.0 / 28_000.0).abs() < 1e-6, "{dc}");
        // Too little damping for the contact: unstable either way.
        let weak = AxisParams::new(1.0, 1.0, 0.0, 0.0).unwrap();
        assert!(!lp.is_stable_without_integral(&weak).unwrap());
    }
}
