//! The cycle on an external force source, stepped with synthetic inputs on a test
//! clock: cycle `n` wakes at `T0 + n` ms on CLOCK_MONOTONIC.

use super::tests::{config, inputs, scales, task};
use super::*;
use crate::ring::ForceSample;
use crate::safety::{FaultFlags, Reaction, Reason};

/// CLOCK_MONOTONIC at cycle 0, ns.
const T0: u64 = 10_000_000_000;
/// The sample age limit of these tests, ns.
const MAX_AGE: u64 = 5_000_000;

fn external_config() -> CycleConfig {
    let mut c = config();
    c.force_source = ForceSource::External;
    c.safety.source_max_age_ns = Some(MAX_AGE);
    c
}

/// The sample the source would send for a reading of `counts` (the EtherCAT scales, so the two
/// sources can be compared bit for bit).
fn sample(counts: [i32; 6], counter: u64) -> ForceSample {
    ForceSample {
        wrench: scales().wrench(&counts),
        counter,
        status: 0,
    }
}

/// Cycle `n` with the EtherCAT sensor reading `counts` and the external `sample` stamped at
/// `stamp_ns` (its `publications` so far: `n + 1`).
fn step(
    c: &mut Controller,
    n: u64,
    counts: [i32; 6],
    sample: ForceSample,
    stamp_ns: u64,
) -> StepResult {
    let mut i = inputs(counts);
    i.external = ExternalInput {
        publications: n + 1,
        stamp_ns,
        wake_ns: T0 + n * 1_000_000,
        sample,
    };
    c.step(n * 1_000_000, n, &i)
}

/// A pressing force that grows after the tare: counts on z (negative: pressing at the paper
/// pose) for cycle `n`.
fn pressing(n: u64) -> [i32; 6] {
    let z = -(n.saturating_sub(30) as i32 * 10).min(6000);
    [3, -2, z, 1, 0, -1]
}

#[test]
fn the_external_sample_drives_the_law_exactly_as_the_ethercat_sensor_would() {
    let mut ecat = Controller::new(config(), scales(), task()).unwrap();
    let mut ext = Controller::new(external_config(), scales(), task()).unwrap();
    let (mut contact, mut moved) = (false, false);
    for n in 0..1500 {
        let stamp = T0 + n * 1_000_000;
        let a = ecat.step(n * 1_000_000, n, &inputs(pressing(n)));
        // The EtherCAT sensor of the external run reads nothing: it is not the force source.
        let b = step(&mut ext, n, [0; 6], sample(pressing(n), n), stamp);
        assert_eq!(b.sample.wrench_raw, a.sample.wrench_raw, "cycle {n}");
        assert_eq!(b.sample.q_cmd, a.sample.q_cmd, "cycle {n}");
        assert_eq!(b.sample.ex, a.sample.ex, "cycle {n}");
        assert_eq!(b.outputs, a.outputs, "cycle {n}");
        assert_eq!(
            a.sample.force_age_ns,
            u64::MAX,
            "no age for the EtherCAT sensor"
        );
        assert_eq!(b.sample.force_age_ns, 0, "stamped at the wake");
        contact |= ext.contact_ns().is_some();
        moved |= b.sample.ex[2] != 0.0;
    }
    assert!(contact, "the external force made the contact");
    assert_eq!(ext.contact_ns(), ecat.contact_ns());
    assert_eq!(ext.mode(), Mode::Running);
    assert!(ext.stop_record().is_none());
    assert!(moved, "the law ran on it: the admittance offset moved");
}

#[test]
fn a_source_that_stops_or_repeats_its_counter_goes_stale_and_retracts() {
    for repeat in [false, true] {
        let mut c = Controller::new(external_config(), scales(), task()).unwrap();
        let mut last_new = 0;
        let mut n = 0;
        while c.stop_record().is_none() {
            assert!(n < 2000, "never went stale");
            // Fresh until cycle 500; then the source is silent (the slot keeps its last sample)
            // or repeats its counter with new stamps.
            let live = n < 500;
            let (counter, stamp) = if live {
                last_new = n;
                (n, T0 + n * 1_000_000)
            } else if repeat {
                (last_new, T0 + n * 1_000_000)
            } else {
                (last_new, T0 + last_new * 1_000_000)
            };
            let r = step(&mut c, n, [0; 6], sample(pressing(counter), counter), stamp);
            if !live {
                assert_eq!(
                    r.sample.force_age_ns,
                    (n - last_new) * 1_000_000,
                    "the age grows from the last new sample"
                );
                assert_eq!(
                    r.sample.wrench_raw,
                    scales().wrench(&pressing(last_new)),
                    "old data is not taken"
                );
            }
            n += 1;
        }
        let s = c.stop_record().unwrap();
        // Strictly older than 5 ms: the sixth cycle after the last new sample.
        assert_eq!(n - 1, 499 + 6, "repeat = {repeat}");
        assert_eq!(
            s.reason,
            StopReason::Safety(Reason::SourceStale {
                age_ns: 6_000_000,
                limit_ns: MAX_AGE
            })
        );
        assert_eq!(s.reaction, Reaction::RetractAndStop);
        assert_eq!(c.mode(), Mode::Retracting);
        assert_eq!(
            s.reason.to_string(),
            "safety: second force source stale: newest sample 6.0 ms old (limit 5.0 ms)"
        );
    }
}

#[test]
fn no_sample_at_all_is_stale_from_the_first_cycle() {
    let mut c = Controller::new(external_config(), scales(), task()).unwrap();
    let r = c.step(0, 0, &inputs([0; 6]));
    assert_eq!(r.sample.force_age_ns, u64::MAX);
    assert_eq!(
        c.stop_record().unwrap().reason,
        StopReason::Safety(Reason::SourceStale {
            age_ns: u64::MAX,
            limit_ns: MAX_AGE
        })
    );
    // Nothing was enabled yet: straight to disabling.
    assert_eq!(c.mode(), Mode::Disabling);
}

#[test]
fn a_bad_status_or_a_non_finite_sample_is_a_sensor_fault() {
    type Spoil = fn(&mut ForceSample);
    let cases: [(Spoil, u32); 3] = [
        (|s| s.status = 0x41, FaultFlags::SENSOR_STATUS.bits()),
        (
            |s| s.wrench[1] = f64::NAN,
            FaultFlags::SENSOR_NOT_FINITE.bits(),
        ),
        (
            |s| s.wrench[4] = f64::INFINITY,
            FaultFlags::SENSOR_NOT_FINITE.bits(),
        ),
    ];
    for (spoil, flag) in cases {
        let mut c = Controller::new(external_config(), scales(), task()).unwrap();
        for n in 0..300 {
            let mut s = sample(pressing(n), n);
            if n >= 200 {
                spoil(&mut s);
            }
            step(&mut c, n, [0; 6], s, T0 + n * 1_000_000);
            if n < 200 {
                assert!(c.stop_record().is_none(), "cycle {n}");
            }
        }
        let s = c.stop_record().unwrap();
        assert_eq!(s.at_ns, 200_000_000, "tripped in the first bad cycle");
        assert_eq!(s.reaction, Reaction::RetractAndStop);
        let StopReason::Safety(reason) = s.reason else {
            panic!("{:?}", s.reason)
        };
        assert_eq!(reason.flag().bits(), flag, "{reason}");
        if let Reason::SensorNotFinite { value, .. } = reason {
            assert!(!value.is_finite());
        } else {
            assert_eq!(reason, Reason::SensorStatus { status: 0x41 });
        }
    }
}

#[test]
fn stuck_counts_new_samples_only_and_the_tare_averages_new_samples() {
    let mut cfg = external_config();
    cfg.safety.stuck_samples = Some(10);
    let mut c = Controller::new(cfg, scales(), task()).unwrap();
    // Each sample is sent for three cycles (a 333 Hz source): repeats are not new, so they
    // neither fill the tare faster nor count as stuck. Sample k reads 0.1·k + 0.1 N on x.
    let mut n = 0;
    while c.mode() != Mode::Running {
        let k = n / 3;
        let s = ForceSample {
            wrench: [k as f64 * 0.1 + 0.1, 0.0, 0.0, 0.0, 0.0, 0.0],
            counter: k,
            status: 0,
        };
        step(&mut c, n, [0; 6], s, T0 + k * 3_000_000);
        n += 1;
        assert!(n < 100, "stuck in {:?}", c.mode());
    }
    // Enabling sees the drives at cycle 0 (sample 0 is taken there, not tared), then the tare
    // averages samples 1..=10: 0.2 … 1.1 N, mean 0.65 N.
    assert!((c.bias()[0] - 0.65).abs() < 1e-12, "{:?}", c.bias());
    // A sensor frozen on one value while its counter runs: stuck after ten new samples.
    let frozen = [1.0, 2.0, -3.0, 0.1, 0.2, 0.3];
    let first = n;
    while c.stop_record().is_none() {
        let k = n / 3;
        let s = ForceSample {
            wrench: frozen,
            counter: 1000 + k,
            status: 0,
        };
        step(&mut c, n, [0; 6], s, T0 + n * 1_000_000);
        n += 1;
        assert!(n < first + 100, "never stuck");
    }
    assert_eq!(
        c.stop_record().unwrap().reason,
        StopReason::Safety(Reason::SensorStuck { samples: 10 })
    );
}

#[test]
fn the_source_and_its_age_limit_go_together() {
    let mut cfg = external_config();
    cfg.safety.source_max_age_ns = None;
    let e = cfg.validate().unwrap_err().to_string();
    assert!(
        e.contains("safety.source_max_age_ns") && e.contains("force_source"),
        "{e}"
    );
    let mut cfg = config();
    cfg.safety.source_max_age_ns = Some(MAX_AGE);
    assert!(cfg.validate().is_err());
    assert!(external_config().validate().is_ok());
}
