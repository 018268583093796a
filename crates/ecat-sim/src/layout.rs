//! What every emulated iaac device shares on the ESC side: the memory layout of its
//! SyncManagers (a 128-byte mailbox each way at 0x1000/0x1080, process data from 0x1100), and the
//! SII image template around it (identity, CoE details, mailbox SMs) that the drive and the sensor
//! complete with their process data.
//!
//! Mailboxes of 128 bytes are large enough that every object a MainDevice reads by expedited or
//! normal upload fits one reply.

use iaac_proto::identity::{REVISION, VENDOR_ID};

use crate::coe::objects::PdoMap;
use crate::coe::od::ObjectDictionary;
use crate::esc::sii::{
    COE_ENABLE_PDO_ASSIGN, COE_ENABLE_PDO_CONFIG, COE_ENABLE_SDO, COE_ENABLE_SDO_INFO,
    MBX_PROTO_COE, SiiImage, SiiPdo, SiiPdoEntry, SiiSyncManager, SmKind,
};

/// Mailbox size, both directions, bytes.
pub const MAILBOX_SIZE: u16 = 128;
/// SM0 (mailbox out) start.
pub const MBX_OUT_START: u16 = 0x1000;
/// SM1 (mailbox in) start.
pub const MBX_IN_START: u16 = 0x1080;
/// First process-data SM start.
pub const PD_FIRST_START: u16 = 0x1100;
/// Second process-data SM start.
pub const PD_SECOND_START: u16 = 0x1180;

/// Bytes of the process data `map` maps.
pub(crate) fn bytes_of(map: &PdoMap) -> u16 {
    map.iter().map(|(_, _, t)| t.size() as u16).sum()
}

/// The SII PDO entries describing `map`, named as `od` names the mapped entries.
fn sii_entries(map: &PdoMap, od: &ObjectDictionary) -> Vec<SiiPdoEntry> {
    map.iter()
        .map(|&(index, sub, t)| SiiPdoEntry {
            index,
            sub,
            data_type: t.code() as u8,
            bits: (8 * t.size()) as u8,
            name: od
                .slot(index, sub)
                .map_or("", |s| od.entry(s).name)
                .to_owned(),
        })
        .collect()
}

/// The SII PDO `index` on SM `sm` describing `map`, named as `od` names the mapping object and
/// the mapped entries.
pub(crate) fn sii_pdo(index: u16, sm: u8, map: &PdoMap, od: &ObjectDictionary) -> SiiPdo {
    SiiPdo {
        index,
        sm,
        name: od.object(index).map_or("", |o| o.name).to_owned(),
        entries: sii_entries(map, od),
    }
}

/// The two mailbox SyncManagers.
fn mbx_sms() -> Vec<SiiSyncManager> {
    vec![
        SiiSyncManager {
            start: MBX_OUT_START,
            len: MAILBOX_SIZE,
            kind: SmKind::MailboxOut,
        },
        SiiSyncManager {
            start: MBX_IN_START,
            len: MAILBOX_SIZE,
            kind: SmKind::MailboxIn,
        },
    ]
}

/// The SII image of an iaac device of `product` named `name`, without process data: its
/// identity, CoE with SDO Information, PDO assignment and configuration, the mailbox SMs.
pub(crate) fn base_image(product: u32, name: &str) -> SiiImage {
    SiiImage {
        vendor_id: VENDOR_ID,
        product_code: product,
        revision: REVISION,
        serial: 0,
        rx_mailbox: (MBX_OUT_START, MAILBOX_SIZE),
        tx_mailbox: (MBX_IN_START, MAILBOX_SIZE),
        mailbox_protocols: MBX_PROTO_COE,
        eeprom_kbit: 16,
        name: name.into(),
        group: "IAAC".into(),
        coe_details: COE_ENABLE_SDO
            | COE_ENABLE_SDO_INFO
            | COE_ENABLE_PDO_ASSIGN
            | COE_ENABLE_PDO_CONFIG,
        sync_managers: mbx_sms(),
        fmmus: Vec::new(),
        tx_pdos: Vec::new(),
        rx_pdos: Vec::new(),
        dc_modes: Vec::new(),
    }
}
