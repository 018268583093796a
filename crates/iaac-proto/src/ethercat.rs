//! EtherCAT words the MainDevice and the SubDevices share, in ETG's names: the AL status codes
//! (ETG.1000.6 Table 11), the SyncManager registers the mailbox poll reads (ETG.1000.4 §6.7) and the synchronisation objects of ETG.1020 — the sync manager
//! parameter objects 0x1C32 (outputs) and 0x1C33 (inputs) with their subindices and sync
//! types, and the error settings 0x10F1.

/// AL status codes (0x0134) the project uses.
pub mod al_status {
    /// No error.
    pub const NO_ERROR: u16 = 0x0000;
    /// Unspecified error.
    pub const UNSPECIFIED: u16 = 0x0001;
    /// Invalid requested state change.
    pub const INVALID_STATE_CHANGE: u16 = 0x0011;
    /// Unknown requested state.
    pub const UNKNOWN_STATE: u16 = 0x0012;
    /// Bootstrap not supported.
    pub const BOOTSTRAP_NOT_SUPPORTED: u16 = 0x0013;
    /// Invalid mailbox configuration (in INIT → PRE-OP).
    pub const INVALID_MAILBOX_CONFIG: u16 = 0x0016;
    /// Invalid sync manager configuration.
    pub const INVALID_SM_CONFIG: u16 = 0x0017;
    /// Synchronization error.
    pub const SYNC_ERROR: u16 = 0x001A;
    /// Sync manager watchdog.
    pub const SM_WATCHDOG: u16 = 0x001B;
    /// Invalid output configuration.
    pub const INVALID_OUTPUT_CONFIG: u16 = 0x001D;
    /// Invalid input configuration.
    pub const INVALID_INPUT_CONFIG: u16 = 0x001E;
    /// Synchronization not supported.
    pub const SYNC_NOT_SUPPORTED: u16 = 0x0028;
    /// Fatal sync error (SYNC0 events passed without new outputs beyond the limit).
    pub const FATAL_SYNC_ERROR: u16 = 0x002C;
    /// Invalid DC SYNC configuration.
    pub const INVALID_DC_SYNC_CONFIG: u16 = 0x0030;
    /// DC invalid sync cycle time.
    pub const DC_INVALID_SYNC_CYCLE_TIME: u16 = 0x0035;

    /// The standard's text for a code, "unknown" for others.
    pub fn describe(code: u16) -> &'static str {
        match code {
            NO_ERROR => "no error",
            UNSPECIFIED => "unspecified error",
            INVALID_STATE_CHANGE => "invalid requested state change",
            UNKNOWN_STATE => "unknown requested state",
            BOOTSTRAP_NOT_SUPPORTED => "bootstrap not supported",
            INVALID_MAILBOX_CONFIG => "invalid mailbox configuration",
            INVALID_SM_CONFIG => "invalid sync manager configuration",
            SYNC_ERROR => "synchronization error",
            SM_WATCHDOG => "sync manager watchdog",
            INVALID_OUTPUT_CONFIG => "invalid output configuration",
            INVALID_INPUT_CONFIG => "invalid input configuration",
            SYNC_NOT_SUPPORTED => "synchronization not supported",
            FATAL_SYNC_ERROR => "fatal sync error",
            INVALID_DC_SYNC_CONFIG => "invalid DC SYNC configuration",
            DC_INVALID_SYNC_CYCLE_TIME => "DC invalid sync cycle time",
            _ => "unknown",
        }
    }
}

/// Where an ESC's process memory starts (ETG.1000.4 §6.1): the registers lie below, the
/// SyncManagers' buffers (mailboxes, process data) at or above.
pub const PROCESS_MEMORY: u16 = 0x1000;

/// The frame's layout on the wire (ETG.1000.4 §5): the Ethernet II header, the EtherCAT header
/// and the datagrams, each a header, its data and a working counter.
pub mod frame {
    /// Length of the Ethernet II header (destination, source, EtherType).
    pub const ETH_HEADER_LEN: usize = 14;
    /// Length of the EtherCAT header.
    pub const ECAT_HEADER_LEN: usize = 2;
    /// Length of a datagram header.
    pub const DATAGRAM_HEADER_LEN: usize = 10;
    /// Length of the working counter that trails each datagram.
    pub const WKC_LEN: usize = 2;
    /// Largest data length a datagram header can express (11 bits).
    pub const MAX_DATAGRAM_DATA: usize = 0x07FF;
    /// The datagram length word's "more datagrams follow" bit.
    pub const MORE_FOLLOWS: u16 = 0x8000;
    /// EtherCAT header type of a frame carrying datagrams (DLPDU).
    pub const ECAT_TYPE_DLPDU: u8 = 1;
}

/// The datagram commands' codes (ETG.1000.4 Table 13).
pub mod command {
    /// No operation.
    pub const NOP: u8 = 0;
    /// Auto-increment physical read.
    pub const APRD: u8 = 1;
    /// Auto-increment physical write.
    pub const APWR: u8 = 2;
    /// Auto-increment physical read-write.
    pub const APRW: u8 = 3;
    /// Configured-address physical read.
    pub const FPRD: u8 = 4;
    /// Configured-address physical write.
    pub const FPWR: u8 = 5;
    /// Configured-address physical read-write.
    pub const FPRW: u8 = 6;
    /// Broadcast read.
    pub const BRD: u8 = 7;
    /// Broadcast write.
    pub const BWR: u8 = 8;
    /// Broadcast read-write.
    pub const BRW: u8 = 9;
    /// Logical read.
    pub const LRD: u8 = 10;
    /// Logical write.
    pub const LWR: u8 = 11;
    /// Logical read-write.
    pub const LRW: u8 = 12;
    /// Auto-increment read, multiple write.
    pub const ARMW: u8 = 13;
    /// Configured-address read, multiple write.
    pub const FRMW: u8 = 14;
}

/// The SyncManager registers (ETG.1000.4 §6.7): eight channels of eight bytes from 0x0800.
pub mod sync_manager {
    /// The first channel's registers (SM0).
    pub const BASE: u16 = 0x0800;
    /// Bytes per channel.
    pub const STRIDE: u16 = 8;
    /// Offset of the status byte in a channel.
    pub const STATUS_OFFSET: u16 = 5;
    /// Status bit 3: the mailbox is full (for SM1: a message waits for the MainDevice).
    pub const STATUS_MAILBOX_FULL: u8 = 0x08;
    /// The channel of the mailbox the SubDevice writes (mailbox out, read by the MainDevice).
    pub const MAILBOX_OUT: u16 = 1;

    /// The address of channel `n`'s first register (physical start address, u16; length at +2).
    pub const fn channel(n: u16) -> u16 {
        BASE + n * STRIDE
    }

    /// The address of channel `n`'s status byte.
    pub const fn status(n: u16) -> u16 {
        channel(n) + STATUS_OFFSET
    }
}

/// The AssignActivate word of DC-synchronous operation with SYNC0 (the ESI's `<AssignActivate>`,
/// written to 0x0980/0x0981: cyclic unit enabled, SYNC0 active).
pub const ASSIGN_ACTIVATE_SYNC0: u16 = 0x0300;

/// Sync manager 2 (outputs) parameter object.
pub const SM_OUTPUT_PARAMETER: u16 = 0x1C32;
/// Sync manager 3 (inputs) parameter object.
pub const SM_INPUT_PARAMETER: u16 = 0x1C33;
/// Error settings object.
pub const ERROR_SETTINGS: u16 = 0x10F1;

/// Subindices of 0x1C32/0x1C33.
pub mod sm_parameter {
    /// Synchronization type (UNSIGNED16).
    pub const SYNC_TYPE: u8 = 0x01;
    /// Cycle time, ns (UNSIGNED32).
    pub const CYCLE_TIME: u8 = 0x02;
    /// Shift time, ns (UNSIGNED32): outputs valid / inputs latched this long after SYNC0.
    pub const SHIFT_TIME: u8 = 0x03;
    /// Synchronization types supported (UNSIGNED16).
    pub const SYNC_TYPES_SUPPORTED: u8 = 0x04;
    /// Minimum cycle time, ns (UNSIGNED32).
    pub const MIN_CYCLE_TIME: u8 = 0x05;
    /// Calc and copy time, ns (UNSIGNED32).
    pub const CALC_AND_COPY_TIME: u8 = 0x06;
    /// Delay time, ns (UNSIGNED32).
    pub const DELAY_TIME: u8 = 0x09;
    /// SYNC0 cycle time, ns (UNSIGNED32).
    pub const SYNC0_CYCLE_TIME: u8 = 0x0A;
    /// SM-event missed counter (UNSIGNED16).
    pub const SM_EVENT_MISSED: u8 = 0x0B;
    /// Cycle time too small counter (UNSIGNED16).
    pub const CYCLE_TIME_TOO_SMALL: u8 = 0x0C;
    /// Sync error (BOOLEAN).
    pub const SYNC_ERROR: u8 = 0x20;
}

/// Synchronization types of 0x1C32:01/0x1C33:01.
pub mod sync_type {
    /// Free run: outputs taken and inputs sampled as the frame passes, not synchronised.
    pub const FREE_RUN: u16 = 0x00;
    /// Synchronous with the SM2 (outputs) / SM3 event.
    pub const SM_SYNCHRON: u16 = 0x01;
    /// DC mode, synchronous with SYNC0.
    pub const DC_SYNC0: u16 = 0x02;
    /// DC mode, synchronous with SYNC1.
    pub const DC_SYNC1: u16 = 0x03;
    /// Input side: synchronous with the SM2 (outputs) event.
    pub const SM2_SYNCHRON: u16 = 0x22;
}

/// Bits of 0x1C32:04/0x1C33:04.
pub mod sync_supported {
    /// Free run supported.
    pub const FREE_RUN: u16 = 0x0001;
    /// SM-synchronous supported.
    pub const SM_SYNCHRON: u16 = 0x0002;
    /// DC SYNC0 supported (bits 2–4 = 001).
    pub const DC_SYNC0: u16 = 0x0004;
    /// Shift with the local timer (bits 5–6 = 01).
    pub const SHIFT_LOCAL_TIMER: u16 = 0x0020;
}

/// Subindices of 0x10F1.
pub mod error_settings {
    /// Local error reaction (UNSIGNED32).
    pub const LOCAL_ERROR_REACTION: u8 = 0x01;
    /// Sync error counter limit (UNSIGNED16).
    pub const SYNC_ERROR_COUNTER_LIMIT: u8 = 0x02;
}

/// The sync error counter: +3 for a SYNC0 without new outputs, −1 for one with (ETG.1020's
/// counting); a sync error when it exceeds the limit 0x10F1:02.
pub mod sync_error_counter {
    /// Added for a missed event.
    pub const MISSED: u16 = 3;
    /// Taken off for a good event.
    pub const GOOD: u16 = 1;
}
