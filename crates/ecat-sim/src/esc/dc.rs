//! Distributed clocks (ETG.1000.4 §6.8), present when the ESC advertises DC in 0x0008 bit 2:
//! port receive times (0x0900–0x090F, latched by a write to 0x0900), the receive time of the
//! processing unit (0x0918), the system time (0x0910, local time + offset 0x0920), the
//! transmission delay (0x0928) and the system time difference (0x092C) that the drift
//! compensation (FRMW/ARMW writes to 0x0910) measures.

/// Port 0 receive time register.
pub const RECEIVE_TIME_PORT0: usize = 0x0900;
/// System time register.
pub const SYSTEM_TIME: usize = 0x0910;
/// Receive time of the ECAT processing unit.
pub const RECEIVE_TIME_ECAT: usize = 0x0918;
/// System time offset register.
pub const SYSTEM_TIME_OFFSET: usize = 0x0920;
/// System time delay register (the MainDevice writes it; nothing here reads it back).
#[allow(dead_code)]
pub const SYSTEM_TIME_DELAY: usize = 0x0928;
/// System time difference register.
pub const SYSTEM_TIME_DIFFERENCE: usize = 0x092C;

/// The DC unit's own state: its free-running local clock is the bus time plus `local_base_ns`
/// (a per-device start offset, so the masters' offset computation has something to do), plus
/// the correction the drift compensation has accumulated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Dc {
    /// Offset of this device's local clock from the bus clock.
    pub local_base_ns: u64,
    /// Correction applied by the drift compensation (the ESC's speed control, folded in).
    pub correction_ns: i64,
}

fn get_u64(mem: &[u8], at: usize) -> u64 {
    let mut b = [0u8; 8];
    b.copy_from_slice(&mem[at..at + 8]);
    u64::from_le_bytes(b)
}

impl Dc {
    /// Local time of the device when the bus clock reads `bus_ns`.
    pub fn local(&self, bus_ns: u64) -> u64 {
        bus_ns.wrapping_add(self.local_base_ns)
    }

    /// The system time (0x0910) at local time `local`.
    pub fn system_time(&self, mem: &[u8], local: u64) -> u64 {
        local
            .wrapping_add(get_u64(mem, SYSTEM_TIME_OFFSET))
            .wrapping_add(self.correction_ns as u64)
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
        mem[RECEIVE_TIME_ECAT..RECEIVE_TIME_ECAT + 8].copy_from_slice(&t0.to_le_bytes());
    }

    /// A write to 0x0910 (`len` = 4 or 8 bytes written): compare the received system time plus
    /// the delay with the own system time, store the difference (0x092C, sign in bit 31: set when
    /// the local copy is ahead) and correct part of it, as the ESC's control loop does.
    pub fn system_time_written(&mut self, mem: &mut [u8], local: u64, len: usize) {
        let delay = u64::from(u32::from_le_bytes([
            mem[0x0928],
            mem[0x0929],
            mem[0x092A],
            mem[0x092B],
        ]));
        let own = self.system_time(mem, local);
        let diff: i64 = if len >= 8 {
            get_u64(mem, SYSTEM_TIME)
                .wrapping_add(delay)
                .wrapping_sub(own) as i64
        } else {
            let rx = u32::from_le_bytes([mem[0x0910], mem[0x0911], mem[0x0912], mem[0x0913]]);
            i64::from(rx.wrapping_add(delay as u32).wrapping_sub(own as u32) as i32)
        };
        let mag = diff.unsigned_abs().min(0x7FFF_FFFF) as u32;
        let reg = if diff <= 0 { mag | 0x8000_0000 } else { mag };
        mem[SYSTEM_TIME_DIFFERENCE..SYSTEM_TIME_DIFFERENCE + 4].copy_from_slice(&reg.to_le_bytes());
        self.correction_ns = self.correction_ns.wrapping_add(diff / 4);
        self.refresh_system_time(mem, local);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn system_time_is_local_plus_offset_and_latch_stores_ports() {
        let mut mem = vec![0u8; 0x1000];
        let dc = Dc {
            local_base_ns: 1_000,
            correction_ns: 0,
        };
        mem[SYSTEM_TIME_OFFSET..SYSTEM_TIME_OFFSET + 8].copy_from_slice(&500u64.to_le_bytes());
        assert_eq!(dc.system_time(&mem, dc.local(10)), 1_510);
        dc.latch(&mut mem, [Some(0x1_0000_0010), Some(0x20), None, None]);
        assert_eq!(&mem[0x0900..0x0908], &[0x10, 0, 0, 0, 0x20, 0, 0, 0]);
        assert_eq!(get_u64(&mem, RECEIVE_TIME_ECAT), 0x1_0000_0010);
    }

    #[test]
    fn drift_compensation_converges() {
        let mut mem = vec![0u8; 0x1000];
        let mut dc = Dc {
            local_base_ns: 0,
            correction_ns: 0,
        };
        for _ in 0..60 {
            mem[SYSTEM_TIME..SYSTEM_TIME + 8].copy_from_slice(&1_000_000u64.to_le_bytes());
            dc.system_time_written(&mut mem, 0, 8);
        }
        let d = u32::from_le_bytes([mem[0x092C], mem[0x092D], mem[0x092E], mem[0x092F]]);
        assert!(d & 0x7FFF_FFFF < 10, "difference {d:#x}");
        assert!((dc.system_time(&mem, 0) as i64 - 1_000_000).abs() < 10);
    }
}
