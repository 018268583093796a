//! Batch runs for gain sweeps: many parameter sets through one scenario template, each reduced
//! to a handful of metrics without leaving Rust.
//!
//! A sweep point ([`Point`]) is one set of gains (m, b, k, ki, u_max), one control period, one
//! environment (ke, noise, surface amplitude and frequency), one filter cutoff and one seed. The
//! [`Template`] holds what every point shares: the run length, the force target, when the surface
//! starts to move, the initial gap, the contact kind and the filter kind. [`run_batch`] runs the
//! section 4 loop ([`crate::sim::simulate_into`], one trace reused across the batch) with the
//! cascade IAAC law and returns one [`Metrics`] per point.
//!
//! The scenario of one point, t = nT:
//!
//! ```text
//! fd(t) = force (a step at 0, or a quintic rise over [0, load_time])
//! xe(t) = 0 for t < surface_start, then A·sin(2π f (t − surface_start))   (paper Fig. 7a)
//! xd(t) = gap (> 0: the nominal path, and the tool at rest, gap metres off the surface)
//! ```
//!
//! Phase windows (sample ranges of the run):
//!
//! - **step** `[0, surface_start)`: the force step response. Rise time, overshoot, settling time
//!   and peak force follow `control.step_info` of python-control on the true contact force f
//!   sampled at t = nT with final value `force` (10–90 % rise from the first sample at or above
//!   10 % to the first at or above 90 %; overshoot 100·(max f − force)/force, 0 when below;
//!   settling: the time of the first sample after the last one outside the 2 % band). The
//!   steady-state error is relative, 1 − mean(f)/force over the last tenth of the window, as
//!   `iaac.analysis.StepMetrics` defines it (1 − dcgain).
//! - **hold** `[hold_start, surface_start)`: the flat surface once settled; error band max |f − fd|
//!   and RMS(f − fd).
//! - **track** `[surface_start, end)`: the moving surface; error band max |f − fd| and RMS.
//!
//! The bands use the true force error f − fd, not the filtered measured ef the law sees: the
//! measurement noise would otherwise set the band, and the surface feels f.
//!
//! A run **diverged** when any sample is non-finite or the largest |f − fd| over its last tenth
//! exceeds `divergence_force`. With unilateral contact an unstable loop cannot grow without
//! bound — it bounces off the surface into a limit cycle — so divergence is judged by the size
//! of the error left at the end, not by overflow.

use crate::admittance::{AxisParams, Cascade, CascadeLanes};
use crate::environment::Contact;
use crate::error::{Error, finite, non_negative, positive};
use crate::filter::{FirLowPass, Window};
use crate::profile::Profile;
use crate::sim::lanes::{LaneTrace, References, lane_compatible, simulate_lanes};
use crate::sim::{FilterSpec, Scenario, Trace, simulate_into};

/// The force filter kind shared by a sweep; the cutoff is per point ([`Point::filter_cutoff_hz`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FilterKind {
    /// No filter.
    None,
    /// A first-order low-pass at the point's cutoff.
    FirstOrder,
    /// A windowed-sinc FIR low-pass of `taps` taps at the point's cutoff, designed at 1/dt.
    Fir {
        /// Number of taps, ≥ 3.
        taps: usize,
        /// The window.
        window: Window,
    },
}

/// What every point of a sweep shares.
#[derive(Debug, Clone, PartialEq)]
pub struct Template {
    /// The run length, s (> 0).
    pub duration: f64,
    /// The force target, N (> 0, compression).
    pub force: f64,
    /// 0 for a force step at t = 0, else the duration of a quintic rise from 0, s (≥ 0).
    pub load_time: f64,
    /// Start of the hold window, s (in [0, surface_start)).
    pub hold_start: f64,
    /// When the surface starts to move, s; the end of the step and hold windows (in (0, duration]).
    pub surface_start: f64,
    /// Initial free-space distance from the surface, m (≥ 0; 0 starts in contact at zero force).
    pub gap: f64,
    /// Unilateral (a real surface) or bilateral (the paper's linear spring).
    pub contact: Contact,
    /// The filter kind.
    pub filter: FilterKind,
    /// The largest |f − fd| over the last tenth of the run that still counts as not diverged, N
    /// (> 0).
    pub divergence_force: f64,
    /// The settling band as a fraction of the target (python-control's 2 % is 0.02), in (0, 1).
    pub settling_threshold: f64,
    /// A task profile's scenario: fd(t), replacing the step (or quintic rise) to `force`.
    pub fd: Option<Profile>,
    /// A task profile's scenario: xd(t), replacing the constant `gap`.
    pub xd: Option<Profile>,
    /// A task profile's scenario: the surface xe(t), replacing the still-then-sinusoid surface
    /// (the points' surface amplitude and frequency are then unused).
    pub surface: Option<Profile>,
    /// Ends of the task's phases, s (increasing, in (0, duration]): phase i spans
    /// [end(i − 1), end(i)), the first from 0; each gets its error band ([`Metrics::phases`]).
    pub phase_ends: Vec<f64>,
}

impl Template {
    /// The paper's section 4 scenario (Fig. 7): 30 s, a 10 N step, the surface still for 10 s and
    /// then moving, hold window from 5 s, in contact at the start, unilateral, a first-order
    /// low-pass (a 31-tap FIR's 15-sample delay destabilizes the paper's m = 1, b = 300 at
    /// ke = 27 000 N/m); divergence above 5 N of error at the end; 2 % settling band.
    pub fn section4() -> Self {
        Self {
            duration: 30.0,
            force: 10.0,
            load_time: 0.0,
            hold_start: 5.0,
            surface_start: 10.0,
            gap: 0.0,
            contact: Contact::Unilateral,
            filter: FilterKind::FirstOrder,
            divergence_force: 5.0,
            settling_threshold: 0.02,
            fd: None,
            xd: None,
            surface: None,
            phase_ends: Vec::new(),
        }
    }

    /// Checks every field; the error names the field.
    pub fn validate(&self) -> crate::Result<()> {
        let duration = positive("duration", self.duration)?;
        positive("force", self.force)?;
        non_negative("load_time", self.load_time)?;
        non_negative("gap", self.gap)?;
        positive("divergence_force", self.divergence_force)?;
        let s = positive("surface_start", self.surface_start)?;
        if s > duration {
            return Err(Error::Conflict {
                parameter: "surface_start",
                other: "duration",
                reason: "the surface must start to move within the run",
            });
        }
        let h = non_negative("hold_start", self.hold_start)?;
        if h >= s {
            return Err(Error::Conflict {
                parameter: "hold_start",
                other: "surface_start",
                reason: "the hold window must end after it starts",
            });
        }
        let thr = finite("settling_threshold", self.settling_threshold)?;
        if !(thr > 0.0 && thr < 1.0) {
            return Err(Error::OutOfRange {
                parameter: "settling_threshold",
                value: thr,
                allowed: "between 0 and 1, exclusive",
            });
        }
        let mut previous = 0.0;
        for &end in &self.phase_ends {
            let end = finite("phase_ends", end)?;
            if !(end > previous && end <= duration) {
                return Err(Error::OutOfRange {
                    parameter: "phase_ends",
                    value: end,
                    allowed: "increasing times in (0, duration]",
                });
            }
            previous = end;
        }
        if let FilterKind::Fir { taps, .. } = self.filter
            && taps < 3
        {
            return Err(Error::OutOfRange {
                parameter: "taps",
                value: taps as f64,
                allowed: "an integer >= 3",
            });
        }
        Ok(())
    }
}

/// One parameter set of a sweep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Point {
    /// Virtual mass, > 0.
    pub m: f64,
    /// Virtual damping, ≥ 0.
    pub b: f64,
    /// Virtual stiffness, ≥ 0.
    pub k: f64,
    /// Integral gain, ≥ 0.
    pub ki: f64,
    /// Saturation bound of u (eq. (10)), > 0, or `None`.
    pub u_max: Option<f64>,
    /// Control period T, s, > 0.
    pub dt: f64,
    /// Environment stiffness, N/m, ≥ 0.
    pub ke: f64,
    /// Half-width of the uniform measurement noise, N, ≥ 0.
    pub noise: f64,
    /// Amplitude of the surface motion after `surface_start`, m.
    pub surface_amplitude: f64,
    /// Frequency of the surface motion, Hz, ≥ 0.
    pub surface_frequency: f64,
    /// Filter cutoff, Hz (ignored with [`FilterKind::None`]).
    pub filter_cutoff_hz: f64,
    /// Seed of the measurement noise.
    pub seed: u64,
}

/// The metrics of one run (see the module documentation for the definitions). Times in s from
/// the start of the run, forces in N; NaN where a metric does not exist (for example no rise
/// time when the force never reaches 90 % of the target).
#[derive(Debug, Clone, PartialEq)]
pub struct Metrics {
    /// 10–90 % rise time of f in the step window.
    pub rise_time: f64,
    /// Overshoot of f above the target in the step window, percent.
    pub overshoot: f64,
    /// 2 % settling time in the step window.
    pub settling_time: f64,
    /// 1 − mean(f)/force over the last tenth of the step window.
    pub steady_state_error: f64,
    /// Largest f in the step window (the impact peak when starting with a gap).
    pub peak_force: f64,
    /// Time of the first sample with f > 0 (NaN: never touched).
    pub contact_time: f64,
    /// max |f − fd| in the hold window.
    pub hold_max_error: f64,
    /// RMS(f − fd) in the hold window.
    pub hold_rms_error: f64,
    /// max |f − fd| in the track window (NaN when it is empty).
    pub track_max_error: f64,
    /// RMS(f − fd) in the track window (NaN when it is empty).
    pub track_rms_error: f64,
    /// max |f − fd| over the last tenth of the run.
    pub final_max_error: f64,
    /// Non-finite samples, or `final_max_error` above the template's `divergence_force`.
    pub diverged: bool,
    /// max |f − fd| and RMS(f − fd) in each phase of [`Template::phase_ends`] (NaN, NaN for a
    /// phase shorter than a sample).
    pub phases: Vec<(f64, f64)>,
}

/// Builds the scenario of one point.
///
/// # Errors
/// An invalid template or point value, named (for example a cutoff at or above 1/(2 dt)).
pub fn scenario(
    template: &Template,
    point: &Point,
    fir: Option<&FirLowPass>,
) -> crate::Result<Scenario> {
    template.validate()?;
    let fd = match &template.fd {
        Some(p) => p.clone(),
        None if template.load_time > 0.0 => {
            Profile::quintic(0.0, template.load_time, 0.0, template.force)?
        }
        None => Profile::constant(template.force)?,
    };
    let surface = match &template.surface {
        Some(p) => p.clone(),
        None => still_then_sinusoid(template, point)?,
    };
    let xd = match &template.xd {
        Some(p) => p.clone(),
        None => Profile::constant(template.gap)?,
    };
    let dt = positive("dt", point.dt)?;
    let filter = match template.filter {
        FilterKind::None => FilterSpec::None,
        FilterKind::FirstOrder => FilterSpec::FirstOrder {
            cutoff_hz: point.filter_cutoff_hz,
        },
        FilterKind::Fir { taps, window } => FilterSpec::Fir(match fir {
            Some(d) => d.clone(),
            None => FirLowPass::design(point.filter_cutoff_hz, 1.0 / dt, taps, window)?,
        }),
    };
    Scenario::builder()
        .dt(dt)
        .duration(template.duration)
        .ke(point.ke)
        .contact(template.contact)
        .surface(surface)
        .desired_force(fd)
        .noise(point.noise, point.seed)
        .filter(filter)
        .desired_position(xd)
        .build()
}

/// The section 4 surface (paper Fig. 7a): still until `surface_start`, then the point's sinusoid.
fn still_then_sinusoid(template: &Template, point: &Point) -> crate::Result<Profile> {
    Profile::piecewise([
        (0.0, Profile::constant(0.0)?),
        (
            template.surface_start,
            Profile::sinusoid(
                0.0,
                finite("surface_amplitude", point.surface_amplitude)?,
                non_negative("surface_frequency", point.surface_frequency)?,
                0.0,
            )?,
        ),
    ])
}

/// The law of one point: the cascade realization of IAAC (saturating when `u_max` is set).
///
/// # Errors
/// An invalid gain, named.
pub fn law(point: &Point) -> crate::Result<Cascade> {
    let mut p = AxisParams::new(point.m, point.b, point.k, point.ki)?;
    if let Some(u) = point.u_max {
        p = p.with_u_max(u)?;
    }
    Cascade::new(p, point.dt)
}

/// Runs one point into `trace` (reused) and reduces it to its metrics.
///
/// # Errors
/// As [`scenario`] and [`law`].
pub fn run_point(
    template: &Template,
    point: &Point,
    fir: Option<&FirLowPass>,
    trace: &mut Trace,
) -> crate::Result<Metrics> {
    let scenario = scenario(template, point, fir)?;
    let mut law = law(point)?;
    simulate_into(&mut law, &scenario, trace);
    Ok(metrics(template, trace))
}

/// How many points [`run_batch`] simulates side by side, one per lane.
pub const LANES: usize = 8;

/// Runs every point of a batch through `template`; one result per point, in order (a point with
/// an invalid value gives its error and does not stop the batch).
///
/// Points whose scenarios share their clock and references (the same dt, and with the template's
/// surface, the same surface amplitude and frequency) and a filter that is none or first-order
/// run [`LANES`] at a time in lanes ([`crate::sim::lanes`]): each point's metrics are exactly
/// those of [`run_point`] (the same arithmetic on every lane, bit for bit). Any other point (a
/// FIR, or one with no partner) runs alone through [`run_point`]: one trace is allocated for
/// those and FIR designs are kept per (dt, cutoff), so a batch of one period and cutoff designs
/// its filter once.
pub fn run_batch(template: &Template, points: &[Point]) -> Vec<crate::Result<Metrics>> {
    let mut results: Vec<Option<crate::Result<Metrics>>> = points.iter().map(|_| None).collect();
    if !matches!(template.filter, FilterKind::Fir { .. }) {
        run_lanes(template, points, &mut results);
    }
    let mut alone: Vec<usize> = Vec::new();
    for (i, r) in results.iter().enumerate() {
        if r.is_none() {
            alone.push(i);
        }
    }
    let alone_points: Vec<Point> = alone.iter().map(|&i| points[i]).collect();
    for (i, r) in alone.into_iter().zip(run_alone(template, &alone_points)) {
        results[i] = Some(r);
    }
    results
        .into_iter()
        .map(|r| r.expect("every point was run"))
        .collect()
}

/// The points that can share lanes, [`LANES`] at a time, into `results`; the others are left
/// `None` (an invalid point, one of a FIR template, the last ones of a group short of a full
/// set of lanes).
fn run_lanes(
    template: &Template,
    points: &[Point],
    results: &mut [Option<crate::Result<Metrics>>],
) {
    // Groups of points whose scenarios are lane-compatible with the group's first.
    let mut groups: Vec<Vec<(usize, Scenario, Cascade)>> = Vec::new();
    let mut run = LaneRun::default();
    for (i, p) in points.iter().enumerate() {
        let (Ok(s), Ok(c)) = (scenario(template, p, None), law(p)) else {
            continue;
        };
        let g = match groups.iter().position(|g| lane_compatible(&g[0].1, &s)) {
            Some(g) => g,
            None => {
                groups.push(Vec::with_capacity(LANES));
                groups.len() - 1
            }
        };
        groups[g].push((i, s, c));
        if groups[g].len() == LANES {
            let group = groups.swap_remove(g);
            run_group(template, group, &mut run, results);
        }
    }
    // A group of two or more: padded with copies of its last point, whose results are dropped.
    for group in groups.into_iter().filter(|g| g.len() >= 2) {
        run_group(template, group, &mut run, results);
    }
}

/// What the lane runs of a batch reuse: the arrays, and the last references sampled with the
/// scenario they were sampled for.
#[derive(Default)]
struct LaneRun {
    trace: LaneTrace<LANES>,
    refs: References,
    refs_of: Option<Scenario>,
}

/// One lane run of up to [`LANES`] compatible points (padded to [`LANES`] with the last).
fn run_group(
    template: &Template,
    mut group: Vec<(usize, Scenario, Cascade)>,
    run: &mut LaneRun,
    results: &mut [Option<crate::Result<Metrics>>],
) {
    let used = group.len();
    while group.len() < LANES {
        let last = group[used - 1].clone();
        group.push(last);
    }
    let mut law = CascadeLanes::from_axes(core::array::from_fn(|l| group[l].2.clone()));
    let scenarios: [&Scenario; LANES] = core::array::from_fn(|l| &group[l].1);
    if !run
        .refs_of
        .as_ref()
        .is_some_and(|s| lane_compatible(s, scenarios[0]))
    {
        run.refs.sample(scenarios[0]);
        run.refs_of = Some(scenarios[0].clone());
    }
    let (trace, refs) = (&mut run.trace, &run.refs);
    simulate_lanes(&mut law, scenarios, refs, trace);
    for (l, (i, _, _)) in group.iter().take(used).enumerate() {
        results[*i] = Some(Ok(metrics_of(
            template,
            &refs.t,
            &trace.f[l],
            &refs.fd,
            &trace.ex[l],
        )));
    }
}

/// Runs each point alone through [`run_point`], in order (one trace, FIR designs kept).
fn run_alone(template: &Template, points: &[Point]) -> Vec<crate::Result<Metrics>> {
    let mut trace = Trace::default();
    let mut designs: Vec<(u64, u64, FirLowPass)> = Vec::new();
    points
        .iter()
        .map(|p| {
            let fir = match template.filter {
                FilterKind::Fir { taps, window } => {
                    let key = (p.dt.to_bits(), p.filter_cutoff_hz.to_bits());
                    match designs.iter().position(|(a, b, _)| (*a, *b) == key) {
                        Some(i) => Some(&designs[i].2),
                        None => {
                            let dt = positive("dt", p.dt)?;
                            let d = FirLowPass::design(p.filter_cutoff_hz, 1.0 / dt, taps, window)?;
                            designs.push((key.0, key.1, d));
                            designs.last().map(|(_, _, d)| d)
                        }
                    }
                }
                _ => None,
            };
            run_point(template, p, fir, &mut trace)
        })
        .collect()
}

/// Index of the first sample at or after time `t` (samples at nT).
fn index_at(t: f64, dt: f64, n: usize) -> usize {
    // A small tolerance so that a boundary that is a multiple of dt lands on its sample.
    let i = (t / dt - 1e-9).ceil().max(0.0);
    (i as usize).min(n)
}

/// max |e| and RMS(e) of f − fd over `range` (NaN, NaN when empty).
fn band(f: &[f64], fd: &[f64]) -> (f64, f64) {
    if f.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let (mut max, mut sq) = (0.0_f64, 0.0);
    for (&a, &b) in f.iter().zip(fd) {
        let e = a - b;
        // NaN propagates through the comparison below only if we let it: keep it visible.
        max = if e.abs() > max || e.is_nan() {
            e.abs()
        } else {
            max
        };
        sq += e * e;
    }
    (max, (sq / f.len() as f64).sqrt())
}

/// The metrics of a finished trace of `template`.
pub fn metrics(template: &Template, trace: &Trace) -> Metrics {
    metrics_of(template, &trace.t, &trace.f, &trace.fd, &trace.ex)
}

/// The metrics from the arrays they read: the times, f, fd and ex of a run (of one length).
fn metrics_of(template: &Template, times: &[f64], f: &[f64], fd: &[f64], ex: &[f64]) -> Metrics {
    let n = times.len();
    let dt = if n > 1 {
        times[1] - times[0]
    } else {
        template.duration
    };
    let target = template.force;
    let step_end = index_at(template.surface_start, dt, n).max(1);
    let hold_start = index_at(template.hold_start, dt, n).min(step_end - 1);
    let y = &f[..step_end];
    let t = &times[..step_end];

    // python-control step_info, with final value `target` > 0 (so sgnInf = +1), in one pass:
    // first sample at or above 10 % and 90 %, last sample outside the settling band, peak.
    let thr = template.settling_threshold;
    let (lo_level, hi_level) = (0.1 * target, 0.9 * target);
    let (mut lo, mut hi, mut last_out) = (None, None, None);
    let mut peak_force = f64::NEG_INFINITY;
    for (i, &v) in y.iter().enumerate() {
        if lo.is_none() && v - lo_level >= 0.0 {
            lo = Some(i);
        }
        if hi.is_none() && v - hi_level >= 0.0 {
            hi = Some(i);
        }
        // A NaN sample counts as outside the band (numpy's comparison would call it inside;
        // a run with NaN is diverged and its settling time meaningless).
        let inside = (v / target - 1.0).abs() < thr;
        if !inside {
            last_out = Some(i);
        }
        peak_force = peak_force.max(v);
    }
    let rise_time = match (lo, hi) {
        (Some(lo), Some(hi)) => t[hi] - t[lo],
        _ => f64::NAN,
    };
    let settling_time = match last_out {
        None => t[0],
        Some(i) if i + 1 < y.len() => t[i + 1],
        Some(_) => f64::NAN,
    };
    let overshoot = if peak_force > target {
        100.0 * (peak_force - target) / target
    } else {
        0.0
    };
    let tail = (step_end / 10).max(1);
    let mean_tail = y[step_end - tail..].iter().sum::<f64>() / tail as f64;
    let steady_state_error = 1.0 - mean_tail / target;
    let contact_time = f
        .iter()
        .position(|&v| v > 0.0)
        .map_or(f64::NAN, |i| times[i]);

    let (hold_max_error, hold_rms_error) =
        band(&f[hold_start..step_end], &fd[hold_start..step_end]);
    let (track_max_error, track_rms_error) = band(&f[step_end..], &fd[step_end..]);
    let last = n - (n / 10).max(1);
    let (final_max_error, _) = band(&f[last..], &fd[last..]);
    let finite_run = f.iter().chain(ex).all(|v| v.is_finite());
    let within = final_max_error <= template.divergence_force; // false for NaN
    let diverged = !finite_run || !within;
    let mut phase_start = 0;
    let phases = template
        .phase_ends
        .iter()
        .map(|&end| {
            let stop = index_at(end, dt, n).max(phase_start);
            let b = band(&f[phase_start..stop], &fd[phase_start..stop]);
            phase_start = stop;
            b
        })
        .collect();
    Metrics {
        rise_time,
        overshoot,
        settling_time,
        steady_state_error,
        peak_force,
        contact_time,
        hold_max_error,
        hold_rms_error,
        track_max_error,
        track_rms_error,
        final_max_error,
        diverged,
        phases,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point() -> Point {
        Point {
            m: 1.0,
            b: 300.0,
            k: 0.0,
            ki: 20.0,
            u_max: None,
            dt: 1e-3,
            ke: 27_000.0,
            noise: 0.2,
            surface_amplitude: 0.01,
            surface_frequency: 0.2,
            filter_cutoff_hz: 30.0,
            seed: 7,
        }
    }

    fn step_template() -> Template {
        Template {
            duration: 4.0,
            surface_start: 4.0,
            hold_start: 2.0,
            filter: FilterKind::None,
            contact: Contact::Bilateral,
            ..Template::section4()
        }
    }

    #[test]
    fn section4_paper_gains_track_as_predicted() {
        // docs/design.md §1: the force error on a slow sinusoidal surface is about A·b·ω²/ki
        // = 0.01 · 300 · (0.4π)² / 20 = 0.237 N for the paper's IAAC gains. The last tenth of
        // the run is the steady sinusoid (the start at 10 s is a jump in surface velocity, whose
        // transient b·A·ω ≈ 3.8 N sets the track window's maximum).
        let mut p = point();
        p.noise = 0.0;
        let t = Template {
            filter: FilterKind::None,
            ..Template::section4()
        };
        let m = run_batch(&t, &[p])[0].clone().unwrap();
        assert!(!m.diverged);
        let predicted = 0.01 * 300.0 * (0.4 * core::f64::consts::PI).powi(2) / 20.0;
        assert!(
            (m.final_max_error - predicted).abs() < 0.1 * predicted,
            "{m:?}"
        );
        assert!(m.track_max_error > 3.0 && m.track_max_error < 0.01 * 300.0 * 0.4 * 3.2);
        assert!(m.hold_max_error < 1e-6, "{m:?}");
        assert!(m.steady_state_error.abs() < 1e-9);
        // With the default noise and filter the paper's scenario stays stable and close.
        let n = run_batch(&Template::section4(), &[point()])[0]
            .clone()
            .unwrap();
        assert!(
            !n.diverged && n.hold_max_error < 0.2 && n.final_max_error < 0.5,
            "{n:?}"
        );
    }

    #[test]
    fn batch_equals_single_runs_and_is_deterministic() {
        let t = Template::section4();
        let mut pts = vec![point(); 3];
        pts[1].ki = 5.0;
        pts[2].seed = 8;
        let fir = Template {
            filter: FilterKind::Fir {
                taps: 11,
                window: Window::Hamming,
            },
            ..t.clone()
        };
        for t in [t, fir] {
            let a = run_batch(&t, &pts);
            for (p, m) in pts.iter().zip(&a) {
                let mut tr = Trace::default();
                assert_eq!(
                    run_point(&t, p, None, &mut tr).unwrap(),
                    *m.as_ref().unwrap()
                );
            }
            assert_eq!(a, run_batch(&t, &pts));
            assert_ne!(a[0], a[2]); // another seed, another noise
        }
    }

    #[test]
    fn step_metrics_follow_the_definitions() {
        let t = step_template();
        let mut tr = Trace::default();
        let m = run_point(&t, &point(), None, &mut tr).unwrap();
        // Recompute from the trace by the definitions, independently of `metrics`.
        let f = &tr.f[..4000];
        let i10 = f.iter().position(|&v| v >= 1.0).unwrap();
        let i90 = f.iter().position(|&v| v >= 9.0).unwrap();
        assert_eq!(m.rise_time, tr.t[i90] - tr.t[i10]);
        let last_out = f
            .iter()
            .rposition(|&v| (v / 10.0 - 1.0).abs() >= 0.02)
            .unwrap();
        assert_eq!(m.settling_time, tr.t[last_out + 1]);
        let peak = f.iter().copied().fold(f64::MIN, f64::max);
        assert_eq!(m.peak_force, peak);
        assert!((m.overshoot - (peak - 10.0) * 10.0).abs() < 1e-12);
        assert!(m.track_max_error.is_nan()); // no track window
        assert_eq!(m.contact_time, 1e-3); // f(0) = 0 at rest, pressing from the first command
    }

    #[test]
    fn above_the_routh_bound_diverges_and_below_does_not() {
        // b/m = 300 with ke ≫ k: ki = 600 is far above (21), ki = 20 far below.
        let t = step_template();
        let mut p = point();
        p.noise = 0.0;
        let stable = run_batch(&t, &[p])[0].clone().unwrap();
        p.ki = 600.0;
        let unstable = run_batch(&t, &[p])[0].clone().unwrap();
        assert!(
            !stable.diverged && unstable.diverged,
            "{stable:?} {unstable:?}"
        );
        // Unilateral contact: the unstable loop bounces but stays finite.
        let uni = Template {
            contact: Contact::Unilateral,
            ..t
        };
        let bouncing = run_batch(&uni, &[p])[0].clone().unwrap();
        assert!(bouncing.diverged && bouncing.final_max_error.is_finite());
    }

    #[test]
    fn a_gap_gives_an_impact_peak_later() {
        let t = Template {
            gap: 0.002,
            contact: Contact::Unilateral,
            ..step_template()
        };
        let mut p = point();
        p.noise = 0.0;
        let m = run_batch(&t, &[p])[0].clone().unwrap();
        assert!(m.contact_time > 0.01, "{m:?}");
        let s = run_batch(&step_template(), &[p])[0].clone().unwrap();
        assert!(m.peak_force > s.peak_force, "{m:?} {s:?}");
        // The saturation bound limits the wound-up impact (docs/design.md §2.3).
        p.u_max = Some(15.0);
        let sat = run_batch(&t, &[p])[0].clone().unwrap();
        assert!(sat.peak_force < m.peak_force, "{sat:?} {m:?}");
    }

    #[test]
    fn bad_points_and_templates_are_named_and_do_not_stop_the_batch() {
        let mut bad = point();
        bad.filter_cutoff_hz = 600.0; // above Nyquist at 1 kHz
        let mut neg = point();
        neg.ki = -1.0;
        let r = run_batch(&Template::section4(), &[bad, point(), neg]);
        assert!(r[0].as_ref().unwrap_err().to_string().contains("cutoff"));
        assert!(r[1].is_ok());
        assert!(r[2].as_ref().unwrap_err().to_string().contains("`ki`"));
        let t = Template {
            hold_start: 20.0,
            ..Template::section4()
        };
        assert!(t.validate().unwrap_err().to_string().contains("hold_start"));
        let t = Template {
            surface_start: 31.0,
            ..Template::section4()
        };
        assert!(
            t.validate()
                .unwrap_err()
                .to_string()
                .contains("surface_start")
        );
    }

    #[test]
    fn a_task_profile_replaces_the_step_and_its_phases_get_error_bands() {
        // fd steps from 5 N to 10 N at 1 s; xd and the surface are still. Three phases.
        let t = Template {
            fd: Some(Profile::step(1.0, 5.0, 10.0).unwrap()),
            xd: Some(Profile::constant(0.0).unwrap()),
            surface: Some(Profile::constant(0.0).unwrap()),
            phase_ends: vec![1.0, 1.5, 3.0],
            ..step_template()
        };
        let mut p = point();
        p.noise = 0.0;
        let mut tr = Trace::default();
        let m = run_point(&t, &p, None, &mut tr).unwrap();
        assert_eq!(tr.fd[999], 5.0);
        assert_eq!(tr.fd[1000], 10.0);
        assert_eq!(m.phases.len(), 3);
        for (i, (a, b)) in [(0, 1000), (1000, 1500), (1500, 3000)]
            .into_iter()
            .enumerate()
        {
            let e: Vec<f64> = (a..b).map(|j| tr.f[j] - tr.fd[j]).collect();
            let max = e.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
            let rms = (e.iter().map(|v| v * v).sum::<f64>() / e.len() as f64).sqrt();
            assert_eq!(m.phases[i].0, max);
            assert!((m.phases[i].1 - rms).abs() < 1e-12);
        }
        // The second step of fd disturbs the second phase; the first has settled to 5 N.
        assert!(m.phases[1].0 > 4.0 && m.phases[0].0 <= 5.0 && m.phases[2].0 < m.phases[1].0);
        let bad = Template {
            phase_ends: vec![1.0, 0.5],
            ..t
        };
        assert!(
            bad.validate()
                .unwrap_err()
                .to_string()
                .contains("phase_ends")
        );
    }

    /// Every field of the metrics as bits (NaN compares equal to itself).
    fn metric_bits(m: &Metrics) -> (Vec<u64>, bool) {
        let mut v = [
            m.rise_time,
            m.overshoot,
            m.settling_time,
            m.steady_state_error,
            m.peak_force,
            m.contact_time,
            m.hold_max_error,
            m.hold_rms_error,
            m.track_max_error,
            m.track_rms_error,
            m.final_max_error,
        ]
        .map(f64::to_bits)
        .to_vec();
        v.extend(
            m.phases
                .iter()
                .flat_map(|&(a, b)| [a.to_bits(), b.to_bits()]),
        );
        (v, m.diverged)
    }

    /// `run_batch` against `run_point` on each point alone: the same result, bit for bit.
    fn assert_batch_is_points(t: &Template, points: &[Point]) {
        let batch = run_batch(t, points);
        assert_eq!(batch.len(), points.len());
        let mut tr = Trace::default();
        for (i, (p, b)) in points.iter().zip(&batch).enumerate() {
            match (run_point(t, p, None, &mut tr), b) {
                (Ok(a), Ok(b)) => assert_eq!(metric_bits(&a), metric_bits(b), "point {i}: {p:?}"),
                (Err(a), Err(b)) => assert_eq!(a.to_string(), b.to_string()),
                (a, b) => panic!("point {i}: alone {a:?}, in the batch {b:?}"),
            }
        }
    }

    #[test]
    fn a_mixed_batch_runs_in_lanes_and_alone_with_the_results_of_single_runs() {
        // Eleven points: two periods, two surfaces, an invalid point, saturation, a point
        // alone in its group; lanes of 4 and padded groups and lone runs in one batch.
        let t = Template {
            duration: 1.5,
            hold_start: 0.5,
            surface_start: 1.0,
            phase_ends: vec![0.3, 1.2],
            ..Template::section4()
        };
        let mut pts = vec![point(); 11];
        for (i, p) in pts.iter_mut().enumerate() {
            p.seed = i as u64;
            p.ki = 5.0 + 40.0 * i as f64;
            p.filter_cutoff_hz = 10.0 + 5.0 * i as f64;
        }
        pts[2].dt = 5e-4;
        pts[5].dt = 5e-4;
        pts[6].surface_frequency = 1.0;
        pts[7].ke = -1.0; // invalid
        pts[8].u_max = Some(11.0);
        pts[9].noise = 0.0;
        pts[10].dt = 2e-3; // alone
        assert_batch_is_points(&t, &pts);
        let none = Template {
            filter: FilterKind::None,
            gap: 0.001,
            ..t
        };
        assert_batch_is_points(&none, &pts);
    }

    /// A fixed seed and no persisted failures: the same cases on every run.
    fn lanes_config() -> proptest::prelude::ProptestConfig {
        proptest::prelude::ProptestConfig {
            cases: 32,
            failure_persistence: None,
            rng_seed: proptest::test_runner::RngSeed::Fixed(0x5ec4_0004),
            ..proptest::prelude::ProptestConfig::default()
        }
    }

    proptest::proptest! {
        #![proptest_config(lanes_config())]
        /// Points run in lanes give the one-point simulator's metrics bit for bit: random
        /// gains (unstable ones, saturating ones), contact stiffness, noise and cutoffs, on
        /// either contact, with a gap or without, with no filter or a first-order one.
        #[test]
        fn lanes_give_the_metrics_of_single_runs_bit_for_bit(
            gains in proptest::collection::vec(
                (0.1..5.0f64, 0.0..500.0f64, 0.0..2000.0f64, 0.0..800.0f64,
                 proptest::option::of(1.0..40.0f64)),
                1..11),
            envs in proptest::collection::vec(
                (1e3..2e5f64, 0.0..0.5f64, 0u64..1000, 1.0..200.0f64), 11),
            gap in proptest::prop_oneof![proptest::strategy::Just(0.0), 0.0..0.002f64],
            bilateral in proptest::bool::ANY,
            filtered in proptest::bool::ANY,
        ) {
            let t = Template {
                duration: 0.8,
                hold_start: 0.3,
                surface_start: 0.5,
                gap,
                contact: if bilateral { Contact::Bilateral } else { Contact::Unilateral },
                filter: if filtered { FilterKind::FirstOrder } else { FilterKind::None },
                ..Template::section4()
            };
            let pts: Vec<Point> = gains
                .iter()
                .zip(&envs)
                .map(|(&(m, b, k, ki, u_max), &(ke, noise, seed, cutoff))| Point {
                    m, b, k, ki, u_max, ke, noise, seed, filter_cutoff_hz: cutoff,
                    surface_frequency: 2.0,
                    ..point()
                })
                .collect();
            assert_batch_is_points(&t, &pts);
        }
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(24))]
        /// A point's metrics do not depend on its batch or its place in it (what lets a
        /// distributed or resumed sweep equal a serial one), and the step metrics keep their
        /// order: 10 % is reached no later than 90 %, the peak is at least the final mean.
        #[test]
        fn metrics_are_independent_of_the_batch(
            ki in 0.0..400.0f64, b in 20.0..400.0f64, ke in 1e3..2e5f64, noise in 0.0..0.5f64,
            seed in 0u64..1000, gap in 0.0..0.001f64,
        ) {
            let t = Template { duration: 0.6, surface_start: 0.4, hold_start: 0.2, gap,
                               ..Template::section4() };
            let mut p = point();
            (p.ki, p.b, p.ke, p.noise, p.seed) = (ki, b, ke, noise, seed);
            let mut q = p;
            q.ki = 0.5 * ki;
            let ab = run_batch(&t, &[p, q]);
            let ba = run_batch(&t, &[q, p]);
            let bits = |m: &Metrics| [m.rise_time, m.overshoot, m.settling_time,
                m.steady_state_error, m.peak_force, m.contact_time, m.hold_max_error,
                m.hold_rms_error, m.track_max_error, m.track_rms_error, m.final_max_error]
                .map(f64::to_bits);
            let (a0, a1) = (ab[0].clone().unwrap(), ab[1].clone().unwrap());
            let (b0, b1) = (ba[0].clone().unwrap(), ba[1].clone().unwrap());
            proptest::prop_assert_eq!(bits(&a0), bits(&b1));
            proptest::prop_assert_eq!(bits(&a1), bits(&b0));
            proptest::prop_assert_eq!(a0.diverged, b1.diverged);
            if a0.rise_time.is_finite() {
                proptest::prop_assert!(a0.rise_time >= 0.0);
                proptest::prop_assert!(a0.peak_force >= 0.9 * t.force);
            }
        }
    }
}
