//! The emulated arm behind the engine's [`FrameLink`]: ecat-sim's bus of seven CiA 402 drives
//! and the F/T sensor, built from ecat-sim's own configuration (the run's `[bus.emulator]`,
//! [`ecat_sim::config::Config`], with the run's clock and probe: see
//! [`crate::config::RunConfig::emulator_config`]).
//!
//! Clocks: on the virtual clock the bus runs on ecat-sim's virtual clock, which the engine
//! advances by one period per cycle (and by the bring-up frame time per bring-up frame), so a
//! run is deterministic; in real time each exchange brings the emulator up to the real time
//! elapsed.
//!
//! The emulated arm is the paper's SRS geometry (ecat-sim's `paper_arm`) with the configured
//! probe length; `arm.*` lengths other than the paper's change the engine's model only.

use std::sync::mpsc;

use ecat_sim::config::Config as SimConfig;
use ecat_sim::{AlState, Bus, Observer, Outcome, SubDevice, VirtualClock};
use iaac_engine::bus::{FrameLink, Transport};
use iaac_engine::clock::monotonic_ns;
use iaac_engine::ring::{LatestReader, latest_slot};

/// What the emulator looked like when the engine let go of the link.
#[derive(Debug, Clone, PartialEq)]
pub struct EmulatedEnd {
    /// AL state of each device, line order.
    pub al: Vec<AlState>,
    /// Frames the bus processed.
    pub frames: u64,
    /// Final joint positions of the world, rad.
    pub q: [f64; 7],
    /// Bus time at the end, ns.
    pub time_ns: u64,
}

/// The reading end of the emulated world's contact wrench: the noise-free wrench the F/T
/// sensor feels (sensor frame, N and N·m), stamped on `CLOCK_MONOTONIC` when the emulator
/// stepped. A CAN sensor emulator publishes it as its measurement.
pub type WorldReader = LatestReader<[f64; 6]>;

/// A world slot: the observer that publishes into it from the bus (install it with
/// [`Bus::observe`]) and its reading end.
pub fn world_slot() -> (Observer, WorldReader) {
    let (mut w, r) = latest_slot::<[f64; 6]>();
    // Wait-free: the world computes the wrench lazily and caches it (the sensor reads the same
    // value), the slot write is one atomic swap.
    let observer = move |world: &mut ecat_sim::World| {
        let wrench: [f64; 6] = world.sensor_wrench().into();
        w.publish(monotonic_ns(), wrench);
    };
    (Box::new(observer), r)
}

/// The emulated bus behind the engine's [`FrameLink`].
pub struct EmulatedLink {
    bus: Option<Bus>,
    /// The virtual clock's handle (`None` on real time).
    clock: Option<VirtualClock>,
    end: Option<mpsc::Sender<EmulatedEnd>>,
}

impl EmulatedLink {
    /// The bus (for inspection); `None` if it could not be built.
    pub fn bus(&self) -> Option<&Bus> {
        self.bus.as_ref()
    }

    /// The emulator's state now.
    pub fn end_state(&self) -> EmulatedEnd {
        match &self.bus {
            Some(bus) => EmulatedEnd {
                al: bus.devices().iter().map(SubDevice::al_state).collect(),
                frames: bus.frames(),
                q: *bus.world().joints(),
                time_ns: bus.now_ns(),
            },
            None => EmulatedEnd {
                al: Vec::new(),
                frames: 0,
                q: [0.0; 7],
                time_ns: 0,
            },
        }
    }
}

impl FrameLink for EmulatedLink {
    fn exchange(&mut self, frame: &mut [u8]) -> bool {
        // No bus (its construction failed after validation, which validation rules out): every
        // frame is lost and the engine's bring-up reports the bus missing.
        self.bus
            .as_mut()
            .is_some_and(|b| b.process(frame) == Outcome::Reply)
    }

    fn advance(&mut self, ns: u64) {
        // Virtual: one period (or one bring-up frame) of bus time. Real time: the clock has
        // moved by itself; the tick brings every device's dynamics up to it.
        if let Some(c) = &self.clock {
            c.advance(ns);
        }
        if let Some(b) = &mut self.bus {
            b.tick();
        }
    }
}

impl Drop for EmulatedLink {
    fn drop(&mut self) {
        if let Some(tx) = self.end.take() {
            let _ = tx.send(self.end_state());
        }
    }
}

/// The engine's in-process transport on the emulator `config` (validated: the bus is built on
/// the cycle thread), the receiver of its end state and the reading end of its world's contact
/// wrench.
pub fn transport(config: SimConfig) -> (Transport, mpsc::Receiver<EmulatedEnd>, WorldReader) {
    let (tx, rx) = mpsc::channel();
    let (observer, world_reader) = world_slot();
    let make = move || -> Box<dyn FrameLink> {
        let (bus, clock) = match config.build_bus() {
            Ok((mut b, c)) => {
                b.observe(observer);
                (Some(b), c)
            }
            Err(_) => (None, None),
        };
        Box::new(EmulatedLink {
            bus,
            clock,
            end: Some(tx),
        })
    };
    (Transport::InProcess(Box::new(make)), rx, world_reader)
}
