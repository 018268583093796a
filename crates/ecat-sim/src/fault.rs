//! Fault injection, seeded and scriptable over time. Link level: random frame drops and
//! corruption, forced working-counter errors, the link down for a period, and a SubDevice
//! losing power (the line ends before it while it is off; it comes back in INIT with station
//! address 0, as after a real power loss). Application level: at a scheduled time an
//! [`AppFault`] (a drive faulting, an encoder glitch, the F/T sensor stuck, NaN-like, saturated
//! or over range, or healed) is handed to one device's [`Application::inject_fault`](crate::app::Application::inject_fault).

use rand_core::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::app::AppFault;
use crate::esc::frame::Command;

/// A scheduled fault.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FaultKind {
    /// No frame passes (dropped) during the event.
    LinkDown,
    /// SubDevice `device` (0-based position) is without power during the event.
    PowerLoss {
        /// Position of the device in the line.
        device: usize,
    },
    /// Every frame during the event gets a wrong working counter on its first datagram.
    WkcError,
    /// At `at_ns` (once; the duration is not used) device `device` gets an application fault.
    App {
        /// Position of the device in the line.
        device: usize,
        /// The fault handed to its application.
        fault: AppFault,
    },
}

/// What the injector asks of the line before a frame enters it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Action {
    /// The device at this position has power again: reboot it (INIT, station address 0).
    PowerRestored(usize),
    /// Hand `fault` to the application of the device at `device`.
    App {
        /// Position of the device in the line.
        device: usize,
        /// The fault.
        fault: AppFault,
    },
}

/// A fault active from `at_ns` for `duration_ns` of bus time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultEvent {
    /// Start (bus time).
    pub at_ns: u64,
    /// Duration.
    pub duration_ns: u64,
    /// What happens.
    pub kind: FaultKind,
}

impl FaultEvent {
    fn active(&self, now: u64) -> bool {
        now >= self.at_ns && now < self.at_ns.saturating_add(self.duration_ns)
    }
}

/// The fault plan: rates per frame (0..=1) and scheduled events.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FaultPlan {
    /// Seed of the random faults.
    pub seed: u64,
    /// Probability a frame is lost.
    pub drop_rate: f64,
    /// Probability a returned frame has one bit flipped in a datagram's data.
    pub corrupt_rate: f64,
    /// Probability a returned frame's process-data working counter (its first logical
    /// datagram's, else its first datagram's) is off by one.
    pub wkc_error_rate: f64,
    /// Scheduled events.
    pub events: Vec<FaultEvent>,
}

/// What the injector decided for one frame before it enters the line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Verdict {
    /// Drop the frame.
    pub drop: bool,
    /// Devices from this position on are unreachable (first unpowered device).
    pub line_ends_at: Option<usize>,
}

/// Applies a [`FaultPlan`] frame by frame.
#[derive(Debug, Clone)]
pub struct FaultInjector {
    plan: FaultPlan,
    rng: Xoshiro256PlusPlus,
    /// Devices currently without power.
    unpowered: Vec<bool>,
    /// Per event: an application fault already delivered.
    fired: Vec<bool>,
}

fn chance(rng: &mut Xoshiro256PlusPlus, p: f64) -> bool {
    p > 0.0 && ((rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64) < p
}

impl FaultInjector {
    /// An injector for `devices` SubDevices.
    pub fn new(plan: FaultPlan, devices: usize) -> Self {
        let rng = Xoshiro256PlusPlus::seed_from_u64(plan.seed);
        let fired = vec![false; plan.events.len()];
        Self {
            plan,
            rng,
            unpowered: vec![false; devices],
            fired,
        }
    }

    /// Decide the fate of a frame at bus time `now`. `act` receives what the line must do
    /// first: devices whose power came back since the last frame (the caller reboots them), and
    /// the application faults that fell due, in the plan's order.
    pub fn before(&mut self, now: u64, mut act: impl FnMut(Action)) -> Verdict {
        let mut link_down = false;
        for dev in 0..self.unpowered.len() {
            let off = self.plan.events.iter().any(|e| {
                matches!(e.kind, FaultKind::PowerLoss { device } if device == dev) && e.active(now)
            });
            if self.unpowered[dev] && !off {
                act(Action::PowerRestored(dev));
            }
            self.unpowered[dev] = off;
        }
        for (e, fired) in self.plan.events.iter().zip(self.fired.iter_mut()) {
            if let FaultKind::App { device, fault } = e.kind
                && !*fired
                && now >= e.at_ns
            {
                *fired = true;
                act(Action::App { device, fault });
            }
        }
        for e in &self.plan.events {
            if e.kind == FaultKind::LinkDown && e.active(now) {
                link_down = true;
            }
        }
        let drop = link_down || chance(&mut self.rng, self.plan.drop_rate);
        Verdict {
            drop,
            line_ends_at: self.unpowered.iter().position(|&u| u),
        }
    }

    /// Damage a returned EtherCAT payload (datagram chain of `body_len` bytes after the 2-byte
    /// header) according to the plan.
    pub fn after(&mut self, now: u64, payload: &mut [u8]) {
        let forced = self
            .plan
            .events
            .iter()
            .any(|e| e.kind == FaultKind::WkcError && e.active(now));
        if (forced || chance(&mut self.rng, self.plan.wkc_error_rate))
            && let Some(at) = first_wkc_offset(payload)
        {
            let w = u16::from_le_bytes([payload[at], payload[at + 1]]).wrapping_add(1);
            payload[at..at + 2].copy_from_slice(&w.to_le_bytes());
        }
        if chance(&mut self.rng, self.plan.corrupt_rate) && payload.len() > 12 {
            // Flip one bit of the first datagram's data or working counter.
            let span = payload.len() - 12;
            let at = 12 + (self.rng.next_u64() as usize) % span;
            let bit = (self.rng.next_u64() % 8) as u8;
            payload[at] ^= 1 << bit;
        }
    }
}

/// The working counter a WKC fault corrupts: the first process-data (logical: LRD, LWR, LRW)
/// datagram's — the one a MainDevice checks — or, in a frame without one, the first datagram's.
fn first_wkc_offset(payload: &[u8]) -> Option<usize> {
    let mut at = 2;
    let mut first = None;
    while at + 10 <= payload.len() {
        let len = usize::from(u16::from_le_bytes([payload[at + 6], payload[at + 7]]) & 0x07FF);
        let wkc = at + 10 + len;
        if wkc + 2 > payload.len() {
            break;
        }
        let logical = matches!(
            Command::from_u8(payload[at]),
            Some(Command::Lrd | Command::Lwr | Command::Lrw)
        );
        if logical {
            return Some(wkc);
        }
        first.get_or_insert(wkc);
        if payload[at + 7] & 0x80 == 0 {
            break;
        }
        at = wkc + 2;
    }
    first
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drop_rate_is_seeded_and_close_to_the_rate() {
        let plan = FaultPlan {
            seed: 7,
            drop_rate: 0.25,
            ..FaultPlan::default()
        };
        let mut a = FaultInjector::new(plan.clone(), 1);
        let mut b = FaultInjector::new(plan, 1);
        let da: Vec<bool> = (0..4000).map(|t| a.before(t, |_| {}).drop).collect();
        let db: Vec<bool> = (0..4000).map(|t| b.before(t, |_| {}).drop).collect();
        assert_eq!(da, db);
        let n = da.iter().filter(|&&d| d).count();
        assert!((900..1100).contains(&n), "{n} drops of 4000");
    }

    #[test]
    fn scheduled_link_down_and_power_loss() {
        let plan = FaultPlan {
            events: vec![
                FaultEvent {
                    at_ns: 100,
                    duration_ns: 50,
                    kind: FaultKind::LinkDown,
                },
                FaultEvent {
                    at_ns: 200,
                    duration_ns: 100,
                    kind: FaultKind::PowerLoss { device: 1 },
                },
            ],
            ..FaultPlan::default()
        };
        let mut f = FaultInjector::new(plan, 3);
        assert!(!f.before(99, |_| {}).drop);
        assert!(f.before(100, |_| {}).drop);
        assert!(!f.before(150, |_| {}).drop);
        assert_eq!(f.before(250, |_| {}).line_ends_at, Some(1));
        let mut restored = Vec::new();
        assert_eq!(f.before(300, |a| restored.push(a)).line_ends_at, None);
        assert_eq!(restored, vec![Action::PowerRestored(1)]);
    }

    #[test]
    fn application_faults_are_delivered_once_when_due_in_plan_order() {
        use crate::app::FtFault;
        let ev = |at_ns, device, fault| FaultEvent {
            at_ns,
            duration_ns: 0,
            kind: FaultKind::App { device, fault },
        };
        let plan = FaultPlan {
            events: vec![
                ev(100, 7, AppFault::Sensor(FtFault::NanLike)),
                ev(100, 2, AppFault::DriveFault { code: 0x7500 }),
                ev(300, 7, AppFault::Sensor(FtFault::None)),
            ],
            ..FaultPlan::default()
        };
        let mut f = FaultInjector::new(plan, 8);
        let mut seen = Vec::new();
        f.before(99, |a| seen.push(a));
        assert!(seen.is_empty());
        // A late frame still delivers what fell due meanwhile, once.
        f.before(150, |a| seen.push(a));
        f.before(200, |a| seen.push(a));
        assert_eq!(
            seen,
            vec![
                Action::App {
                    device: 7,
                    fault: AppFault::Sensor(FtFault::NanLike)
                },
                Action::App {
                    device: 2,
                    fault: AppFault::DriveFault { code: 0x7500 }
                },
            ]
        );
        seen.clear();
        f.before(1000, |a| seen.push(a));
        assert_eq!(
            seen,
            vec![Action::App {
                device: 7,
                fault: AppFault::Sensor(FtFault::None)
            }]
        );
    }

    #[test]
    fn forced_wkc_error_changes_first_wkc() {
        let plan = FaultPlan {
            events: vec![FaultEvent {
                at_ns: 0,
                duration_ns: 10,
                kind: FaultKind::WkcError,
            }],
            ..FaultPlan::default()
        };
        let mut f = FaultInjector::new(plan, 1);
        let mut p = crate::esc::frame::FrameBuilder::udp()
            .physical(crate::esc::frame::Command::Brd, 0, 0, 0, &[0; 2])
            .build();
        f.after(5, &mut p);
        assert_eq!(crate::esc::frame::datagrams(&p).next().unwrap().wkc, 1);
    }
}
