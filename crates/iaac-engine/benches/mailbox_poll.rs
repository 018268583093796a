//! What the emergency poll (crates/iaac-engine/src/emergency.rs) costs the cycle thread on the
//! emulated arm, beside the cycle's own exchange: one step when the BRD of the SM1 status is
//! due and no mailbox holds a message (the quiet bus), and a sweep of the eight devices (eight
//! FPRDs of an empty SM1 status). Each through the in-process link, lock-step.
//!
//! `cargo bench -p iaac-engine --bench mailbox_poll -- --warm-up-time 1 --measurement-time 2`

#[path = "../tests/common/mod.rs"]
mod common;

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use ethercrab::{MainDevice, MainDeviceConfig, PduStorage, Timeouts};
use iaac_engine::bringup::{BusConfig, bring_up};
use iaac_engine::bus::{LinkDriver, Transport, timed_by_the_link};
use iaac_engine::emergency::{MailboxPoll, mailboxes};
use iaac_engine::engine::exchange;
use iaac_engine::stats::CycleStats;

fn bench(c: &mut Criterion) {
    let (Transport::InProcess(make), _end) = common::Sim::default().transport() else {
        unreachable!()
    };
    let storage = PduStorage::<16, { PduStorage::element_size(1100) }>::new();
    let (tx, rx, pdu_loop) = storage.try_split().unwrap();
    let md = MainDevice::new(
        pdu_loop,
        timed_by_the_link(Timeouts::default()),
        MainDeviceConfig {
            dc_static_sync_iterations: 0,
            ..MainDeviceConfig::default()
        },
    );
    let mut driver = LinkDriver::new(tx, rx, make(), 50_000);
    let (group, layout) = bring_up(&mut driver, &md, &BusConfig::default(), 1_000_000).unwrap();
    let found = mailboxes(&mut driver, &md, &group, &layout, Duration::from_secs(1));
    assert_eq!(found.len(), 8);
    let mut poll = MailboxPoll::new(found, 1_000_000);
    let mut stats = CycleStats::new(1_000_000);
    let mut g = c.benchmark_group("mailbox_poll");
    g.bench_function("cycle_exchange", |b| {
        b.iter(|| {
            let mut dc = None;
            black_box(exchange(
                &mut driver,
                &md,
                &group,
                &layout,
                &mut stats,
                &mut dc,
            ))
        })
    });
    g.bench_function("brd_step_quiet", |b| {
        b.iter(|| poll.poll(&mut driver, &md, black_box(0), 0))
    });
    g.bench_function("sweep_8_quiet", |b| {
        b.iter(|| poll.sweep(&mut driver, &md, 0))
    });
    assert_eq!(poll.count(), 0, "a quiet bus");
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
