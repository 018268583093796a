//! The stuck-sensor check at the default threshold (100 identical readings) against the
//! emulator's F/T sensor with its default noise (±0.2 N, ±0.02 N·m, 1 mN and 1 mN·m counts):
//! a million samples of a steady 5 N contact never trip it, and a stuck sensor trips it at
//! exactly the threshold. The monitor sees the readings as the cycle decodes them.

use ecat_sim::{FtFault, FtParams, FtSensorModel};
use iaac_core::Vector6;
use iaac_engine::pdi::Scales;
use iaac_engine::safety::{BusStatus, Reason, SafetyConfig, SafetyInputs, SafetyMonitor, Verdict};

const THRESHOLD: u32 = 100;

fn monitor() -> SafetyMonitor {
    SafetyMonitor::new(SafetyConfig {
        max_lost_frames: 3,
        max_wkc_errors: 3,
        force_limit: [50.0, 50.0, 50.0, 5.0, 5.0, 5.0],
        sensor_range: [500.0, 500.0, 500.0, 50.0, 50.0, 50.0],
        stuck_samples: Some(THRESHOLD),
        sensor_counter_timeout_cycles: Some(20),
        joint_lower: [-3.0; 7],
        joint_upper: [3.0; 7],
        watchdog_ns: None,
        source_max_age_ns: None,
    })
    .unwrap()
}

fn inputs(sensor: &FtSensorModel, scales: &Scales) -> SafetyInputs {
    let raw = scales.wrench(&sensor.counts());
    SafetyInputs {
        bus: BusStatus::Ok,
        statuswords: [0x0237; 7],
        expect_enabled: true,
        resetting_faults: false,
        q: [0.0; 7],
        wrench_raw: raw,
        wrench_fresh: true,
        sensor_counter: Some(sensor.counter()),
        wrench: raw,
        sensor_status: u32::from(sensor.status()),
        heartbeat_age_ns: 0,
        source_age_ns: None,
        late_replies: Default::default(),
    }
}

#[test]
fn the_default_threshold_never_trips_on_the_emulators_noise_in_a_million_samples() {
    let params = FtParams::default();
    let scales = Scales {
        counts_per_rad: [1.0; 7],
        counts_per_newton: f64::from(params.counts_per_newton),
        counts_per_newton_metre: f64::from(params.counts_per_newton_metre),
    };
    let mut sensor = FtSensorModel::new(params).unwrap();
    let mut m = monitor();
    let contact = Vector6::new(0.0, 0.0, -5.0, 0.01, -0.02, 0.0);
    let (mut longest, mut run, mut last) = (0u32, 0u32, [0i32; 6]);
    for n in 0..1_000_000u64 {
        sensor.sample(&contact);
        let counts = sensor.counts();
        run = if n > 0 && counts == last { run + 1 } else { 1 };
        longest = longest.max(run);
        last = counts;
        assert_eq!(
            m.check(&inputs(&sensor, &scales)),
            Verdict::Ok,
            "sample {n}"
        );
    }
    // Not even two identical readings in a row.
    assert_eq!(longest, 1);

    // Stuck (the counter runs on): tripped at the threshold exactly.
    sensor.inject(FtFault::Stuck {
        counter_frozen: false,
    });
    let mut tripped = None;
    for n in 1..=THRESHOLD + 5 {
        sensor.sample(&contact);
        if let Verdict::Stop(s) = m.check(&inputs(&sensor, &scales)) {
            tripped = Some((n, s.reason));
            break;
        }
    }
    // The first stuck sample equals the last live one: the 100th identical reading is the 99th
    // stuck sample.
    assert_eq!(
        tripped,
        Some((THRESHOLD - 1, Reason::SensorStuck { samples: THRESHOLD }))
    );
}
