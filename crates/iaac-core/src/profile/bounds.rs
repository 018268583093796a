//! What a profile can reach, computed from its pieces rather than sampled: the largest |value|
//! over a time span and the highest frequency it contains. A safety check that samples a
//! profile on a grid misses what falls between the samples (a 100 Hz sinusoid sampled every
//! 10 ms is zero at every sample); these bounds are exact for every shape.

use core::f64::consts::{FRAC_PI_2, PI, TAU};

use super::{Profile, Segment, Shape};

impl Shape {
    /// The supremum of |value| over local times τ in [`a`, `b`) (`b` may be +∞).
    fn max_abs(&self, a: f64, b: f64) -> f64 {
        match *self {
            Shape::Constant { value } => value.abs(),
            Shape::Step { at, before, after } => {
                let lo = if a < at { before.abs() } else { 0.0 };
                let hi = if b > at { after.abs() } else { 0.0 };
                lo.max(hi)
            }
            Shape::Ramp { slope, .. } => {
                if b.is_infinite() && slope != 0.0 {
                    f64::INFINITY
                } else {
                    // Constant, then linear: monotone, so the ends bound it.
                    self.eval(a).abs().max(self.eval(b).abs())
                }
            }
            Shape::Quintic { v1, .. } => {
                // Monotone between v0 and v1.
                let end = if b.is_infinite() { v1 } else { self.eval(b) };
                self.eval(a).abs().max(end.abs())
            }
            Shape::Sinusoid {
                offset,
                amplitude,
                omega,
                phase,
            } => sinusoid_max_abs(offset, amplitude, omega, phase, a, b),
        }
    }
}

/// max |o + A sin(ωτ + φ)| over [a, b): a whole period reaches |o| + |A|; a shorter span its
/// ends and the crests (ωτ + φ = π/2 + nπ) inside it.
fn sinusoid_max_abs(o: f64, amp: f64, omega: f64, phase: f64, a: f64, b: f64) -> f64 {
    let f = |tau: f64| (o + amp * (omega * tau + phase).sin()).abs();
    if omega == 0.0 || amp == 0.0 {
        return f(0.0);
    }
    if b - a >= TAU / omega {
        return o.abs() + amp.abs();
    }
    let mut best = f(a).max(f(b));
    // Crests: ωτ + φ = π/2 + nπ, n from the first one at or after a.
    let n0 = ((omega * a + phase - FRAC_PI_2) / PI).ceil();
    for n in [n0, n0 + 1.0, n0 + 2.0] {
        let tau = (FRAC_PI_2 + n * PI - phase) / omega;
        if tau >= a && tau < b {
            best = best.max(f(tau));
        }
    }
    best
}

impl Profile {
    /// The supremum of |value| over t ≥ `t0` (s), exact for every shape; +∞ for a ramp that
    /// never ends. What a force limit must be checked against: sampling misses what lies
    /// between the samples.
    pub fn max_abs_from(&self, t0: f64) -> f64 {
        self.max_abs_over(t0, f64::INFINITY)
    }

    /// The supremum of |value| over t in [`t0`, `t1`) (`t1` may be +∞), exact for every shape.
    pub fn max_abs_over(&self, t0: f64, t1: f64) -> f64 {
        let mut best: f64 = 0.0;
        for (s, from, to) in self.spans(t0, t1) {
            best = best.max(s.shape.max_abs(from - s.origin, to - s.origin));
        }
        best
    }

    /// The highest frequency of the profile's sinusoidal pieces that apply at some t ≥ `t0`
    /// (0 for a profile without one), Hz.
    pub fn max_frequency_hz_from(&self, t0: f64) -> f64 {
        self.max_frequency_hz_over(t0, f64::INFINITY)
    }

    /// The highest frequency of the sinusoidal pieces that apply at some t in [`t0`, `t1`), Hz.
    pub fn max_frequency_hz_over(&self, t0: f64, t1: f64) -> f64 {
        let mut best: f64 = 0.0;
        for (s, _, _) in self.spans(t0, t1) {
            if let Shape::Sinusoid {
                amplitude, omega, ..
            } = s.shape
                && amplitude != 0.0
            {
                best = best.max(omega / TAU);
            }
        }
        best
    }

    /// The segments active in [`t0`, `t1`), each with the part of that span it covers (the
    /// first segment also applies before its start).
    fn spans(&self, t0: f64, t1: f64) -> impl Iterator<Item = (&Segment, f64, f64)> {
        let segs = &self.segments;
        segs.iter().enumerate().filter_map(move |(i, s)| {
            let from = if i == 0 { t0 } else { s.from.max(t0) };
            let to = segs.get(i + 1).map_or(f64::INFINITY, |n| n.from).min(t1);
            (from < to).then_some((s, from, to))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn a_fast_sinusoid_reaches_offset_plus_amplitude_between_any_samples() {
        // The attack: 5 + 100 sin(2π·100 t) is 5 at every multiple of 10 ms.
        let p = Profile::sinusoid(5.0, 100.0, 100.0, 0.0).unwrap();
        assert!((0..100).all(|n| (p.eval(n as f64 * 0.01) - 5.0).abs() < 1e-9));
        assert_eq!(p.max_abs_from(0.0), 105.0);
        assert_eq!(p.max_frequency_hz_from(0.0), 100.0);
    }

    #[test]
    fn each_shape_is_bounded_by_its_ends_and_extrema() {
        let q = Profile::quintic(0.0, 1.0, -2.0, 7.0).unwrap();
        assert_eq!(q.max_abs_from(0.0), 7.0);
        let s = Profile::step(1.0, -9.0, 3.0).unwrap();
        assert_eq!(s.max_abs_from(0.0), 9.0);
        assert_eq!(s.max_abs_from(2.0), 3.0);
        assert_eq!(
            Profile::ramp(0.0, 1.0, 0.5).unwrap().max_abs_from(0.0),
            f64::INFINITY
        );
        assert_eq!(
            Profile::ramp(0.0, -4.0, 0.0).unwrap().max_abs_from(0.0),
            4.0
        );
        // A rising ramp cut off after 4 s by a constant: 1 + 0.5·4.
        let cut = Profile::piecewise([
            (0.0, Profile::ramp(0.0, 1.0, 0.5).unwrap()),
            (4.0, Profile::constant(2.0).unwrap()),
        ])
        .unwrap();
        assert_eq!(cut.max_abs_from(0.0), 3.0);
        // A span: the endless ramp up to 2 s only.
        let ramp = Profile::ramp(0.0, 1.0, 0.5).unwrap();
        assert_eq!(ramp.max_abs_over(0.0, 2.0), 2.0);
        // Nested pieces: a short burst of a sinusoid inside constants.
        let burst = Profile::piecewise([
            (0.0, Profile::constant(1.0).unwrap()),
            (2.0, Profile::sinusoid(0.0, 30.0, 50.0, 0.0).unwrap()),
            (2.02, Profile::constant(1.0).unwrap()),
        ])
        .unwrap();
        assert_eq!(burst.max_abs_from(0.0), 30.0);
        assert_eq!(burst.max_abs_from(3.0), 1.0);
        assert_eq!(burst.max_frequency_hz_from(0.0), 50.0);
        assert_eq!(burst.max_frequency_hz_from(3.0), 0.0);
    }

    proptest! {
        #[test]
        fn the_bound_is_never_below_a_sample_and_a_short_span_is_tight(
            o in -50.0f64..50.0, amp in -50.0f64..50.0, f in 0.01f64..200.0, ph in -7.0f64..7.0,
            start in 0.0f64..3.0, span in 0.0001f64..0.5,
        ) {
            let inner = Profile::sinusoid(o, amp, f, ph).unwrap();
            let p = Profile::piecewise([
                (0.0, Profile::constant(0.0).unwrap()),
                (start, inner.clone()),
                (start + span, Profile::constant(0.0).unwrap()),
            ]).unwrap();
            let bound = p.max_abs_from(0.0);
            let mut sampled: f64 = 0.0;
            for n in 0..=4000 {
                let t = start + span * n as f64 / 4000.0 * (1.0 - 1e-12);
                sampled = sampled.max(p.eval(t).abs());
            }
            prop_assert!(bound >= sampled - 1e-9, "{bound} < {sampled}");
            // Dense sampling of the span comes within its slope times the step of the bound.
            let slope = (amp * TAU * f).abs();
            prop_assert!(bound - sampled <= slope * span / 4000.0 + 1e-9, "{bound} vs {sampled}");
        }
    }
}
