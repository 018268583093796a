//! Running a law through a scenario: the section 4 loop, once for any [`Axes`], and its entry
//! points for a single-axis and a six-axis law.

use super::axes::Axes;
use super::filter::ResolvedFilter;
use super::scenario::{Scenario, Scenario6, ScenarioOf};
use super::trace::{Trace, Trace6};
use crate::filter::{Filter, Filter6, FirstOrderLowPass, FirstOrderLowPass6};
use crate::law::{AxisLaw, SixAxisLaw};

/// Runs `law` through `scenario` and returns the trace. The law is [`reset`](AxisLaw::reset)
/// first, so the same law and scenario always give the same trace.
pub fn simulate<L: AxisLaw + ?Sized>(law: &mut L, scenario: &Scenario) -> Trace {
    let mut trace = Trace::default();
    simulate_into(law, scenario, &mut trace);
    trace
}

/// As [`simulate`], writing into `trace` and reusing its arrays: a sweep that runs many scenarios
/// of one length allocates once.
pub fn simulate_into<L: AxisLaw + ?Sized>(law: &mut L, scenario: &Scenario, trace: &mut Trace) {
    law.reset();
    let mut step = |e: &f64| law.step(*e);
    match &scenario.filter {
        ResolvedFilter::None => run_loop(scenario, trace, |m| *m, &mut step),
        ResolvedFilter::Fir(d) => {
            let mut f = d.filter();
            run_loop(scenario, trace, |m| f.step(*m), &mut step)
        }
        ResolvedFilter::FirstOrder {
            cutoff_hz,
            sample_rate_hz,
        } => {
            let mut f = FirstOrderLowPass::new(*cutoff_hz, *sample_rate_hz)
                .expect("validated when the scenario was built");
            run_loop(scenario, trace, |m| f.step(*m), &mut step)
        }
    }
}

/// Runs the six-axis `law` through `scenario` (the law is reset first).
pub fn simulate6<L: SixAxisLaw + ?Sized>(law: &mut L, scenario: &Scenario6) -> Trace6 {
    let mut trace = Trace6::default();
    simulate6_into(law, scenario, &mut trace);
    trace
}

/// As [`simulate6`], writing into `trace` and reusing its arrays.
pub fn simulate6_into<L: SixAxisLaw + ?Sized>(
    law: &mut L,
    scenario: &Scenario6,
    trace: &mut Trace6,
) {
    law.reset();
    let mut step = |e: &_| law.step(e);
    match &scenario.filter {
        ResolvedFilter::None => run_loop(scenario, trace, |m| *m, &mut step),
        ResolvedFilter::Fir(d) => {
            let mut f = d.filter6();
            run_loop(scenario, trace, |m| f.step(m), &mut step)
        }
        ResolvedFilter::FirstOrder {
            cutoff_hz,
            sample_rate_hz,
        } => {
            let mut f = FirstOrderLowPass6::new(*cutoff_hz, *sample_rate_hz)
                .expect("validated when the scenario was built");
            run_loop(scenario, trace, |m| f.step(m), &mut step)
        }
    }
}

/// The section 4 loop (see the module docs); `filter` and `law` are closures over the concrete
/// filter and law, so each combination is monomorphized and the loop has no dynamic dispatch.
/// The caller resets the law.
#[inline(always)]
fn run_loop<A: Axes>(
    s: &ScenarioOf<A>,
    tr: &mut Trace,
    mut filter: impl FnMut(&A) -> A,
    mut law: impl FnMut(&A) -> A,
) {
    let n = s.steps;
    // The loop pushes into emptied arrays with room for n samples: nothing is written twice.
    tr.clear_for(n, A::WIDTH);
    let Trace {
        t,
        xe,
        xd,
        xr,
        x,
        f,
        f_measured,
        f_filtered,
        fd,
        ef,
        ex,
    } = tr;
    let mut noise = A::noise(s.noise_amplitude, s.seed);
    let mut position = s.x0;
    for i in 0..n {
        let time = i as f64 * s.dt;
        let (surface, desired, force_desired) = s.references(time);
        let force = A::force(&s.spring, &surface, &position);
        let measured = force + A::sample(&mut noise);
        let filtered = filter(&measured);
        let error = filtered - force_desired;
        let correction = law(&error);
        let command = desired + correction;
        t.push(time);
        surface.push_to(xe);
        desired.push_to(xd);
        position.push_to(x);
        force.push_to(f);
        measured.push_to(f_measured);
        filtered.push_to(f_filtered);
        force_desired.push_to(fd);
        error.push_to(ef);
        correction.push_to(ex);
        command.push_to(xr);
        // Ideal tracking, one sample late: the command sent now is where the tool is next.
        position = command;
    }
}
