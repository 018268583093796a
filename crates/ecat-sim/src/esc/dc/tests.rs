use super::sync::*;
use super::*;

fn mem() -> Vec<u8> {
    let mut m = vec![0u8; 0x1000];
    reset_registers(&mut m);
    m
}

fn diff_reg(m: &[u8]) -> i64 {
    let d = get_u32(m, SYSTEM_TIME_DIFFERENCE);
    let mag = i64::from(d & 0x7FFF_FFFF);
    if d & 0x8000_0000 != 0 { -mag } else { mag }
}

#[test]
fn system_time_is_local_plus_offset_and_latch_stores_ports() {
    let mut m = mem();
    let dc = Dc::new(1_000, 0);
    m[SYSTEM_TIME_OFFSET..SYSTEM_TIME_OFFSET + 8].copy_from_slice(&500u64.to_le_bytes());
    assert_eq!(dc.system_time(&m, dc.local(10)), 1_510);
    dc.latch(&mut m, [Some(0x1_0000_0010), Some(0x20), None, None]);
    assert_eq!(&m[0x0900..0x0908], &[0x10, 0, 0, 0, 0x20, 0, 0, 0]);
    assert_eq!(get_u64(&m, RECEIVE_TIME_ECAT_PU), 0x1_0000_0010);
}

#[test]
fn the_local_clock_runs_at_its_oscillator_error() {
    let dc = Dc::new(0, 50_000);
    assert_eq!(dc.local(1_000_000_000), 1_000_050_000, "50 ppm fast");
    let slow = Dc::new(7, -3_000);
    assert_eq!(slow.local(1_000_000_000), 999_997_007);
}

/// The reference's system time and a follower drifting `ppb`, compared every `interval(k)` ns
/// of bus time as a MainDevice's FRMW does; the largest |difference| over the last comparisons.
fn run_loop(ppb: i64, steps: usize, interval: impl Fn(usize) -> u64) -> (i64, Vec<u8>, Dc) {
    let mut m = mem();
    let mut dc = Dc::new(0, ppb);
    let mut bus = 0u64;
    let mut worst = 0i64;
    for k in 0..steps {
        bus += interval(k);
        let reference = bus;
        m[SYSTEM_TIME..SYSTEM_TIME + 8].copy_from_slice(&reference.to_le_bytes());
        let local = dc.local(bus);
        let before = dc.system_time(&m, local) as i64 - reference as i64;
        dc.system_time_written(&mut m, local, 8);
        if k + 50 >= steps {
            worst = worst.max(before.abs());
        }
    }
    (worst, m, dc)
}

#[test]
fn drift_compensation_locks_phase_and_frequency_at_a_steady_cycle() {
    // 1 kHz, a follower 40 ppm fast: the loop learns the rate and the error stays at a few ns
    // (a phase-only loop would leave 4 × 40 ns).
    let (worst, m, dc) = run_loop(40_000, 400, |_| 1_000_000);
    assert!(worst <= 5, "error {worst} ns");
    assert!(
        (dc.rate_ppb + 40_000).abs() <= 1_500,
        "rate {}",
        dc.rate_ppb
    );
    assert!(diff_reg(&m).abs() <= 5, "0x092C {}", diff_reg(&m));
    let speed = i16::from_le_bytes([m[SPEED_COUNTER_DIFF], m[SPEED_COUNTER_DIFF + 1]]);
    assert_eq!(i64::from(speed), dc.rate_ppb / SPEED_DIFF_PPB);
}

#[test]
fn drift_compensation_converges_over_irregular_intervals() {
    // A burst of static-sync writes microseconds apart, then a cycle with jitter.
    let (worst, _, _) = run_loop(-25_000, 3_000, |k| {
        if k < 1_000 {
            5_000 + (k as u64 * 37) % 3_000
        } else {
            1_000_000 + (k as u64 * 7919) % 200_000
        }
    });
    assert!(worst < 50, "error {worst} ns");
}

#[test]
fn static_sync_at_one_instant_corrects_the_phase_only() {
    let mut m = mem();
    let mut dc = Dc::new(0, 0);
    for _ in 0..300 {
        m[SYSTEM_TIME..SYSTEM_TIME + 8].copy_from_slice(&1_000_000u64.to_le_bytes());
        dc.system_time_written(&mut m, 0, 8);
    }
    assert!(diff_reg(&m).abs() < 10, "difference {}", diff_reg(&m));
    assert!((dc.system_time(&m, 0) as i64 - 1_000_000).abs() < 10);
    assert_eq!(dc.rate_ppb, 0, "no interval, no frequency");
}

#[test]
fn a_write_of_the_speed_counter_start_resets_the_loop() {
    let (_, mut m, mut dc) = run_loop(10_000, 100, |_| 1_000_000);
    assert_ne!(dc.rate_ppb, 0);
    dc.speed_counter_written(&mut m);
    assert_eq!((dc.rate_ppb, dc.correction_ns, dc.last_write), (0, 0, None));
    assert_eq!(get_u32(&m, SYSTEM_TIME_DIFFERENCE), 0);
}

#[test]
fn the_difference_register_has_the_sign_in_bit_31() {
    let mut m = mem();
    m[SYSTEM_TIME_DIFFERENCE_FILTER_DEPTH] = 0;
    let mut dc = Dc::new(0, 0);
    m[SYSTEM_TIME..SYSTEM_TIME + 8].copy_from_slice(&900u64.to_le_bytes());
    dc.system_time_written(&mut m, 1_000, 8);
    assert_eq!(
        get_u32(&m, SYSTEM_TIME_DIFFERENCE),
        0x8000_0000 | 100,
        "local copy ahead"
    );
}

fn activate(m: &mut [u8], unit: &mut SyncUnit, start: u64, cycle: u32, now: u64) {
    m[START_TIME_CYCLIC_OPERATION..START_TIME_CYCLIC_OPERATION + 8]
        .copy_from_slice(&start.to_le_bytes());
    m[SYNC0_CYCLE_TIME..SYNC0_CYCLE_TIME + 4].copy_from_slice(&cycle.to_le_bytes());
    m[CYCLIC_UNIT_CONTROL] = 0x00;
    m[ACTIVATION] = ACTIVATE_CYCLIC | ACTIVATE_SYNC0;
    unit.activation_written(m, now);
}

#[test]
fn sync0_pulses_come_from_the_system_time_every_cycle() {
    let mut m = mem();
    let mut u = SyncUnit::default();
    activate(&mut m, &mut u, 10_000, 1_000, 500);
    assert!(u.active());
    assert_eq!(m[ACTIVATION_STATUS], STATUS_SYNC0_ACTIVE);
    assert_eq!(u.due(&mut m, 9_999), None, "before the start time");
    assert_eq!(
        get_u64(&m, START_TIME_CYCLIC_OPERATION),
        10_000,
        "next pulse"
    );
    let e = u.due(&mut m, 10_000).unwrap();
    assert_eq!((e.first, e.count, e.cycle), (10_000, 1, 1_000));
    assert_eq!(m[SYNC0_STATUS], 1);
    assert_eq!(get_u64(&m, START_TIME_CYCLIC_OPERATION), 11_000);
    assert_eq!(u.due(&mut m, 10_999), None);
    let e = u.due(&mut m, 13_500).unwrap();
    assert_eq!((e.first, e.count), (11_000, 3), "three edges passed");
    assert_eq!(u.pulses(), 4);
    assert_eq!(u.next(), 14_000);
    // Deactivation stops the pulses and clears the status.
    m[ACTIVATION] = 0;
    u.activation_written(&mut m, 13_600);
    assert!(!u.active());
    assert_eq!(m[ACTIVATION_STATUS], 0);
    assert_eq!(u.due(&mut m, 20_000), None);
}

#[test]
fn a_start_time_in_the_past_starts_at_the_next_whole_cycle_and_says_so() {
    let mut m = mem();
    let mut u = SyncUnit::default();
    activate(&mut m, &mut u, 1_000, 1_000, 5_500);
    assert_eq!(u.next(), 6_000);
    assert_ne!(m[ACTIVATION_STATUS] & STATUS_START_IN_PAST, 0);
}

#[test]
fn a_zero_cycle_is_a_single_shot_and_pdi_control_keeps_the_unit_off() {
    let mut m = mem();
    let mut u = SyncUnit::default();
    activate(&mut m, &mut u, 2_000, 0, 0);
    assert_eq!(u.due(&mut m, 5_000).map(|e| e.count), Some(1));
    assert!(!u.active());
    assert_eq!(u.due(&mut m, 9_000), None);
    let mut u = SyncUnit::default();
    m[CYCLIC_UNIT_CONTROL] = 0x01;
    m[ACTIVATION] = ACTIVATE_CYCLIC | ACTIVATE_SYNC0;
    u.activation_written(&mut m, 0);
    assert!(!u.active(), "the PDI owns the unit");
}

#[test]
fn the_setup_reads_the_assign_activate_word_and_the_cycles() {
    let mut m = mem();
    m[CYCLIC_UNIT_CONTROL..CYCLIC_UNIT_CONTROL + 2].copy_from_slice(&0x0700u16.to_le_bytes());
    m[SYNC0_CYCLE_TIME..SYNC0_CYCLE_TIME + 4].copy_from_slice(&1_000_000u32.to_le_bytes());
    m[SYNC1_CYCLE_TIME..SYNC1_CYCLE_TIME + 4].copy_from_slice(&500_000u32.to_le_bytes());
    let s = SyncUnit::setup(&m);
    assert!(s.cyclic && s.sync0 && s.sync1 && !s.pdi_controlled);
    assert_eq!((s.sync0_cycle_ns, s.sync1_cycle_ns), (1_000_000, 500_000));
}
