//! The drift measurement: both float64 realizations and the double-double cascade against the
//! double-double (14), open loop or closed through a spring, reported at checkpoints.

use twofloat::TwoFloat;

use super::reference::{CascadeRef, DirectRef, RelErr, WhiteNoise};
use crate::AxisLaw;
use crate::admittance::{AxisParams, Cascade, DirectForm};
use crate::error::{Error, finite, non_negative, positive};

/// The relative drift `max |ex − ref| / max |ref|` up to each checkpoint, `ref` being eq. (14)
/// in double-double ([`DirectRef`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Drift {
    /// The checkpoints (s), as given.
    pub t: Vec<f64>,
    /// The float64 direct form (14) ([`DirectForm`]), one value per checkpoint.
    pub direct: Vec<f64>,
    /// The float64 cascade ([`Cascade`]), one value per checkpoint.
    pub cascade: Vec<f64>,
    /// The double-double cascade ([`CascadeRef`]) against the double-double (14): how exact the
    /// yardstick is, one value per checkpoint.
    pub reference_cross: Vec<f64>,
    /// max |ref| over the whole run, in the unit of ex (m or rad).
    pub scale: f64,
}

/// One closed loop with the one-sample delay, in float64: x(n) = xr(n−1), f = ke (xe − x) with
/// xe = xd = 0 (a bilateral spring, the paper's linear model), ef = f + w(n) − fd.
struct Loop64<L: AxisLaw> {
    law: L,
    xr: f64,
}

impl<L: AxisLaw> Loop64<L> {
    fn new(law: L) -> Self {
        Self { law, xr: 0.0 }
    }

    fn step(&mut self, ke: f64, fd: f64, w: f64) -> f64 {
        let f = ke * (0.0 - self.xr);
        self.xr = self.law.step(f + w - fd);
        self.xr
    }
}

/// A double-double evaluation of the law, for [`LoopRef`].
trait Reference {
    fn step(&mut self, ef: f64) -> TwoFloat;
}

impl Reference for DirectRef {
    fn step(&mut self, ef: f64) -> TwoFloat {
        DirectRef::step(self, ef)
    }
}

impl Reference for CascadeRef {
    fn step(&mut self, ef: f64) -> TwoFloat {
        CascadeRef::step(self, ef)
    }
}

/// The same loop around a double-double law: x and f are carried in double-double; the force
/// error enters the reference law rounded to float64 (its input type), a per-sample rounding of
/// relative size 1e-16 that the stable loop does not accumulate.
struct LoopRef<R: Reference> {
    law: R,
    xr: TwoFloat,
}

impl<R: Reference> LoopRef<R> {
    fn new(law: R) -> Self {
        Self {
            law,
            xr: TwoFloat::from(0.0),
        }
    }

    fn step(&mut self, ke: f64, fd: f64, w: f64) -> TwoFloat {
        let f = -(self.xr * ke);
        let ef = f64::from(f + w - fd);
        self.xr = self.law.step(ef);
        self.xr
    }
}

/// Runs `sample` (one sample of: the reference, the float64 direct form, the float64 cascade,
/// the double-double cascade) up to each checkpoint's sample count and records the drifts.
fn measure(
    checkpoints: &[f64],
    dt: f64,
    mut sample: impl FnMut() -> (TwoFloat, f64, f64, TwoFloat),
) -> Drift {
    let (mut e_direct, mut e_cascade, mut e_cross) =
        (RelErr::default(), RelErr::default(), RelErr::default());
    let k = checkpoints.len();
    let mut out = Drift {
        t: checkpoints.to_vec(),
        direct: Vec::with_capacity(k),
        cascade: Vec::with_capacity(k),
        reference_cross: Vec::with_capacity(k),
        scale: 0.0,
    };
    let mut n = 0u64;
    for &t in checkpoints {
        let end = (t / dt).round() as u64;
        while n < end {
            let (r, direct, cascade, cross) = sample();
            e_direct.add(direct, r);
            e_cascade.add(cascade, r);
            e_cross.add_wide(cross, r);
            n += 1;
        }
        out.direct.push(e_direct.get());
        out.cascade.push(e_cascade.get());
        out.reference_cross.push(e_cross.get());
    }
    out.scale = e_direct.scale();
    out
}

/// Float64 drift of the two realizations of the law against the law in double-double: the
/// measurement of the paper's claim that (14) "improves calculation accuracy" (docs/design.md §2.8),
/// behind `examples/accuracy.rs` and `iaac reproduce`'s accuracy section.
///
/// One run at period `dt` (s) of the unsaturated law with `params`, `round(t / dt)` samples up to
/// each checkpoint t (s), with seeded white noise w uniform in ±`noise` ([`WhiteNoise`] for
/// `seed`):
///
/// - open loop (`closed_loop = None`): the force error is ef = w(n);
/// - closed loop (`closed_loop = Some((ke, fd))`, ke in N/m, fd in N): each realization runs its
///   own loop with the one-sample delay, x(n) = xr(n−1), f = −ke x (a bilateral spring at
///   xe = xd = 0), ef = f + w(n) − fd, with the same noise; the references run the same loop in
///   double-double ([`DirectRef`] is the yardstick, [`CascadeRef`] the cross-check).
///
/// A drift is NaN while the reference has been exactly 0 (for instance open loop with
/// `noise = 0`). Refuses, in this order, invalid `params` or any `u_max` (the direct form cannot
/// saturate), a `dt` that is not finite and > 0, empty `checkpoints` ([`Error::Empty`]),
/// checkpoints that are not finite, > 0 and strictly increasing, a `noise` that is not finite
/// and ≥ 0, a non-finite `fd`, and a `ke` that is not finite and > 0.
///
/// Cost: four evaluations of the law per sample, two of them in double-double; an hour at 1 kHz
/// takes 1 to 2 s in a release build (measured 1.7 s). Allocates only the output.
pub fn drift(
    params: AxisParams,
    dt: f64,
    checkpoints: &[f64],
    seed: u64,
    noise: f64,
    closed_loop: Option<(f64, f64)>,
) -> crate::Result<Drift> {
    params.validate()?;
    let direct = DirectForm::new(params, dt)?;
    let cascade = Cascade::new(params, dt)?;
    let mut direct_ref = DirectRef::new(params, dt)?;
    let mut cascade_ref = CascadeRef::new(params, dt)?;
    if checkpoints.is_empty() {
        return Err(Error::Empty {
            parameter: "checkpoints",
        });
    }
    let mut last = 0.0;
    for &t in checkpoints {
        finite("checkpoints", t)?;
        if t <= last {
            return Err(Error::OutOfRange {
                parameter: "checkpoints",
                value: t,
                allowed: "times > 0, strictly increasing",
            });
        }
        last = t;
    }
    let noise = non_negative("noise", noise)?;
    let mut w = WhiteNoise::new(seed);
    Ok(match closed_loop {
        None => {
            let (mut direct, mut cascade) = (direct, cascade);
            measure(checkpoints, dt, || {
                let ef = noise * w.sample();
                let r = direct_ref.step(ef);
                (r, direct.step(ef), cascade.step(ef), cascade_ref.step(ef))
            })
        }
        Some((ke, fd)) => {
            let fd = finite("fd", fd)?;
            let ke = positive("ke", ke)?;
            let (mut direct, mut cascade) = (Loop64::new(direct), Loop64::new(cascade));
            let (mut reference, mut cross) = (LoopRef::new(direct_ref), LoopRef::new(cascade_ref));
            measure(checkpoints, dt, || {
                let wn = noise * w.sample();
                let r = reference.step(ke, fd, wn);
                (
                    r,
                    direct.step(ke, fd, wn),
                    cascade.step(ke, fd, wn),
                    cross.step(ke, fd, wn),
                )
            })
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const SECTION4: (f64, f64, f64, f64, f64) = (1.0, 300.0, 0.0, 20.0, 1e-3);

    fn section4() -> AxisParams {
        AxisParams::new(SECTION4.0, SECTION4.1, SECTION4.2, SECTION4.3).unwrap()
    }

    #[test]
    fn open_loop_shows_the_direct_form_drifting_and_the_cascade_not() {
        let d = drift(section4(), SECTION4.4, &[4.0, 30.0], 0x1AAC, 1.0, None).unwrap();
        assert_eq!(d.t, [4.0, 30.0]);
        // Measured 5.5e-10 and 6.1e-8 (examples/accuracy.rs): the k = 0 double pole at z = 1.
        assert!(1e-10 < d.direct[0] && d.direct[0] < 1e-9 && 1e-9 < d.direct[1]);
        assert!(d.cascade.iter().all(|&e| e < 1e-13), "{:?}", d.cascade);
        assert!(
            d.reference_cross.iter().all(|&e| e < 1e-22),
            "{:?}",
            d.reference_cross
        );
        assert!(d.scale > 0.1);
    }

    #[test]
    fn closed_loop_settles_at_the_spring_and_stays_accurate() {
        let (ke, fd) = (27_000.0, 5.0);
        let d = drift(
            section4(),
            SECTION4.4,
            &[1.0, 8.0],
            0x1AAC,
            1.0,
            Some((ke, fd)),
        )
        .unwrap();
        // x settles near −fd/ke; the loop keeps (14)'s rounding from accumulating.
        assert!((d.scale / (fd / ke) - 1.0).abs() < 0.5, "scale {}", d.scale);
        assert!(
            d.direct[1] < 1e-11 && d.cascade.iter().all(|&e| e < 1e-14),
            "{d:?}"
        );
    }

    #[test]
    fn checkpoints_only_sample_one_run() {
        // The drifts are read off one run: more checkpoints change nothing at the shared ones.
        let p = AxisParams::new(2.0, 50.0, 300.0, 5.0).unwrap();
        for closed in [None, Some((1000.0, -2.0))] {
            let coarse = drift(p, 5e-4, &[0.5, 2.0], 7, 3.0, closed).unwrap();
            let fine = drift(p, 5e-4, &[0.25, 0.5, 1.0, 2.0], 7, 3.0, closed).unwrap();
            assert_eq!(coarse.direct, [fine.direct[1], fine.direct[3]]);
            assert_eq!(coarse.cascade, [fine.cascade[1], fine.cascade[3]]);
            assert_eq!(coarse.scale, fine.scale);
            assert_eq!(
                coarse.reference_cross,
                [fine.reference_cross[1], fine.reference_cross[3]]
            );
            let other_seed = drift(p, 5e-4, &[0.5, 2.0], 8, 3.0, closed).unwrap();
            assert_ne!(coarse.scale, other_seed.scale);
        }
    }

    #[test]
    fn refusals_name_the_parameter() {
        let p = section4();
        let dt = SECTION4.4;
        let run = |p, dt, c: &[f64], noise, closed| drift(p, dt, c, 0, noise, closed).unwrap_err();
        let bad_m = AxisParams { m: 0.0, ..p };
        assert!(matches!(
            run(bad_m, dt, &[1.0], 1.0, None),
            Error::OutOfRange { parameter: "m", .. }
        ));
        let sat = p.with_u_max(1.0).unwrap();
        assert!(matches!(
            run(sat, dt, &[1.0], 1.0, None),
            Error::Conflict {
                parameter: "u_max",
                ..
            }
        ));
        assert!(matches!(
            run(p, -1.0, &[1.0], 1.0, None),
            Error::OutOfRange {
                parameter: "dt",
                ..
            }
        ));
        assert_eq!(
            run(p, dt, &[], 1.0, None),
            Error::Empty {
                parameter: "checkpoints"
            }
        );
        for c in [[2.0, 1.0], [0.0, 1.0], [1.0, 1.0]] {
            assert!(matches!(
                run(p, dt, &c, 1.0, None),
                Error::OutOfRange {
                    parameter: "checkpoints",
                    ..
                }
            ));
        }
        assert!(matches!(
            run(p, dt, &[f64::NAN], 1.0, None),
            Error::NotFinite {
                parameter: "checkpoints",
                ..
            }
        ));
        assert!(matches!(
            run(p, dt, &[1.0], -1.0, None),
            Error::OutOfRange {
                parameter: "noise",
                ..
            }
        ));
        assert!(matches!(
            run(p, dt, &[1.0], f64::INFINITY, None),
            Error::NotFinite {
                parameter: "noise",
                ..
            }
        ));
        let closed = |ke, fd| run(p, dt, &[1.0], 1.0, Some((ke, fd)));
        assert!(matches!(
            closed(0.0, 5.0),
            Error::OutOfRange {
                parameter: "ke",
                ..
            }
        ));
        assert!(matches!(
            closed(f64::NAN, 5.0),
            Error::NotFinite {
                parameter: "ke",
                ..
            }
        ));
        assert!(matches!(
            closed(1e3, f64::INFINITY),
            Error::NotFinite {
                parameter: "fd",
                ..
            }
        ));
    }
}
