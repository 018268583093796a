//! The ESI's `<Profile><Dictionary>` (ETG.2000 §5.4.4): the data types — the basic types the
//! device uses and one structure type per ARRAY or RECORD (`DT` + index) with a sub-item per
//! entry — and the objects with their index, name, type, bit size and access flags, all from the
//! device's object-dictionary listing.

use std::collections::BTreeMap;
use std::io;

use super::xml::{Xml, hex, text};
use crate::describe::{EntryListing, ObjectListing};

/// ETG.2000 access text of an SDO Information access word.
pub(crate) fn access_text(access: u16) -> (&'static str, Option<&'static str>) {
    let (read, write) = (access & 0x07 != 0, access & 0x38);
    match (read, write) {
        (true, 0) => ("ro", None),
        (true, 0x08) => ("rw", Some("PreOp")),
        (true, _) => ("rw", None),
        (false, _) => ("wo", None),
    }
}

/// The PdoMapping flag text: `R` RxPDO, `T` TxPDO.
fn pdo_text(access: u16) -> Option<&'static str> {
    match access & 0xC0 {
        0x40 => Some("R"),
        0x80 => Some("T"),
        _ => None,
    }
}

fn flags(w: &mut Xml, access: u16) -> io::Result<()> {
    w.create_element("Flags").write_inner_content(|w| {
        let (text_of, write_restriction) = access_text(access);
        let mut e = w.create_element("Access");
        if let Some(r) = write_restriction {
            e = e.with_attribute(("WriteRestrictions", r));
        }
        e.write_text_content(quick_xml::events::BytesText::new(text_of))?;
        if let Some(p) = pdo_text(access) {
            text(w, "PdoMapping", p)?;
        }
        Ok(())
    })?;
    Ok(())
}

/// The structure type name of an ARRAY or RECORD.
pub(crate) fn structure_name(index: u16) -> String {
    format!("DT{index:04X}")
}

/// Bit offsets of a structure's entries: subindex 0 at 0, the others from bit 16 on, each
/// after the previous (ETG.2000's layout of sub-items).
fn offsets(entries: &[EntryListing]) -> Vec<u32> {
    let mut at = 16;
    entries
        .iter()
        .map(|e| {
            if e.sub == 0 {
                return 0;
            }
            let here = at;
            at += u32::from(e.bit_len);
            here
        })
        .collect()
}

/// Bit size of an object: its entry's, or a structure's up to the end of its last entry.
pub(crate) fn object_bits(o: &ObjectListing) -> u32 {
    if o.object_code == 7 {
        return o.entries.first().map_or(0, |e| u32::from(e.bit_len));
    }
    let offs = offsets(&o.entries);
    match (offs.last(), o.entries.last()) {
        (Some(at), Some(e)) if e.sub > 0 => at + u32::from(e.bit_len),
        _ => 8,
    }
}

/// The ESI type name of an object.
pub(crate) fn object_type(o: &ObjectListing) -> String {
    if o.object_code == 7 {
        return o
            .entries
            .first()
            .map_or_else(String::new, |e| e.type_name.clone());
    }
    structure_name(o.index)
}

fn data_types(w: &mut Xml, objects: &[ObjectListing]) -> io::Result<()> {
    let basic: BTreeMap<&str, u16> = objects
        .iter()
        .flat_map(|o| o.entries.iter())
        .map(|e| (e.type_name.as_str(), e.bit_len))
        .collect();
    w.create_element("DataTypes").write_inner_content(|w| {
        for (name, bits) in &basic {
            w.create_element("DataType").write_inner_content(|w| {
                text(w, "Name", name)?;
                text(w, "BitSize", &bits.to_string())
            })?;
        }
        for o in objects.iter().filter(|o| o.object_code != 7) {
            structure(w, o)?;
        }
        Ok(())
    })?;
    Ok(())
}

fn structure(w: &mut Xml, o: &ObjectListing) -> io::Result<()> {
    w.create_element("DataType").write_inner_content(|w| {
        text(w, "Name", &structure_name(o.index))?;
        text(w, "BitSize", &object_bits(o).to_string())?;
        for (e, offs) in o.entries.iter().zip(offsets(&o.entries)) {
            w.create_element("SubItem").write_inner_content(|w| {
                text(w, "SubIdx", &e.sub.to_string())?;
                text(w, "Name", e.name)?;
                text(w, "Type", &e.type_name)?;
                text(w, "BitSize", &e.bit_len.to_string())?;
                text(w, "BitOffs", &offs.to_string())?;
                flags(w, e.access)
            })?;
        }
        Ok(())
    })?;
    Ok(())
}

fn object(w: &mut Xml, o: &ObjectListing) -> io::Result<()> {
    w.create_element("Object").write_inner_content(|w| {
        text(w, "Index", &hex(u32::from(o.index), 4))?;
        text(w, "Name", o.name)?;
        text(w, "Type", &object_type(o))?;
        text(w, "BitSize", &object_bits(o).to_string())?;
        if o.object_code != 7 {
            w.create_element("Info").write_inner_content(|w| {
                for e in &o.entries {
                    w.create_element("SubItem")
                        .write_inner_content(|w| text(w, "Name", e.name))?;
                }
                Ok(())
            })?;
        }
        let access = o.entries.first().map_or(0x07, |e| e.access);
        flags(w, access)
    })?;
    Ok(())
}

/// `<Dictionary>` of a device.
pub(super) fn dictionary(w: &mut Xml, objects: &[ObjectListing]) -> io::Result<()> {
    w.create_element("Dictionary").write_inner_content(|w| {
        data_types(w, objects)?;
        w.create_element("Objects").write_inner_content(|w| {
            for o in objects {
                object(w, o)?;
            }
            Ok(())
        })?;
        Ok(())
    })?;
    Ok(())
}
