//! The extended-precision (double-double, ~32 significant digits) evaluations of the law, the
//! seeded white-noise input and the relative-error accumulator.
//!
//! Two independent evaluations are given, eq. (14) verbatim ([`DirectRef`]) and the cascade
//! ([`CascadeRef`]); both are exact for float64 purposes over an hour at 1 kHz (they agree to
//! ~1e-20 relative after 3.6 million samples with k = 0, measured by `examples/accuracy.rs`).

use rand_core::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use twofloat::TwoFloat;

use crate::admittance::AxisParams;
use crate::error::Error;

/// 1/a to double-double accuracy, by one Newton step from the float64 reciprocal.
///
/// Not `TwoFloat`'s own division: twofloat 0.8.4 forms the residual 1 − a·(1/a) without a fused
/// multiply-add, which leaves its quotient only about float64-accurate (measured: the two
/// evaluations below then disagree by ~1e-11 after 4000 samples, so the yardstick would be no
/// better than what it measures). With r0 = 1/a.hi, the residual e = 1 − a r0 is small and
/// computed exactly enough in double-double, and r0 + e r0 has relative error O(e²) ≈ 1e-32.
pub fn recip(a: TwoFloat) -> TwoFloat {
    let r0 = 1.0 / a.hi();
    let e = TwoFloat::from(1.0) - a * r0;
    TwoFloat::from(r0) + e * r0
}

/// Refuses the parameters of a reference: valid [`AxisParams`] without `u_max` (the references
/// evaluate the unsaturated law), and a finite period dt > 0.
fn check(params: &AxisParams, dt: f64) -> crate::Result<()> {
    params.validate()?;
    if params.u_max.is_some() {
        return Err(Error::Conflict {
            parameter: "u_max",
            other: "reference",
            reason: "the double-double references evaluate the unsaturated law (13)/(14); \
                     saturation has no reference",
        });
    }
    crate::admittance::check_dt(dt)?;
    Ok(())
}

/// Seeded white noise, uniform in [−1, 1): the input of the accuracy measurement.
///
/// Xoshiro256++ seeded by `seed_from_u64`, so the sequence for a seed is the same on every
/// platform and in every release of this crate that keeps `rand_xoshiro` 0.8.
#[derive(Debug, Clone)]
pub struct WhiteNoise(Xoshiro256PlusPlus);

impl WhiteNoise {
    /// The sequence for `seed`.
    pub fn new(seed: u64) -> Self {
        Self(Xoshiro256PlusPlus::seed_from_u64(seed))
    }

    /// The next sample, in [−1, 1).
    pub fn sample(&mut self) -> f64 {
        // 53 random bits → [0, 1), then to [−1, 1): exact in float64.
        let unit = (self.0.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
        2.0 * unit - 1.0
    }
}

/// Eq. (14) in double-double: ex(n) = (T²/2 Σ b_i ef(n−i) − Σ_{i≥1} a_i ex(n−i)) / a0, with
/// b_i, a_i of eq. (13) computed in double-double from the float64 parameters.
#[derive(Debug, Clone)]
pub struct DirectRef {
    b: [TwoFloat; 4],
    a: [TwoFloat; 4],
    half_t2: TwoFloat,
    /// 1/a0, by [`recip`].
    inv_a0: TwoFloat,
    ef: [TwoFloat; 3],
    ex: [TwoFloat; 3],
}

impl DirectRef {
    /// At rest, for the parameters m, b, k, ki and the period `dt` (s). Refuses invalid
    /// parameters, any `u_max` and a `dt` that is not finite and > 0.
    pub fn new(params: AxisParams, dt: f64) -> crate::Result<Self> {
        check(&params, dt)?;
        let AxisParams { m, b, k, ki, .. } = params;
        let tt = TwoFloat::from(dt);
        let tki = tt * ki;
        let bt2 = tt * b * 2.0;
        let kt2 = tt * tt * k;
        let m4 = TwoFloat::from(m) * 4.0;
        let m12 = TwoFloat::from(m) * 12.0;
        let two = TwoFloat::from(2.0);
        let a = [
            m4 + bt2 + kt2,
            -m12 - bt2 + kt2,
            m12 - bt2 - kt2,
            -m4 + bt2 - kt2,
        ];
        Ok(Self {
            b: [two + tki, two + tki * 3.0, tki * 3.0 - two, tki - two],
            a,
            half_t2: tt * tt * 0.5,
            inv_a0: recip(a[0]),
            ef: [TwoFloat::from(0.0); 3],
            ex: [TwoFloat::from(0.0); 3],
        })
    }

    /// One sample: the force error ef(n) in, ex(n) out.
    pub fn step(&mut self, ef: f64) -> TwoFloat {
        let e = TwoFloat::from(ef);
        let fwd = self.b[0] * e
            + self.b[1] * self.ef[0]
            + self.b[2] * self.ef[1]
            + self.b[3] * self.ef[2];
        let back = self.a[1] * self.ex[0] + self.a[2] * self.ex[1] + self.a[3] * self.ex[2];
        let ex = (self.half_t2 * fwd - back) * self.inv_a0;
        self.ef = [e, self.ef[0], self.ef[1]];
        self.ex = [ex, self.ex[0], self.ex[1]];
        ex
    }
}

/// The unsaturated cascade in double-double: z += T/2 ki (ef + ef_prev); u = ef + z; trapezoidal
/// m ẍ + b ẋ + k x = u. An evaluation independent of [`DirectRef`]'s fused form, so that their
/// agreement shows how exact the yardstick is.
#[derive(Debug, Clone)]
pub struct CascadeRef {
    h: TwoFloat,
    b: TwoFloat,
    k: TwoFloat,
    ki: TwoFloat,
    /// h / (m + h b + h² k).
    g: TwoFloat,
    z: TwoFloat,
    ef_prev: TwoFloat,
    u_prev: TwoFloat,
    x: TwoFloat,
    v: TwoFloat,
}

impl CascadeRef {
    /// At rest, for the parameters m, b, k, ki and the period `dt` (s). Refuses invalid
    /// parameters, any `u_max` and a `dt` that is not finite and > 0.
    pub fn new(params: AxisParams, dt: f64) -> crate::Result<Self> {
        check(&params, dt)?;
        let AxisParams { m, b, k, ki, .. } = params;
        let zero = TwoFloat::from(0.0);
        let h = TwoFloat::from(dt) * 0.5;
        Ok(Self {
            h,
            g: h * recip(h * b + h * h * k + m),
            b: b.into(),
            k: k.into(),
            ki: ki.into(),
            z: zero,
            ef_prev: zero,
            u_prev: zero,
            x: zero,
            v: zero,
        })
    }

    /// One sample: the force error ef(n) in, ex(n) out.
    pub fn step(&mut self, ef: f64) -> TwoFloat {
        let e = TwoFloat::from(ef);
        let h = self.h;
        self.z += h * self.ki * (e + self.ef_prev);
        self.ef_prev = e;
        let u = e + self.z;
        // (m + h b + h² k) Δv = h (u + u_prev − 2 b v − 2 k (x + h v))
        let dv = self.g
            * (u + self.u_prev - self.b * self.v * 2.0 - self.k * (self.x + h * self.v) * 2.0);
        let v_new = self.v + dv;
        self.x += h * (self.v + v_new);
        self.v = v_new;
        self.u_prev = u;
        self.x
    }
}

/// max |value − reference| and max |reference| accumulated over a run; their ratio is the
/// relative drift the accuracy measurement reports.
#[derive(Debug, Clone, Copy, Default)]
pub struct RelErr {
    err: f64,
    scale: f64,
}

impl RelErr {
    /// Adds one float64 sample against its reference.
    pub fn add(&mut self, value: f64, reference: TwoFloat) {
        let d = f64::from(reference - value).abs();
        self.err = self.err.max(d);
        self.scale = self.scale.max(f64::from(reference).abs());
    }

    /// Adds one sample of another extended-precision evaluation against the reference.
    pub fn add_wide(&mut self, value: TwoFloat, reference: TwoFloat) {
        let d = f64::from(reference - value).abs();
        self.err = self.err.max(d);
        self.scale = self.scale.max(f64::from(reference).abs());
    }

    /// max |value − reference| / max |reference| so far; NaN while the reference has been
    /// exactly 0 throughout (no scale to be relative to).
    pub fn get(&self) -> f64 {
        self.err / self.scale
    }

    /// max |reference| so far.
    pub fn scale(&self) -> f64 {
        self.scale
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::AxisLaw;
    use crate::admittance::{Cascade, DirectForm};
    use proptest::prelude::*;

    fn p(m: f64, b: f64, k: f64, ki: f64) -> AxisParams {
        AxisParams::new(m, b, k, ki).unwrap()
    }

    #[test]
    fn recip_is_double_double_accurate() {
        for a in [3.0, 1.0 / 3.0, 1e-7, 4.0 + 600e-3, 12_345.678] {
            // A value with a nonzero low word, so that the float64 reciprocal is not enough.
            let a = TwoFloat::from(a) + TwoFloat::from(a) * 1e-17;
            let r = recip(a);
            let residual = f64::from(TwoFloat::from(1.0) - a * r).abs();
            assert!(residual < 1e-30, "a = {a:?}: residual {residual:e}");
        }
    }

    #[test]
    fn white_noise_is_seeded_and_in_range() {
        let (mut a, mut b, mut c) = (WhiteNoise::new(7), WhiteNoise::new(7), WhiteNoise::new(8));
        let (mut sum, mut differs) = (0.0, false);
        for _ in 0..10_000 {
            let x = a.sample();
            assert!((-1.0..1.0).contains(&x));
            assert_eq!(x, b.sample());
            differs |= x != c.sample();
            sum += x;
        }
        assert!(differs, "another seed gives another sequence");
        // Zero mean: the standard deviation of the mean is 1/sqrt(3 · 10⁴) ≈ 0.006.
        assert!((sum / 10_000.0f64).abs() < 0.03);
    }

    #[test]
    fn rel_err_is_max_error_over_max_reference() {
        let mut e = RelErr::default();
        assert!(e.get().is_nan(), "no scale yet");
        e.add(1.5, TwoFloat::from(2.0));
        e.add(-4.0, TwoFloat::from(-4.25));
        e.add_wide(TwoFloat::from(1.0), TwoFloat::from(1.0));
        assert_eq!(e.scale(), 4.25);
        assert_eq!(e.get(), 0.5 / 4.25);
    }

    #[test]
    fn references_refuse_what_they_cannot_evaluate() {
        let bad_m = AxisParams {
            m: 0.0,
            ..p(1.0, 300.0, 0.0, 20.0)
        };
        assert!(matches!(
            DirectRef::new(bad_m, 1e-3),
            Err(Error::OutOfRange { parameter: "m", .. })
        ));
        let sat = p(1.0, 300.0, 0.0, 20.0).with_u_max(10.0).unwrap();
        assert!(matches!(
            CascadeRef::new(sat, 1e-3),
            Err(Error::Conflict {
                parameter: "u_max",
                ..
            })
        ));
        assert!(matches!(
            CascadeRef::new(p(1.0, 300.0, 0.0, 20.0), f64::NAN),
            Err(Error::NotFinite {
                parameter: "dt",
                ..
            })
        ));
    }

    proptest! {
        #[test]
        fn the_two_references_agree_and_float64_follows_them(
            m in 0.2f64..5.0, b in 20.0f64..1000.0, k in 0.0f64..5000.0, ki in 0.0f64..50.0,
            dt in 2.5e-4f64..4e-3, seed in any::<u64>(),
        ) {
            let params = p(m, b, k, ki);
            let (mut d, mut c) = (DirectRef::new(params, dt).unwrap(), CascadeRef::new(params, dt).unwrap());
            let mut f64_law = Cascade::new(params, dt).unwrap();
            let mut f64_direct = DirectForm::new(params, dt).unwrap();
            let mut w = WhiteNoise::new(seed);
            let (mut cross, mut e64, mut e64d) = (RelErr::default(), RelErr::default(), RelErr::default());
            for _ in 0..400 {
                let ef = 10.0 * w.sample();
                let r = d.step(ef);
                cross.add_wide(c.step(ef), r);
                e64.add(f64_law.step(ef), r);
                e64d.add(f64_direct.step(ef), r);
            }
            prop_assert!(cross.get() < 1e-24, "references disagree: {:e}", cross.get());
            prop_assert!(e64.get() < 1e-12, "cascade: {:e}", e64.get());
            // The direct form's drift depends on the damping and the period (2.05e-9 was seen at
            // m 4.35, b 87.8, k 828, ki 17.1, dt 0.25 ms): it must follow, not match.
            prop_assert!(e64d.get() < 1e-7, "direct form: {:e}", e64d.get());
        }
    }
}
