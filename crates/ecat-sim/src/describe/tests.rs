//! DEVICES.md's dictionary tables against the dictionaries the devices serve: every row names
//! an entry that exists with that name, type, access and PDO direction, and every object's name.

use super::*;

/// The CoE name of a data type code and bit length, as DEVICES.md writes it.
fn type_text(code: u16, bits: u16) -> String {
    match code {
        1 => "BOOLEAN".into(),
        2 => "INTEGER8".into(),
        3 => "INTEGER16".into(),
        4 => "INTEGER32".into(),
        5 => "UNSIGNED8".into(),
        6 => "UNSIGNED16".into(),
        7 => "UNSIGNED32".into(),
        8 => "REAL32".into(),
        9 => format!("VISIBLE_STRING({})", bits / 8),
        c => format!("type {c:#06x}"),
    }
}

fn access_text(access: u16) -> &'static str {
    match access & 0x3F {
        0x07 => "ro",
        0x3F => "rw",
        0x0F => "rw (PRE-OP)",
        0x38 => "wo",
        _ => "?",
    }
}

fn pdo_text(access: u16) -> &'static str {
    match access & 0xC0 {
        0x40 => "RxPDO",
        0x80 => "TxPDO",
        _ => "",
    }
}

/// The table rows `| 0xIIII:SS | name | type | access | PDO |` of the section `title`.
fn rows(doc: &str, title: &str) -> Vec<(u16, u8, String, String, String, String)> {
    let section = doc.split("\n## ").find(|s| s.starts_with(title)).unwrap();
    section
        .lines()
        .filter_map(|l| {
            let cells: Vec<&str> = l.split('|').map(str::trim).collect();
            let (index, sub) = cells.get(1)?.strip_prefix("0x")?.split_once(':')?;
            let index = u16::from_str_radix(index, 16).ok()?;
            let sub = u8::from_str_radix(sub, 16).ok()?;
            let text = |i: usize| cells[i].to_owned();
            Some((index, sub, text(2), text(3), text(4), text(5)))
        })
        .collect()
}

#[test]
fn devices_md_tables_are_the_dictionaries_the_devices_serve() {
    let doc = include_str!("../../DEVICES.md");
    let devices = arm_device_types().unwrap();
    for (device, title) in devices
        .iter()
        .zip(["Object dictionary: drive", "Object dictionary: F/T"])
    {
        let rows = rows(doc, title);
        assert!(rows.len() > 30, "{title}: {} rows", rows.len());
        for (index, sub, name, ty, access, pdo) in rows {
            let o = device.objects.iter().find(|o| o.index == index);
            let o = o.unwrap_or_else(|| panic!("{title}: no object {index:#06x}"));
            let e = o.entries.iter().find(|e| e.sub == sub).unwrap();
            let want_name = match o.object_code {
                7 => o.name.to_owned(),
                _ if sub == 0 => format!("{}: {}", o.name, e.name),
                _ => e.name.to_owned(),
            };
            let row = (name, ty, access, pdo);
            let want = (
                want_name,
                type_text(e.data_type, e.bit_len),
                access_text(e.access).to_owned(),
                pdo_text(e.access).to_owned(),
            );
            assert_eq!(row, want, "{title}: {index:#06x}:{sub:02x}");
        }
    }
}

#[test]
fn every_name_is_visible_string_ascii() {
    for d in arm_device_types().unwrap() {
        for o in &d.objects {
            assert!(o.name.is_ascii(), "{:#06x} {}", o.index, o.name);
            for e in &o.entries {
                assert!(e.name.is_ascii(), "{:#06x}:{} {}", o.index, e.sub, e.name);
            }
        }
    }
}
