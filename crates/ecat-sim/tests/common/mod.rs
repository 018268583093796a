//! What the ethercrab tests against the arm share: the PDU storage ethercrab's MainDevice takes,
//! a clock for it, and the loop that carries its frames to the in-process bus until its future
//! completes.

// Each test binary that includes this module uses a part of it.
#![allow(dead_code)]

use std::future::Future;
use std::pin::pin;
use std::sync::OnceLock;
use std::task::{Context, Poll, Waker};
use std::time::{Duration, Instant};

use ecat_sim::{Bus, Outcome};
use ethercrab::{PduRx, PduStorage, PduTx};

pub const MAX_SUBDEVICES: usize = 8;
pub const MAX_PDU_DATA: usize = PduStorage::element_size(1100);
pub const MAX_FRAMES: usize = 16;
pub const PDI_LEN: usize = 256;

pub static PDU_STORAGE: PduStorage<MAX_FRAMES, MAX_PDU_DATA> = PduStorage::new();

pub fn now_ns() -> u64 {
    static START: OnceLock<Instant> = OnceLock::new();
    START.get_or_init(Instant::now).elapsed().as_nanos() as u64
}

pub fn run<F: Future>(fut: F, bus: &mut Bus, tx: &mut PduTx<'_>, rx: &mut PduRx<'_>) -> F::Output {
    run_observed(fut, bus, tx, rx, |_| ())
}

/// As [`run`], with `sent` shown every frame as ethercrab sent it, before the bus processes it
/// (the benches capture the cyclic frame this way).
pub fn run_observed<F: Future>(
    fut: F,
    bus: &mut Bus,
    tx: &mut PduTx<'_>,
    rx: &mut PduRx<'_>,
    mut sent: impl FnMut(&[u8]),
) -> F::Output {
    let mut fut = pin!(fut);
    let mut cx = Context::from_waker(Waker::noop());
    let deadline = Instant::now() + Duration::from_secs(60);
    let mut buf = Vec::with_capacity(1600);
    loop {
        if let Poll::Ready(v) = fut.as_mut().poll(&mut cx) {
            return v;
        }
        while let Some(frame) = tx.next_sendable_frame() {
            buf.clear();
            frame
                .send_blocking(|bytes| {
                    buf.extend_from_slice(bytes);
                    Ok(bytes.len())
                })
                .expect("send");
            sent(&buf);
            if bus.process(&mut buf) == Outcome::Reply {
                rx.receive_frame(&buf).expect("receive");
            }
        }
        bus.tick();
        assert!(
            Instant::now() < deadline,
            "ethercrab did not finish within 60 s"
        );
    }
}
