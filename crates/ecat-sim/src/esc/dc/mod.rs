//! Distributed clocks (ETG.1000.4 §6.8, ETG.1000.3 §4.8), present when the ESC advertises DC in
//! 0x0008 bits 2–3: the device's free-running local clock, the port receive times for the
//! propagation-delay measurement, the system time and its offset and delay, the time control
//! loop (drift compensation) and, in [`sync`], the sync unit that raises SYNC0/SYNC1 from the
//! system time.
//!
//! The register addresses are defined here once, in the ESC datasheets' names.

pub mod sync;

/// Receive Time Port 0 (a write latches the receive times of every port).
pub const RECEIVE_TIME_PORT0: usize = 0x0900;
/// System Time (64 bit): read the local copy, write to compare (time control loop).
pub const SYSTEM_TIME: usize = 0x0910;
/// Receive Time ECAT Processing Unit (64 bit).
pub const RECEIVE_TIME_ECAT_PU: usize = 0x0918;
/// System Time Offset (64 bit).
pub const SYSTEM_TIME_OFFSET: usize = 0x0920;
/// System Time Delay (32 bit): the propagation delay from the reference clock.
pub const SYSTEM_TIME_DELAY: usize = 0x0928;
/// System Time Difference (32 bit, bit 31 set when the local copy is ahead).
pub const SYSTEM_TIME_DIFFERENCE: usize = 0x092C;
/// Speed Counter Start (16 bit): the control loop's bandwidth; a write resets the loop.
pub const SPEED_COUNTER_START: usize = 0x0930;
/// Speed Counter Diff (16 bit, signed): the frequency correction in force.
pub const SPEED_COUNTER_DIFF: usize = 0x0932;
/// System Time Difference Filter Depth (8 bit).
pub const SYSTEM_TIME_DIFFERENCE_FILTER_DEPTH: usize = 0x0934;
/// Speed Counter Filter Depth (8 bit).
pub const SPEED_COUNTER_FILTER_DEPTH: usize = 0x0935;

/// Reset value of 0x0930.
pub const SPEED_COUNTER_START_RESET: u16 = 0x1000;
/// Reset value of 0x0934.
pub const DIFFERENCE_FILTER_DEPTH_RESET: u8 = 4;
/// Reset value of 0x0935.
pub const SPEED_FILTER_DEPTH_RESET: u8 = 12;

/// Units of 0x0932: the frequency correction in steps of this many parts per billion.
pub const SPEED_DIFF_PPB: i64 = 10;
/// The largest frequency correction the control loop applies, parts per billion (±1000 ppm).
pub const MAX_RATE_PPB: i64 = 1_000_000;
/// Writes of 0x0910 closer together than this (local ns) correct the phase only: too short an
/// interval to measure a frequency.
pub const MIN_RATE_INTERVAL_NS: u64 = 1_000;

pub(crate) fn get_u64(mem: &[u8], at: usize) -> u64 {
    let mut b = [0u8; 8];
    b.copy_from_slice(&mem[at..at + 8]);
    u64::from_le_bytes(b)
}

pub(crate) fn get_u32(mem: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([mem[at], mem[at + 1], mem[at + 2], mem[at + 3]])
}

/// The clock's reset values (0x0930, 0x0934, 0x0935), at power-on.
pub fn reset_registers(mem: &mut [u8]) {
    mem[SPEED_COUNTER_START..SPEED_COUNTER_START + 2]
        .copy_from_slice(&SPEED_COUNTER_START_RESET.to_le_bytes());
    mem[SYSTEM_TIME_DIFFERENCE_FILTER_DEPTH] = DIFFERENCE_FILTER_DEPTH_RESET;
    mem[SPEED_COUNTER_FILTER_DEPTH] = SPEED_FILTER_DEPTH_RESET;
}

/// The DC unit's clock. Its free-running local clock is the bus time scaled by the device's
/// oscillator error (`drift_ppb`) plus `local_base_ns` (a per-device start offset, so the
/// masters' offset computation has something to do). The system time is the local time plus
/// the offset 0x0920 plus what the time control loop has corrected: a phase `correction_ns` and
/// a frequency `rate_ppb` running since local time `rate_since`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Dc {
    /// Offset of this device's local clock from the bus clock.
    pub local_base_ns: u64,
    /// Oscillator error of the local clock, parts per billion (positive: it runs fast).
    pub drift_ppb: i64,
    /// Phase correction of the control loop, ns (frequency corrections folded in).
    pub correction_ns: i64,
    /// Frequency correction of the control loop, parts per billion.
    pub rate_ppb: i64,
    /// Local time from which `rate_ppb` runs.
    pub rate_since: u64,
    /// Local time of the last write of 0x0910, if any since the loop was reset.
    pub last_write: Option<u64>,
    /// The filtered difference (0x092C before the sign encoding), ns × 256.
    pub filtered: i64,
}

fn scale(ns: u64, ppb: i64) -> i64 {
    ((i128::from(ns) * i128::from(ppb)) / 1_000_000_000) as i64
}

impl Dc {
    /// A clock starting `local_base_ns` ahead of the bus, running `drift_ppb` fast.
    pub fn new(local_base_ns: u64, drift_ppb: i64) -> Self {
        Dc {
            local_base_ns,
            drift_ppb,
            ..Dc::default()
        }
    }

    /// The control loop back to its reset state (power-on, a write of 0x0930).
    pub fn reset_loop(&mut self) {
        self.correction_ns = 0;
        self.rate_ppb = 0;
        self.rate_since = 0;
        self.last_write = None;
        self.filtered = 0;
    }

    /// Local time of the device when the bus clock reads `bus_ns`.
    pub fn local(&self, bus_ns: u64) -> u64 {
        bus_ns
            .wrapping_add(self.local_base_ns)
            .wrapping_add(scale(bus_ns, self.drift_ppb) as u64)
    }

    /// The correction at local time `local`.
    fn corrected(&self, local: u64) -> i64 {
        self.correction_ns
            .wrapping_add(scale(local.saturating_sub(self.rate_since), self.rate_ppb))
    }

    /// The system time (0x0910) at local time `local`.
    pub fn system_time(&self, mem: &[u8], local: u64) -> u64 {
        local
            .wrapping_add(get_u64(mem, SYSTEM_TIME_OFFSET))
            .wrapping_add(self.corrected(local) as u64)
    }

    /// The bus time at which the system time reaches `system`, from the pair (`bus_ns`,
    /// `system_now`) of the same instant (exact to the nanosecond over the short spans the sync
    /// unit asks about).
    pub fn bus_time_of(&self, system: u64, bus_ns: u64, system_now: u64) -> u64 {
        bus_ns.saturating_sub(system_now.saturating_sub(system))
    }

    /// Refresh 0x0910 before it is read.
    pub fn refresh_system_time(&self, mem: &mut [u8], local: u64) {
        let st = self.system_time(mem, local);
        mem[SYSTEM_TIME..SYSTEM_TIME + 8].copy_from_slice(&st.to_le_bytes());
    }

    /// A write to 0x0900: latch the receive times of the frame at each port (local times, 32 bit)
    /// and the 64-bit receive time of the processing unit. Closed ports keep 0.
    pub fn latch(&self, mem: &mut [u8], port_times: [Option<u64>; 4]) {
        for (p, t) in port_times.iter().enumerate() {
            let v = t.map_or(0, |t| t as u32);
            let at = RECEIVE_TIME_PORT0 + 4 * p;
            mem[at..at + 4].copy_from_slice(&v.to_le_bytes());
        }
        let t0 = port_times[0].unwrap_or(0);
        mem[RECEIVE_TIME_ECAT_PU..RECEIVE_TIME_ECAT_PU + 8].copy_from_slice(&t0.to_le_bytes());
    }

    /// A write to 0x0930: the control loop starts over.
    pub fn speed_counter_written(&mut self, mem: &mut [u8]) {
        self.reset_loop();
        mem[SPEED_COUNTER_DIFF..SPEED_COUNTER_DIFF + 2].fill(0);
        mem[SYSTEM_TIME_DIFFERENCE..SYSTEM_TIME_DIFFERENCE + 4].fill(0);
    }

    /// A write to 0x0910 (`len` = 4 or 8 bytes written), the time control loop: compare the
    /// received system time plus the delay (0x0928) with the own system time, filter the
    /// difference into 0x092C (depth 0x0934; sign in bit 31, set when the local copy is ahead),
    /// correct a quarter of it in phase and, from the interval since the previous write, adjust
    /// the frequency by a quarter of the rate the difference shows (0x0932).
    pub fn system_time_written(&mut self, mem: &mut [u8], local: u64, len: usize) {
        let delay = u64::from(get_u32(mem, SYSTEM_TIME_DELAY));
        let own = self.system_time(mem, local);
        let diff: i64 = if len >= 8 {
            get_u64(mem, SYSTEM_TIME)
                .wrapping_add(delay)
                .wrapping_sub(own) as i64
        } else {
            let rx = get_u32(mem, SYSTEM_TIME);
            i64::from(rx.wrapping_add(delay as u32).wrapping_sub(own as u32) as i32)
        };
        let depth = u32::from(mem[SYSTEM_TIME_DIFFERENCE_FILTER_DEPTH].min(15));
        let step = diff.unsigned_abs() > 1 << 24;
        let d = diff.clamp(-(1 << 40), 1 << 40);
        self.filtered += ((d << 8) - self.filtered) >> depth;
        if self.last_write.is_none() || depth == 0 || step {
            // The first comparison, or a step (a new offset): the mean starts again.
            self.filtered = d << 8;
        }
        let mean = (self.filtered + 128) >> 8;
        let mag = mean.unsigned_abs().min(0x7FFF_FFFF) as u32;
        let reg = if mean < 0 { mag | 0x8000_0000 } else { mag };
        mem[SYSTEM_TIME_DIFFERENCE..SYSTEM_TIME_DIFFERENCE + 4].copy_from_slice(&reg.to_le_bytes());
        // Fold the frequency correction so far into the phase, then correct.
        self.correction_ns = self.corrected(local);
        self.rate_since = local;
        self.correction_ns = self.correction_ns.wrapping_add(diff / 4);
        if let Some(prev) = self.last_write {
            let dt = local.saturating_sub(prev);
            if dt >= MIN_RATE_INTERVAL_NS && !step {
                let step = (i128::from(diff) * 1_000_000_000 / i128::from(dt) / 4) as i64;
                self.rate_ppb = (self.rate_ppb + step).clamp(-MAX_RATE_PPB, MAX_RATE_PPB);
            }
        }
        self.last_write = Some(local);
        let speed =
            (self.rate_ppb / SPEED_DIFF_PPB).clamp(i64::from(i16::MIN), i64::from(i16::MAX));
        mem[SPEED_COUNTER_DIFF..SPEED_COUNTER_DIFF + 2]
            .copy_from_slice(&(speed as i16).to_le_bytes());
        self.refresh_system_time(mem, local);
    }
}

#[cfg(test)]
mod tests;
