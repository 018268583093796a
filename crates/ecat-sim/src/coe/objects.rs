//! The CiA 301 objects every iaac device serves beside its own: the communication objects (device
//! type, error register, names, versions, identity, SM communication types) and the PDO mapping
//! and assignment objects its process data is described by.

use iaac_proto::identity::{REVISION, VENDOR_ID};

use crate::coe::od::{Access, DataType, Entry, ObjectDictionary, PdoMapping, mapping_entry};
use crate::error::AppError;

/// The CiA 301 structure type of the PDO mapping objects (DEFSTRUCT PDO_MAPPING).
pub const PDO_MAPPING_TYPE: u16 = 0x0021;
/// The CiA 301 structure type of the identity object 0x1018 (DEFSTRUCT IDENTITY).
pub const IDENTITY_TYPE: u16 = 0x0023;

/// A PDO's entries: object index, subindex, type.
pub(crate) type PdoMap = [(u16, u8, DataType)];

/// The objects every device has: 0x1000, 0x1001, 0x1008, 0x1009, 0x100A, 0x1018, 0x1C00.
pub(crate) fn communication_objects(
    od: &mut ObjectDictionary,
    device_type: u32,
    name: &'static str,
    product: u32,
    sm_types: &[u8],
) -> Result<(), AppError> {
    let ro = Access::ReadOnly;
    od.insert(Entry::new(
        0x1000,
        0,
        "device type",
        DataType::U32,
        ro,
        i64::from(device_type),
    ))?;
    od.insert(
        Entry::new(0x1001, 0, "error register", DataType::U8, ro, 0).mappable(PdoMapping::Tx),
    )?;
    od.insert(Entry::string(0x1008, 0, "manufacturer device name", name))?;
    od.insert(Entry::string(
        0x1009,
        0,
        "manufacturer hardware version",
        "1.0",
    ))?;
    od.insert(Entry::string(
        0x100A,
        0,
        "manufacturer software version",
        env!("CARGO_PKG_VERSION"),
    ))?;
    od.insert_record(
        0x1018,
        "identity",
        IDENTITY_TYPE,
        ro,
        vec![
            Entry::new(0, 0, "vendor id", DataType::U32, ro, i64::from(VENDOR_ID)),
            Entry::new(0, 0, "product code", DataType::U32, ro, i64::from(product)),
            Entry::new(0, 0, "revision", DataType::U32, ro, i64::from(REVISION)),
            Entry::new(0, 0, "serial number", DataType::U32, ro, 0),
        ],
    )?;
    // SM communication types; subindex 0 > 2 (SOEM reads the process-data SMs from it).
    od.insert_array(
        0x1C00,
        "sync manager communication type",
        ro,
        sm_types
            .iter()
            .map(|&t| Entry::new(0, 0, "sm type", DataType::U8, ro, i64::from(t)))
            .collect(),
    )?;
    Ok(())
}

/// A PDO mapping object with room for 8 entries, `map` active.
pub(crate) fn mapping_object(
    od: &mut ObjectDictionary,
    index: u16,
    name: &'static str,
    map: &PdoMap,
) -> Result<(), AppError> {
    let rw = Access::ReadWritePreOp;
    let mut subs: Vec<Entry> = map
        .iter()
        .map(|&(i, s, t)| {
            Entry::new(
                0,
                0,
                "mapping entry",
                DataType::U32,
                rw,
                mapping_entry(i, s, (8 * t.size()) as u8),
            )
        })
        .collect();
    while subs.len() < 8 {
        subs.push(Entry::new(0, 0, "mapping entry", DataType::U32, rw, 0));
    }
    od.insert_record(index, name, PDO_MAPPING_TYPE, rw, subs)?;
    let s0 = od.slot(index, 0)?;
    od.set_value(s0, map.len() as i64);
    Ok(())
}

/// A PDO assignment object (0x1C12/0x1C13) assigning `pdo`.
pub(crate) fn assignment_object(
    od: &mut ObjectDictionary,
    index: u16,
    pdo: u16,
) -> Result<(), AppError> {
    let rw = Access::ReadWritePreOp;
    od.insert_array(
        index,
        "sync manager PDO assignment",
        rw,
        vec![Entry::new(
            0,
            0,
            "assigned PDO",
            DataType::U16,
            rw,
            i64::from(pdo),
        )],
    )
}
