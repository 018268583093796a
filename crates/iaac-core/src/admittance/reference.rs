//! An extended-precision (double-double, `twofloat`) evaluation of the law, the yardstick of the
//! accuracy tests and of `examples/accuracy.rs` (which includes this file by path, so it depends
//! on nothing of the crate).
//!
//! Two independent evaluations are given, eq. (14) verbatim and the cascade; with ~32 significant
//! digits both are exact for float64 purposes over an hour at 1 kHz (they agree to ~1e-25).

use rand_core::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use twofloat::TwoFloat;

/// 1/a to double-double accuracy by one Newton step from the float64 reciprocal.
///
/// Not `TwoFloat`'s own division: twofloat 0.8.4 forms the residual 1 − a·(1/a) without a fused
/// multiply-add, which leaves its quotient only about float64-accurate (measured: the two
/// evaluations below then disagree by ~1e-11 after 4000 samples).
pub fn recip(a: TwoFloat) -> TwoFloat {
    let r0 = 1.0 / a.hi();
    // e = 1 − a r0, exact enough in double-double since a r0 ≈ 1.
    let e = TwoFloat::from(1.0) - a * r0;
    TwoFloat::from(r0) + e * r0
}

/// Seeded white noise, uniform in [−1, 1).
pub struct WhiteNoise(Xoshiro256PlusPlus);

impl WhiteNoise {
    /// The sequence for `seed`.
    pub fn new(seed: u64) -> Self {
        Self(Xoshiro256PlusPlus::seed_from_u64(seed))
    }

    /// The next sample.
    pub fn sample(&mut self) -> f64 {
        // 53 random bits → [0, 1), then to [−1, 1): exact in float64.
        let unit = (self.0.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
        2.0 * unit - 1.0
    }
}

/// Eq. (14) in double-double: ex(n) = (T²/2 Σ b_i ef(n−i) − Σ_{i≥1} a_i ex(n−i)) / a0, with
/// b_i, a_i of eq. (13) computed in double-double from the float64 parameters.
pub struct DirectRef {
    b: [TwoFloat; 4],
    a: [TwoFloat; 4],
    half_t2: TwoFloat,
    /// 1/a0.
    inv_a0: TwoFloat,
    ef: [TwoFloat; 3],
    ex: [TwoFloat; 3],
}

impl DirectRef {
    /// At rest, for m, b, k, ki and period t.
    pub fn new(m: f64, b: f64, k: f64, ki: f64, t: f64) -> Self {
        let tt = TwoFloat::from(t);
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
        Self {
            b: [two + tki, two + tki * 3.0, tki * 3.0 - two, tki - two],
            a,
            half_t2: tt * tt * 0.5,
            inv_a0: recip(a[0]),
            ef: [TwoFloat::from(0.0); 3],
            ex: [TwoFloat::from(0.0); 3],
        }
    }

    /// One sample.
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
/// m ẍ + b ẋ + k x = u.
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
    /// At rest, for m, b, k, ki and period t.
    pub fn new(m: f64, b: f64, k: f64, ki: f64, t: f64) -> Self {
        let zero = TwoFloat::from(0.0);
        let h = TwoFloat::from(t) * 0.5;
        Self {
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
        }
    }

    /// One sample.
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

/// max |a − ref| and max |ref| accumulated over a run.
#[derive(Default)]
pub struct RelErr {
    err: f64,
    scale: f64,
}

impl RelErr {
    /// Adds one sample.
    pub fn add(&mut self, value: f64, reference: TwoFloat) {
        let d = f64::from(reference - value).abs();
        self.err = self.err.max(d);
        self.scale = self.scale.max(f64::from(reference).abs());
    }

    /// Adds one sample of another extended-precision evaluation.
    pub fn add_wide(&mut self, value: TwoFloat, reference: TwoFloat) {
        let d = f64::from(reference - value).abs();
        self.err = self.err.max(d);
        self.scale = self.scale.max(f64::from(reference).abs());
    }

    /// max |a − ref| / max |ref| so far.
    pub fn get(&self) -> f64 {
        self.err / self.scale
    }
}
