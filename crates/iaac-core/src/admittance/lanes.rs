//! The cascade on N independent axes at once, each signal a lane of an `[f64; N]` (structure of
//! arrays): the six axes of [`super::IntegralAdmittance`] and the parameter points a sweep runs
//! side by side ([`crate::sweep`]).
//!
//! Every lane does exactly the arithmetic of [`Cascade`]'s step, in the same order, so a lane's
//! output is bit for bit that of a lone [`Cascade`] with the same parameters and inputs. What the
//! layout buys: the N recurrences are independent, so the loops over the lanes compile to packed
//! SIMD operations (the compiler auto-vectorizes fixed-width arrays on any target; no `unsafe`,
//! no target-specific code), and N samples' dependency chains overlap instead of running one
//! after another. [`CascadeLanes::filter`] keeps the state in locals across a whole record, so
//! the recurrences stay in registers instead of going through memory every sample.
//!
//! The per-sample path is [`CascadeLanes::step`]; everything else (new parameters, continuing
//! from a limited output, the telemetry getters) takes a lane out as a [`Cascade`], runs the
//! scalar code and puts it back, so those paths are the scalar ones by construction.

// A lane's index runs over several arrays at once: index loops are the clear form here.
#![allow(clippy::needless_range_loop)]

use super::cascade::{Cascade, saturate};
use super::section::Section;
use crate::AxisLaw;

/// The lanes' constants, from their parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Constants<const N: usize> {
    /// (T/2)·ki per lane.
    h_ki: [f64; N],
    /// u_max per lane, +∞ where there is none.
    bound: [f64; N],
    /// Whether a lane has a bound.
    limited: [bool; N],
    /// The admittance section's constants (see [`Section`]).
    a_p: [f64; N],
    g_u: [f64; N],
    g_x: [f64; N],
}

/// The lanes' state between two samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct State<const N: usize> {
    /// The integral z(n−1).
    z: [f64; N],
    /// (T/2)·ki·ef(n−1).
    half_prev: [f64; N],
    /// The last (saturated) input u(n−1).
    u: [f64; N],
    /// Whether u_max was active in the last sample.
    saturated: [bool; N],
    /// The section's states x(n−1), p(n−1) = (T/2)·ẋ(n−1) and u(n−1) as it saw it.
    x: [f64; N],
    p: [f64; N],
    u_prev: [f64; N],
}

impl<const N: usize> State<N> {
    const REST: Self = Self {
        z: [0.0; N],
        half_prev: [0.0; N],
        u: [0.0; N],
        saturated: [false; N],
        x: [0.0; N],
        p: [0.0; N],
        u_prev: [0.0; N],
    };
}

/// N cascades in lanes. Built from N [`Cascade`]s ([`CascadeLanes::from_axes`]).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct CascadeLanes<const N: usize> {
    /// The lanes' cascades as last put back, held at rest: their parameters are current, their
    /// states are in `state`.
    axes: [Cascade; N],
    constants: Constants<N>,
    state: State<N>,
}

impl<const N: usize> CascadeLanes<N> {
    /// The lanes of `axes`, states included.
    pub(crate) fn from_axes(axes: [Cascade; N]) -> Self {
        let mut lanes = Self {
            constants: Constants {
                h_ki: [0.0; N],
                bound: [0.0; N],
                limited: [false; N],
                a_p: [0.0; N],
                g_u: [0.0; N],
                g_x: [0.0; N],
            },
            state: State::REST,
            axes,
        };
        for i in 0..N {
            let c = lanes.axes[i].clone();
            lanes.put(i, c);
        }
        lanes
    }

    /// Lane `i` as a lone cascade, its state the live one.
    pub(crate) fn get(&self, i: usize) -> Cascade {
        let s = &self.state;
        let mut c = self.axes[i].clone();
        c.z = s.z[i];
        c.half_prev = s.half_prev[i];
        c.u = s.u[i];
        c.saturated = s.saturated[i];
        c.section.x = s.x[i];
        c.section.p = s.p[i];
        c.section.u_prev = s.u_prev[i];
        c
    }

    /// Makes lane `i` the cascade `c`: parameters, constants and state.
    pub(crate) fn put(&mut self, i: usize, c: Cascade) {
        let k = &mut self.constants;
        k.h_ki[i] = c.h_ki;
        k.bound[i] = c.bound;
        k.limited[i] = c.limited;
        let Section {
            a_p,
            g_u,
            g_x,
            x,
            p,
            u_prev,
            ..
        } = c.section;
        (k.a_p[i], k.g_u[i], k.g_x[i]) = (a_p, g_u, g_x);
        let s = &mut self.state;
        (s.x[i], s.p[i], s.u_prev[i]) = (x, p, u_prev);
        s.z[i] = c.z;
        s.half_prev[i] = c.half_prev;
        s.u[i] = c.u;
        s.saturated[i] = c.saturated;
        let mut at_rest = c;
        AxisLaw::reset(&mut at_rest);
        self.axes[i] = at_rest;
    }

    /// Runs `f` on lane `i` as a lone cascade and keeps what it left.
    pub(crate) fn with<R>(&mut self, i: usize, f: impl FnOnce(&mut Cascade) -> R) -> R {
        let mut c = self.get(i);
        let r = f(&mut c);
        self.put(i, c);
        r
    }

    /// All lanes back to rest.
    pub(crate) fn reset(&mut self) {
        self.state = State::REST;
    }

    /// One sample on every lane: ex(n) from ef(n), as [`Cascade`]'s `AxisLaw::step` on each.
    #[inline(always)]
    pub(crate) fn step(&mut self, ef: &[f64; N]) -> [f64; N] {
        step(&self.constants, &mut self.state, ef)
    }

    /// [`CascadeLanes::step`] on every row (ef, ex) in turn, writing ex.
    #[inline]
    pub(crate) fn filter<'a>(
        &mut self,
        rows: impl Iterator<Item = (&'a [f64; N], &'a mut [f64; N])>,
    ) {
        let k = self.constants;
        let mut s = self.state;
        for (e, x) in rows {
            *x = step(&k, &mut s, e);
        }
        self.state = s;
    }
}

/// One sample of the cascade (eq. (14) realized as in [`Cascade`]) on every lane.
#[inline(always)]
fn step<const N: usize>(k: &Constants<N>, s: &mut State<N>, ef: &[f64; N]) -> [f64; N] {
    // Stage 1 and the trial of stage 2 on every lane: z(n) = z(n−1) + T/2 (ki ef(n) +
    // ki ef(n−1)), u = ef + z (see `Cascade`).
    let z_old = s.z;
    let mut inside = [0u64; N];
    for i in 0..N {
        let half = k.h_ki[i] * ef[i];
        let z = z_old[i] + (half + s.half_prev[i]);
        let u = ef[i] + z;
        (s.half_prev[i], s.z[i], s.u[i]) = (half, z, u);
        // Inside the bound: |u| ≤ u_max and |z| ≤ u_max, tested as max(|u|, |z|) ≤ u_max with
        // a max that keeps the NaN of |z| (a select, one packed max), as a mask of all ones.
        // That is the scalar test on a bounded lane: there u = ef + z is NaN only when z is
        // (ef NaN makes z NaN) or when ef and z are infinities of opposite signs (|z| = ∞ is
        // then outside). A lane without a bound (+∞) may go either way: the per-lane path
        // below does for it what this path does.
        let (au, az) = (u.abs(), z.abs());
        inside[i] = u64::from((if au > az { au } else { az }) <= k.bound[i]).wrapping_neg();
    }
    if inside.iter().fold(u64::MAX, |a, &m| a & m) == u64::MAX {
        // The usual case: the linear law on every lane, no branch per lane.
        s.saturated = [false; N];
    } else {
        // By value, so the state is not borrowed here and can stay in registers in a loop.
        (s.z, s.u, s.saturated) = limit(k, *ef, z_old, s.z, s.u);
    }
    // Stage 3, the section on every lane (`Section::step`): p(n) = a_p p(n−1) + g_u (u(n) +
    // u(n−1)) − g_x x(n−1), x(n) = x(n−1) + (p(n−1) + p(n)).
    let mut ex = [0.0; N];
    for i in 0..N {
        let (p, x, u) = (s.p[i], s.x[i], s.u[i]);
        let p_new = k.a_p[i] * p + k.g_u[i] * (u + s.u_prev[i]) - k.g_x[i] * x;
        ex[i] = x + (p + p_new);
        s.p[i] = p_new;
        s.u_prev[i] = u;
    }
    s.x = ex;
    ex
}

/// Stage 2 lane by lane, for a sample where some lane left its bound (or saw NaN): the
/// integral, the input and the saturation flags.
#[cold]
#[inline(never)]
#[allow(clippy::type_complexity)]
fn limit<const N: usize>(
    k: &Constants<N>,
    ef: [f64; N],
    z_old: [f64; N],
    z_try: [f64; N],
    u_try: [f64; N],
) -> ([f64; N], [f64; N], [bool; N]) {
    let (mut z, mut u, mut saturated) = (z_try, u_try, [false; N]);
    for i in 0..N {
        let b = k.bound[i];
        // A lane without a bound is never saturated; one inside its bound keeps the trial.
        if k.limited[i] && !(u_try[i].abs() <= b && z_try[i].abs() <= b) {
            (z[i], u[i], saturated[i]) = saturate(ef[i], z_old[i], z_try[i], u_try[i], b);
        }
    }
    (z, u, saturated)
}
