//! The section 4 loop on L single-axis scenarios at once, one per lane (structure of arrays), for
//! a sweep's points: the scenarios share their clock and references (dt, length, xe, xd, fd,
//! x0) and the kind of filter, and differ in what a gain sweep varies: the law's gains, the
//! contact stiffness, the noise (amplitude and seed) and the filter's cutoff.
//!
//! Each lane does the arithmetic of [`super::simulate_into`]'s loop in the same order, on the
//! same types ([`crate::environment::Spring`], [`crate::environment::UniformNoise`],
//! [`FirstOrderLowPass`], and the cascade in [`CascadeLanes`], bit for bit a lone
//! [`crate::admittance::Cascade`]), so every lane's f and ex are those of the one-point
//! simulator. What is shared is computed once ([`References`]): the time and the three
//! references, sampled once for every lane run on them. Only what a sweep's metrics read is
//! kept: t and fd (shared), f and ex per lane.

// A lane's index runs over several arrays at once: index loops are the clear form here.
#![allow(clippy::needless_range_loop)]

use super::filter::ResolvedFilter;
use super::scenario::Scenario;
use crate::admittance::CascadeLanes;
use crate::environment::UniformNoise;
use crate::filter::{Filter, FirstOrderLowPass};

/// The references of a scenario sampled at t = nT, shared by every lane run of scenarios
/// [`lane_compatible`] with it (a sweep's batch evaluates its profiles once).
#[derive(Debug, Clone, Default)]
pub(crate) struct References {
    /// Time t = nT, s.
    pub(crate) t: Vec<f64>,
    /// Surface height xe(n).
    xe: Vec<f64>,
    /// Desired position xd(n).
    xd: Vec<f64>,
    /// Desired force fd(n).
    pub(crate) fd: Vec<f64>,
}

impl References {
    /// Samples `s`'s references into these arrays (reused).
    pub(crate) fn sample(&mut self, s: &Scenario) {
        let n = s.steps;
        for v in [&mut self.t, &mut self.xe, &mut self.xd, &mut self.fd] {
            v.clear();
            v.reserve_exact(n);
        }
        for i in 0..n {
            // As the one-point loop computes them.
            let time = i as f64 * s.dt;
            let (surface, desired, force_desired) = s.references(time);
            self.t.push(time);
            self.xe.push(surface);
            self.xd.push(desired);
            self.fd.push(force_desired);
        }
    }
}

/// The arrays a lane run writes, reused from one run to the next.
#[derive(Debug, Clone)]
pub(crate) struct LaneTrace<const L: usize> {
    /// True contact force f(n) per lane.
    pub(crate) f: [Vec<f64>; L],
    /// The law's output ex(n) per lane.
    pub(crate) ex: [Vec<f64>; L],
}

impl<const L: usize> Default for LaneTrace<L> {
    fn default() -> Self {
        Self {
            f: core::array::from_fn(|_| Vec::new()),
            ex: core::array::from_fn(|_| Vec::new()),
        }
    }
}

/// Whether `b` can run in lanes beside `a`: the same clock, length, references and initial
/// position (compared bit for bit), and a filter of a kind the lanes run (none or first-order,
/// the same kind on both; the cutoff may differ).
pub(crate) fn lane_compatible(a: &Scenario, b: &Scenario) -> bool {
    let filters = match (&a.filter, &b.filter) {
        (ResolvedFilter::None, ResolvedFilter::None) => true,
        (
            ResolvedFilter::FirstOrder {
                sample_rate_hz: ra, ..
            },
            ResolvedFilter::FirstOrder {
                sample_rate_hz: rb, ..
            },
        ) => ra.to_bits() == rb.to_bits(),
        _ => false,
    };
    filters
        && a.dt.to_bits() == b.dt.to_bits()
        && a.steps == b.steps
        && a.x0.to_bits() == b.x0.to_bits()
        && a.xe == b.xe
        && a.xd == b.xd
        && a.fd == b.fd
}

/// Runs lane i's scenario `scenarios[i]` with lane i of `law` (reset first), into `trace`;
/// `refs` are the first scenario's references ([`References::sample`]).
///
/// # Panics
/// If the scenarios are not [`lane_compatible`] with the first, or `refs` are not as long.
pub(crate) fn simulate_lanes<const L: usize>(
    law: &mut CascadeLanes<L>,
    scenarios: [&Scenario; L],
    refs: &References,
    trace: &mut LaneTrace<L>,
) {
    let first = scenarios[0];
    assert!(
        scenarios.iter().all(|s| lane_compatible(first, s)),
        "the scenarios of a lane run share their clock, references and filter kind"
    );
    assert_eq!(refs.t.len(), first.steps, "the references of the scenarios");
    law.reset();
    let mut step = |e: &[f64; L]| law.step(e);
    match &first.filter {
        ResolvedFilter::FirstOrder { sample_rate_hz, .. } => {
            let mut filters: [FirstOrderLowPass; L] = core::array::from_fn(|i| {
                let ResolvedFilter::FirstOrder { cutoff_hz, .. } = scenarios[i].filter else {
                    unreachable!("checked by lane_compatible");
                };
                FirstOrderLowPass::new(cutoff_hz, *sample_rate_hz)
                    .expect("validated when the scenario was built")
            });
            let filter = |m: &[f64; L]| core::array::from_fn(|i| filters[i].step(m[i]));
            run_loop(scenarios, refs, trace, filter, &mut step);
        }
        _ => run_loop(scenarios, refs, trace, |m| *m, &mut step),
    }
}

/// [`super::run`]'s loop, lane by lane, on the sampled references.
#[inline(always)]
fn run_loop<const L: usize>(
    scenarios: [&Scenario; L],
    refs: &References,
    tr: &mut LaneTrace<L>,
    mut filter: impl FnMut(&[f64; L]) -> [f64; L],
    mut law: impl FnMut(&[f64; L]) -> [f64; L],
) {
    let s = scenarios[0];
    let n = s.steps;
    for v in tr.f.iter_mut().chain(&mut tr.ex) {
        v.clear();
        v.reserve_exact(n);
    }
    let springs = scenarios.map(|s| s.spring);
    let mut noise =
        scenarios.map(|s| UniformNoise::new(s.noise_amplitude, s.seed).expect("validated"));
    let mut position = [s.x0; L];
    let references = refs.xe.iter().zip(&refs.xd).zip(&refs.fd).take(n);
    for ((&surface, &desired), &force_desired) in references {
        let force: [f64; L] = core::array::from_fn(|l| springs[l].force(surface, position[l]));
        let measured: [f64; L] = core::array::from_fn(|l| force[l] + noise[l].sample());
        let filtered = filter(&measured);
        let error: [f64; L] = core::array::from_fn(|l| filtered[l] - force_desired);
        let correction = law(&error);
        for l in 0..L {
            tr.f[l].push(force[l]);
            tr.ex[l].push(correction[l]);
            // Ideal tracking, one sample late: the command sent now is where the tool is next.
            position[l] = desired + correction[l];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::AxisLaw;
    use crate::admittance::{AxisParams, Cascade};
    use crate::environment::Contact;
    use crate::profile::Profile;
    use crate::sim::{FilterSpec, Trace, simulate_into};

    fn scenario(ke: f64, noise: f64, seed: u64, filter: FilterSpec) -> Scenario {
        let xe = Profile::piecewise([
            (0.0, Profile::constant(0.0).unwrap()),
            (0.4, Profile::sinusoid(0.0, 0.01, 2.0, 0.0).unwrap()),
        ])
        .unwrap();
        Scenario::builder()
            .dt(1e-3)
            .duration(1.0)
            .ke(ke)
            .contact(Contact::Unilateral)
            .surface(xe)
            .desired_force(Profile::quintic(0.0, 0.2, 0.0, 10.0).unwrap())
            .desired_position(Profile::constant(0.0005).unwrap())
            .noise(noise, seed)
            .filter(filter)
            .build()
            .unwrap()
    }

    #[test]
    fn each_lane_is_the_one_point_simulator_bit_for_bit() {
        let params = [
            AxisParams::new(1.0, 300.0, 0.0, 20.0).unwrap(),
            AxisParams::new(0.5, 100.0, 500.0, 200.0).unwrap(),
            AxisParams::new(2.0, 50.0, 0.0, 600.0).unwrap(), // above the Routh bound
            AxisParams::new(1.0, 300.0, 0.0, 80.0)
                .unwrap()
                .with_u_max(10.5)
                .unwrap(),
        ];
        for first_order in [false, true] {
            let filter = |fc: f64| {
                if first_order {
                    FilterSpec::FirstOrder { cutoff_hz: fc }
                } else {
                    FilterSpec::None
                }
            };
            let scenarios = [
                scenario(27_000.0, 0.2, 1, filter(30.0)),
                scenario(5_000.0, 0.0, 2, filter(80.0)),
                scenario(100_000.0, 0.5, 3, filter(10.0)),
                scenario(27_000.0, 0.2, 4, filter(30.0)),
            ];
            let mut cascades = params.map(|p| Cascade::new(p, 1e-3).unwrap());
            // Lanes that start dirty: the run resets them, as simulate_into resets its law.
            cascades.iter_mut().for_each(|c| {
                c.step(3.0);
            });
            let mut law = CascadeLanes::from_axes(cascades.clone());
            let mut lanes = LaneTrace::<4>::default();
            let mut refs = References::default();
            refs.sample(&scenarios[0]);
            simulate_lanes(&mut law, scenarios.each_ref(), &refs, &mut lanes);
            let mut trace = Trace::default();
            for l in 0..4 {
                simulate_into(&mut cascades[l], &scenarios[l], &mut trace);
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&refs.t), bits(&trace.t));
                assert_eq!(bits(&refs.fd), bits(&trace.fd));
                assert_eq!(bits(&lanes.f[l]), bits(&trace.f), "f, lane {l}");
                assert_eq!(bits(&lanes.ex[l]), bits(&trace.ex), "ex, lane {l}");
            }
        }
    }

    #[test]
    fn scenarios_with_other_references_or_filters_do_not_share_lanes() {
        let a = scenario(27_000.0, 0.2, 1, FilterSpec::FirstOrder { cutoff_hz: 30.0 });
        let b = scenario(9_000.0, 0.1, 5, FilterSpec::FirstOrder { cutoff_hz: 60.0 });
        assert!(lane_compatible(&a, &b));
        assert!(!lane_compatible(
            &a,
            &scenario(27_000.0, 0.2, 1, FilterSpec::None)
        ));
        let fir =
            crate::filter::FirLowPass::design(30.0, 1000.0, 11, crate::filter::Window::Hamming)
                .unwrap();
        let c = scenario(27_000.0, 0.2, 1, FilterSpec::Fir(fir));
        assert!(!lane_compatible(&c, &c));
        let other_clock = Scenario::builder().dt(5e-4).duration(1.0).build().unwrap();
        assert!(!lane_compatible(&a, &other_clock));
    }
}
