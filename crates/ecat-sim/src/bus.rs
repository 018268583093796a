//! A line of SubDevices and the shared [`World`]: a frame passes every device in order, each
//! handling every datagram of the frame before the frame moves on (as on the wire), and comes
//! back to the MainDevice from the last one. This is also the in-process link:
//! [`Bus::process`] turns a frame into its reply in place.

use crate::clock::Clock;
use crate::esc::frame::{self, Command, DATAGRAM_HEADER_LEN, ECAT_HEADER_LEN, FrameError, WKC_LEN};
use crate::fault::{Action, FaultInjector, FaultPlan};
use crate::subdevice::{DatagramHeader, SubDevice};
use crate::world::World;

/// Processing delay modelled per device and direction (for the DC receive times).
pub const HOP_NS: u64 = 500;

/// What became of a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// The frame was processed in place and is the reply.
    Reply,
    /// The frame was not accepted; no reply.
    Malformed(FrameError),
    /// The frame was lost to an injected fault; no reply.
    Lost,
}

/// Called with the world each time the devices have moved it: after every frame the line
/// processed and every [`Bus::tick`] (see [`Bus::observe`]). It runs on the bus's thread, inside
/// the frame's turnaround, so it must be short and must not block.
pub type Observer = Box<dyn FnMut(&mut World) + Send>;

/// A line of emulated SubDevices.
pub struct Bus {
    devices: Vec<SubDevice>,
    world: World,
    clock: Box<dyn Clock>,
    faults: Option<FaultInjector>,
    reachable: usize,
    frames: u64,
    observer: Option<Observer>,
}

impl core::fmt::Debug for Bus {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Bus")
            .field("devices", &self.devices.len())
            .field("frames", &self.frames)
            .finish_non_exhaustive()
    }
}

impl Bus {
    /// A line of `devices` (position 0 next to the MainDevice) sharing `world`, timed by `clock`.
    pub fn new(devices: Vec<SubDevice>, world: World, clock: Box<dyn Clock>) -> Self {
        let mut bus = Self {
            reachable: devices.len(),
            devices,
            world,
            clock,
            faults: None,
            frames: 0,
            observer: None,
        };
        bus.set_line_end(bus.reachable);
        bus
    }

    /// Inject faults according to `plan`.
    pub fn with_faults(mut self, plan: FaultPlan) -> Self {
        self.faults = Some(FaultInjector::new(plan, self.devices.len()));
        self
    }

    /// Let `observer` see the world after every processed frame and every tick (for a reader
    /// of the world's state outside the bus, e.g. a second sensor emulated beside it).
    pub fn observe(&mut self, observer: Observer) {
        self.observer = Some(observer);
    }

    fn notify(&mut self) {
        if let Some(o) = &mut self.observer {
            o(&mut self.world);
        }
    }

    /// The devices, in line order.
    pub fn devices(&self) -> &[SubDevice] {
        &self.devices
    }

    /// The devices, mutable.
    pub fn devices_mut(&mut self) -> &mut [SubDevice] {
        &mut self.devices
    }

    /// The shared world.
    pub fn world(&self) -> &World {
        &self.world
    }

    /// The shared world, mutable.
    pub fn world_mut(&mut self) -> &mut World {
        &mut self.world
    }

    /// The bus clock's current time.
    pub fn now_ns(&self) -> u64 {
        self.clock.now_ns()
    }

    /// Frames processed so far (replied or not).
    pub fn frames(&self) -> u64 {
        self.frames
    }

    fn set_line_end(&mut self, reachable: usize) {
        self.reachable = reachable;
        for (i, d) in self.devices.iter_mut().enumerate() {
            d.esc_mut().set_last_in_line(i + 1 >= reachable);
        }
    }

    /// Advance every reachable device to the current bus time without a frame (for a virtual
    /// clock: call after advancing it when no frame is due, so watchdogs and dynamics run).
    pub fn tick(&mut self) {
        let now = self.clock.now_ns();
        for d in self.devices.iter_mut().take(self.reachable) {
            d.advance(now, &mut self.world);
        }
        self.notify();
    }

    /// Process an Ethernet frame in place. On [`Outcome::Reply`] the buffer holds the reply
    /// (source MAC marked as an ESC does).
    pub fn process(&mut self, frame: &mut [u8]) -> Outcome {
        let off = match frame::ethercat_offset(frame) {
            Ok(o) => o,
            Err(e) => return Outcome::Malformed(e),
        };
        let out = self.process_ecat(&mut frame[off..]);
        if out == Outcome::Reply {
            frame::mark_source_mac(frame);
        }
        out
    }

    /// Process an EtherCAT payload (EtherCAT header onwards, as in a UDP datagram) in place.
    pub fn process_ecat(&mut self, payload: &mut [u8]) -> Outcome {
        self.frames += 1;
        let now = self.clock.now_ns();
        let mut line_end = self.devices.len();
        if let Some(f) = self.faults.as_mut() {
            let (devices, world) = (&mut self.devices, &mut self.world);
            let v = f.before(now, |a| match a {
                Action::PowerRestored(d) => devices[d].power_cycle(),
                Action::App { device, fault } => {
                    // The configuration checks that the fault fits the device; an unfit one is
                    // ignored, as the application reports. The device is brought to `now`
                    // first, so a fault with a duration starts now, not at its last frame.
                    if let Some(d) = devices.get_mut(device) {
                        d.advance(now, world);
                        let _ = d.app_mut().inject_fault(fault);
                    }
                }
            });
            line_end = v.line_ends_at.unwrap_or(devices.len());
            if v.drop {
                if line_end != self.reachable {
                    self.set_line_end(line_end);
                }
                return Outcome::Lost;
            }
        }
        if line_end != self.reachable {
            self.set_line_end(line_end);
        }
        let body_len = match frame::validate(payload) {
            Ok(l) => l,
            Err(e) => return Outcome::Malformed(e),
        };
        let n = self.reachable;
        let body = &mut payload[ECAT_HEADER_LEN..ECAT_HEADER_LEN + body_len];
        for (i, dev) in self.devices.iter_mut().take(n).enumerate() {
            dev.advance(now, &mut self.world);
            let i64_ = i as u64;
            let p0 = dev.esc().local_time(now + i64_ * HOP_NS);
            let p1 = (i + 1 < n).then(|| {
                dev.esc()
                    .local_time(now + (2 * n as u64 - 2 - i64_) * HOP_NS)
            });
            dev.begin_frame([Some(p0), p1, None, None]);
            process_datagrams(dev, body, &mut self.world);
        }
        if let Some(f) = self.faults.as_mut() {
            f.after(now, payload);
        }
        self.notify();
        Outcome::Reply
    }
}

/// Walk the (validated) datagram chain of `body` through one device.
fn process_datagrams(dev: &mut SubDevice, body: &mut [u8], world: &mut World) {
    let mut rest = body;
    loop {
        if rest.len() < DATAGRAM_HEADER_LEN + WKC_LEN {
            return;
        }
        let word = u16::from_le_bytes([rest[6], rest[7]]);
        let len = usize::from(word & 0x07FF);
        let total = DATAGRAM_HEADER_LEN + len + WKC_LEN;
        if rest.len() < total {
            return;
        }
        let (dg, tail) = core::mem::take(&mut rest).split_at_mut(total);
        rest = tail;
        if let Some(command) = Command::from_u8(dg[0]) {
            let (head, data_wkc) = dg.split_at_mut(DATAGRAM_HEADER_LEN);
            let (data, wkc_bytes) = data_wkc.split_at_mut(len);
            let mut header = DatagramHeader {
                command,
                address: u32::from_le_bytes([head[2], head[3], head[4], head[5]]),
            };
            let mut wkc = u16::from_le_bytes([wkc_bytes[0], wkc_bytes[1]]);
            dev.process(&mut header, data, &mut wkc, world);
            head[2..6].copy_from_slice(&header.address.to_le_bytes());
            wkc_bytes.copy_from_slice(&wkc.to_le_bytes());
        }
        // Undefined commands pass unchanged, as through a real ESC.
        if word & 0x8000 == 0 {
            return;
        }
    }
}

#[cfg(test)]
mod tests;
