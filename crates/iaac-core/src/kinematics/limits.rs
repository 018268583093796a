//! Joint limits, and placing an angle (known modulo 2π) within them.

use core::f64::consts::TAU;

use super::Joints;
use crate::Result;
use crate::error::{Error, finite, positive};

/// Slack on the joint limits for rounding: a solution this close outside is clamped in.
pub(super) const LIMIT_TOL: f64 = 1e-10;

const LOWER_NAMES: [&str; 7] = [
    "lower[0]", "lower[1]", "lower[2]", "lower[3]", "lower[4]", "lower[5]", "lower[6]",
];
const UPPER_NAMES: [&str; 7] = [
    "upper[0]", "upper[1]", "upper[2]", "upper[3]", "upper[4]", "upper[5]", "upper[6]",
];
const HALF_NAMES: [&str; 7] = [
    "half_range[0]",
    "half_range[1]",
    "half_range[2]",
    "half_range[3]",
    "half_range[4]",
    "half_range[5]",
    "half_range[6]",
];

/// Lower and upper joint limits in radians.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    pub(super) lower: Joints,
    pub(super) upper: Joints,
}

impl JointLimits {
    /// Default half ranges, degrees: ±170, ±120, ±170, ±120, ±170, ±120, ±175.
    pub const PAPER_HALF_RANGE_DEG: [f64; 7] = [170.0, 120.0, 170.0, 120.0, 170.0, 120.0, 175.0];

    /// Limits `lower[i] < upper[i]`, each finite and within −2π…2π (a joint may turn more than
    /// a full revolution in total, up to two).
    pub fn new(lower: Joints, upper: Joints) -> Result<Self> {
        for i in 0..7 {
            let lo = finite(LOWER_NAMES[i], lower[i])?;
            let hi = finite(UPPER_NAMES[i], upper[i])?;
            for (name, v) in [(LOWER_NAMES[i], lo), (UPPER_NAMES[i], hi)] {
                if v.abs() > TAU {
                    return Err(Error::OutOfRange {
                        parameter: name,
                        value: v,
                        allowed: "-2π <= value <= 2π rad",
                    });
                }
            }
            if hi <= lo {
                return Err(Error::Conflict {
                    parameter: UPPER_NAMES[i],
                    other: LOWER_NAMES[i],
                    reason: "the upper limit must exceed the lower limit",
                });
            }
        }
        Ok(Self { lower, upper })
    }

    /// Symmetric limits ±`half_range[i]`, each in 0 < h ≤ 2π rad.
    pub fn symmetric(half_range: Joints) -> Result<Self> {
        for i in 0..7 {
            let h = positive(HALF_NAMES[i], half_range[i])?;
            if h > TAU {
                return Err(Error::OutOfRange {
                    parameter: HALF_NAMES[i],
                    value: h,
                    allowed: "0 < value <= 2π rad",
                });
            }
        }
        Self::new(-half_range, half_range)
    }

    /// Lower limits, rad.
    pub fn lower(&self) -> &Joints {
        &self.lower
    }

    /// Upper limits, rad.
    pub fn upper(&self) -> &Joints {
        &self.upper
    }

    /// Whether every joint of `q` is within its limits (inclusive).
    pub fn contains(&self, q: &Joints) -> bool {
        (0..7).all(|i| q[i] >= self.lower[i] && q[i] <= self.upper[i])
    }

    /// `q` with every joint clamped into its limits.
    pub fn clamp(&self, q: &Joints) -> Joints {
        Joints::from_fn(|i, _| q[i].clamp(self.lower[i], self.upper[i]))
    }
}

impl Default for JointLimits {
    /// The documented paper arm: ±170°, ±120°, ±170°, ±120°, ±170°, ±120°, ±175°.
    fn default() -> Self {
        Self::symmetric(Joints::from_fn(|i, _| {
            Self::PAPER_HALF_RANGE_DEG[i].to_radians()
        }))
        .expect("the paper limits are valid")
    }
}

/// Places `raw` (an angle modulo 2π) in `lo..=hi`: the representative nearest `current`. With
/// `strict`, only the representative nearest `current` overall is allowed (no wrapping round);
/// otherwise any representative within the limits. Values within `LIMIT_TOL` outside are
/// clamped in.
#[inline]
pub(super) fn place(raw: f64, current: f64, lo: f64, hi: f64, strict: bool) -> Option<f64> {
    let near = raw + TAU * ((current - raw) / TAU).round();
    if near >= lo - LIMIT_TOL && near <= hi + LIMIT_TOL {
        return Some(near.clamp(lo, hi));
    }
    if strict {
        return None;
    }
    let mut best: Option<f64> = None;
    for k in [-2.0, -1.0, 1.0, 2.0] {
        let v = near + k * TAU;
        if v >= lo - LIMIT_TOL
            && v <= hi + LIMIT_TOL
            && best.is_none_or(|b| (v - current).abs() < (b - current).abs())
        {
            best = Some(v.clamp(lo, hi));
        }
    }
    best
}

/// Signed distance (rad) of `raw`, placed as [`place`] would, inside `lo..=hi`; negative
/// outside. Without `strict`, the best representative within two turns.
#[inline]
pub(super) fn joint_margin(raw: f64, current: f64, lo: f64, hi: f64, strict: bool) -> f64 {
    let near = raw + TAU * ((current - raw) / TAU).round();
    let m = |v: f64| (v - lo).min(hi - v);
    if strict {
        m(near)
    } else {
        [-2.0, -1.0, 0.0, 1.0, 2.0]
            .iter()
            .map(|k| m(near + k * TAU))
            .fold(f64::NEG_INFINITY, f64::max)
    }
}
