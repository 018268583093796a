//! The EtherCAT SubDevice Controller: a 64 KiB address space (registers below 0x1000, process
//! RAM above) and what physical reads and writes do to it — the AL state machine behind
//! 0x0120/0x0130, the SII interface at 0x0500, the SyncManager handshakes, the FMMU map cache,
//! the DC registers and the SM watchdog.
//!
//! Every access goes through [`Esc::read`] / [`Esc::write`], which run the register and
//! SyncManager side effects; the datagram addressing and working counter live in
//! [`crate::subdevice`].
//!
//! The ESC's parts, each in its module: [`al`] the AL state machine, [`sm`] the SyncManagers,
//! [`fmmu`] the FMMUs, [`eeprom`] the SII EEPROM interface and [`sii`] the image it serves, [`dc`]
//! the distributed clocks; [`frame`] the frames and datagrams on the wire.

pub mod al;
pub mod dc;
pub mod eeprom;
pub mod fmmu;
pub mod frame;
pub mod sii;
pub mod sm;

use al::{AlMachine, Decision};
use dc::Dc;
use dc::sync::{self as dc_sync, MAX_EDGES_PER_ADVANCE, SyncUnit};
use eeprom::Eeprom;
use fmmu::{FMMU_BASE, FMMU_COUNT, FMMU_STRIDE, Fmmu};
use sm::{Direction, Mode, SM_BASE, SM_COUNT, SM_STRIDE, SmConfig};

use crate::app::{AlState, Application, SyncSetup};
use crate::world::World;

/// Size of the ESC address space.
pub const MEM_SIZE: usize = 0x1_0000;
/// First address of process RAM.
pub const PROCESS_RAM: usize = iaac_proto::ethercat::PROCESS_MEMORY as usize;
/// Station address register.
pub const STATION_ADDRESS: usize = 0x0010;
/// Station alias register.
pub const STATION_ALIAS: usize = 0x0012;
/// DL control register (bit 24: station alias enabled for configured addressing).
pub const DL_CONTROL: usize = 0x0100;
/// DL status register.
pub const DL_STATUS: usize = 0x0110;
/// AL control register.
pub const AL_CONTROL: usize = 0x0120;
/// AL status register.
pub const AL_STATUS: usize = 0x0130;
/// AL status code register.
pub const AL_STATUS_CODE: usize = 0x0134;
/// Watchdog divider register.
pub const WATCHDOG_DIVIDER: usize = 0x0400;
/// PDI watchdog time register.
pub const WATCHDOG_TIME_PDI: usize = 0x0410;
/// Process-data (SM) watchdog time register.
pub const WATCHDOG_TIME_PD: usize = 0x0420;
/// Process-data watchdog status (bit 0: 1 = not expired).
pub const WATCHDOG_STATUS_PD: usize = 0x0440;
/// Process-data watchdog expiry counter.
pub const WATCHDOG_COUNTER_PD: usize = 0x0442;

/// What the ESC is built with (fixed at power-on).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EscConfig {
    /// SII EEPROM content, 16-bit words.
    pub eeprom: Vec<u16>,
    /// Whether the EEPROM interface delivers 8 bytes per read (else 4).
    pub eeprom_read_8: bool,
    /// Whether distributed clocks (64 bit) are advertised in 0x0008.
    pub dc: bool,
    /// Offset of the device's local DC clock from the bus clock.
    pub dc_local_base_ns: u64,
    /// Oscillator error of the device's local DC clock, parts per billion (positive: fast).
    pub dc_drift_ppb: i64,
}

impl EscConfig {
    /// An ESC with this SII content, 8-byte EEPROM reads, no DC.
    pub fn new(eeprom: Vec<u16>) -> Self {
        Self {
            eeprom,
            eeprom_read_8: true,
            dc: false,
            dc_local_base_ns: 0,
            dc_drift_ppb: 0,
        }
    }
}

/// Mailbox handshake state of the SM1 (SubDevice → MainDevice) side.
#[derive(Debug, Clone, Default)]
struct TxMailbox {
    /// SM1 holds a message not yet read.
    full: bool,
    /// The message in SM1 is the application's current reply (not a repeat).
    from_app: bool,
    /// Repeat acknowledge bit currently shown.
    repeat_ack: bool,
    /// The last message read by the MainDevice, for the repeat request.
    last: Vec<u8>,
}

/// Borrowed application and world an access may need.
pub struct Ctx<'a> {
    /// The application behind the ESC.
    pub app: &'a mut dyn Application,
    /// The shared world.
    pub world: &'a mut World,
}

/// One emulated ESC.
pub struct Esc {
    mem: Box<[u8; MEM_SIZE]>,
    config: EscConfig,
    al: AlMachine,
    eeprom: Eeprom,
    dc: Dc,
    sync: SyncUnit,
    sms: [SmConfig; SM_COUNT],
    fmmus: [Fmmu; FMMU_COUNT],
    tx: TxMailbox,
    has_mailbox: bool,
    last_in_line: bool,
    /// Local time at which the current frame entered port 0 / re-entered port 1.
    frame_times: [Option<u64>; 4],
    last_output_ns: u64,
    now_local: u64,
}

impl core::fmt::Debug for Esc {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Esc")
            .field("al", &self.al)
            .field("station", &self.station_address())
            .field("sms", &self.sms)
            .field("fmmus", &self.fmmus)
            .finish_non_exhaustive()
    }
}

/// Little-endian u16 at `at`; bytes past the end of the address space read as 0 (an SM may
/// start at 0xFFFF).
fn u16_at(mem: &[u8], at: usize) -> u16 {
    let b = |i: usize| mem.get(i).copied().unwrap_or(0);
    u16::from_le_bytes([b(at), b(at + 1)])
}

/// Whether the MainDevice may change the byte at `addr` (read-only registers keep their value).
fn writable(addr: usize) -> bool {
    if addr >= PROCESS_RAM {
        return true;
    }
    match addr {
        0x0000..=0x000F => false,
        0x0110..=0x0111 => false,
        0x0130..=0x0135 => false,
        0x0440..=0x0441 => false,
        0x0918..=0x091F | 0x092C..=0x092F | 0x0932..=0x0933 => false,
        0x0982..=0x0985 | 0x098E..=0x098F | 0x0998..=0x099F => false,
        a if (SM_BASE..SM_BASE + SM_COUNT * SM_STRIDE).contains(&a) => {
            let off = (a - SM_BASE) % SM_STRIDE;
            off != 5 && off != 7
        }
        _ => true,
    }
}

fn overlaps(addr: usize, len: usize, start: usize, end: usize) -> bool {
    addr < end && start < addr + len
}

impl Esc {
    /// An ESC at power-on (INIT, station address 0, registers at their reset values).
    pub fn new(config: EscConfig) -> Self {
        let eeprom = Eeprom::new(config.eeprom.clone(), config.eeprom_read_8);
        let dc = Dc::new(config.dc_local_base_ns, config.dc_drift_ppb);
        let mut esc = Self {
            mem: vec![0u8; MEM_SIZE]
                .into_boxed_slice()
                .try_into()
                .expect("MEM_SIZE bytes"),
            config,
            al: AlMachine::default(),
            eeprom,
            dc,
            sync: SyncUnit::default(),
            sms: [SmConfig::default(); SM_COUNT],
            fmmus: [Fmmu::default(); FMMU_COUNT],
            tx: TxMailbox::default(),
            has_mailbox: false,
            last_in_line: true,
            frame_times: [None; 4],
            last_output_ns: 0,
            now_local: 0,
        };
        esc.power_on();
        esc
    }

    /// Reset everything to power-on values (a SubDevice that lost power comes back in INIT
    /// with station address 0). The EEPROM content survives, as it would.
    pub fn power_on(&mut self) {
        self.mem.fill(0);
        let m = &mut self.mem;
        m[0x0000] = 0x11; // type: ET1100-like
        m[0x0001] = 0x02; // revision
        m[0x0002..0x0004].copy_from_slice(&0x0001u16.to_le_bytes()); // build
        m[0x0004] = FMMU_COUNT as u8;
        m[0x0005] = SM_COUNT as u8;
        m[0x0006] = 60; // process RAM in KiB (0x1000..0xFFFF)
        m[0x0007] = 0x0F; // ports 0 and 1: MII
        let features: u16 = if self.config.dc { 0x000C } else { 0x0000 };
        m[0x0008..0x000A].copy_from_slice(&features.to_le_bytes());
        m[WATCHDOG_DIVIDER..WATCHDOG_DIVIDER + 2].copy_from_slice(&2498u16.to_le_bytes());
        m[WATCHDOG_TIME_PDI..WATCHDOG_TIME_PDI + 2].copy_from_slice(&1000u16.to_le_bytes());
        m[WATCHDOG_TIME_PD..WATCHDOG_TIME_PD + 2].copy_from_slice(&1000u16.to_le_bytes());
        self.eeprom = Eeprom::new(self.eeprom.words().to_vec(), self.config.eeprom_read_8);
        self.eeprom.reset_regs(
            &mut self.mem[eeprom::EEPROM_BASE..eeprom::EEPROM_BASE + eeprom::EEPROM_REGS],
        );
        // The alias (SII word 4) and the mailbox layout (words 0x18–0x1B) load from the EEPROM.
        let alias = self.eeprom.word(4);
        self.mem[STATION_ALIAS..STATION_ALIAS + 2].copy_from_slice(&alias.to_le_bytes());
        self.has_mailbox = self.eeprom.word(0x19) != 0 && self.eeprom.word(0x19) != 0xFFFF;
        self.al = AlMachine::default();
        self.dc.reset_loop();
        self.sync = SyncUnit::default();
        if self.config.dc {
            dc::reset_registers(&mut self.mem[..]);
        }
        self.sms = [SmConfig::default(); SM_COUNT];
        self.fmmus = [Fmmu::default(); FMMU_COUNT];
        self.tx = TxMailbox::default();
        self.last_output_ns = 0;
        self.update_al_regs();
        self.set_last_in_line(self.last_in_line);
    }

    /// Set the DL status (0x0110) for the device's place in the line: ports 0 and 1 open, or
    /// port 0 only for the last device (ports 2 and 3 closed).
    pub fn set_last_in_line(&mut self, last: bool) {
        self.last_in_line = last;
        // bit 0 PDI operational, bit 1 watchdog ok; bits 4–7 link per port; per port p:
        // bit 8+2p loop closed, bit 9+2p communication.
        let mut s: u16 = 0x0003 | 0x0010 | 0x0200;
        if last {
            s |= 0x0400;
        } else {
            s |= 0x0020 | 0x0800;
        }
        s |= 0x1000 | 0x4000;
        self.mem[DL_STATUS..DL_STATUS + 2].copy_from_slice(&s.to_le_bytes());
    }

    /// The whole address space (registers and process RAM), for inspection.
    pub fn mem(&self) -> &[u8; MEM_SIZE] {
        &self.mem
    }

    /// Raw memory for bit-level read-modify-write without side effects.
    pub(crate) fn mem_raw(&self, addr: usize, len: usize) -> &[u8] {
        &self.mem[addr..addr + len]
    }

    /// The current AL state.
    pub fn al_state(&self) -> AlState {
        self.al.state
    }

    /// The AL machine (state, error flag, status code).
    pub fn al(&self) -> &AlMachine {
        &self.al
    }

    /// Configured station address (0x0010).
    pub fn station_address(&self) -> u16 {
        u16_at(&self.mem[..], STATION_ADDRESS)
    }

    /// Whether a configured-address datagram with `adp` addresses this device: the station
    /// address, or the alias when DL control bit 24 enables it.
    pub fn matches_configured(&self, adp: u16) -> bool {
        adp == self.station_address()
            || (self.mem[DL_CONTROL + 3] & 1 != 0 && adp == u16_at(&self.mem[..], STATION_ALIAS))
    }

    /// The FMMUs as currently configured.
    pub fn fmmus(&self) -> &[Fmmu; FMMU_COUNT] {
        &self.fmmus
    }

    /// The SyncManagers as currently configured.
    pub fn sync_managers(&self) -> &[SmConfig; SM_COUNT] {
        &self.sms
    }

    /// The EEPROM (its content may have been written through the interface).
    pub fn eeprom(&self) -> &Eeprom {
        &self.eeprom
    }

    /// Start of a frame: local times of arrival at each port (None for closed ports).
    pub fn begin_frame(&mut self, port_times: [Option<u64>; 4]) {
        self.frame_times = port_times;
        if let Some(t) = port_times[0] {
            self.now_local = t;
        }
    }

    /// The DC unit.
    pub fn dc(&self) -> &Dc {
        &self.dc
    }

    /// The DC sync unit.
    pub fn sync_unit(&self) -> &SyncUnit {
        &self.sync
    }

    /// The system time (0x0910) now.
    pub fn system_time(&self) -> u64 {
        self.dc.system_time(&self.mem[..], self.now_local)
    }

    /// Local time of this device for bus time `bus_ns`.
    pub fn local_time(&self, bus_ns: u64) -> u64 {
        self.dc.local(bus_ns)
    }

    fn update_al_regs(&mut self) {
        self.mem[AL_STATUS] = self.al.status_byte();
        self.mem[AL_STATUS + 1] = 0;
        self.mem[AL_STATUS_CODE..AL_STATUS_CODE + 2]
            .copy_from_slice(&self.al.status_code.to_le_bytes());
    }

    fn set_sm_status(&mut self, n: usize, full: bool) {
        let at = SM_BASE + n * SM_STRIDE + 5;
        if full {
            self.mem[at] |= sm::STATUS_MAILBOX_FULL;
        } else {
            self.mem[at] &= !sm::STATUS_MAILBOX_FULL;
        }
    }

    fn tx_mailbox_sm(&self) -> Option<usize> {
        self.sms.iter().position(|s| {
            s.enabled() && s.mode() == Mode::Mailbox && s.direction() == Direction::Read
        })
    }

    /// Put the application's next reply into SM1 if the SyncManager is free.
    fn load_reply(&mut self, ctx: &mut Ctx<'_>) {
        if self.tx.full {
            return;
        }
        let Some(n) = self.tx_mailbox_sm() else {
            return;
        };
        let Some(reply) = ctx.app.next_mailbox_reply() else {
            return;
        };
        let s = self.sms[n];
        let len = reply.len().min(s.area_len());
        let start = usize::from(s.start);
        self.mem[start..start + len].copy_from_slice(&reply[..len]);
        self.mem[start + len..s.end()].fill(0);
        self.tx.full = true;
        self.tx.from_app = true;
        self.set_sm_status(n, true);
    }

    /// Physical read of `out.len()` bytes at `addr`. Returns false when the access does not
    /// count (an empty read mailbox), in which case `out` is left untouched.
    pub fn read(&mut self, addr: u16, out: &mut [u8], ctx: &mut Ctx<'_>) -> bool {
        let addr = usize::from(addr);
        let len = out.len().min(MEM_SIZE - addr);
        if len == 0 {
            return true;
        }
        if self.config.dc && overlaps(addr, len, dc::SYSTEM_TIME, dc::SYSTEM_TIME + 8) {
            self.dc
                .refresh_system_time(&mut self.mem[..], self.now_local);
        }
        let state = self.al.state;
        for n in 0..SM_COUNT {
            let s = self.sms[n];
            if !s.overlaps(addr, len) {
                continue;
            }
            match (s.mode(), s.direction()) {
                (Mode::Mailbox, Direction::Read) if !self.tx.full => return false,
                (Mode::Buffered, Direction::Read) if s.touches_first(addr, len) => {
                    if matches!(state, AlState::SafeOp | AlState::Op) {
                        ctx.app
                            .read_inputs(&mut self.mem[usize::from(s.start)..s.end()], ctx.world);
                    }
                }
                _ => {}
            }
        }
        out[..len].copy_from_slice(&self.mem[addr..addr + len]);
        if self.config.dc && overlaps(addr, len, dc_sync::SYNC0_STATUS, dc_sync::SYNC1_STATUS + 1) {
            // Acknowledge mode (pulse length 0): reading the status clears it.
            for a in dc_sync::SYNC0_STATUS..=dc_sync::SYNC1_STATUS {
                if overlaps(addr, len, a, a + 1) {
                    self.mem[a] = 0;
                }
            }
        }
        for n in 0..SM_COUNT {
            let s = self.sms[n];
            if s.mode() == Mode::Mailbox
                && s.direction() == Direction::Read
                && s.touches_last(addr, len)
                && self.tx.full
            {
                self.tx.full = false;
                self.set_sm_status(n, false);
                if self.tx.from_app {
                    self.tx.last.clear();
                    self.tx
                        .last
                        .extend_from_slice(&self.mem[usize::from(s.start)..s.end()]);
                    self.tx.from_app = false;
                    ctx.app.mailbox_reply_taken();
                }
                self.load_reply(ctx);
            }
        }
        true
    }

    /// Physical write of `data` at `addr`. Returns false when the access does not count (a
    /// write into a full mailbox), in which case nothing changes.
    pub fn write(&mut self, addr: u16, data: &[u8], ctx: &mut Ctx<'_>) -> bool {
        let addr = usize::from(addr);
        let len = data.len().min(MEM_SIZE - addr);
        if len == 0 {
            return true;
        }
        for n in 0..SM_COUNT {
            let s = self.sms[n];
            if s.overlaps(addr, len)
                && s.mode() == Mode::Mailbox
                && s.direction() == Direction::Write
            {
                let at = SM_BASE + n * SM_STRIDE + 5;
                if self.mem[at] & sm::STATUS_MAILBOX_FULL != 0 {
                    return false;
                }
            }
        }
        if addr >= PROCESS_RAM {
            self.mem[addr..addr + len].copy_from_slice(&data[..len]);
        } else {
            let start_locked = self.sync.active();
            for (k, &b) in data[..len].iter().enumerate() {
                let a = addr + k;
                let locked = start_locked
                    && (dc_sync::START_TIME_CYCLIC_OPERATION
                        ..dc_sync::START_TIME_CYCLIC_OPERATION + 8)
                        .contains(&a);
                if writable(a) && !locked {
                    self.mem[addr + k] = b;
                }
            }
            self.register_written(addr, len, ctx);
        }
        for n in 0..SM_COUNT {
            let s = self.sms[n];
            if !s.touches_last(addr, len) {
                continue;
            }
            match (s.mode(), s.direction()) {
                (Mode::Mailbox, Direction::Write) => {
                    let start = usize::from(s.start);
                    let declared = usize::from(u16_at(&self.mem[..], start)) + 6;
                    let mlen = declared.min(s.area_len());
                    ctx.app
                        .mailbox_write(&self.mem[start..start + mlen], ctx.world);
                    // The application consumed the message at once: SM0 is free again.
                    self.set_sm_status(n, false);
                    self.load_reply(ctx);
                }
                (Mode::Buffered, Direction::Write) => {
                    let state = self.al.state;
                    if matches!(state, AlState::SafeOp | AlState::Op) {
                        ctx.app.write_outputs(
                            &self.mem[usize::from(s.start)..s.end()],
                            state,
                            ctx.world,
                        );
                    }
                    self.last_output_ns = self.now_local;
                    self.mem[WATCHDOG_STATUS_PD] |= 1;
                }
                _ => {}
            }
        }
        true
    }

    fn register_written(&mut self, addr: usize, len: usize, ctx: &mut Ctx<'_>) {
        if overlaps(addr, len, AL_CONTROL, AL_CONTROL + 1) {
            self.al_control_written(ctx);
        }
        if overlaps(addr, len, 0x0502, 0x0504) {
            self.eeprom.control_written(
                &mut self.mem[eeprom::EEPROM_BASE..eeprom::EEPROM_BASE + eeprom::EEPROM_REGS],
            );
        }
        if overlaps(addr, len, FMMU_BASE, FMMU_BASE + FMMU_COUNT * FMMU_STRIDE) {
            for n in 0..FMMU_COUNT {
                let at = FMMU_BASE + n * FMMU_STRIDE;
                self.fmmus[n] = Fmmu::from_regs(&self.mem[at..at + FMMU_STRIDE]);
            }
        }
        if overlaps(addr, len, SM_BASE, SM_BASE + SM_COUNT * SM_STRIDE) {
            for n in 0..SM_COUNT {
                let at = SM_BASE + n * SM_STRIDE;
                let before = self.sms[n];
                self.sms[n] = SmConfig::from_regs(&self.mem[at..at + SM_STRIDE]);
                let now = self.sms[n];
                if now.mode() == Mode::Mailbox && now.direction() == Direction::Read {
                    if !now.enabled() && before.enabled() {
                        self.tx.full = false;
                        self.set_sm_status(n, false);
                    }
                    if overlaps(addr, len, at + 6, at + 7) {
                        self.repeat_requested(n);
                    }
                }
            }
            self.load_reply(ctx);
        }
        if self.config.dc {
            if overlaps(
                addr,
                len,
                dc::RECEIVE_TIME_PORT0,
                dc::RECEIVE_TIME_PORT0 + 4,
            ) {
                self.dc.latch(&mut self.mem[..], self.frame_times);
            }
            if overlaps(addr, len, dc::SYSTEM_TIME, dc::SYSTEM_TIME + 8) {
                let n = (addr + len).min(dc::SYSTEM_TIME + 8) - addr.max(dc::SYSTEM_TIME);
                self.dc
                    .system_time_written(&mut self.mem[..], self.now_local, n);
            }
            if overlaps(
                addr,
                len,
                dc::SPEED_COUNTER_START,
                dc::SPEED_COUNTER_START + 2,
            ) {
                self.dc.speed_counter_written(&mut self.mem[..]);
            }
            if overlaps(addr, len, dc_sync::ACTIVATION, dc_sync::ACTIVATION + 1) {
                let now = self.system_time();
                self.sync.activation_written(&mut self.mem[..], now);
            }
        }
    }

    /// The MainDevice toggled the repeat request of the read mailbox: put the last message back.
    fn repeat_requested(&mut self, n: usize) {
        let at = SM_BASE + n * SM_STRIDE;
        let req = self.mem[at + 6] & sm::ACTIVATE_REPEAT != 0;
        if req == self.tx.repeat_ack {
            return;
        }
        self.tx.repeat_ack = req;
        if req {
            self.mem[at + 7] |= sm::PDI_REPEAT_ACK;
        } else {
            self.mem[at + 7] &= !sm::PDI_REPEAT_ACK;
        }
        let s = self.sms[n];
        if !self.tx.last.is_empty() && s.enabled() {
            let start = usize::from(s.start);
            let l = self.tx.last.len().min(s.area_len());
            self.mem[start..start + l].copy_from_slice(&self.tx.last[..l]);
            // An application reply already in SM1 stays queued in the application (it was
            // not taken) and is loaded again after the repeated message has been read.
            self.tx.full = true;
            self.tx.from_app = false;
            self.set_sm_status(n, true);
        }
    }

    fn al_control_written(&mut self, ctx: &mut Ctx<'_>) {
        let control = self.mem[AL_CONTROL];
        let from = self.al.state;
        match self.al.decide(control) {
            Decision::Stay => {}
            Decision::Refuse(code) => self.al.refuse(code),
            Decision::Go(to) => match self.check_target(from, to, ctx) {
                Ok(()) => match ctx.app.request_state(from, to) {
                    Ok(()) => self.enter(to),
                    Err(code) => self.al.refuse(code),
                },
                Err(code) => self.al.refuse(code),
            },
        }
        self.update_al_regs();
    }

    fn check_target(&self, from: AlState, to: AlState, ctx: &mut Ctx<'_>) -> Result<(), u16> {
        match (from, to) {
            (AlState::Init, AlState::PreOp) if self.has_mailbox => {
                if sm::check_mailbox(&self.sms[0], &self.sms[1]) {
                    Ok(())
                } else {
                    Err(al::code::INVALID_MAILBOX_CONFIG)
                }
            }
            (AlState::PreOp, AlState::SafeOp) => {
                let (outs, ins) = ctx.app.process_data_len();
                sm::check_process_data(&self.sms, Direction::Write, outs)
                    .map_err(|_| al::code::INVALID_OUTPUT_CONFIG)?;
                sm::check_process_data(&self.sms, Direction::Read, ins)
                    .map_err(|_| al::code::INVALID_INPUT_CONFIG)?;
                ctx.app.check_sync(&self.sync_setup())
            }
            _ => Ok(()),
        }
    }

    /// The sync unit's setup as the application checks it (nothing active without DC).
    fn sync_setup(&self) -> SyncSetup {
        if self.config.dc {
            SyncUnit::setup(&self.mem[..])
        } else {
            SyncSetup::default()
        }
    }

    /// The SYNC0 edges the system time has passed by bus time `bus_ns`, handed to the
    /// application one by one (each at its own bus time, the application advanced to it first),
    /// or as one lump after a long gap. An application's refusal drops the device to SAFE-OP
    /// with its code.
    fn sync_edges(&mut self, bus_ns: u64, ctx: &mut Ctx<'_>) {
        let system_now = self.system_time();
        let Some(e) = self.sync.due(&mut self.mem[..], system_now) else {
            return;
        };
        let at = |k: u64| {
            let t = e.first.saturating_add(k.saturating_mul(e.cycle));
            self.dc.bus_time_of(t, bus_ns, system_now)
        };
        let mut result = Ok(());
        if e.count <= MAX_EDGES_PER_ADVANCE {
            for k in 0..e.count {
                let t = at(k);
                ctx.app.advance(t, ctx.world);
                result = result.and(ctx.app.sync0(t, 1, e.cycle, ctx.world));
            }
        } else {
            ctx.app.advance(at(0), ctx.world);
            result = ctx.app.sync0(at(e.count - 1), e.count, e.cycle, ctx.world);
        }
        if let Err(code) = result
            && matches!(self.al.state, AlState::SafeOp | AlState::Op)
        {
            self.al.fall(AlState::SafeOp, code);
            self.update_al_regs();
        }
    }

    fn enter(&mut self, to: AlState) {
        self.al.state = to;
        match to {
            AlState::Init => {
                self.tx.full = false;
                self.tx.from_app = false;
                self.tx.last.clear();
                for n in 0..SM_COUNT {
                    self.set_sm_status(n, false);
                }
            }
            AlState::Op | AlState::SafeOp => {
                // The watchdog runs from the moment process data becomes live.
                self.last_output_ns = self.now_local;
            }
            _ => {}
        }
    }

    /// Advance to bus time `bus_ns`: the application's dynamics, then the SM watchdog — when an
    /// enabled watchdog SyncManager has not been written for the configured period in OP,
    /// outputs fall to safe values and the device drops to SAFE-OP with code 0x001B.
    pub fn advance(&mut self, bus_ns: u64, ctx: &mut Ctx<'_>) {
        let local = self.dc.local(bus_ns);
        self.now_local = local;
        if self.config.dc && self.sync.active() {
            self.sync_edges(bus_ns, ctx);
        }
        ctx.app.advance(bus_ns, ctx.world);
        // What the application queued on its own (an emergency) reaches a free SM1.
        self.load_reply(ctx);
        let Some(period) = sm::watchdog_period_ns(
            u16_at(&self.mem[..], WATCHDOG_DIVIDER),
            u16_at(&self.mem[..], WATCHDOG_TIME_PD),
        ) else {
            return;
        };
        let watched = self.sms.iter().any(|s| {
            s.enabled()
                && s.mode() == Mode::Buffered
                && s.direction() == Direction::Write
                && s.watchdog()
        });
        if watched
            && self.al.state == AlState::Op
            && local.saturating_sub(self.last_output_ns) > period
        {
            ctx.app.watchdog_expired(ctx.world);
            self.mem[WATCHDOG_STATUS_PD] &= !1;
            self.mem[WATCHDOG_COUNTER_PD] = self.mem[WATCHDOG_COUNTER_PD].saturating_add(1);
            self.al.fall(AlState::SafeOp, al::code::SM_WATCHDOG);
            self.update_al_regs();
            self.load_reply(ctx);
        }
    }
}
