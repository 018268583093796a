//! The arm's two device types described as configuration tools see them — identity, SII image
//! and object dictionary — taken from the devices themselves (a drive and a sensor built with
//! their defaults), so the SDO Information a device serves, its SII and the ESI file written from
//! this description cannot disagree.

use crate::coe::info::{max_subindex, object_data_type};
use crate::coe::od::ObjectDictionary;
use crate::drive::Drive;
use crate::error::AppError;
use crate::ft::{FT_NAME, ForceTorqueSensor, FtParams};

/// One entry as SDO Information's Get Entry Description gives it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EntryListing {
    /// Subindex.
    pub sub: u8,
    /// Name.
    pub name: &'static str,
    /// Data type code (ETG.1000.6 Table 63).
    pub data_type: u16,
    /// The ESI name of the data type (`UINT`, `DINT`, …).
    pub type_name: String,
    /// Length in bits.
    pub bit_len: u16,
    /// Access word: rights (bits 0..5) and PDO mappability (0x40 RxPDO, 0x80 TxPDO).
    pub access: u16,
    /// Unit type (0: none).
    pub unit: u32,
}

/// One object as SDO Information's Get Object Description gives it, with its entries.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ObjectListing {
    /// Object index.
    pub index: u16,
    /// Name.
    pub name: &'static str,
    /// Data type code (a RECORD's structure type).
    pub data_type: u16,
    /// Object code: 7 VAR, 8 ARRAY, 9 RECORD.
    pub object_code: u8,
    /// Highest subindex.
    pub max_sub: u8,
    /// The entries in subindex order.
    pub entries: Vec<EntryListing>,
}

/// A device type of the arm.
#[derive(Debug, Clone)]
pub struct DeviceDescription {
    /// Device name (SII string 1, 0x1008).
    pub name: &'static str,
    /// Product code.
    pub product: u32,
    /// The CiA device profile (0x1000's low 16 bits: 402 for the drive, 0 for none).
    pub profile: u16,
    /// The SII image words.
    pub sii: Vec<u16>,
    /// The object dictionary, objects in index order.
    pub objects: Vec<ObjectListing>,
    pub(crate) image: crate::esc::sii::SiiImage,
}

/// The listing of a dictionary.
pub(crate) fn listing(od: &ObjectDictionary) -> Vec<ObjectListing> {
    od.objects()
        .iter()
        .map(|o| ObjectListing {
            index: o.index,
            name: o.name,
            data_type: object_data_type(od, o),
            object_code: o.code.code(),
            max_sub: max_subindex(od, o.index),
            entries: od
                .entries_of(o.index)
                .iter()
                .map(|e| EntryListing {
                    sub: e.sub,
                    name: e.name,
                    data_type: e.data_type.code(),
                    type_name: e.data_type.esi_name(),
                    bit_len: e.data_type.bit_len(),
                    access: e.rights(),
                    unit: e.unit,
                })
                .collect(),
        })
        .collect()
}

/// The device profile number of a dictionary's device type 0x1000.
fn profile(od: &ObjectDictionary) -> Result<u16, AppError> {
    Ok(od.value(od.slot(0x1000, 0)?) as u16)
}

/// The arm's device types in line order of first appearance: the joint drive, the F/T sensor.
pub fn arm_device_types() -> Result<Vec<DeviceDescription>, AppError> {
    let drive = Drive::new(0, 0.0)?;
    let sensor = ForceTorqueSensor::new(FtParams::default())?;
    let drive_image = crate::drive::drive_sii_image();
    let ft_image = crate::ft::ft_sii_image();
    Ok(vec![
        DeviceDescription {
            name: crate::drive::DRIVE_NAME,
            product: iaac_proto::identity::DRIVE_PRODUCT,
            profile: profile(drive.od())?,
            sii: drive_image.build()?,
            objects: listing(drive.od()),
            image: drive_image,
        },
        DeviceDescription {
            name: FT_NAME,
            product: iaac_proto::identity::FT_PRODUCT,
            profile: profile(sensor.od())?,
            sii: ft_image.build()?,
            objects: listing(sensor.od()),
            image: ft_image,
        },
    ])
}

#[cfg(test)]
mod tests;
