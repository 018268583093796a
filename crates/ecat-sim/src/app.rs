//! The contract between an emulated ESC (registers, SyncManagers, FMMUs, AL state machine) and
//! the application behind it (the drive's or the sensor's firmware): the AL states, what the ESC
//! asks of the application and when ([`Application`]), and the application-level faults the
//! fault scheduler can hand it ([`AppFault`], with the sensor's [`FtFault`]).

use crate::world::World;

/// The AL (application layer) states of an EtherCAT SubDevice.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum AlState {
    /// INIT (1).
    Init,
    /// PRE-OPERATIONAL (2): mailbox running.
    PreOp,
    /// BOOTSTRAP (3).
    Bootstrap,
    /// SAFE-OPERATIONAL (4): inputs valid, outputs in a safe state.
    SafeOp,
    /// OPERATIONAL (8): inputs and outputs valid.
    Op,
}

/// What an application behind an ESC provides. The ESC calls these from the frame path; none of
/// them may block.
pub trait Application {
    /// Lengths in bytes of the process data the application currently maps:
    /// (outputs = RxPDO written by the MainDevice into SM2, inputs = TxPDO read from SM3).
    fn process_data_len(&self) -> (usize, usize);

    /// A complete mailbox message the MainDevice wrote into SM0 (6-byte mailbox header + body).
    /// Replies are queued by the application and fetched with [`Application::next_mailbox_reply`].
    fn mailbox_write(&mut self, message: &[u8], world: &mut World);

    /// The next queued mailbox reply (6-byte header + body) to put into SM1, if any. The ESC
    /// copies it into SM1 and calls [`Application::mailbox_reply_taken`] once the MainDevice has
    /// read it.
    fn next_mailbox_reply(&self) -> Option<&[u8]>;

    /// The reply returned by `next_mailbox_reply` has been read out of SM1.
    fn mailbox_reply_taken(&mut self);

    /// The MainDevice asks for an AL state change; return `Err(al_status_code)` to refuse it
    /// (for example 0x001D invalid output configuration).
    fn request_state(&mut self, from: AlState, to: AlState) -> Result<(), u16>;

    /// The MainDevice has written new outputs (the RxPDO image) in SAFE-OP or OP.
    fn write_outputs(&mut self, outputs: &[u8], state: AlState, world: &mut World);

    /// Fill the inputs (the TxPDO image) the MainDevice is about to read.
    fn read_inputs(&mut self, inputs: &mut [u8], world: &World);

    /// The SyncManager watchdog expired: outputs must fall to their safe values.
    fn watchdog_expired(&mut self, world: &mut World);

    /// Advance the device's own dynamics to `now_ns` (the emulator's clock, real or virtual).
    fn advance(&mut self, now_ns: u64, world: &mut World);

    /// The SubDevice lost power and is booting again (its ESC is back in INIT with station
    /// address 0): drop queued mailbox replies and volatile state. The default keeps everything,
    /// for applications with nothing volatile.
    fn power_on(&mut self) {}

    /// An application-level fault the fault scheduler asks for (a drive faulting, an encoder
    /// glitch, the F/T sensor stuck, NaN-like, saturated or over range). Returns whether this
    /// application has such a fault; by default it has none.
    fn inject_fault(&mut self, fault: AppFault) -> bool {
        let _ = fault;
        false
    }

    /// PRE-OP → SAFE-OP: the MainDevice's DC sync setup (the ESC's sync unit registers); return
    /// `Err(al_status_code)` to refuse it (0x0030 invalid DC SYNC configuration, 0x0035 DC
    /// invalid sync cycle time, …). By default an application runs free and accepts any setup
    /// that leaves SYNC0 off.
    fn check_sync(&mut self, setup: &SyncSetup) -> Result<(), u16> {
        if setup.cyclic && setup.sync0 {
            Err(iaac_proto::ethercat::al_status::INVALID_DC_SYNC_CONFIG)
        } else {
            Ok(())
        }
    }

    /// SYNC0 edges: `count` of them (one, unless the device was not advanced for a while), the
    /// last at bus time `bus_ns`, `cycle_ns` apart. The ESC has advanced the application to the
    /// first edge. Return `Err(al_status_code)` when the application must leave OP (0x002C fatal
    /// sync error: too many edges passed without new outputs). By default nothing happens.
    fn sync0(
        &mut self,
        bus_ns: u64,
        count: u64,
        cycle_ns: u64,
        world: &mut World,
    ) -> Result<(), u16> {
        let _ = (bus_ns, count, cycle_ns, world);
        Ok(())
    }
}

/// The DC sync setup an ESC's sync unit holds (0x0980, 0x0981, 0x09A0, 0x09A4), as the
/// application sees it when the MainDevice asks for SAFE-OP.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SyncSetup {
    /// 0x0980 bit 0: the PDI drives the cyclic unit (not the MainDevice).
    pub pdi_controlled: bool,
    /// 0x0981 bit 0: cyclic operation enabled.
    pub cyclic: bool,
    /// 0x0981 bit 1: SYNC0 activated.
    pub sync0: bool,
    /// 0x0981 bit 2: SYNC1 activated.
    pub sync1: bool,
    /// 0x09A0, ns.
    pub sync0_cycle_ns: u32,
    /// 0x09A4, ns.
    pub sync1_cycle_ns: u32,
}

/// An application-level fault the ESC side's fault scheduler can inject.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AppFault {
    /// A drive faults with this error code (0x603F; 0 → generic 0x1000).
    DriveFault {
        /// The CiA 402 error code.
        code: u16,
    },
    /// A drive's encoder reads `offset` counts off for `duration_ns`.
    EncoderGlitch {
        /// Counts added to the reading.
        offset: i32,
        /// How long, ns.
        duration_ns: u64,
    },
    /// The F/T sensor shows this fault ([`FtFault::None`] heals it).
    Sensor(FtFault),
}

/// Faults the sensor can be made to show.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FtFault {
    /// Healthy.
    None,
    /// The readings freeze at their last value; the status stays clean. With `counter_frozen`
    /// the sample counter stops too (a hung sensor), without it the counter keeps running (the
    /// insidious case only a plausibility check finds).
    Stuck {
        /// Whether the sample counter stops as well.
        counter_frozen: bool,
    },
    /// Every channel reads the NaN-like pattern 0x80000000, status
    /// [`iaac_proto::ft::status::INVALID`].
    NanLike,
    /// Every channel is pinned at ±0x7FFFFFFF by its sign, status
    /// [`iaac_proto::ft::status::SATURATED`].
    Saturated,
    /// The gauges report overload: every channel at ± full scale, status
    /// [`iaac_proto::ft::status::OVER_RANGE`].
    OverRange,
}
