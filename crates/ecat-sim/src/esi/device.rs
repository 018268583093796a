//! One `<Device>` of the ESI (ETG.2000 §5.4): identity, SyncManagers, FMMUs, the PDOs with their
//! entries, the mailbox and its CoE services, the DC op-modes, the EEPROM, and the dictionary —
//! from the device's SII image contents and its dictionary listing.

use std::io;

use quick_xml::events::BytesText;

use super::dictionary::dictionary;
use super::xml::{Xml, hex, text};
use crate::describe::{DeviceDescription, ObjectListing};
use crate::esc::sii::{
    COE_ENABLE_PDO_ASSIGN, COE_ENABLE_PDO_CONFIG, COE_ENABLE_SDO_INFO, FmmuUsage, SiiPdo, SmKind,
};

/// The ESI name of a SyncManager's kind.
fn sm_text(kind: SmKind) -> &'static str {
    match kind {
        SmKind::MailboxOut => "MBoxOut",
        SmKind::MailboxIn => "MBoxIn",
        SmKind::Outputs => "Outputs",
        SmKind::Inputs => "Inputs",
    }
}

fn fmmu_text(usage: FmmuUsage) -> &'static str {
    match usage {
        FmmuUsage::Outputs => "Outputs",
        FmmuUsage::Inputs => "Inputs",
        FmmuUsage::SyncManagerStatus => "MBoxState",
    }
}

fn pdo(w: &mut Xml, tag: &str, p: &SiiPdo, objects: &[ObjectListing]) -> io::Result<()> {
    let sm = p.sm.to_string();
    w.create_element(tag)
        .with_attributes([
            ("Fixed", "false"),
            ("Mandatory", "true"),
            ("Sm", sm.as_str()),
        ])
        .write_inner_content(|w| {
            text(w, "Index", &hex(u32::from(p.index), 4))?;
            text(w, "Name", &p.name)?;
            for e in &p.entries {
                let type_name = objects
                    .iter()
                    .find(|o| o.index == e.index)
                    .and_then(|o| o.entries.iter().find(|x| x.sub == e.sub))
                    .map_or_else(String::new, |x| x.type_name.clone());
                w.create_element("Entry").write_inner_content(|w| {
                    text(w, "Index", &hex(u32::from(e.index), 4))?;
                    text(w, "SubIndex", &e.sub.to_string())?;
                    text(w, "BitLen", &e.bits.to_string())?;
                    text(w, "Name", &e.name)?;
                    text(w, "DataType", &type_name)
                })?;
            }
            Ok(())
        })?;
    Ok(())
}

fn sync_managers(w: &mut Xml, d: &DeviceDescription) -> io::Result<()> {
    for sm in &d.image.sync_managers {
        let (start, control) = (
            hex(u32::from(sm.start), 4),
            hex(u32::from(sm.kind.control()), 2),
        );
        let size = sm.len.to_string();
        let mut e = w.create_element("Sm");
        if matches!(sm.kind, SmKind::MailboxOut | SmKind::MailboxIn) {
            e = e.with_attributes([
                ("MinSize", "34"),
                ("MaxSize", size.as_str()),
                ("DefaultSize", size.as_str()),
            ]);
        } else {
            e = e.with_attribute(("DefaultSize", size.as_str()));
        }
        e.with_attributes([
            ("StartAddress", start.as_str()),
            ("ControlByte", control.as_str()),
            ("Enable", "1"),
        ])
        .write_text_content(BytesText::new(sm_text(sm.kind)))?;
    }
    Ok(())
}

fn mailbox(w: &mut Xml, coe_details: u8) -> io::Result<()> {
    let flag = |bit: u8| {
        if coe_details & bit != 0 {
            "true"
        } else {
            "false"
        }
    };
    w.create_element("Mailbox")
        .with_attribute(("DataLinkLayer", "true"))
        .write_inner_content(|w| {
            w.create_element("CoE")
                .with_attributes([
                    ("SdoInfo", flag(COE_ENABLE_SDO_INFO)),
                    ("PdoAssign", flag(COE_ENABLE_PDO_ASSIGN)),
                    ("PdoConfig", flag(COE_ENABLE_PDO_CONFIG)),
                ])
                .write_empty()?;
            Ok(())
        })?;
    Ok(())
}

fn dc(w: &mut Xml, d: &DeviceDescription) -> io::Result<()> {
    if d.image.dc_modes.is_empty() {
        return Ok(());
    }
    w.create_element("Dc").write_inner_content(|w| {
        for m in &d.image.dc_modes {
            w.create_element("OpMode").write_inner_content(|w| {
                text(w, "Name", &m.name)?;
                text(w, "Desc", &m.description)?;
                text(w, "AssignActivate", &hex(u32::from(m.assign_activate), 4))?;
                w.create_element("CycleTimeSync0")
                    .with_attribute(("Factor", "1"))
                    .write_text_content(BytesText::new(&m.cycle_time_sync0.to_string()))?;
                text(w, "ShiftTimeSync0", &m.shift_time_sync0.to_string())
            })?;
        }
        Ok(())
    })?;
    Ok(())
}

/// The SII's configuration area (words 0..=6, the bytes a configuration tool writes with the
/// checksum it computes itself) as ETG.2000's `ConfigData` hex.
fn config_data(sii: &[u16]) -> String {
    sii.iter()
        .take(7)
        .flat_map(|w| w.to_le_bytes())
        .map(|b| format!("{b:02X}"))
        .collect()
}

fn eeprom(w: &mut Xml, d: &DeviceDescription) -> io::Result<()> {
    w.create_element("Eeprom").write_inner_content(|w| {
        let bytes = u32::from(d.image.eeprom_kbit) * 1024 / 8;
        text(w, "ByteSize", &bytes.to_string())?;
        text(w, "ConfigData", &config_data(&d.sii))
    })?;
    Ok(())
}

/// `<Device>` for `d`, its `<GroupType>` `group`.
pub(super) fn device(w: &mut Xml, d: &DeviceDescription, group: &str) -> io::Result<()> {
    let product = hex(d.product, 8);
    let revision = hex(d.image.revision, 8);
    let short = d.name.split(' ').next().unwrap_or(d.name);
    w.create_element("Device")
        .with_attribute(("Physics", "YY"))
        .write_inner_content(|w| {
            w.create_element("Type")
                .with_attributes([
                    ("ProductCode", product.as_str()),
                    ("RevisionNo", revision.as_str()),
                ])
                .write_text_content(BytesText::new(short))?;
            text(w, "Name", d.name)?;
            text(w, "GroupType", group)?;
            w.create_element("Profile").write_inner_content(|w| {
                if d.profile != 0 {
                    text(w, "ProfileNo", &d.profile.to_string())?;
                }
                dictionary(w, &d.objects)
            })?;
            for f in &d.image.fmmus {
                text(w, "Fmmu", fmmu_text(*f))?;
            }
            sync_managers(w, d)?;
            for p in &d.image.rx_pdos {
                pdo(w, "RxPdo", p, &d.objects)?;
            }
            for p in &d.image.tx_pdos {
                pdo(w, "TxPdo", p, &d.objects)?;
            }
            mailbox(w, d.image.coe_details)?;
            dc(w, d)?;
            eeprom(w, d)
        })?;
    Ok(())
}
