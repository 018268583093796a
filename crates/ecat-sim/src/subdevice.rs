//! One SubDevice: an [`Esc`] and the [`Application`] behind it, and how a datagram passing
//! through it is addressed and counted (ETG.1000.4 §5.4, working counter rules):
//! read +1, write +1, read-write +3 (+1 read, +2 write) when addressed; logical commands count
//! per device once for any read FMMU hit (+1) and once for any write FMMU hit (+1 for LWR, +2 for
//! LRW); ARMW/FRMW: the addressed device reads (+1), every other device writes (+1).

use crate::app::{AlState, Application};
use crate::esc::fmmu::copy_bits;
use crate::esc::frame::{Command, MAX_DATAGRAM_DATA};
use crate::esc::{Ctx, Esc, EscConfig};
use crate::world::World;

/// An emulated SubDevice.
pub struct SubDevice {
    esc: Esc,
    app: Box<dyn Application>,
    scratch: Box<[u8; MAX_DATAGRAM_DATA + 1]>,
}

impl core::fmt::Debug for SubDevice {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("SubDevice")
            .field("esc", &self.esc)
            .finish_non_exhaustive()
    }
}

/// The header fields of a datagram the device may change on its way through.
#[derive(Debug, Clone, Copy)]
pub struct DatagramHeader {
    /// The command.
    pub command: Command,
    /// Address field (ADP low 16 bits, ADO high 16 bits; or the logical address).
    pub address: u32,
}

impl SubDevice {
    /// A SubDevice at power-on.
    pub fn new(config: EscConfig, app: Box<dyn Application>) -> Self {
        Self {
            esc: Esc::new(config),
            app,
            scratch: Box::new([0u8; MAX_DATAGRAM_DATA + 1]),
        }
    }

    /// The ESC.
    pub fn esc(&self) -> &Esc {
        &self.esc
    }

    /// The ESC, mutable (for set-up and fault injection).
    pub fn esc_mut(&mut self) -> &mut Esc {
        &mut self.esc
    }

    /// The application.
    pub fn app(&self) -> &dyn Application {
        &*self.app
    }

    /// The application, mutable (for set-up and application-level fault injection).
    pub fn app_mut(&mut self) -> &mut dyn Application {
        &mut *self.app
    }

    /// The current AL state.
    pub fn al_state(&self) -> AlState {
        self.esc.al_state()
    }

    /// The device loses power and comes back: INIT, station address 0, registers reset.
    pub fn power_cycle(&mut self) {
        self.app.power_on();
        self.esc.power_on();
    }

    /// Advance the application and the SM watchdog to bus time `bus_ns`.
    pub fn advance(&mut self, bus_ns: u64, world: &mut World) {
        let mut ctx = Ctx {
            app: &mut *self.app,
            world,
        };
        self.esc.advance(bus_ns, &mut ctx);
    }

    /// Mark the start of a frame (port arrival times, local clock).
    pub fn begin_frame(&mut self, port_times: [Option<u64>; 4]) {
        self.esc.begin_frame(port_times);
    }

    /// Process one datagram passing through: may change the address field (auto-increment),
    /// the data and the working counter.
    pub fn process(
        &mut self,
        header: &mut DatagramHeader,
        data: &mut [u8],
        wkc: &mut u16,
        world: &mut World,
    ) {
        use Command::*;
        let mut ctx = Ctx {
            app: &mut *self.app,
            world,
        };
        let adp = header.address as u16;
        let ado = (header.address >> 16) as u16;
        let esc = &mut self.esc;
        let scratch = &mut self.scratch[..];
        let mut add = 0u16;
        match header.command {
            Nop => {}
            Aprd | Apwr | Aprw | Armw => {
                let addressed = adp == 0;
                header.address = (header.address & 0xFFFF_0000) | u32::from(adp.wrapping_add(1));
                if addressed || header.command == Armw {
                    add = physical(esc, header.command, addressed, ado, data, scratch, &mut ctx);
                }
            }
            Fprd | Fpwr | Fprw | Frmw => {
                let addressed = esc.matches_configured(adp);
                if addressed || header.command == Frmw {
                    add = physical(esc, header.command, addressed, ado, data, scratch, &mut ctx);
                }
            }
            Brd | Bwr | Brw => {
                header.address = (header.address & 0xFFFF_0000) | u32::from(adp.wrapping_add(1));
                add = physical(esc, header.command, true, ado, data, scratch, &mut ctx);
            }
            Lrd | Lwr | Lrw => {
                add = logical(esc, header.command, header.address, data, scratch, &mut ctx)
            }
        }
        *wkc = wkc.wrapping_add(add);
    }
}

fn physical(
    esc: &mut Esc,
    cmd: Command,
    addressed: bool,
    ado: u16,
    data: &mut [u8],
    scratch: &mut [u8],
    ctx: &mut Ctx<'_>,
) -> u16 {
    use Command::*;
    let scratch = &mut scratch[..data.len()];
    match cmd {
        Aprd | Fprd => u16::from(esc.read(ado, data, ctx)),
        Apwr | Fpwr | Bwr => u16::from(esc.write(ado, data, ctx)),
        Aprw | Fprw => {
            // Read and write in one pass: the old content goes back, the new one stays.
            scratch.copy_from_slice(data);
            let r = esc.read(ado, data, ctx);
            let w = esc.write(ado, scratch, ctx);
            u16::from(r) + 2 * u16::from(w)
        }
        Brd => {
            // Every device ORs what it holds into the datagram.
            if esc.read(ado, scratch, ctx) {
                for (d, s) in data.iter_mut().zip(scratch.iter()) {
                    *d |= *s;
                }
                1
            } else {
                0
            }
        }
        Brw => {
            let r = esc.read(ado, scratch, ctx);
            let w = esc.write(ado, data, ctx);
            if r {
                for (d, s) in data.iter_mut().zip(scratch.iter()) {
                    *d |= *s;
                }
            }
            u16::from(r) + 2 * u16::from(w)
        }
        Armw | Frmw => {
            if addressed {
                u16::from(esc.read(ado, data, ctx))
            } else {
                u16::from(esc.write(ado, data, ctx))
            }
        }
        Nop | Lrd | Lwr | Lrw => 0,
    }
}

fn logical(
    esc: &mut Esc,
    cmd: Command,
    address: u32,
    data: &mut [u8],
    scratch: &mut [u8],
    ctx: &mut Ctx<'_>,
) -> u16 {
    let fmmus = *esc.fmmus();
    let mut read_hit = false;
    let mut write_hit = false;
    // Writes first (they use the data as it arrived), then reads replace their bits.
    if matches!(cmd, Command::Lwr | Command::Lrw) {
        for f in fmmus.iter().filter(|f| f.writes()) {
            let Some(s) = f.span(address, data.len()) else {
                continue;
            };
            let (first, n) = s.phys_bytes();
            if s.byte_aligned() {
                let d0 = s.dgram_bit / 8;
                write_hit |= esc.write(first as u16, &data[d0..d0 + n], ctx);
            } else {
                let tmp = &mut scratch[..n];
                tmp.copy_from_slice(esc.mem_raw(first, n));
                copy_bits(data, s.dgram_bit, tmp, s.phys_bit - first * 8, s.bits);
                write_hit |= esc.write(first as u16, tmp, ctx);
            }
        }
    }
    if matches!(cmd, Command::Lrd | Command::Lrw) {
        for f in fmmus.iter().filter(|f| f.reads()) {
            let Some(s) = f.span(address, data.len()) else {
                continue;
            };
            let (first, n) = s.phys_bytes();
            if s.byte_aligned() {
                let d0 = s.dgram_bit / 8;
                read_hit |= esc.read(first as u16, &mut data[d0..d0 + n], ctx);
            } else {
                let tmp = &mut scratch[..n];
                if esc.read(first as u16, tmp, ctx) {
                    read_hit = true;
                    copy_bits(tmp, s.phys_bit - first * 8, data, s.dgram_bit, s.bits);
                }
            }
        }
    }
    let w = if cmd == Command::Lrw { 2 } else { 1 };
    u16::from(read_hit) + w * u16::from(write_hit)
}
