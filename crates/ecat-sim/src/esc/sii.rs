//! The SII (slave information interface) EEPROM image of a SubDevice, as ETG.1000.6 §5.4 and
//! ETG.2010 lay it out: a fixed header of 64 words followed by categories.
//!
//! The builder produces the image as little-endian 16-bit words, which is what the ESC's EEPROM
//! interface (registers 0x0500–0x050F) serves. Only the parts masters read are emitted; every
//! value is checked against what strict decoders (ethercrab) accept, so a built image never holds
//! an undefined bit.

use crate::error::AppError;

/// Word address of the configuration-area checksum (covers words 0..=6).
pub const CHECKSUM_WORD: usize = 0x0007;
/// Word address where the categories start.
pub const CATEGORIES_WORD: usize = 0x0040;

/// Category type: strings.
pub const CAT_STRINGS: u16 = 10;
/// Category type: General.
pub const CAT_GENERAL: u16 = 30;
/// Category type: FMMU usage.
pub const CAT_FMMU: u16 = 40;
/// Category type: SyncManagers.
pub const CAT_SYNCM: u16 = 41;
/// Category type: TxPDO (inputs of the MainDevice).
pub const CAT_TXPDO: u16 = 50;
/// Category type: RxPDO (outputs of the MainDevice).
pub const CAT_RXPDO: u16 = 51;
/// End-of-categories marker.
pub const CAT_END: u16 = 0xFFFF;
/// Category: distributed clocks (the DC op-modes, ETG.2010 Table "DC").
pub const CAT_DC: u16 = 60;
/// Bytes of one DC op-mode entry in category 60.
pub const DC_ENTRY_LEN: usize = 24;

/// One DC op-mode of category 60 (and of the ESI's `<Dc><OpMode>`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SiiDcMode {
    /// Name (a string of the Strings category; the ESI's `<Name>`).
    pub name: String,
    /// Description (the ESI's `<Desc>`).
    pub description: String,
    /// The AssignActivate word the MainDevice writes to 0x0980 (0x0300: cyclic unit and
    /// SYNC0).
    pub assign_activate: u16,
    /// SYNC0 cycle, ns (0: the MainDevice's cycle).
    pub cycle_time_sync0: u32,
    /// SYNC0 shift, ns.
    pub shift_time_sync0: u32,
}

/// Mailbox protocol bit of CoE in header word 0x001C.
pub const MBX_PROTO_COE: u16 = 0x0004;

/// CoE details of the General category: SDO enabled.
pub const COE_ENABLE_SDO: u8 = 0x01;
/// CoE details: SDO Information (CoE service 8) served.
pub const COE_ENABLE_SDO_INFO: u8 = 0x02;
/// CoE details: PDO assignment objects are writable/readable by SDO.
pub const COE_ENABLE_PDO_ASSIGN: u8 = 0x04;
/// CoE details: PDO mapping objects are readable by SDO.
pub const COE_ENABLE_PDO_CONFIG: u8 = 0x08;
/// CoE details bits a builder accepts. Complete access (0x20) is deliberately excluded: SOEM
/// would use it and the SDO server does not implement it (docs/design.md §4).
const COE_DETAILS_ALLOWED: u8 = 0x01 | 0x02 | 0x04 | 0x08 | 0x10;

/// The CRC-8 of the SII configuration area: polynomial 0x07 (x⁸ + x² + x + 1), initial value 0xFF,
/// not reflected, no final XOR — the checksum ETG.1000.6 specifies for word 7 and that SOEM and
/// ethercrab compute.
pub fn crc8(bytes: &[u8]) -> u8 {
    let mut crc: u8 = 0xFF;
    for &b in bytes {
        crc ^= b;
        for _ in 0..8 {
            crc = if crc & 0x80 != 0 {
                (crc << 1) ^ 0x07
            } else {
                crc << 1
            };
        }
    }
    crc
}

/// The kind of a SyncManager, as category 41 codes it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SmKind {
    /// Mailbox out (MainDevice → SubDevice), code 1.
    MailboxOut,
    /// Mailbox in (SubDevice → MainDevice), code 2.
    MailboxIn,
    /// Process data outputs, code 3.
    Outputs,
    /// Process data inputs, code 4.
    Inputs,
}

impl SmKind {
    /// The category-41 type code (also the 0x1C00 communication type).
    pub fn code(self) -> u8 {
        match self {
            SmKind::MailboxOut => 1,
            SmKind::MailboxIn => 2,
            SmKind::Outputs => 3,
            SmKind::Inputs => 4,
        }
    }

    /// The SM control byte (register 0x0804) a SubDevice of this kind uses: mailbox mode for the
    /// mailboxes, 3-buffer mode for process data, direction from the kind; PDI interrupt enabled on
    /// the write directions as ESI files commonly carry.
    pub fn control(self) -> u8 {
        match self {
            SmKind::MailboxOut => 0x26,
            SmKind::MailboxIn => 0x22,
            SmKind::Outputs => 0x64,
            SmKind::Inputs => 0x20,
        }
    }
}

/// One SyncManager entry of category 41.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SiiSyncManager {
    /// Physical start address in ESC memory.
    pub start: u16,
    /// Default length in bytes.
    pub len: u16,
    /// What the SM carries.
    pub kind: SmKind,
}

/// The FMMU usage codes of category 40.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FmmuUsage {
    /// Maps outputs (code 1).
    Outputs,
    /// Maps inputs (code 2).
    Inputs,
    /// Maps the SyncManager status (code 3).
    SyncManagerStatus,
}

impl FmmuUsage {
    fn code(self) -> u8 {
        match self {
            FmmuUsage::Outputs => 1,
            FmmuUsage::Inputs => 2,
            FmmuUsage::SyncManagerStatus => 3,
        }
    }
}

/// One entry of a PDO in categories 50/51.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SiiPdoEntry {
    /// Object index of the mapped object.
    pub index: u16,
    /// Subindex of the mapped object.
    pub sub: u8,
    /// CoE data type code (ETG.1000.6 Table 63: 0x0006 UNSIGNED16, 0x0004 INTEGER32, …).
    pub data_type: u8,
    /// Length in bits.
    pub bits: u8,
    /// Name (a string of the Strings category; the mapped entry's name in the dictionary).
    pub name: String,
}

/// One PDO of categories 50/51.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SiiPdo {
    /// The PDO's index (0x16xx for RxPDOs, 0x1Axx for TxPDOs).
    pub index: u16,
    /// The SyncManager it is assigned to.
    pub sm: u8,
    /// Name (a string of the Strings category; the mapping object's name).
    pub name: String,
    /// Its entries in image order.
    pub entries: Vec<SiiPdoEntry>,
}

/// The SII image of a device type.
#[derive(Debug, Clone, PartialEq)]
pub struct SiiImage {
    /// Vendor id (header word 0x0008).
    pub vendor_id: u32,
    /// Product code (0x000A).
    pub product_code: u32,
    /// Revision number (0x000C).
    pub revision: u32,
    /// Serial number (0x000E).
    pub serial: u32,
    /// Standard receive mailbox (MainDevice → SubDevice) offset and size in bytes (0x0018/0x0019).
    pub rx_mailbox: (u16, u16),
    /// Standard send mailbox (SubDevice → MainDevice) offset and size in bytes (0x001A/0x001B).
    pub tx_mailbox: (u16, u16),
    /// Mailbox protocols (0x001C), e.g. [`MBX_PROTO_COE`].
    pub mailbox_protocols: u16,
    /// EEPROM size in Kbit (written as Kbit − 1 at 0x003E).
    pub eeprom_kbit: u16,
    /// Device name (string 1; General's order and name indices both point at it, because
    /// ethercrab takes the name from the order index and SOEM from the name index).
    pub name: String,
    /// Group name (string 2).
    pub group: String,
    /// CoE details of the General category.
    pub coe_details: u8,
    /// SyncManagers in SM order.
    pub sync_managers: Vec<SiiSyncManager>,
    /// FMMU usages in FMMU order.
    pub fmmus: Vec<FmmuUsage>,
    /// TxPDOs (inputs), category 50.
    pub tx_pdos: Vec<SiiPdo>,
    /// RxPDOs (outputs), category 51.
    pub rx_pdos: Vec<SiiPdo>,
    /// DC op-modes, category 60 (none: no category).
    pub dc_modes: Vec<SiiDcMode>,
}

impl SiiImage {
    /// Builds the EEPROM words. Refuses names longer than 64 bytes or non-ASCII (ethercrab's
    /// limit), undefined CoE detail bits (complete access included), mailbox protocols other than
    /// the six defined, an image larger than the declared EEPROM size, and PDOs pointing at an SM
    /// that does not exist or is not a process-data SM of the matching direction.
    pub fn build(&self) -> Result<Vec<u16>, AppError> {
        for (parameter, s) in [("name", &self.name), ("group", &self.group)] {
            if s.is_empty() || s.len() > 64 || !s.is_ascii() {
                return Err(AppError::InvalidText {
                    parameter,
                    value: s.clone(),
                    allowed: "1 to 64 ASCII bytes",
                });
            }
        }
        if self.coe_details & !COE_DETAILS_ALLOWED != 0 {
            return Err(AppError::OutOfRange {
                parameter: "coe_details",
                value: f64::from(self.coe_details),
                allowed: "bits 0x01, 0x02, 0x04, 0x08, 0x10 (complete access 0x20 is not implemented)",
            });
        }
        if self.mailbox_protocols & !0x003F != 0 {
            return Err(AppError::OutOfRange {
                parameter: "mailbox_protocols",
                value: f64::from(self.mailbox_protocols),
                allowed: "bits 0x0001..=0x0020 (AoE, EoE, CoE, FoE, SoE, VoE)",
            });
        }
        if self.eeprom_kbit == 0 {
            return Err(AppError::OutOfRange {
                parameter: "eeprom_kbit",
                value: 0.0,
                allowed: "a size >= 1 Kbit",
            });
        }
        for (pdos, want, parameter) in [
            (&self.tx_pdos, SmKind::Inputs, "tx_pdos"),
            (&self.rx_pdos, SmKind::Outputs, "rx_pdos"),
        ] {
            for pdo in pdos {
                let ok = self
                    .sync_managers
                    .get(usize::from(pdo.sm))
                    .is_some_and(|sm| sm.kind == want);
                if !ok || pdo.entries.len() > 255 {
                    return Err(AppError::OutOfRange {
                        parameter,
                        value: f64::from(pdo.sm),
                        allowed: "an SM index of a process-data SM of the PDO's direction, <= 255 entries",
                    });
                }
            }
        }

        let mut w = vec![0u16; CATEGORIES_WORD];
        // Words 0..=6 (PDI control/configuration, sync impulse, alias) stay 0: no PDI is emulated.
        put_u32(&mut w, 0x0008, self.vendor_id);
        put_u32(&mut w, 0x000A, self.product_code);
        put_u32(&mut w, 0x000C, self.revision);
        put_u32(&mut w, 0x000E, self.serial);
        w[0x0018] = self.rx_mailbox.0;
        w[0x0019] = self.rx_mailbox.1;
        w[0x001A] = self.tx_mailbox.0;
        w[0x001B] = self.tx_mailbox.1;
        w[0x001C] = self.mailbox_protocols;
        w[0x003E] = self.eeprom_kbit - 1;
        w[0x003F] = 1;
        w[CHECKSUM_WORD] = u16::from(crc8(&words_to_bytes(&w[..CHECKSUM_WORD])));

        // Strings (10): count, then length-prefixed ASCII strings. Index 1 = name, 2 = group,
        // then each DC op-mode's name and description.
        let mut texts: Vec<&str> = vec![&self.name, &self.group];
        for m in &self.dc_modes {
            texts.push(&m.name);
            texts.push(&m.description);
        }
        // Then the PDOs' and their entries' names, each text once (ETG.2010: categories 50/51
        // point at them by string index).
        for pdo in self.tx_pdos.iter().chain(&self.rx_pdos) {
            for name in std::iter::once(&pdo.name).chain(pdo.entries.iter().map(|e| &e.name)) {
                if !name.is_empty() && !texts.contains(&name.as_str()) {
                    texts.push(name);
                }
            }
        }
        let string_index = |s: &str| -> u8 {
            texts
                .iter()
                .position(|t| !s.is_empty() && *t == s)
                .map_or(0, |i| (i + 1) as u8)
        };
        if texts.len() > 255 || texts.iter().any(|t| t.len() > 255 || !t.is_ascii()) {
            return Err(AppError::OutOfRange {
                parameter: "dc_modes",
                value: texts.len() as f64,
                allowed: "at most 255 strings (names, op-modes, PDO names), each ASCII of at most 255 bytes",
            });
        }
        let mut strings = vec![texts.len() as u8];
        for s in &texts {
            strings.push(s.len() as u8);
            strings.extend_from_slice(s.as_bytes());
        }
        push_category(&mut w, CAT_STRINGS, &strings);

        // General (30), ETG.1000.6 Table 21, 32 bytes.
        let mut general = [0u8; 32];
        general[0] = 2; // group string
        general[1] = 0; // image string: none
        general[2] = 1; // order string (ethercrab's device name)
        general[3] = 1; // name string (SOEM's device name)
        general[5] = self.coe_details;
        general[11] = 0; // flags: none of ENABLE_SAFE_OP, NOT_LRW, …
        general[12..14].copy_from_slice(&0i16.to_le_bytes()); // E-bus current
        // Physical ports: port 0 and 1 MII/EBUS-like "MII" (1), ports 2 and 3 unused.
        general[16..18].copy_from_slice(&0x0011u16.to_le_bytes());
        push_category(&mut w, CAT_GENERAL, &general);

        let fmmu: Vec<u8> = self.fmmus.iter().map(|f| f.code()).collect();
        push_category(&mut w, CAT_FMMU, &fmmu);

        let mut syncm = Vec::with_capacity(8 * self.sync_managers.len());
        for sm in &self.sync_managers {
            syncm.extend_from_slice(&sm.start.to_le_bytes());
            syncm.extend_from_slice(&sm.len.to_le_bytes());
            syncm.push(sm.kind.control());
            syncm.push(0); // status
            syncm.push(0x01); // enable
            syncm.push(sm.kind.code());
        }
        push_category(&mut w, CAT_SYNCM, &syncm);

        for (cat, pdos) in [(CAT_TXPDO, &self.tx_pdos), (CAT_RXPDO, &self.rx_pdos)] {
            if pdos.is_empty() {
                continue;
            }
            let mut data = Vec::new();
            for pdo in pdos {
                data.extend_from_slice(&pdo.index.to_le_bytes());
                data.push(pdo.entries.len() as u8);
                data.push(pdo.sm);
                data.push(0); // DC sync
                data.push(string_index(&pdo.name));
                data.extend_from_slice(&0x0001u16.to_le_bytes()); // PDO_MANDATORY
                for e in &pdo.entries {
                    data.extend_from_slice(&e.index.to_le_bytes());
                    data.push(e.sub);
                    data.push(string_index(&e.name));
                    data.push(e.data_type);
                    data.push(e.bits);
                    data.extend_from_slice(&0u16.to_le_bytes());
                }
            }
            push_category(&mut w, cat, &data);
        }
        if !self.dc_modes.is_empty() {
            let mut dc = Vec::with_capacity(DC_ENTRY_LEN * self.dc_modes.len());
            for (k, m) in self.dc_modes.iter().enumerate() {
                dc.extend_from_slice(&m.cycle_time_sync0.to_le_bytes());
                dc.extend_from_slice(&m.shift_time_sync0.to_le_bytes());
                dc.extend_from_slice(&0u32.to_le_bytes()); // shift time SYNC1
                dc.extend_from_slice(&0i16.to_le_bytes()); // SYNC1 cycle factor
                dc.extend_from_slice(&m.assign_activate.to_le_bytes());
                dc.extend_from_slice(&1i16.to_le_bytes()); // SYNC0 cycle factor
                dc.push((3 + 2 * k) as u8); // name string
                dc.push((4 + 2 * k) as u8); // description string
                dc.extend_from_slice(&[0; 4]);
            }
            push_category(&mut w, CAT_DC, &dc);
        }
        w.push(CAT_END);

        let capacity_words = usize::from(self.eeprom_kbit) * 1024 / 16;
        if w.len() > capacity_words {
            return Err(AppError::OutOfRange {
                parameter: "eeprom_kbit",
                value: f64::from(self.eeprom_kbit),
                allowed: "a size that holds the whole image",
            });
        }
        Ok(w)
    }
}

fn put_u32(w: &mut [u16], at: usize, v: u32) {
    w[at] = v as u16;
    w[at + 1] = (v >> 16) as u16;
}

/// The words as the little-endian byte stream the EEPROM interface serves.
pub fn words_to_bytes(words: &[u16]) -> Vec<u8> {
    words.iter().flat_map(|w| w.to_le_bytes()).collect()
}

/// Appends a category: type word, size in words, data padded to a whole word.
fn push_category(w: &mut Vec<u16>, kind: u16, data: &[u8]) {
    let words = data.len().div_ceil(2);
    w.push(kind);
    w.push(words as u16);
    for i in 0..words {
        let lo = data[2 * i];
        let hi = data.get(2 * i + 1).copied().unwrap_or(0);
        w.push(u16::from_le_bytes([lo, hi]));
    }
}

#[cfg(test)]
pub(crate) mod reader {
    //! A small, independent SII reader for the tests: walks the header and the categories of an
    //! image the way a MainDevice would.
    use super::*;

    /// A PDO as read back: (index, SM, entries as (index, subindex, bits)).
    pub type PdoBack = (u16, u8, Vec<(u16, u8, u8)>);

    /// What the tests read back from an image.
    #[derive(Debug, Default)]
    pub struct Parsed {
        pub vendor: u32,
        pub product: u32,
        pub revision: u32,
        pub serial: u32,
        pub checksum_ok: bool,
        pub rx_mbx: (u16, u16),
        pub tx_mbx: (u16, u16),
        pub protocols: u16,
        pub size_kbit: u32,
        pub version: u16,
        pub strings: Vec<String>,
        pub general: Vec<u8>,
        pub fmmu: Vec<u8>,
        /// (start, len, control, enable, type)
        pub sms: Vec<(u16, u16, u8, u8, u8)>,
        /// (index, sm, entries (index, sub, bits))
        pub tx: Vec<PdoBack>,
        pub rx: Vec<PdoBack>,
        pub categories: Vec<u16>,
        pub ended: bool,
        /// Names of the PDOs and their entries through the string indices: (PDO, entries).
        pub pdo_names: Vec<(String, Vec<String>)>,
        /// (AssignActivate, cycle, shift, name, description)
        pub dc: Vec<(u16, u32, u32, String, String)>,
    }

    fn pdos(d: &[u8]) -> Vec<PdoBack> {
        let mut out = Vec::new();
        let mut i = 0;
        while i + 8 <= d.len() {
            let index = u16::from_le_bytes([d[i], d[i + 1]]);
            let n = usize::from(d[i + 2]);
            let sm = d[i + 3];
            i += 8;
            let mut entries = Vec::new();
            for _ in 0..n {
                entries.push((u16::from_le_bytes([d[i], d[i + 1]]), d[i + 2], d[i + 5]));
                i += 8;
            }
            out.push((index, sm, entries));
        }
        out
    }

    fn pdo_names(d: &[u8], strings: &[String]) -> Vec<(String, Vec<String>)> {
        let text = |i: u8| match i {
            0 => String::new(),
            i => strings[usize::from(i) - 1].clone(),
        };
        let mut out = Vec::new();
        let mut i = 0;
        while i + 8 <= d.len() {
            let (n, name) = (usize::from(d[i + 2]), text(d[i + 5]));
            i += 8;
            let entries = (0..n).map(|k| text(d[i + 8 * k + 3])).collect();
            i += 8 * n;
            out.push((name, entries));
        }
        out
    }

    pub fn parse(w: &[u16]) -> Parsed {
        let b = words_to_bytes(w);
        let u32_at = |word: usize| u32::from(w[word]) | (u32::from(w[word + 1]) << 16);
        let mut p = Parsed {
            vendor: u32_at(0x08),
            product: u32_at(0x0A),
            revision: u32_at(0x0C),
            serial: u32_at(0x0E),
            checksum_ok: crc8(&b[0..14]) == b[14] && b[15] == 0,
            rx_mbx: (w[0x18], w[0x19]),
            tx_mbx: (w[0x1A], w[0x1B]),
            protocols: w[0x1C],
            size_kbit: u32::from(w[0x3E]) + 1,
            version: w[0x3F],
            ..Default::default()
        };
        let mut at = CATEGORIES_WORD;
        while at < w.len() {
            let kind = w[at];
            if kind == CAT_END {
                p.ended = true;
                break;
            }
            let len = usize::from(w[at + 1]);
            let data = &b[2 * (at + 2)..2 * (at + 2 + len)];
            p.categories.push(kind);
            match kind {
                CAT_STRINGS => {
                    let mut i = 1;
                    for _ in 0..data[0] {
                        let l = usize::from(data[i]);
                        p.strings
                            .push(String::from_utf8(data[i + 1..i + 1 + l].to_vec()).unwrap());
                        i += 1 + l;
                    }
                }
                CAT_GENERAL => p.general = data.to_vec(),
                CAT_FMMU => p.fmmu = data.to_vec(),
                CAT_SYNCM => {
                    for c in data.chunks_exact(8) {
                        p.sms.push((
                            u16::from_le_bytes([c[0], c[1]]),
                            u16::from_le_bytes([c[2], c[3]]),
                            c[4],
                            c[6],
                            c[7],
                        ));
                    }
                }
                CAT_TXPDO | CAT_RXPDO => {
                    let names = pdo_names(data, &p.strings);
                    p.pdo_names.extend(names);
                    if kind == CAT_TXPDO {
                        p.tx = pdos(data);
                    } else {
                        p.rx = pdos(data);
                    }
                }
                CAT_DC => {
                    for c in data.chunks_exact(DC_ENTRY_LEN) {
                        let u32_of =
                            |i: usize| u32::from_le_bytes([c[i], c[i + 1], c[i + 2], c[i + 3]]);
                        let text = |i: u8| p.strings[usize::from(i) - 1].clone();
                        p.dc.push((
                            u16::from_le_bytes([c[14], c[15]]),
                            u32_of(0),
                            u32_of(4),
                            text(c[18]),
                            text(c[19]),
                        ));
                    }
                }
                _ => {}
            }
            at += 2 + len;
        }
        p
    }
}

#[cfg(test)]
mod tests;
