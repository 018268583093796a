//! The 8 solution branches at one arm angle (signs of sin q4, sin q2, sin q6), the branch the
//! current joints sit on, and the best solution at one arm angle.

use nalgebra::Matrix3;

use super::limits::place;
use super::prepare::Prepared;
use super::rotation::zyz;
use super::{Joints, SrsArm};

/// Below this |sin| of q2, q4 or q6 the current joints sit on both branches of that joint.
const BRANCH_EPS: f64 = 1e-9;

/// A set of the 8 solutions at one ψ: index 0 is the + sign of sin q4 / sin q2 / sin q6,
/// `None` allows both signs.
#[derive(Clone, Copy, PartialEq, Debug)]
pub(super) struct Branch {
    pub(super) elbow: Option<usize>,
    pub(super) shoulder: Option<usize>,
    pub(super) wrist: Option<usize>,
}

impl Branch {
    pub(super) const ANY: Self = Self {
        elbow: None,
        shoulder: None,
        wrist: None,
    };
}

pub(super) const SIGNS: [f64; 2] = [1.0, -1.0];

/// The four search classes in priority order: (strict, branch set) — tracking on the current
/// branch, tracking on any branch, wrapping allowed on the current branch, on any branch.
#[inline]
pub(super) fn classes(own: &Branch) -> [(bool, &Branch); 4] {
    [
        (true, own),
        (true, &Branch::ANY),
        (false, own),
        (false, &Branch::ANY),
    ]
}

impl SrsArm {
    /// The best solution at arm angle `psi`, over all branches or only `only`, with the squared
    /// joint travel from `current`.
    pub(super) fn best_at(
        &self,
        p: &Prepared,
        psi: f64,
        current: &Joints,
        strict: bool,
        only: &Branch,
    ) -> Option<(Joints, f64)> {
        let (lo, hi) = (&self.limits.lower, &self.limits.upper);
        let (s, c) = psi.sin_cos();
        let mut best: Option<(Joints, f64)> = None;
        for (e, el) in p.elbows.iter().enumerate() {
            if only.elbow.is_some_and(|b| b != e) {
                continue;
            }
            let Some(q4) = place(el.q4, current[3], lo[3], hi[3], strict) else {
                continue;
            };
            let r03 = el.a_s * s + el.b_s * c + el.c_s;
            let r47 = el.a_w * s + el.b_w * c + el.c_w;
            // The shoulder (joints 1–3) and wrist (5–7) choices are independent, and so are
            // their contributions to the travel: pick the best of each.
            let side = |r: &Matrix3<f64>, first: usize, pick: Option<usize>| {
                let mut out: Option<([f64; 3], f64)> = None;
                let pair = zyz(r, current[first]);
                for (b, raw) in pair.iter().enumerate() {
                    if pick.is_some_and(|k| k != b) {
                        continue;
                    }
                    let mut v = [0.0; 3];
                    let mut d = 0.0;
                    let mut ok = true;
                    for j in 0..3 {
                        let i = first + j;
                        match place(raw[j], current[i], lo[i], hi[i], strict) {
                            Some(x) => {
                                v[j] = x;
                                d += (x - current[i]) * (x - current[i]);
                            }
                            None => {
                                ok = false;
                                break;
                            }
                        }
                    }
                    if ok && out.is_none_or(|(_, od)| d < od) {
                        out = Some((v, d));
                    }
                }
                out
            };
            let Some((sh, ds)) = side(&r03, 0, only.shoulder) else {
                continue;
            };
            let Some((wr, dw)) = side(&r47, 4, only.wrist) else {
                continue;
            };
            let d = ds + dw + (q4 - current[3]) * (q4 - current[3]);
            if best.is_none_or(|(_, bd)| d < bd) {
                best = Some((
                    Joints::from([sh[0], sh[1], sh[2], q4, wr[0], wr[1], wr[2]]),
                    d,
                ));
            }
        }
        best
    }

    /// The branch `q` sits on (sign of sin q4, sin q2, sin q6; both where it vanishes).
    pub(super) fn branch_of(q: &Joints) -> Branch {
        let b = |x: f64| {
            let s = x.sin();
            (s.abs() > BRANCH_EPS).then_some(usize::from(s < 0.0))
        };
        Branch {
            elbow: b(q[3]),
            shoulder: b(q[1]),
            wrist: b(q[5]),
        }
    }
}
