//! Gain changes while the arm presses on the surface (the emulated arm, in-process, virtual
//! clock): whatever sequence of *accepted* gain sets reaches the cycle, at whatever times, the
//! reference never steps further than the speed bound allows in one cycle and the contact force
//! never reaches the force limit.
//!
//! "Accepted" is what the configuration and the control API accept: gains in the range the
//! sampled analysis describes (`AxisParams::check_sampled`) whose sampled loop — the one-sample
//! measurement delay and the cycle's first-order force filter in the feedback, against the
//! surface's stiffness — is stable (`iaac_core::stability`). The changes reach the cycle at
//! exact bus times through a rendezvous with the emulator's link, so every case is
//! deterministic.

mod common;

use common::{KE, Sim, config, drain, rendezvous};
use iaac_core::admittance::AxisParams;
use iaac_core::filter::FirstOrderLowPass;
use iaac_core::stability::{Feedback, SampledLoop};
use iaac_engine::cycle::{FilterConfig, StopReason};
use iaac_engine::engine::Engine;
use iaac_engine::task::Task;
use iaac_proto::{AxisGains, Command};
use proptest::prelude::*;

const DT: f64 = 1e-3;

/// The cycle's sampled force loop (the test configuration: first-order filter at 30 Hz).
fn sampled_loop() -> SampledLoop {
    let FilterConfig::FirstOrder { cutoff_hz } = config(task()).cycle.filter else {
        panic!("the test configuration filters with a first-order low-pass")
    };
    let alpha = FirstOrderLowPass::new(cutoff_hz, 1.0 / DT).unwrap().alpha();
    SampledLoop::new(KE, DT, 1, &Feedback::first_order(alpha).unwrap()).unwrap()
}

fn accepted(p: &AxisParams) -> bool {
    p.check_sampled(DT).is_ok() && sampled_loop().is_stable(p).unwrap_or(false)
}

/// Approach at 10 mm/s, 5 N, 100 mm along −x in 4 s.
fn task() -> Task {
    Task::paper_surface(5.0, 0.01, -0.1, 4.0).unwrap()
}

fn log_uniform(lo: f64, hi: f64) -> impl Strategy<Value = f64> {
    (lo.ln()..hi.ln()).prop_map(f64::exp)
}

fn accepted_gains() -> impl Strategy<Value = AxisParams> {
    let k = prop_oneof![Just(0.0), log_uniform(10.0, 1e6)];
    (
        log_uniform(0.2, 5.0),
        log_uniform(20.0, 5000.0),
        k,
        log_uniform(0.1, 500.0),
    )
        .prop_map(|(m, b, k, ki)| AxisParams {
            m,
            b,
            k,
            ki,
            u_max: Some(20.0),
        })
        .prop_filter(
            "accepted by the configuration's and the API's checks",
            accepted,
        )
}

/// Runs the task with `changes` (bus time ns, gains) and returns (largest reference step, m;
/// largest raw force, N; the stop).
fn run_with(changes: &[(u64, AxisParams)]) -> (f64, f64, StopReason) {
    let (meeting, handle) = rendezvous(changes.iter().map(|c| c.0).collect());
    let sim = Sim {
        rendezvous: Some(meeting),
        ..Sim::default()
    };
    let (transport, _end) = sim.transport();
    let mut engine = Engine::start(config(task()), transport).unwrap();
    for (_, p) in changes {
        if handle.wait().is_none() {
            break;
        }
        let gains = AxisGains {
            m: p.m,
            b: p.b,
            k: p.k,
            ki: p.ki,
            u_max: p.u_max.unwrap_or(f64::INFINITY),
        };
        engine.send(Command::SetGains { axis: 2, gains }).unwrap();
        handle.resume();
    }
    let (report, mut tele) = engine.join().unwrap();
    let samples = drain(&mut tele);
    let xr: Vec<[f64; 3]> = samples
        .iter()
        .map(|s| [s.xr[0], s.xr[1], s.xr[2]])
        .skip_while(|x| x.iter().all(|v| *v == 0.0))
        .collect();
    let step = xr
        .windows(2)
        .map(|w| {
            (0..3)
                .map(|i| (w[1][i] - w[0][i]).powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .fold(0.0, f64::max);
    let force = report
        .phases
        .iter()
        .map(|p| p.max_force_raw)
        .fold(0.0, f64::max);
    (step, force, report.stop.unwrap().reason)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 6, ..ProptestConfig::default() })]

    #[test]
    fn any_accepted_gain_sequence_keeps_the_reference_and_the_force_bounded(
        changes in prop::collection::vec((1_500u64..7_000, accepted_gains()), 1..5),
    ) {
        let mut changes: Vec<(u64, AxisParams)> =
            changes.into_iter().map(|(ms, p)| (ms * 1_000_000, p)).collect();
        changes.sort_by_key(|c| c.0);
        let cfg = config(task());
        let bound = cfg.cycle.reference.speed * DT;
        let limit = cfg.cycle.safety.force_limit[2];
        let (step, force, stop) = run_with(&changes);
        prop_assert!(step <= bound * (1.0 + 1e-9), "reference step {step} m, bound {bound} m");
        prop_assert!(force < limit, "raw force {force} N, limit {limit} N ({stop})");
        prop_assert_eq!(stop, StopReason::Completed);
    }
}

#[test]
fn the_attack_on_the_stiffness_is_refused_by_the_cycle_and_moves_nothing() {
    // k = 1e12 during the move, then back to k = 0: the first is outside the sampled range and
    // the cycle keeps the gains it had; the run ends as without it.
    let paper = config(task()).cycle.axes[2].unwrap();
    let huge = AxisParams { k: 1e12, ..paper };
    assert!(huge.check_sampled(DT).is_err());
    let (step, force, stop) = run_with(&[(4_000_000_000, huge), (4_500_000_000, paper)]);
    let (step0, force0, _) = run_with(&[]);
    assert_eq!(stop, StopReason::Completed);
    assert_eq!((step, force), (step0, force0));
}
