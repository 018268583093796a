use iaac_proto::ethercat::{SM_INPUT_PARAMETER as IN, SM_OUTPUT_PARAMETER as OUT};

use super::*;
use crate::app::AlState;

fn od() -> ObjectDictionary {
    let mut od = ObjectDictionary::new();
    insert_objects(&mut od, true).unwrap();
    od
}

fn dc(cycle: u32) -> SyncSetup {
    SyncSetup {
        cyclic: true,
        sync0: true,
        sync0_cycle_ns: cycle,
        ..SyncSetup::default()
    }
}

fn value(od: &ObjectDictionary, index: u16, s: u8) -> i64 {
    od.value(od.slot(index, s).unwrap())
}

fn write(od: &mut ObjectDictionary, sync: &mut Sync, index: u16, s: u8, v: &[u8]) {
    od.sdo_write(index, s, v, AlState::PreOp).unwrap();
    sync.written(index, s);
}

#[test]
fn the_objects_have_the_etg_1020_layout_and_are_written_in_pre_op_only() {
    let mut od = od();
    for index in [OUT, IN] {
        assert_eq!(value(&od, index, 0), 0x20);
        assert_eq!(value(&od, index, sub::SYNC_TYPES_SUPPORTED), 0x0027);
        assert_eq!(
            value(&od, index, sub::MIN_CYCLE_TIME),
            i64::from(MIN_CYCLE_NS)
        );
        assert_eq!(value(&od, index, sub::SYNC_TYPE), 0, "free run at power-on");
    }
    assert_eq!(
        value(
            &od,
            ERROR_SETTINGS,
            error_settings::SYNC_ERROR_COUNTER_LIMIT
        ),
        i64::from(DEFAULT_SYNC_ERROR_LIMIT)
    );
    assert!(
        od.sdo_write(OUT, sub::SYNC_TYPE, &[2, 0], AlState::PreOp)
            .is_ok()
    );
    assert_eq!(
        od.sdo_write(OUT, sub::SYNC_TYPE, &[2, 0], AlState::SafeOp),
        Err(crate::coe::abort::DEVICE_STATE)
    );
    assert_eq!(
        od.sdo_write(OUT, sub::SYNC_TYPE, &[3, 0], AlState::PreOp),
        Err(crate::coe::abort::VALUE_RANGE),
        "SYNC1 mode is not supported"
    );
    assert_eq!(
        od.sdo_write(OUT, sub::SM_EVENT_MISSED, &[0, 0], AlState::PreOp),
        Err(crate::coe::abort::READ_ONLY)
    );
}

#[test]
fn left_alone_the_mode_follows_the_sync_unit() {
    let mut od = od();
    let mut s = Sync::new(&od).unwrap();
    s.check(&mut od, &SyncSetup::default()).unwrap();
    assert!(!s.is_dc());
    s.check(&mut od, &dc(1_000_000)).unwrap();
    assert!(s.is_dc());
    for index in [OUT, IN] {
        assert_eq!(value(&od, index, sub::SYNC_TYPE), 2);
        assert_eq!(value(&od, index, sub::CYCLE_TIME), 1_000_000);
        assert_eq!(value(&od, index, sub::SYNC0_CYCLE_TIME), 1_000_000);
    }
}

#[test]
fn a_later_bring_up_may_run_another_cycle_unless_the_cycle_time_was_written() {
    let mut od = od();
    let mut s = Sync::new(&od).unwrap();
    // The device settles 0x1C32:02 at the first cycle; a second MainDevice (or the same one
    // at another rate) that writes nothing runs its own.
    s.check(&mut od, &dc(250_000)).unwrap();
    s.leave();
    s.check(&mut od, &dc(125_000)).unwrap();
    assert_eq!(value(&od, OUT, sub::CYCLE_TIME), 125_000);
    // A cycle time the MainDevice wrote holds SYNC0 to it.
    write(
        &mut od,
        &mut s,
        OUT,
        sub::CYCLE_TIME,
        &1_000_000u32.to_le_bytes(),
    );
    s.leave();
    assert_eq!(
        s.check(&mut od, &dc(125_000)),
        Err(al_status::DC_INVALID_SYNC_CYCLE_TIME)
    );
    s.check(&mut od, &dc(1_000_000)).unwrap();
}

#[test]
fn bad_dc_setups_are_refused_with_the_standard_codes() {
    // DC asked for, SYNC0 off.
    let mut od = od();
    let mut s = Sync::new(&od).unwrap();
    write(&mut od, &mut s, OUT, sub::SYNC_TYPE, &[2, 0]);
    assert_eq!(
        s.check(&mut od, &SyncSetup::default()),
        Err(al_status::INVALID_DC_SYNC_CONFIG)
    );
    // Free run asked for, SYNC0 on.
    let mut od2 = self::od();
    let mut s2 = Sync::new(&od2).unwrap();
    write(&mut od2, &mut s2, OUT, sub::SYNC_TYPE, &[0, 0]);
    assert_eq!(
        s2.check(&mut od2, &dc(1_000_000)),
        Err(al_status::INVALID_DC_SYNC_CONFIG)
    );
    // A zero cycle, a cycle below the minimum, a cycle time that is not SYNC0's, a shift
    // outside the cycle.
    let mut od = self::od();
    let mut s = Sync::new(&od).unwrap();
    assert_eq!(
        s.check(&mut od, &dc(0)),
        Err(al_status::INVALID_DC_SYNC_CONFIG)
    );
    assert_eq!(
        s.check(&mut od, &dc(MIN_CYCLE_NS - 1)),
        Err(al_status::DC_INVALID_SYNC_CYCLE_TIME)
    );
    assert_eq!(value(&od, OUT, sub::CYCLE_TIME_TOO_SMALL), 1);
    write(
        &mut od,
        &mut s,
        OUT,
        sub::CYCLE_TIME,
        &500_000u32.to_le_bytes(),
    );
    assert_eq!(
        s.check(&mut od, &dc(1_000_000)),
        Err(al_status::DC_INVALID_SYNC_CYCLE_TIME)
    );
    write(&mut od, &mut s, OUT, sub::CYCLE_TIME, &0u32.to_le_bytes());
    write(
        &mut od,
        &mut s,
        IN,
        sub::SHIFT_TIME,
        &1_000_000u32.to_le_bytes(),
    );
    assert_eq!(
        s.check(&mut od, &dc(1_000_000)),
        Err(al_status::INVALID_DC_SYNC_CONFIG)
    );
    assert!(!s.is_dc(), "a refused setup leaves the device free-running");
}

#[test]
fn outputs_apply_at_sync0_plus_shift_and_inputs_latch_at_their_shift() {
    let mut od = od();
    let mut s = Sync::new(&od).unwrap();
    write(
        &mut od,
        &mut s,
        OUT,
        sub::SHIFT_TIME,
        &20_000u32.to_le_bytes(),
    );
    write(
        &mut od,
        &mut s,
        IN,
        sub::SHIFT_TIME,
        &300_000u32.to_le_bytes(),
    );
    s.check(&mut od, &dc(1_000_000)).unwrap();
    s.outputs_written();
    s.edges(&mut od, 5_000_000, 1).unwrap();
    assert_eq!(s.next_due(5_010_000), None);
    assert_eq!(
        s.next_due(5_020_000),
        Some((5_020_000, Action::ApplyOutputs))
    );
    assert_eq!(s.next_due(5_299_999), None);
    assert_eq!(
        s.next_due(9_000_000),
        Some((5_300_000, Action::LatchInputs))
    );
    assert_eq!(s.next_due(9_000_000), None);
}

#[test]
fn missed_edges_count_and_past_the_limit_are_a_fatal_sync_error() {
    let mut od = od();
    let mut s = Sync::new(&od).unwrap();
    s.check(&mut od, &dc(1_000_000)).unwrap();
    // Not armed before the first outputs: no misses.
    s.edges(&mut od, 1_000_000, 3).unwrap();
    assert_eq!(value(&od, OUT, sub::SM_EVENT_MISSED), 0);
    s.outputs_written();
    s.edges(&mut od, 2_000_000, 1).unwrap();
    // Good cycles with a miss every other one: +3 −1 per pair, the limit 15 passed at the 8th.
    let mut t = 3_000_000;
    let mut failed_at = None;
    for k in 0..20 {
        let r = s.edges(&mut od, t, 1);
        t += 1_000_000;
        if r.is_err() {
            assert_eq!(r, Err(al_status::FATAL_SYNC_ERROR));
            failed_at = Some(k);
            break;
        }
        s.outputs_written();
        s.edges(&mut od, t, 1).unwrap();
        t += 1_000_000;
    }
    assert_eq!(failed_at, Some(7));
    assert_eq!(value(&od, OUT, sub::SM_EVENT_MISSED), 8);
    assert_eq!(value(&od, OUT, sub::SYNC_ERROR), 1);
    // A lump of edges after a stall counts each.
    let mut od = self::od();
    let mut s = Sync::new(&od).unwrap();
    s.check(&mut od, &dc(1_000_000)).unwrap();
    s.outputs_written();
    assert_eq!(
        s.edges(&mut od, 1_000_000, 4),
        Ok(()),
        "1 good + 3 missed = 9"
    );
    assert_eq!(value(&od, OUT, sub::SM_EVENT_MISSED), 3);
    assert_eq!(
        s.edges(&mut od, 2_000_000, 3),
        Err(al_status::FATAL_SYNC_ERROR)
    );
}
