//! Time profiles for the desired position xd(t), the desired force fd(t) and the surface height
//! xe(t).
//!
//! The paper's section 4 scenario (Fig. 7) is built from these: the surface is a fixed height for
//! 10 s and then a sinusoid (a jump in curvature at 10 s), the desired force a fifth-degree
//! polynomial loading followed by a constant; section 5 uses fd = −10 + 10 cos(0.4πt), a
//! [`Profile::sinusoid`] with phase π/2.
//!
//! A profile is validated when it is built and [`Profile::eval`] never allocates.

use crate::error::{Error, finite, non_negative};

mod bounds;
#[cfg(feature = "serde")]
pub mod spec;
#[cfg(feature = "serde")]
pub use spec::{PieceSpec, ProfileSpec};

/// One analytic piece of a profile, in its own local time τ.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Shape {
    Constant {
        value: f64,
    },
    Step {
        at: f64,
        before: f64,
        after: f64,
    },
    Ramp {
        t0: f64,
        v0: f64,
        slope: f64,
    },
    Sinusoid {
        offset: f64,
        amplitude: f64,
        omega: f64,
        phase: f64,
    },
    Quintic {
        t0: f64,
        t1: f64,
        v0: f64,
        v1: f64,
    },
}

impl Shape {
    #[inline]
    fn eval(&self, tau: f64) -> f64 {
        match *self {
            Shape::Constant { value } => value,
            Shape::Step { at, before, after } => {
                if tau < at {
                    before
                } else {
                    after
                }
            }
            Shape::Ramp { t0, v0, slope } => {
                if tau < t0 {
                    v0
                } else {
                    v0 + slope * (tau - t0)
                }
            }
            Shape::Sinusoid {
                offset,
                amplitude,
                omega,
                phase,
            } => offset + amplitude * (omega * tau + phase).sin(),
            Shape::Quintic { t0, t1, v0, v1 } => {
                if tau <= t0 {
                    v0
                } else if tau >= t1 {
                    v1
                } else {
                    // s³(10 − 15 s + 6 s²): zero slope and zero curvature at both ends.
                    let s = (tau - t0) / (t1 - t0);
                    v0 + (v1 - v0) * s * s * s * (10.0 + s * (-15.0 + 6.0 * s))
                }
            }
        }
    }
}

/// A piece of a piecewise profile: active from `from` on, evaluated at local time t − `origin`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Segment {
    from: f64,
    origin: f64,
    shape: Shape,
}

/// A scalar function of time, built from analytic pieces.
///
/// Every profile is piecewise underneath: a single shape is one segment starting at t = 0 (and,
/// being the first, also applying before it). Before the first segment's start the first segment
/// applies, in its (then negative) local time.
#[derive(Debug, Clone, PartialEq)]
pub struct Profile {
    segments: Box<[Segment]>,
}

impl Profile {
    fn single(shape: Shape) -> Self {
        Self {
            segments: Box::new([Segment {
                from: 0.0,
                origin: 0.0,
                shape,
            }]),
        }
    }

    /// The constant `value`.
    ///
    /// # Errors
    /// A non-finite value.
    pub fn constant(value: f64) -> crate::Result<Self> {
        Ok(Self::single(Shape::Constant {
            value: finite("value", value)?,
        }))
    }

    /// `before` for t < `at`, `after` from `at` on.
    ///
    /// # Errors
    /// A non-finite parameter.
    pub fn step(at: f64, before: f64, after: f64) -> crate::Result<Self> {
        Ok(Self::single(Shape::Step {
            at: finite("at", at)?,
            before: finite("before", before)?,
            after: finite("after", after)?,
        }))
    }

    /// `v0` for t < `t0`, then v0 + `slope`·(t − t0), without end (a straight path at constant
    /// speed, or a sloped surface crossed at constant speed). Bound it with [`Profile::piecewise`].
    ///
    /// # Errors
    /// A non-finite parameter.
    pub fn ramp(t0: f64, v0: f64, slope: f64) -> crate::Result<Self> {
        Ok(Self::single(Shape::Ramp {
            t0: finite("t0", t0)?,
            v0: finite("v0", v0)?,
            slope: finite("slope", slope)?,
        }))
    }

    /// `offset` + `amplitude`·sin(2π·`frequency_hz`·t + `phase_rad`). The paper's section 5 force
    /// fd = −10 + 10 cos(0.4πt) is `sinusoid(-10.0, 10.0, 0.2, FRAC_PI_2)`.
    ///
    /// # Errors
    /// A non-finite parameter or a negative frequency.
    pub fn sinusoid(
        offset: f64,
        amplitude: f64,
        frequency_hz: f64,
        phase_rad: f64,
    ) -> crate::Result<Self> {
        Ok(Self::single(Shape::Sinusoid {
            offset: finite("offset", offset)?,
            amplitude: finite("amplitude", amplitude)?,
            omega: 2.0 * core::f64::consts::PI * non_negative("frequency_hz", frequency_hz)?,
            phase: finite("phase_rad", phase_rad)?,
        }))
    }

    /// A smooth transition from `v0` to `v1` over [`t0`, `t1`] by the fifth-degree polynomial
    /// v0 + (v1 − v0)(10s³ − 15s⁴ + 6s⁵), s = (t − t0)/(t1 − t0): velocity and acceleration are
    /// zero at both ends, so the transition starts and stops without a jerk impulse (the paper's
    /// loading force, Fig. 7b). `v0` before t0, `v1` after t1.
    ///
    /// # Errors
    /// A non-finite parameter, or `t1 ≤ t0`.
    pub fn quintic(t0: f64, t1: f64, v0: f64, v1: f64) -> crate::Result<Self> {
        let t0 = finite("t0", t0)?;
        let t1 = finite("t1", t1)?;
        if t1 <= t0 {
            return Err(Error::Conflict {
                parameter: "t1",
                other: "t0",
                reason: "the transition must end after it starts (t1 > t0)",
            });
        }
        Ok(Self::single(Shape::Quintic {
            t0,
            t1,
            v0: finite("v0", v0)?,
            v1: finite("v1", v1)?,
        }))
    }

    /// A sequence of profiles, the i-th active from its start time `sᵢ` until the next start and
    /// evaluated in its own local time t − sᵢ (so a sinusoid that starts at 10 s starts at its
    /// phase, wherever it sits on the time axis). Before the first start the first piece applies.
    /// The pieces may themselves be piecewise: they are flattened, keeping their own local times.
    ///
    /// The paper's surface (Fig. 7a), a fixed height h for 10 s and then a sinusoid of amplitude A
    /// around it, is `piecewise([(0.0, constant(h)), (10.0, sinusoid(h, A, f, 0.0))])`: continuous
    /// in height, with a jump in curvature at 10 s.
    ///
    /// # Errors
    /// No pieces, a non-finite start, or starts that are not strictly increasing.
    pub fn piecewise(pieces: impl IntoIterator<Item = (f64, Profile)>) -> crate::Result<Self> {
        let pieces: Vec<(f64, Profile)> = pieces.into_iter().collect();
        if pieces.is_empty() {
            return Err(Error::OutOfRange {
                parameter: "pieces",
                value: 0.0,
                allowed: "at least one piece",
            });
        }
        for (i, (start, _)) in pieces.iter().enumerate() {
            finite("start", *start)?;
            if i > 0 && *start <= pieces[i - 1].0 {
                return Err(Error::OutOfRange {
                    parameter: "start",
                    value: *start,
                    allowed: "piece starts strictly increasing",
                });
            }
        }
        let mut segments = Vec::new();
        for (i, (start, piece)) in pieces.iter().enumerate() {
            let end = pieces.get(i + 1).map_or(f64::INFINITY, |p| p.0);
            // The inner segment active at the piece's local time 0 covers the piece's start;
            // the ones before it never show.
            let first = piece
                .segments
                .iter()
                .rposition(|seg| seg.from <= 0.0)
                .unwrap_or(0);
            for seg in &piece.segments[first..] {
                let from = (start + seg.from).max(*start);
                if from >= end {
                    break;
                }
                segments.push(Segment {
                    from,
                    origin: start + seg.origin,
                    shape: seg.shape,
                });
            }
        }
        Ok(Self {
            segments: segments.into_boxed_slice(),
        })
    }

    /// The value at time `t` (seconds). Never allocates; O(log segments).
    #[inline]
    pub fn eval(&self, t: f64) -> f64 {
        eval_segments(&self.segments, t)
    }

    /// Fills `out` with the profile sampled at t = `t0` + n·`dt`, n = 0, 1, …
    pub fn sample_into(&self, t0: f64, dt: f64, out: &mut [f64]) {
        for (n, v) in out.iter_mut().enumerate() {
            *v = self.eval(t0 + n as f64 * dt);
        }
    }

    /// The number of analytic segments (1 for a single shape).
    pub fn segments(&self) -> usize {
        self.segments.len()
    }
}

/// The value of the segment active at `t` (the first one also before its start).
#[inline]
fn eval_segments(segs: &[Segment], t: f64) -> f64 {
    let i = if segs.len() == 1 {
        0
    } else {
        segs.partition_point(|s| s.from <= t).max(1) - 1
    };
    let s = &segs[i];
    s.shape.eval(t - s.origin)
}

/// The most pieces an [`InlineProfile`] holds.
pub const INLINE_SEGMENTS: usize = 8;

/// A [`Profile`] of at most [`INLINE_SEGMENTS`] pieces, held inline: `Copy` and without heap
/// storage, so a command ring can carry it to a real-time cycle, which evaluates it every cycle
/// and drops it without freeing anything.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InlineProfile {
    segments: [Segment; INLINE_SEGMENTS],
    len: u8,
}

impl InlineProfile {
    /// The inline copy of `profile`.
    ///
    /// # Errors
    /// A profile of more than [`INLINE_SEGMENTS`] pieces (after flattening).
    pub fn new(profile: &Profile) -> crate::Result<Self> {
        let n = profile.segments.len();
        if n > INLINE_SEGMENTS {
            return Err(Error::OutOfRange {
                parameter: "pieces",
                value: n as f64,
                allowed: "at most 8 pieces (after flattening nested ones)",
            });
        }
        let unused = Segment {
            from: f64::INFINITY,
            origin: 0.0,
            shape: Shape::Constant { value: 0.0 },
        };
        let mut segments = [unused; INLINE_SEGMENTS];
        segments[..n].copy_from_slice(&profile.segments);
        Ok(Self {
            segments,
            len: n as u8,
        })
    }

    /// The value at time `t`, as [`Profile::eval`]. Never allocates.
    #[inline]
    pub fn eval(&self, t: f64) -> f64 {
        eval_segments(&self.segments[..usize::from(self.len)], t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::f64::consts::{FRAC_PI_2, PI};
    use proptest::prelude::*;

    #[test]
    fn simple_shapes() {
        assert_eq!(Profile::constant(3.5).unwrap().eval(-10.0), 3.5);
        let s = Profile::step(1.0, -1.0, 2.0).unwrap();
        assert_eq!((s.eval(0.999), s.eval(1.0), s.eval(5.0)), (-1.0, 2.0, 2.0));
        let r = Profile::ramp(2.0, 0.1, -0.05).unwrap();
        assert_eq!(r.eval(0.0), 0.1);
        assert!((r.eval(4.0) - 0.0).abs() < 1e-15);
        assert!((r.eval(12.0) + 0.4).abs() < 1e-15);
    }

    #[test]
    fn the_papers_section_5_force_is_a_sinusoid() {
        let fd = Profile::sinusoid(-10.0, 10.0, 0.2, FRAC_PI_2).unwrap();
        for i in 0..1000 {
            let t = i as f64 * 0.0137;
            let paper = -10.0 + 10.0 * (0.4 * PI * t).cos();
            assert!((fd.eval(t) - paper).abs() < 1e-12, "{t}");
        }
        assert!((fd.eval(0.0) - 0.0).abs() < 1e-12);
        assert!((fd.eval(2.5) + 20.0).abs() < 1e-12);
    }

    #[test]
    fn quintic_is_smooth_and_reaches_its_ends() {
        let q = Profile::quintic(1.0, 5.0, 0.0, 10.0).unwrap();
        assert_eq!(q.eval(0.0), 0.0);
        assert_eq!(q.eval(1.0), 0.0);
        assert_eq!(q.eval(5.0), 10.0);
        assert_eq!(q.eval(9.0), 10.0);
        assert!((q.eval(3.0) - 5.0).abs() < 1e-12); // symmetric about the middle
        // Zero slope and zero curvature at both ends (finite differences), monotone inside.
        let h = 1e-4;
        for t in [1.0, 5.0] {
            let d1 = (q.eval(t + h) - q.eval(t - h)) / (2.0 * h);
            let d2 = (q.eval(t + h) - 2.0 * q.eval(t) + q.eval(t - h)) / (h * h);
            assert!(d1.abs() < 1e-6 && d2.abs() < 1e-2, "{t}: {d1} {d2}");
        }
        // Peak slope 15/8 · (v1 − v0)/(t1 − t0) at the middle.
        let mid = (q.eval(3.0 + h) - q.eval(3.0 - h)) / (2.0 * h);
        assert!((mid - 15.0 / 8.0 * 10.0 / 4.0).abs() < 1e-6);
        let mut prev = q.eval(1.0);
        for i in 1..=400 {
            let v = q.eval(1.0 + i as f64 * 0.01);
            assert!(v >= prev);
            prev = v;
        }
    }

    #[test]
    fn the_papers_surface_jumps_in_curvature_not_in_height() {
        let h = 0.02;
        let a = 0.01;
        let xe = Profile::piecewise([
            (0.0, Profile::constant(h).unwrap()),
            (10.0, Profile::sinusoid(h, a, 0.5, 0.0).unwrap()),
        ])
        .unwrap();
        assert_eq!(xe.segments(), 2);
        assert_eq!(xe.eval(9.999), h);
        assert_eq!(xe.eval(10.0), h); // the sinusoid starts at its own phase 0
        // 0.5 s into the sinusoid of 0.5 Hz: a quarter period, at its peak.
        assert!((xe.eval(10.5) - (h + a)).abs() < 1e-15);
        // Continuous at 10 s, slope jumps from 0 to 2πfA.
        let e = 1e-7;
        assert!((xe.eval(10.0 + e) - xe.eval(10.0 - e)).abs() < 1e-8);
        let slope = (xe.eval(10.0 + 1e-6) - xe.eval(10.0)) / 1e-6;
        assert!((slope - 2.0 * PI * 0.5 * a).abs() < 1e-6);
        assert_eq!(xe.eval(-1.0), h); // before the first start: the first piece
    }

    #[test]
    fn pieces_run_in_their_own_local_time_and_nest() {
        // A ramp piece starting at 3 s ramps from its own t = 0.
        let p = Profile::piecewise([
            (0.0, Profile::constant(1.0).unwrap()),
            (3.0, Profile::ramp(0.0, 1.0, 2.0).unwrap()),
            (5.0, Profile::constant(5.0).unwrap()),
        ])
        .unwrap();
        assert_eq!(p.eval(2.0), 1.0);
        assert_eq!(p.eval(4.0), 3.0);
        assert_eq!(p.eval(5.0), 5.0);
        // Nested in another piecewise, shifted by 10 s: the same values 10 s later.
        let outer = Profile::piecewise([
            (0.0, Profile::constant(-1.0).unwrap()),
            (10.0, p.clone()),
            (14.5, Profile::constant(9.0).unwrap()),
        ])
        .unwrap();
        assert_eq!(outer.eval(9.0), -1.0);
        for t in [10.0, 12.0, 13.0, 14.0, 14.4] {
            assert_eq!(outer.eval(t), p.eval(t - 10.0), "{t}");
        }
        assert_eq!(outer.eval(14.5), 9.0);
        assert_eq!(outer.segments(), 4); // -1, 1, ramp, 9: the inner constant 5 never shows
    }

    #[test]
    fn a_nested_piece_shows_what_is_active_at_its_local_time_zero() {
        // Inner pieces at local −2 s and +1 s: placed at 10 s, the −2 s piece covers 10–11 s and
        // nothing shows from before 10 s.
        let inner = Profile::piecewise([
            (-2.0, Profile::ramp(0.0, 0.0, 1.0).unwrap()),
            (1.0, Profile::constant(7.0).unwrap()),
        ])
        .unwrap();
        let outer = Profile::piecewise([
            (0.0, Profile::constant(-1.0).unwrap()),
            (10.0, inner.clone()),
        ])
        .unwrap();
        assert_eq!(outer.eval(9.5), -1.0);
        assert_eq!(outer.eval(10.0), inner.eval(0.0)); // the ramp at its local 2 s: 2.0
        assert_eq!(outer.eval(10.0), 2.0);
        assert_eq!(outer.eval(10.5), 2.5);
        assert_eq!(outer.eval(11.0), 7.0);
    }

    #[test]
    fn construction_refuses_bad_input_by_name() {
        assert!(matches!(
            Profile::constant(f64::NAN).unwrap_err(),
            Error::NotFinite {
                parameter: "value",
                ..
            }
        ));
        assert!(matches!(
            Profile::quintic(2.0, 1.0, 0.0, 1.0).unwrap_err(),
            Error::Conflict {
                parameter: "t1",
                other: "t0",
                ..
            }
        ));
        assert!(Profile::quintic(1.0, 1.0, 0.0, 1.0).is_err());
        assert!(matches!(
            Profile::sinusoid(0.0, 1.0, -1.0, 0.0).unwrap_err(),
            Error::OutOfRange {
                parameter: "frequency_hz",
                ..
            }
        ));
        assert!(matches!(
            Profile::ramp(0.0, 0.0, f64::INFINITY).unwrap_err(),
            Error::NotFinite {
                parameter: "slope",
                ..
            }
        ));
        let c = || Profile::constant(0.0).unwrap();
        assert!(matches!(
            Profile::piecewise([(0.0, c()), (2.0, c()), (1.0, c())]).unwrap_err(),
            Error::OutOfRange {
                parameter: "start",
                value: 1.0,
                ..
            }
        ));
        assert!(Profile::piecewise([(1.0, c()), (1.0, c())]).is_err());
        assert!(Profile::piecewise([(f64::NAN, c())]).is_err());
        assert!(matches!(
            Profile::piecewise(Vec::new()).unwrap_err(),
            Error::OutOfRange {
                parameter: "pieces",
                ..
            }
        ));
    }

    #[test]
    fn sample_into_matches_eval() {
        let p = Profile::sinusoid(1.0, 2.0, 3.0, 0.5).unwrap();
        let mut out = [0.0; 50];
        p.sample_into(0.25, 0.001, &mut out);
        for (n, v) in out.iter().enumerate() {
            assert_eq!(*v, p.eval(0.25 + n as f64 * 0.001));
        }
    }

    #[test]
    fn an_inline_profile_evaluates_as_its_profile_and_refuses_too_many_pieces() {
        let p = Profile::piecewise([
            (0.0, Profile::quintic(0.0, 1.0, 0.0, 5.0).unwrap()),
            (2.0, Profile::sinusoid(5.0, 1.0, 3.0, 0.2).unwrap()),
        ])
        .unwrap();
        let inline = InlineProfile::new(&p).unwrap();
        for n in -10..4000 {
            let t = n as f64 * 1e-3;
            assert_eq!(inline.eval(t), p.eval(t), "{t}");
        }
        let many = Profile::piecewise((0..9).map(|i| (i as f64, Profile::constant(1.0).unwrap())))
            .unwrap();
        assert!(InlineProfile::new(&many).is_err());
    }

    proptest! {
        #[test]
        fn piecewise_picks_the_segment_that_started_last(
            gaps in prop::collection::vec(0.01f64..5.0, 1..8),
            t in -5.0f64..40.0,
        ) {
            let mut starts = vec![0.0];
            for g in &gaps {
                starts.push(starts.last().unwrap() + g);
            }
            // Piece i is the ramp i + τ: its value tells which piece and which local time ran.
            let p = Profile::piecewise(
                starts.iter().enumerate().map(|(i, &s)| (s, Profile::ramp(0.0, i as f64, 1.0).unwrap()))
            ).unwrap();
            let i = starts.iter().rposition(|&s| s <= t).unwrap_or(0);
            let expect = if t < 0.0 { 0.0 } else { i as f64 + (t - starts[i]) };
            prop_assert!((p.eval(t) - expect).abs() < 1e-12);
        }
    }
}
