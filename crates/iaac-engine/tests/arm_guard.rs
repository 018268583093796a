//! The gain guard on the emulated arm (in-process, virtual clock, deterministic): a surface
//! stiffer than the gains were configured for, with and without the guard (docs/design.md
//! §2.10).

mod common;

use common::{Sim, Wave, config, drain, paper_gains, tip0};
use iaac_core::admittance::AxisParams;
use iaac_core::filter::{FirLowPass, Window};
use iaac_core::guard::{Verdict, judge};
use iaac_core::stability::{Feedback, SampledLoop};
use iaac_engine::cycle::{FilterConfig, GuardAction, GuardConfig, StopReason};
use iaac_engine::engine::{Engine, EngineConfig, RunReport};
use iaac_engine::ring::TelemetrySample;
use iaac_engine::safety::Reason;
use iaac_engine::task::Task;

const DT: f64 = 1e-3;
const STIFF: f64 = 270_000.0;
const CONFIGURED: f64 = 27_000.0;

/// The guard as the run configuration's defaults set it.
fn guard_on() -> GuardConfig {
    GuardConfig {
        enabled: true,
        fraction: 0.5,
        b_ratio: 10.0,
        check_period_s: 0.01,
        ramp_s: 0.05,
        oscillation_rms: 0.5,
        oscillation_persist_s: 0.5,
        loop_delay: 1,
    }
}

/// Approach at 10 mm/s, 5 N, 100 mm along −x in 4 s.
fn task() -> Task {
    Task::paper_surface(5.0, 0.01, -0.1, 4.0).unwrap()
}

fn run(mut cfg: EngineConfig, sim: Sim) -> (RunReport, Vec<TelemetrySample>) {
    // The guard judges the loop the bus makes: DC-synchronous drives add a sample.
    cfg.cycle.guard.loop_delay = cfg.bus.sync.loop_delay_samples();
    let (transport, _end) = sim.transport();
    let engine = Engine::start(cfg, transport).unwrap();
    let (report, mut tele) = engine.join().unwrap();
    (report, drain(&mut tele))
}

fn describe(r: &RunReport) -> String {
    format!(
        "stop {:?}; events {:?}",
        r.stop.map(|s| s.to_string()),
        r.guard_events
            .iter()
            .map(|e| (
                e.at_ns / 1_000_000,
                e.action.name(),
                e.ke.round(),
                e.b,
                e.ki
            ))
            .collect::<Vec<_>>()
    )
}

/// Case (a)'s gains: m = 1, b = 1000, ki at 0.9 × the sampled bound for the configured
/// 27 kN/m, in the loop the bus makes (DC-synchronous drives add a sample to the measurement's).
fn case_a_gains() -> Option<AxisParams> {
    let delay = config(task()).bus.sync.loop_delay_samples();
    let soft = SampledLoop::new(CONFIGURED, DT, delay, &Feedback::DIRECT).ok()?;
    let ki = 0.9 * soft.ki_bound(1.0, 1000.0, 0.0, 1e-9).ok()?;
    AxisParams::new(1.0, 1000.0, 0.0, ki).ok()
}

/// (a): case (a)'s gains, no filter, 2^24-count encoders, on a 270 kN/m surface.
fn case_a(guard: GuardConfig) -> (RunReport, Vec<TelemetrySample>) {
    let delay = config(task()).bus.sync.loop_delay_samples();
    let stiff = SampledLoop::new(STIFF, DT, delay, &Feedback::DIRECT).unwrap();
    let gains = case_a_gains().unwrap();
    assert!(
        !stiff.is_stable(&gains).unwrap(),
        "unstable on the stiff surface"
    );
    let mut cfg = config(task());
    cfg.cycle.axes[2] = Some(gains);
    cfg.cycle.filter = FilterConfig::None;
    cfg.cycle.guard = guard;
    let sim = Sim {
        ke: STIFF,
        counts_per_rev: Some(1 << 24),
        ..Sim::default()
    };
    run(cfg, sim)
}

#[test]
fn a_without_the_guard_the_stiff_surface_trips_the_force_limit() {
    let (r, _) = case_a(GuardConfig::off());
    assert!(
        matches!(
            r.stop.map(|s| s.reason),
            Some(StopReason::Safety(Reason::ForceLimit { .. }))
        ),
        "{}",
        describe(&r)
    );
}

#[test]
fn a_with_the_guard_the_run_completes_within_2_n() {
    let (r, samples) = case_a(guard_on());
    eprintln!("{}", describe(&r));
    assert_eq!(
        r.stop.map(|s| s.reason),
        Some(StopReason::Completed),
        "{}",
        describe(&r)
    );
    let lowered = r
        .guard_events
        .iter()
        .find(|e| e.action == GuardAction::LowerKi);
    assert!(lowered.is_some(), "{}", describe(&r));
    // The search the cycle spread over its cycles found what the one-shot search finds at the
    // stiffness it judged.
    let e = lowered.unwrap();
    let delay = config(task()).bus.sync.loop_delay_samples();
    let at = SampledLoop::new(e.ke, DT, delay, &Feedback::DIRECT).unwrap();
    let configured = case_a_gains().unwrap();
    let Verdict::LowerKi(q) = judge(&at, &configured, 0.5, 10.0).unwrap() else {
        panic!("the one-shot search lowers ki too: {}", describe(&r))
    };
    assert_eq!((e.b, e.ki), (q.b, q.ki), "{}", describe(&r));
    let worst = r.phases[2].max_abs;
    eprintln!(
        "move phase: max |f - fd| = {worst:.3} N, rms {:.3} N",
        r.phases[2].rms()
    );
    assert!(worst <= 2.0, "max |f - fd| {worst} N in the move");
    // The estimate, in the telemetry, within 10 % of the surface.
    let last = samples
        .iter()
        .rev()
        .find(|s| s.ke_confident & 4 != 0)
        .unwrap();
    assert!(
        (last.ke_estimate[2] - STIFF).abs() <= 0.1 * STIFF,
        "{}",
        last.ke_estimate[2]
    );
    assert_eq!(samples.last().unwrap().guard_events, r.guard_event_count);
}

/// The run configuration's default loop: m = 1, b = 300, ki = 5, the 15-tap Hamming FIR at 50 Hz.
fn default_loop(guard: GuardConfig) -> EngineConfig {
    let mut cfg = config(task());
    cfg.cycle.filter = FilterConfig::Fir {
        cutoff_hz: 50.0,
        taps: 15,
        window: Window::Hamming,
    };
    cfg.cycle.guard = guard;
    cfg
}

fn force_limit(r: &RunReport) -> bool {
    matches!(
        r.stop.map(|s| s.reason),
        Some(StopReason::Safety(Reason::ForceLimit { .. }))
    )
}

#[test]
fn b_the_default_loop_on_a_stiff_surface_is_damped_or_stopped_never_at_the_force_limit() {
    let fir = FirLowPass::design(50.0, 1000.0, 15, Window::Hamming).unwrap();
    let stiff = SampledLoop::new(STIFF, DT, 1, &Feedback::fir(fir.taps()).unwrap()).unwrap();
    assert_eq!(
        stiff.ki_bound(1.0, 300.0, 0.0, 1e-9).unwrap(),
        0.0,
        "no ki is stable"
    );
    // 2^24-count encoders, as in (a): at 270 kN/m one count of the default 2^19 is several
    // newtons, below what the estimate can resolve.
    let sim = || Sim {
        ke: STIFF,
        counts_per_rev: Some(1 << 24),
        ..Sim::default()
    };
    let (without, _) = run(default_loop(GuardConfig::off()), sim());
    eprintln!("without: {}", describe(&without));
    let (r, samples) = run(default_loop(guard_on()), sim());
    eprintln!("with: {}", describe(&r));
    assert!(!force_limit(&r), "{}", describe(&r));
    let raised = r
        .guard_events
        .iter()
        .any(|e| e.action == GuardAction::RaiseB);
    let stopped = matches!(
        r.stop.map(|s| s.reason),
        Some(StopReason::NoStableGains { .. } | StopReason::Oscillation { .. })
    );
    assert!(raised || stopped, "{}", describe(&r));
    let peak = r.phases.iter().map(|p| p.max_force_raw).fold(0.0, f64::max);
    eprintln!(
        "peak raw force {peak:.2} N, largest b {:.0}",
        samples.iter().map(|s| s.gains_b[2]).fold(0.0, f64::max)
    );
    // Never more aggressive than configured: b never below, ki never above.
    let p = paper_gains();
    assert!(
        samples
            .iter()
            .all(|s| s.gains_b[2] >= p.b && s.gains_ki[2] <= p.ki)
    );
}

#[test]
fn c_a_surface_that_stiffens_in_the_middle_of_the_move() {
    // 27 kN/m, then 81 kN/m from halfway along the 100 mm move (the default loop has no stable
    // ki above about 50 kN/m).
    let sim = || Sim {
        stiffness_step: Some((tip0().x - 0.05, 3.0 * CONFIGURED)),
        ..Sim::default()
    };
    let (without, _) = run(default_loop(GuardConfig::off()), sim());
    eprintln!("without: {}", describe(&without));
    let (r, samples) = run(default_loop(guard_on()), sim());
    eprintln!("with: {}", describe(&r));
    assert!(!force_limit(&r), "{}", describe(&r));
    let first = r.guard_events.first().expect("the guard acts");
    assert!(
        first.at_ns > 4_000_000_000,
        "nothing before the stiffer part: {}",
        describe(&r)
    );
    let p = paper_gains();
    assert!(
        samples
            .iter()
            .all(|s| s.gains_b[2] >= p.b && s.gains_ki[2] <= p.ki)
    );
    assert!(
        r.guard_events
            .iter()
            .any(|e| e.action == GuardAction::RaiseB),
        "{}",
        describe(&r)
    );
}

#[test]
fn e_the_default_run_never_triggers_the_guard() {
    let tip = tip0();
    let wave = Wave {
        z0: tip.z - 0.003,
        x0: tip.x - 0.05,
        a: 0.002,
        wavelength: 0.2,
    };
    let (r, samples) = run(
        default_loop(guard_on()),
        Sim {
            surface: Box::new(wave),
            ..Sim::default()
        },
    );
    assert_eq!(r.stop.map(|s| s.reason), Some(StopReason::Completed));
    assert_eq!(r.guard_event_count, 0, "{}", describe(&r));
    let first = samples
        .iter()
        .find(|s| s.ke_confident & 4 != 0)
        .expect("an estimate");
    let last = samples
        .iter()
        .rev()
        .find(|s| s.ke_confident & 4 != 0)
        .unwrap();
    eprintln!(
        "estimate: first confident {:.0} ± {:.0} N/m at {} ms, last {:.0} ± {:.0} N/m",
        first.ke_estimate[2],
        first.ke_sigma[2],
        first.time_ns / 1_000_000,
        last.ke_estimate[2],
        last.ke_sigma[2]
    );
}
