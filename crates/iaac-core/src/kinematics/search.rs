//! The search for the nearest feasible arm angle: joint margins over ψ, a 1° scan, regula falsi
//! onto the limit boundary, and the analytic pitch certificate that skips hopeless branches.

use core::f64::consts::{PI, TAU};

use nalgebra::Matrix3;

use super::branch::{Branch, SIGNS, classes};
use super::limits::{LIMIT_TOL, joint_margin};
use super::prepare::Prepared;
use super::rotation::zyz;
use super::{Joints, SrsArm};

/// Steps of the arm-angle scan over a full turn (1° each).
const SCAN_STEPS: usize = 360;
/// Evaluations at most when homing onto a limit boundary (bisection alone would need 36).
const BOUNDARY_ITERS: usize = 60;
/// Bracket width or joint margin (rad) at which the boundary search stops.
const BOUNDARY_TOL: f64 = 1e-12;

/// A point on the feasible side (g ≥ 0) of the boundary between `a` (g(a) = `fa` < 0) and
/// `b` (g(b) = `fb` ≥ 0): regula falsi with the Illinois halving, falling back to bisection
/// when the secant leaves the bracket; at most `BOUNDARY_ITERS` evaluations.
fn boundary(g: &impl Fn(f64) -> f64, mut a: f64, mut fa: f64, mut b: f64, mut fb: f64) -> f64 {
    let mut side = 0i8;
    for _ in 0..BOUNDARY_ITERS {
        if (b - a).abs() <= BOUNDARY_TOL || fb <= BOUNDARY_TOL {
            break;
        }
        let mut x = (a * fb - b * fa) / (fb - fa);
        if !(x > a.min(b) && x < a.max(b)) {
            x = 0.5 * (a + b);
        }
        let fx = g(x);
        if fx >= 0.0 {
            b = x;
            fb = fx;
            if side == 1 {
                fa *= 0.5;
            }
            side = 1;
        } else {
            a = x;
            fa = fx;
            if side == -1 {
                fb *= 0.5;
            }
            side = -1;
        }
    }
    b
}

/// Whether a pitch joint (2 or 6), read on branch `sigma` as ±acos x with x(ψ) = a sin ψ +
/// b cos ψ + c (the (2, 2) entry of R03 or R47), can meet `lo..=hi` at some arm angle. The
/// range of x over ψ is c ± hypot(a, b), so this is exact and cheap. A certificate only when
/// the limits lie within −π…π (otherwise other representatives could fit): then `true`.
/// Deliberately generous at the edges, so it never refuses a feasible target.
#[inline]
fn pitch_possible(a: f64, b: f64, c: f64, lo: f64, hi: f64, sigma: f64) -> bool {
    const SLACK: f64 = 1e-9;
    if lo < -PI || hi > PI {
        return true;
    }
    let r = a.hypot(b);
    let (x_lo, x_hi) = ((c - r).clamp(-1.0, 1.0), (c + r).clamp(-1.0, 1.0));
    // |q| available over ψ, and |q| the limits allow on this branch.
    let (have_lo, have_hi) = (x_hi.acos(), x_lo.acos());
    let (need_lo, need_hi) = if sigma > 0.0 {
        (lo.max(0.0), hi.min(PI))
    } else {
        ((-hi).max(0.0), (-lo).min(PI))
    };
    need_lo <= need_hi + SLACK && have_lo <= need_hi + SLACK && have_hi >= need_lo - SLACK
}

impl SrsArm {
    /// How far inside its limits (rad; negative outside) the tightest joint is at `psi`, on
    /// the best branch, for each search class in priority order (see [`classes`]): ≥ 0 exactly
    /// when [`Self::best_at`] finds a solution of that class there without clamping. One pass
    /// shares the z-y-z readings of all four classes. Continuous in ψ wherever the solution
    /// is, which the boundary search relies on.
    ///
    /// With `all` false only class 0 (tracking on the current branch) is computed, on that
    /// branch's elbow only; the other entries are −∞.
    fn margins_at(
        &self,
        p: &Prepared,
        psi: f64,
        current: &Joints,
        own: &Branch,
        all: bool,
    ) -> [f64; 4] {
        let (lo, hi) = (&self.limits.lower, &self.limits.upper);
        let (s, c) = psi.sin_cos();
        let mut out = [f64::NEG_INFINITY; 4];
        // m[sigma][mode] per side; mode 0 strict, 1 relaxed.
        let side = |r: &Matrix3<f64>, first: usize| {
            let mut m = [[f64::INFINITY; 2]; 2];
            for (b, raw) in zyz(r, current[first]).iter().enumerate() {
                for (j, &x) in raw.iter().enumerate() {
                    let i = first + j;
                    for (mode, strict) in [true, false].into_iter().enumerate() {
                        m[b][mode] =
                            m[b][mode].min(joint_margin(x, current[i], lo[i], hi[i], strict));
                    }
                }
            }
            m
        };
        for (e, el) in p.elbows.iter().enumerate() {
            if !all && own.elbow.is_some_and(|b| b != e) {
                continue;
            }
            let m4 = [
                joint_margin(el.q4, current[3], lo[3], hi[3], true),
                joint_margin(el.q4, current[3], lo[3], hi[3], false),
            ];
            let ms = side(&(el.a_s * s + el.b_s * c + el.c_s), 0);
            let mw = side(&(el.a_w * s + el.b_w * c + el.c_w), 4);
            for (class, (strict, only)) in classes(own).into_iter().enumerate() {
                if (!all && class > 0) || only.elbow.is_some_and(|b| b != e) {
                    continue;
                }
                let mode = usize::from(!strict);
                let best = |m: &[[f64; 2]; 2], pick: Option<usize>| {
                    (0..2)
                        .filter(|&b| pick.is_none_or(|k| k == b))
                        .map(|b| m[b][mode])
                        .fold(f64::NEG_INFINITY, f64::max)
                };
                let v = m4[mode]
                    .min(best(&ms, only.shoulder))
                    .min(best(&mw, only.wrist));
                out[class] = out[class].max(v);
            }
        }
        out
    }

    /// The arm angle and class to solve at when `psi_c` has no tracking solution on the
    /// current branch. First scans the current branch alone in 1° steps both ways over a full
    /// turn; only if it is nowhere feasible, scans all four classes (see [`classes`]) and takes
    /// the first in priority order that is feasible at `psi_c` or somewhere on the scan. For a
    /// scan hit it finds the limit boundary inside the bracket by regula falsi (Illinois
    /// variant) on that class's margin, ending on the feasible side within 1e-12 rad or 1e-12
    /// rad of margin.
    ///
    /// Branches that [`Self::possible`] rules out are not scanned: a target no branch can
    /// reach returns at once.
    pub(super) fn search(
        &self,
        p: &Prepared,
        psi_c: f64,
        current: &Joints,
        own: &Branch,
    ) -> Option<(f64, usize)> {
        let possible = self.possible(p);
        let any = |b: &Branch| {
            (0..2).any(|e| {
                b.elbow.is_none_or(|x| x == e)
                    && (0..2).any(|k| b.shoulder.is_none_or(|x| x == k) && possible[e][0][k])
                    && (0..2).any(|k| b.wrist.is_none_or(|x| x == k) && possible[e][1][k])
            })
        };
        if !any(&Branch::ANY) {
            return None;
        }
        let own_possible = any(own);
        let h = TAU / SCAN_STEPS as f64;
        // first[class]: the scan step at which the class first turned feasible.
        let scan = |all: bool| {
            let mut first: [Option<usize>; 4] = [None; 4];
            for k in 1..=SCAN_STEPS / 2 {
                for dir in SIGNS {
                    let m = self.margins_at(p, psi_c + dir * k as f64 * h, current, own, all);
                    for c in 0..4 {
                        if first[c].is_none() && m[c] >= 0.0 {
                            first[c] = Some(k);
                        }
                    }
                }
                if first[0].is_some() {
                    break;
                }
            }
            first
        };
        let mut first = if own_possible { scan(false) } else { [None; 4] };
        let mut at_c = [f64::NEG_INFINITY; 4];
        if first[0].is_none() {
            at_c = self.margins_at(p, psi_c, current, own, true);
            first = scan(true);
        }
        let class = (0..4).find(|&c| at_c[c] >= 0.0 || first[c].is_some())?;
        if at_c[class] >= 0.0 {
            return Some((psi_c, class));
        }
        let k = first[class]? as f64;
        let all = class > 0;
        let g = |psi: f64| self.margins_at(p, psi, current, own, all)[class];
        let mut found: Option<f64> = None;
        for dir in SIGNS {
            let (a, b) = (psi_c + dir * (k - 1.0) * h, psi_c + dir * k * h);
            let (fa, fb) = (g(a), g(b));
            if fb < 0.0 || fa >= 0.0 {
                continue;
            }
            let good = boundary(&g, a, fa, b, fb);
            if found.is_none_or(|f| (good - psi_c).abs() < (f - psi_c).abs()) {
                found = Some(good);
            }
        }
        found.map(|psi| (psi, class))
    }

    /// `possible[elbow][side][sign]`: whether the elbow can be placed within its limits and the
    /// pitch joint of that side (0: joint 2, 1: joint 6) on that branch sign can meet its limits
    /// at some arm angle ([`pitch_possible`]).
    pub(super) fn possible(&self, p: &Prepared) -> [[[bool; 2]; 2]; 2] {
        let (lo, hi) = (&self.limits.lower, &self.limits.upper);
        let mut out = [[[false; 2]; 2]; 2];
        for (e, el) in p.elbows.iter().enumerate() {
            if joint_margin(el.q4, el.q4, lo[3], hi[3], false) < -LIMIT_TOL {
                continue;
            }
            for (k, &sigma) in SIGNS.iter().enumerate() {
                let (a, b, c) = (el.a_s[(2, 2)], el.b_s[(2, 2)], el.c_s[(2, 2)]);
                out[e][0][k] = pitch_possible(a, b, c, lo[1], hi[1], sigma);
                let (a, b, c) = (el.a_w[(2, 2)], el.b_w[(2, 2)], el.c_w[(2, 2)]);
                out[e][1][k] = pitch_possible(a, b, c, lo[5], hi[5], sigma);
            }
        }
        out
    }
}
