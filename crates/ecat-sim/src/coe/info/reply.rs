//! The payloads of the three SDO Information services (ETG.1000.6 §5.6.3.2–§5.6.3.5), written
//! from the object dictionary into a buffer sized once: the object list, an object's
//! description and an entry's description. Each returns the payload length or the abort code the
//! SDO Information error request carries.

use crate::coe::abort;
use crate::coe::od::{AbortCode, Object, ObjectCode, ObjectDictionary, PdoMapping};

/// The list types of Get OD List (ETG.1000.6 Table 44).
pub mod list_type {
    /// The number of objects in each of the five lists below.
    pub const LENGTHS: u16 = 0;
    /// All objects.
    pub const ALL: u16 = 1;
    /// Objects with an entry mappable into an RxPDO.
    pub const RX_MAPPABLE: u16 = 2;
    /// Objects with an entry mappable into a TxPDO.
    pub const TX_MAPPABLE: u16 = 3;
    /// Objects stored for a device replacement (none on these devices).
    pub const BACKUP: u16 = 4;
    /// Objects that are startup parameters (none on these devices).
    pub const SETTINGS: u16 = 5;
}

/// Value-info bit of Get Entry Description asking for the unit type.
pub const VALUE_INFO_UNIT: u8 = 0x08;

/// A cursor over the payload buffer; the buffer is sized for the longest payload, so a write
/// past its end is a programming error.
pub(super) struct Writer<'a> {
    buf: &'a mut [u8],
    len: usize,
}

impl<'a> Writer<'a> {
    pub(super) fn new(buf: &'a mut [u8]) -> Self {
        Writer { buf, len: 0 }
    }

    fn bytes(&mut self, b: &[u8]) {
        self.buf[self.len..self.len + b.len()].copy_from_slice(b);
        self.len += b.len();
    }

    fn u16(&mut self, v: u16) {
        self.bytes(&v.to_le_bytes());
    }

    pub(super) fn len(&self) -> usize {
        self.len
    }
}

/// Whether object `o` belongs to list `list` (1..=5).
fn in_list(od: &ObjectDictionary, o: &Object, list: u16) -> bool {
    let maps = |dir| od.entries_of(o.index).iter().any(|e| e.pdo == dir);
    match list {
        list_type::ALL => true,
        list_type::RX_MAPPABLE => maps(PdoMapping::Rx),
        list_type::TX_MAPPABLE => maps(PdoMapping::Tx),
        // No object is stored for a device replacement nor is a startup parameter.
        list_type::BACKUP | list_type::SETTINGS => false,
        _ => false,
    }
}

/// Get OD List response payload: the list type, then the indices (or, for list type 0, the
/// length of each list).
pub(super) fn od_list(od: &ObjectDictionary, list: u16, w: &mut Writer) -> Result<(), AbortCode> {
    if list > list_type::SETTINGS {
        return Err(abort::VALUE_RANGE);
    }
    w.u16(list);
    if list == list_type::LENGTHS {
        for l in list_type::ALL..=list_type::SETTINGS {
            let n = od.objects().iter().filter(|o| in_list(od, o, l)).count();
            w.u16(n as u16);
        }
        return Ok(());
    }
    for o in od.objects().iter().filter(|o| in_list(od, o, list)) {
        w.u16(o.index);
    }
    Ok(())
}

/// The data type code an object description gives: a VAR's entry's, an ARRAY's element's, a
/// RECORD's structure type.
pub fn object_data_type(od: &ObjectDictionary, o: &Object) -> u16 {
    let entries = od.entries_of(o.index);
    match o.code {
        ObjectCode::Var => entries.first().map_or(0, |e| e.data_type.code()),
        ObjectCode::Array => entries.get(1).map_or(0, |e| e.data_type.code()),
        ObjectCode::Record => o.record_type,
    }
}

/// The highest subindex object `index` has.
pub fn max_subindex(od: &ObjectDictionary, index: u16) -> u8 {
    od.entries_of(index).last().map_or(0, |e| e.sub)
}

/// Get Object Description response payload: index, data type, max subindex, object code, name.
pub(super) fn object_description(
    od: &ObjectDictionary,
    index: u16,
    w: &mut Writer,
) -> Result<(), AbortCode> {
    let o = od.object(index).ok_or(abort::NO_OBJECT)?;
    w.u16(index);
    w.u16(object_data_type(od, o));
    w.bytes(&[max_subindex(od, index), o.code.code()]);
    w.bytes(o.name.as_bytes());
    Ok(())
}

/// Get Entry Description response payload: index, subindex, the value info given, data type,
/// bit length, access word, the unit type when asked for (value-info bit 3), name. Default,
/// minimum and maximum (bits 4..6) are not served: their bits are cleared in the reply.
pub(super) fn entry_description(
    od: &ObjectDictionary,
    index: u16,
    sub: u8,
    value_info: u8,
    w: &mut Writer,
) -> Result<(), AbortCode> {
    let entries = od.entries_of(index);
    if entries.is_empty() {
        return Err(abort::NO_OBJECT);
    }
    let e = entries
        .iter()
        .find(|e| e.sub == sub)
        .ok_or(abort::NO_SUBINDEX)?;
    let served = value_info & VALUE_INFO_UNIT;
    w.u16(index);
    w.bytes(&[sub, served]);
    w.u16(e.data_type.code());
    w.u16(e.data_type.bit_len());
    w.u16(e.rights());
    if served != 0 {
        w.bytes(&e.unit.to_le_bytes());
    }
    w.bytes(e.name.as_bytes());
    Ok(())
}
