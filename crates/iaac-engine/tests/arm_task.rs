//! The paper's unknown-surface task (section 5) on the emulated arm, in-process, virtual clock:
//! approach, then 5 N while moving along a line over a curved surface; and determinism.

mod common;

use common::{Sim, Wave, config, drain, tip0};
use iaac_engine::cia402::Progress;
use iaac_engine::cycle::StopReason;
use iaac_engine::engine::{BusFinal, Engine};
use iaac_engine::ring::TelemetrySample;
use iaac_engine::task::Task;

/// The curved surface: a sinusoid of ±2 mm and 200 mm wavelength along x, its crest 1 mm under
/// the tip, so the 100 mm path (toward the base: the arm folds, away from its reach limit) runs
/// from crest to trough.
fn wave() -> Wave {
    let tip = tip0();
    Wave {
        z0: tip.z - 0.003,
        x0: tip.x - 0.05,
        a: 0.002,
        wavelength: 0.2,
    }
}

/// Approach at 10 mm/s, 5 N, 100 mm along −x in 4 s (quintic: peak speed 47 mm/s).
fn paper_task() -> Task {
    Task::paper_surface(5.0, 0.01, -0.1, 4.0).unwrap()
}

fn run(task: Task, sim: Sim) -> (iaac_engine::engine::RunReport, Vec<TelemetrySample>) {
    let (transport, _end) = sim.transport();
    let engine = Engine::start(config(task), transport).unwrap();
    let (report, mut tele) = engine.join().unwrap();
    (report, drain(&mut tele))
}

#[test]
fn the_paper_task_holds_5_n_over_the_curved_surface_without_an_impact_spike() {
    let (report, samples) = run(
        paper_task(),
        Sim {
            surface: Box::new(wave()),
            ..Sim::default()
        },
    );
    let stop = report.stop.unwrap();
    assert_eq!(stop.reason, StopReason::Completed, "{}", stop.reason);
    assert_eq!(report.disable, Some(Progress::Done));
    assert_eq!(report.bus_final, BusFinal::Init);
    assert_eq!((report.stats.lost_frames, report.stats.wkc_errors), (0, 0));
    assert_eq!(report.ik_failures, 0);

    let [approach, hold, mv] = report.phases[..] else {
        panic!("{:?}", report.phases)
    };
    eprintln!("approach {approach:?}\nhold {hold:?}\nmove {mv:?}");
    // The approach ends on contact: 3 mm at 10 mm/s ≈ 0.3 s after the start of the task.
    let contact = report.contact_ns.expect("contact detected");
    eprintln!("contact at {} ms", contact / 1_000_000);
    // No impact spike: the force never exceeds the 5 N target by more than a fraction, in any
    // phase, raw (unfiltered) included.
    let peak_raw = approach.max_force_raw.max(hold.max_force_raw);
    eprintln!("peak raw force approach+hold {peak_raw:.3} N");
    assert!(
        approach.max_force < 2.0,
        "approach peak {:.3} N",
        approach.max_force
    );
    assert!(peak_raw < 6.5, "hold peak raw {peak_raw:.3} N");
    // The 5 N phase over the curved surface: the paper reports ±0.8 N.
    eprintln!(
        "move: mean {:.4} N, rms {:.4} N, max |e| {:.4} N",
        mv.mean(),
        mv.rms(),
        mv.max_abs
    );
    assert!(mv.cycles >= 3_999, "{}", mv.cycles);
    // Measured: max |e| 0.29 N, RMS 0.12 N. The analytic prediction for a sinusoid crossed at
    // the peak speed v = 47 mm/s (k = 0, docs/design.md §1): A b ω² / ki with ω = 2π v / λ gives
    // 0.002 · 300 · 1.47² / 5 = 0.26 N, plus the filtered ±0.2 N noise.
    assert!(mv.max_abs < 0.5, "move max |f - fd| {:.3} N", mv.max_abs);
    assert!(mv.rms() < 0.2, "move rms {:.3} N", mv.rms());
    assert!(mv.mean().abs() < 0.05, "move mean {:.3} N", mv.mean());
    // Right after contact the raw force stays near the threshold: no spike from the approach.
    let after: f64 = samples
        .iter()
        .filter(|s| s.time_ns >= contact && s.time_ns < contact + 200_000_000)
        .map(|s| -s.wrench_raw[2]) // the sensor reads negative when pressing
        .fold(f64::MIN, f64::max);
    eprintln!("peak raw force within 200 ms of contact {after:.3} N");
    // DC-synchronous drives take their targets at SYNC0, up to a period after the frame: the
    // contact's first cycles react that much later (measured 3.015 N, free run under 3).
    assert!(after < 3.1, "{after}");
    // The tool followed the surface: z of the reference spans about the ridge's 4 mm.
    let contact_i = samples.iter().position(|s| s.time_ns >= contact).unwrap();
    let move_from = contact_i + 2000;
    let z: Vec<f64> = samples[move_from..move_from + 4000]
        .iter()
        .map(|s| s.xr[2])
        .collect();
    let span =
        z.iter().cloned().fold(f64::MIN, f64::max) - z.iter().cloned().fold(f64::MAX, f64::min);
    eprintln!("xr z span over the move {:.4} mm", span * 1e3);
    assert!((span - 0.004).abs() < 0.001, "z span {span}");
    // Cycle cost (the cycle's own busy time, exchange with the emulator included).
    let mut busy: Vec<u64> = samples.iter().map(|s| s.busy_ns).collect();
    busy.sort_unstable();
    let pct = |q: f64| busy[((busy.len() - 1) as f64 * q) as usize];
    eprintln!(
        "busy ns: p50 {} p99 {} max {}",
        pct(0.5),
        pct(0.99),
        busy.last().unwrap()
    );
    // After the task: force ramped down, tool lifted off.
    let last = samples.last().unwrap();
    assert!(
        last.wrench_filtered[2].abs() < 0.3,
        "{}",
        last.wrench_filtered[2]
    );
}

#[test]
fn same_seed_same_telemetry() {
    let task = || Task::paper_surface(5.0, 0.01, 0.02, 0.5).unwrap();
    let (r1, a) = run(task(), Sim::default());
    let (r2, b) = run(task(), Sim::default());
    assert_eq!(a.len(), b.len());
    assert!(a.len() > 2000, "{}", a.len());
    for (x, y) in a.iter().zip(&b) {
        // Everything but the real-time measurements of the cycle itself.
        let (mut x, mut y) = (*x, *y);
        x.busy_ns = 0;
        y.busy_ns = 0;
        x.wake_ns = 0;
        y.wake_ns = 0;
        assert_eq!(x.as_bytes(), y.as_bytes(), "cycle {}", x.cycle);
    }
    assert_eq!(r1.contact_ns, r2.contact_ns);
    // A different noise seed gives a different run.
    let mut sim = Sim::default();
    sim.ft.seed = 2;
    let (_, c) = run(task(), sim);
    assert!(a.iter().zip(&c).any(|(x, y)| x.wrench_raw != y.wrench_raw));
}

#[test]
fn the_paper_task_also_holds_its_band_with_the_fir_filter() {
    // The paper filters its sensor with an FIR. A 15-tap Hamming low-pass at 60 Hz delays the
    // force by 7 samples (7 ms) and holds the band (measured: max |e| 0.35 N, RMS 0.13 N). A
    // 31-tap one at 30 Hz (15 ms) does not: with m = 1, b = 300 on 27 kN/m the closed loop's
    // poles sit near −150 ± 67j rad/s and 15 ms of delay makes it oscillate (measured: max |e|
    // 5.9 N, RMS 3.1 N) — the filter's delay belongs in the stability check.
    let mut cfg = config(paper_task());
    cfg.cycle.filter = iaac_engine::cycle::FilterConfig::Fir {
        cutoff_hz: 60.0,
        taps: 15,
        window: iaac_core::filter::Window::Hamming,
    };
    let (transport, _end) = Sim {
        surface: Box::new(wave()),
        ..Sim::default()
    }
    .transport();
    let (report, _) = Engine::start(cfg, transport).unwrap().join().unwrap();
    assert_eq!(report.stop.unwrap().reason, StopReason::Completed);
    let [approach, _, mv] = report.phases[..] else {
        panic!()
    };
    eprintln!(
        "fir: approach peak {:.3} N, move max |e| {:.3} N rms {:.3} N",
        approach.max_force_raw,
        mv.max_abs,
        mv.rms()
    );
    assert!(mv.max_abs < 0.5, "{}", mv.max_abs);
    assert!(approach.max_force < 2.0);
}
