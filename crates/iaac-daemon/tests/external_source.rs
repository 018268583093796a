//! The engine on an external force source in real time on the emulated arm: this
//! test is the source — it reads the emulated world's contact wrench (`Run::world_wrench`),
//! adds a seeded noise, and publishes it at ≈ 2 kHz into the engine's slot with its
//! CLOCK_MONOTONIC stamp and a running counter, as the CAN sensor thread does.
//!
//! Real-time runs of a few seconds each; they take turns (a lock), so two of them do not
//! compete for the machine's cores.

use std::sync::Mutex;
use std::time::Duration;

use iaac_daemon::RunConfig;
use iaac_daemon::run::{Finished, start_with_source};
use iaac_engine::clock::monotonic_ns;
use iaac_engine::cycle::StopReason;
use iaac_engine::ring::{ForceSample, LatestWriter, TelemetrySample, latest_slot};
use iaac_engine::safety::{Reaction, Reason};

static REAL_TIME: Mutex<()> = Mutex::new(());

/// Approach a flat surface 1 mm under the tip, then hold fd (1 → 5 N over 0.5 s, then 5 N)
/// for 1.5 s; the force from the external source, samples older than 100 ms a fault (a limit a
/// test thread keeps on a loaded machine; the cycle's own tests check the rule to the cycle).
fn config() -> RunConfig {
    RunConfig::from_toml(
        r#"
[cycle]
duration = 8.0
[force_sensor]
source = "can"            # the force from outside (Engine::publish_force), judged by its age
max_age = 0.1
[safety]
watchdog_timeout = 60.0   # no supervisor feeds it here
[guard]
enabled = false           # the source reads twice the force: a surface twice as stiff to the guard
[bus.emulator.world.surface]
kind = "plane"
height = -0.001
[[task.phases]]
kind = "approach"
direction = [0, 0, -1]
speed = 0.01
contact_force = 1.0
timeout = 1.0
[[task.phases]]
kind = "hold"
duration = 1.5
fd = { kind = "piecewise", pieces = [
  { start = 0.0, profile = { kind = "quintic", t0 = 0, t1 = 0.5, v0 = 1, v1 = 5 } },
  { start = 0.5, profile = 5.0 },
] }
"#,
    )
    .unwrap()
}

/// xorshift64*: a fixed-seed noise of ±0.05 N, so the source is never bit-identical (a stuck
/// sensor) while the tool is in the air.
struct Noise(u64);

impl Noise {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let u = (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64;
        0.1 * (u - 0.5)
    }
}

/// Runs `config()` with the source publishing `gain ×` the world's wrench until `silent_when`
/// says to stop (given the world's sensor-frame fz); returns the run and every telemetry
/// sample, each with the world's fz (sensor frame) when it was drained (≤ 1 ms later).
fn run(gain: f64, silent_when: impl Fn(f64) -> bool) -> (Finished, Vec<(TelemetrySample, f64)>) {
    let _turn = REAL_TIME
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    let (mut slot, reader): (LatestWriter<ForceSample>, _) = latest_slot();
    let mut run = start_with_source(&config(), reader).unwrap();
    let mut noise = Noise(0x9E37_79B9_7F4A_7C15);
    let mut samples = Vec::new();
    let mut counter = 0u64;
    let mut silent = false;
    while !run.engine.is_finished() {
        let world = run.world_wrench().map_or([0.0; 6], |s| s.value);
        silent |= silent_when(world[2]);
        if !silent {
            counter += 1;
            let wrench = world.map(|w| gain * w + noise.next());
            let now = monotonic_ns();
            slot.publish(
                now,
                ForceSample {
                    wrench,
                    counter,
                    status: 0,
                },
            );
        }
        while let Some(x) = run.engine.telemetry().pop() {
            samples.push((x, world[2]));
        }
        // The source's own rate: a 2 kHz sensor.
        std::thread::sleep(Duration::from_micros(500));
    }
    let mut done = run.join().unwrap();
    samples.extend(std::iter::from_fn(|| done.telemetry.pop()).map(|x| (x, f64::NAN)));
    (done, samples)
}

#[test]
fn the_cycle_regulates_the_external_force_not_the_ethercat_one() {
    // The source reads twice the true force: regulating it to 5 N presses the world with
    // 2.5 N, which the EtherCAT sensor (the world's wrench) would have read.
    let (done, s) = run(2.0, |_| false);
    let stop = done.report.stop.unwrap();
    assert_eq!(stop.reason, StopReason::Completed, "{}", stop.reason);
    let contact = done.report.contact_ns.expect("contact");
    // The last 0.5 s of the hold (it ends 1.5 s after contact).
    let (from, to) = (contact + 1_000_000_000, contact + 1_500_000_000);
    let hold: Vec<_> = s
        .iter()
        .filter(|(x, _)| (from..to).contains(&x.time_ns))
        .collect();
    // 500 cycles at 1 kHz; far fewer in a debug build on a 2-CPU machine, whose cycle (the
    // emulated arm in-process) takes 1-2 ms and skips deadlines (seen: 239 in a clean-clone CI
    // run, 2425 overrun events in 2825 cycles). A hundred still give the mean to well under the
    // bands below.
    assert!(
        hold.len() > 100,
        "{} cycles in the window; stats {:?}; telemetry dropped {}",
        hold.len(),
        done.report.stats,
        done.report.telemetry_dropped
    );
    let n = hold.len() as f64;
    let f = hold.iter().map(|(x, _)| x.wrench_filtered[2]).sum::<f64>() / n;
    assert!((f - 5.0).abs() < 0.25, "the law's force {f:.3} N");
    // The world's own force over the same span (pressing reads negative on the sensor's z).
    let world = -hold.iter().map(|(_, z)| z).sum::<f64>() / n;
    eprintln!("hold: the law's force {f:.3} N, the world's {world:.3} N over {n} cycles");
    assert!(
        (world - 2.5).abs() < 0.3,
        "the world's contact force {world:.3} N, not the 5 N the law saw"
    );
    // Every cycle used a sample within its age limit.
    let ages: Vec<u64> = s.iter().map(|(x, _)| x.force_age_ns).collect();
    assert!(
        ages.iter().all(|a| *a <= 100_000_000),
        "max age {:?}",
        ages.iter().max()
    );
}

#[test]
fn a_source_that_falls_silent_in_contact_retracts_and_stops() {
    // Silent once the tool presses with 3 N (in the hold's ramp).
    let (done, s) = run(1.0, |z| z < -3.0);
    let stop = done.report.stop.unwrap();
    let StopReason::Safety(Reason::SourceStale { age_ns, limit_ns }) = stop.reason else {
        panic!("{}", stop.reason)
    };
    assert_eq!(limit_ns, 100_000_000);
    assert!(
        (100_000_000..110_000_000).contains(&age_ns),
        "tripped at {age_ns} ns"
    );
    assert_eq!(stop.reaction, Reaction::RetractAndStop);
    assert_eq!(stop.phase, 1, "in the hold");
    let s: Vec<_> = s.into_iter().map(|(x, _)| x).collect();
    // The retract moved the reference up (away from the surface) by the configured 10 mm.
    let at_stop = s.iter().find(|x| x.time_ns >= stop.at_ns).unwrap();
    let last = s.last().unwrap();
    // (The sample of the stop's cycle already holds the first 20 µm step.)
    let retracted = last.xd[2] - at_stop.xd[2];
    assert!(
        (retracted - 0.01).abs() < 2.5e-5,
        "retracted {retracted:.6} m"
    );
    assert!(last.force_age_ns > 100_000_000);
}
