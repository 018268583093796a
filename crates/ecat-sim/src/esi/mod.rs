//! The ESI file (EtherCAT Slave Information, ETG.2000) of the arm's devices: one EtherCATInfo
//! document with the vendor, the group and a `<Device>` per device type, generated from the same
//! SII image contents and dictionaries the emulated devices serve ([`crate::describe`]).
//!
//! The XML is written with quick-xml's writer: a maintained, dependency-free streaming writer
//! that escapes text and attributes and indents, where a hand-written one would have to get
//! escaping right itself; the document is small and written once, so no DOM is needed.

mod device;
mod dictionary;
mod xml;

use std::fmt;
use std::path::{Path, PathBuf};

use quick_xml::Writer;
use quick_xml::events::{BytesDecl, Event};

use crate::describe::{DeviceDescription, arm_device_types};
use xml::{hex, text};

/// The file name the ESI is written to in the directory given.
pub const ESI_FILE_NAME: &str = "IAAC-arm.xml";

/// The group all iaac devices belong to (the SII's group string).
const GROUP: &str = "IAAC";

/// Why the ESI could not be written: one line naming the directory and what is wrong.
#[derive(Debug)]
pub enum EsiError {
    /// The directory does not exist.
    Missing(PathBuf),
    /// The path is not a directory.
    NotADirectory(PathBuf),
    /// The file could not be written in it.
    NotWritable(PathBuf, std::io::Error),
    /// The devices could not be described (a programming error the tests catch).
    Devices(crate::error::AppError),
}

impl fmt::Display for EsiError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let allowed = "an existing, writable directory";
        match self {
            EsiError::Missing(p) => {
                write!(f, "esi: {}: does not exist; want {allowed}", p.display())
            }
            EsiError::NotADirectory(p) => {
                write!(
                    f,
                    "esi: {}: is not a directory; want {allowed}",
                    p.display()
                )
            }
            EsiError::NotWritable(p, e) => {
                write!(
                    f,
                    "esi: {}: cannot be written ({e}); want {allowed}",
                    p.display()
                )
            }
            EsiError::Devices(e) => write!(f, "esi: the devices cannot be described: {e}"),
        }
    }
}

impl std::error::Error for EsiError {}

/// The EtherCATInfo document of `devices`.
pub fn esi_xml(devices: &[DeviceDescription]) -> String {
    let mut w = Writer::new_with_indent(Vec::new(), b' ', 2);
    // Writing into a Vec cannot fail.
    document(&mut w, devices).expect("writing XML into memory");
    String::from_utf8(w.into_inner()).expect("quick-xml writes UTF-8 from UTF-8 input")
}

fn document(w: &mut xml::Xml, devices: &[DeviceDescription]) -> std::io::Result<()> {
    w.write_event(Event::Decl(BytesDecl::new("1.0", Some("utf-8"), None)))?;
    let vendor = devices.first().map_or(0, |d| d.image.vendor_id);
    w.create_element("EtherCATInfo")
        .with_attributes([
            ("xmlns:xsi", "http://www.w3.org/2001/XMLSchema-instance"),
            ("Version", "1.6"),
        ])
        .write_inner_content(|w| {
            w.create_element("Vendor").write_inner_content(|w| {
                text(w, "Id", &hex(vendor, 8))?;
                text(w, "Name", GROUP)
            })?;
            w.create_element("Descriptions").write_inner_content(|w| {
                w.create_element("Groups").write_inner_content(|w| {
                    w.create_element("Group").write_inner_content(|w| {
                        text(w, "Type", GROUP)?;
                        text(w, "Name", GROUP)
                    })?;
                    Ok(())
                })?;
                w.create_element("Devices").write_inner_content(|w| {
                    for d in devices {
                        device::device(w, d, GROUP)?;
                    }
                    Ok(())
                })?;
                Ok(())
            })?;
            Ok(())
        })?;
    Ok(())
}

/// Writes the arm's ESI into `dir` as [`ESI_FILE_NAME`]; returns the file's path.
pub fn write_esi(dir: &Path) -> Result<PathBuf, EsiError> {
    match std::fs::metadata(dir) {
        Err(_) => return Err(EsiError::Missing(dir.to_owned())),
        Ok(m) if !m.is_dir() => return Err(EsiError::NotADirectory(dir.to_owned())),
        Ok(_) => {}
    }
    let devices = arm_device_types().map_err(EsiError::Devices)?;
    let path = dir.join(ESI_FILE_NAME);
    std::fs::write(&path, esi_xml(&devices))
        .map_err(|e| EsiError::NotWritable(dir.to_owned(), e))?;
    Ok(path)
}

#[cfg(test)]
mod tests;
