//! The CoE object dictionary of a device: typed entries with access rights and PDO-mappable
//! flags, the SDO-side read/write checks (which return the SDO abort code of a refusal), and the
//! process-data images compiled from the PDO assignment (0x1C12/0x1C13) and mapping objects
//! (0x16xx/0x1Axx, each entry `index << 16 | sub << 8 | bits`).
//!
//! Every entry owns a fixed byte buffer sized at construction: reads, writes and PDO packing copy
//! bytes and never allocate. The device models keep their live values here (the drive writes its
//! statusword and position each cycle, reads its controlword) so SDO and PDO see one truth.

use crate::app::AlState;
use crate::coe::abort;
use crate::error::AppError;

/// CoE basic data types (ETG.1000.6 Table 63 codes).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DataType {
    /// BOOLEAN (0x0001), one byte on SDO.
    Bool,
    /// INTEGER8 (0x0002).
    I8,
    /// INTEGER16 (0x0003).
    I16,
    /// INTEGER32 (0x0004).
    I32,
    /// UNSIGNED8 (0x0005).
    U8,
    /// UNSIGNED16 (0x0006).
    U16,
    /// UNSIGNED32 (0x0007).
    U32,
    /// REAL32 (0x0008).
    F32,
    /// VISIBLE_STRING (0x0009) with a maximum length in bytes.
    String(usize),
}

impl DataType {
    /// The type code.
    pub fn code(self) -> u16 {
        match self {
            DataType::Bool => 1,
            DataType::I8 => 2,
            DataType::I16 => 3,
            DataType::I32 => 4,
            DataType::U8 => 5,
            DataType::U16 => 6,
            DataType::U32 => 7,
            DataType::F32 => 8,
            DataType::String(_) => 9,
        }
    }

    /// Size in bytes (the maximum for strings).
    pub fn size(self) -> usize {
        match self {
            DataType::Bool | DataType::I8 | DataType::U8 => 1,
            DataType::I16 | DataType::U16 => 2,
            DataType::I32 | DataType::U32 | DataType::F32 => 4,
            DataType::String(n) => n,
        }
    }

    /// Length in bits as SDO Information and the ESI give it (BOOLEAN is one bit).
    pub fn bit_len(self) -> u16 {
        match self {
            DataType::Bool => 1,
            t => 8 * t.size() as u16,
        }
    }

    /// The ESI name of the type (ETG.2000 `<DataType>`: `UINT`, `DINT`, `STRING(20)`, …).
    pub fn esi_name(self) -> String {
        match self {
            DataType::Bool => "BOOL".into(),
            DataType::I8 => "SINT".into(),
            DataType::I16 => "INT".into(),
            DataType::I32 => "DINT".into(),
            DataType::U8 => "USINT".into(),
            DataType::U16 => "UINT".into(),
            DataType::U32 => "UDINT".into(),
            DataType::F32 => "REAL".into(),
            DataType::String(n) => format!("STRING({n})"),
        }
    }

    fn signed(self) -> bool {
        matches!(self, DataType::I8 | DataType::I16 | DataType::I32)
    }
}

/// Access rights of an entry over SDO.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Access {
    /// Read only.
    ReadOnly,
    /// Read and write in every state.
    ReadWrite,
    /// Read in every state, write only in PRE-OP (PDO assignment and mapping).
    ReadWritePreOp,
    /// Write only (commands).
    WriteOnly,
}

impl Access {
    /// The object access word of SDO Information (ETG.1000.6 §5.6.3.5, Get Entry Description):
    /// bits 0..2 readable in PRE-OP, SAFE-OP, OP; bits 3..5 writable in those states.
    pub fn rights(self) -> u16 {
        match self {
            Access::ReadOnly => 0x0007,
            Access::ReadWrite => 0x003F,
            Access::ReadWritePreOp => 0x000F,
            Access::WriteOnly => 0x0038,
        }
    }
}

/// Whether an entry can be mapped into a PDO, and in which direction.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PdoMapping {
    /// Not mappable.
    No,
    /// Mappable into an RxPDO (MainDevice → SubDevice).
    Rx,
    /// Mappable into a TxPDO (SubDevice → MainDevice).
    Tx,
}

impl PdoMapping {
    /// The mappable bits of the SDO Information access word: 0x40 RxPDO, 0x80 TxPDO.
    pub fn rights(self) -> u16 {
        match self {
            PdoMapping::No => 0,
            PdoMapping::Rx => 0x0040,
            PdoMapping::Tx => 0x0080,
        }
    }
}

/// The object code of an object (ETG.1000.6 §5.6.3.3, Get Object Description).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ObjectCode {
    /// A single value (7).
    Var,
    /// Subentries of one type (8).
    Array,
    /// Subentries of their own types (9).
    Record,
}

impl ObjectCode {
    /// The code on the wire.
    pub fn code(self) -> u8 {
        match self {
            ObjectCode::Var => 7,
            ObjectCode::Array => 8,
            ObjectCode::Record => 9,
        }
    }
}

/// An object of the dictionary: what SDO Information's object description and the ESI's
/// `<Object>` tell about it beside its entries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Object {
    /// Object index.
    pub index: u16,
    /// Name of the object (a VAR's is its entry's).
    pub name: &'static str,
    /// VAR, ARRAY or RECORD.
    pub code: ObjectCode,
    /// The data type code of a RECORD: a CiA 301 structure (0x0021 PDO mapping, 0x0023
    /// identity) or 0 for a structure of the device's own. VARs and ARRAYs take their entries'.
    pub record_type: u16,
}

/// One entry (object index and subindex) of the dictionary.
#[derive(Debug, Clone, PartialEq)]
pub struct Entry {
    /// Object index.
    pub index: u16,
    /// Subindex.
    pub sub: u8,
    /// Name, for documentation and debugging.
    pub name: &'static str,
    /// Data type.
    pub data_type: DataType,
    /// SDO access.
    pub access: Access,
    /// PDO mappability.
    pub pdo: PdoMapping,
    /// Accepted range of a numeric value written by SDO (inclusive), if restricted.
    pub range: Option<(i64, i64)>,
    /// The only values an SDO write may store, if restricted (e.g. the supported modes).
    pub allowed: Option<&'static [i64]>,
    /// Unit of the value (ETG.1000.6 §5.6.3.5 unit type, coded as in [`crate::coe::info::unit`]);
    /// 0 when the value has none.
    pub unit: u32,
    data: Box<[u8]>,
    len: usize,
}

impl Entry {
    /// A numeric entry with its initial value (interpreted in the entry's type, two's complement
    /// for the signed ones; REAL32 entries take the bits of an `f32`).
    pub fn new(
        index: u16,
        sub: u8,
        name: &'static str,
        data_type: DataType,
        access: Access,
        value: i64,
    ) -> Self {
        let size = data_type.size();
        let bytes = value.to_le_bytes();
        Entry {
            index,
            sub,
            name,
            data_type,
            access,
            pdo: PdoMapping::No,
            range: None,
            allowed: None,
            unit: 0,
            data: bytes[..size.min(8)].to_vec().into_boxed_slice(),
            len: size,
        }
    }

    /// A read-only VISIBLE_STRING entry.
    pub fn string(index: u16, sub: u8, name: &'static str, value: &str) -> Self {
        Entry {
            index,
            sub,
            name,
            data_type: DataType::String(value.len()),
            access: Access::ReadOnly,
            pdo: PdoMapping::No,
            range: None,
            allowed: None,
            unit: 0,
            data: value.as_bytes().to_vec().into_boxed_slice(),
            len: value.len(),
        }
    }

    /// A REAL32 entry.
    pub fn real32(index: u16, sub: u8, name: &'static str, access: Access, value: f32) -> Self {
        Entry::new(
            index,
            sub,
            name,
            DataType::F32,
            access,
            i64::from(value.to_bits()),
        )
    }

    /// Marks the entry PDO-mappable in a direction.
    pub fn mappable(mut self, pdo: PdoMapping) -> Self {
        self.pdo = pdo;
        self
    }

    /// Restricts values written by SDO to `min..=max`.
    pub fn with_range(mut self, min: i64, max: i64) -> Self {
        self.range = Some((min, max));
        self
    }

    /// Restricts values written by SDO to the listed ones.
    pub fn with_values(mut self, allowed: &'static [i64]) -> Self {
        self.allowed = Some(allowed);
        self
    }

    /// Gives the value a unit (a code of [`crate::coe::info::unit`]).
    pub fn with_unit(mut self, unit: u32) -> Self {
        self.unit = unit;
        self
    }

    /// The SDO Information access word: access rights and PDO mappability.
    pub fn rights(&self) -> u16 {
        self.access.rights() | self.pdo.rights()
    }

    /// The current bytes (little-endian).
    pub fn bytes(&self) -> &[u8] {
        &self.data[..self.len]
    }
}

/// Where an entry lives in the dictionary: a stable handle for per-cycle access without lookup.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Slot(usize);

/// One mapped entry of a compiled PDO image.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Mapped {
    slot: Slot,
    offset: usize,
    len: usize,
}

/// A process-data image compiled from an SM's PDO assignment: which entry goes where.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct PdoImage {
    mapped: Vec<Mapped>,
    len: usize,
}

impl PdoImage {
    /// Length of the image in bytes.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether the image is empty (nothing assigned).
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The (index, subindex, byte offset, byte length) of every mapped entry, in image order.
    pub fn layout<'a>(
        &'a self,
        od: &'a ObjectDictionary,
    ) -> impl Iterator<Item = (u16, u8, usize, usize)> + 'a {
        self.mapped.iter().map(|m| {
            let e = &od.entries[m.slot.0];
            (e.index, e.sub, m.offset, m.len)
        })
    }

    /// Copies the mapped entries into `image` (a TxPDO going to the MainDevice). Copies only as
    /// much as fits when `image` is shorter than the compiled length.
    pub fn pack(&self, od: &ObjectDictionary, image: &mut [u8]) {
        for m in &self.mapped {
            if m.offset + m.len <= image.len() {
                image[m.offset..m.offset + m.len]
                    .copy_from_slice(&od.entries[m.slot.0].data[..m.len]);
            }
        }
    }

    /// Copies `image` (an RxPDO from the MainDevice) into the mapped entries.
    pub fn unpack(&self, od: &mut ObjectDictionary, image: &[u8]) {
        for m in &self.mapped {
            if m.offset + m.len <= image.len() {
                od.entries[m.slot.0].data[..m.len]
                    .copy_from_slice(&image[m.offset..m.offset + m.len]);
            }
        }
    }
}

/// The longest process-data image a PDO assignment may build, in bytes (what the emulated ESC's
/// process RAM offers one SyncManager).
pub const MAX_PDO_BYTES: usize = 64;

/// A device's object dictionary, entries sorted by (index, subindex).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ObjectDictionary {
    entries: Vec<Entry>,
    /// The objects, sorted by index.
    objects: Vec<Object>,
    /// Which direction each PDO assignment object (0x1C10 + SM index) carries; by default
    /// 0x1C12 the RxPDOs and 0x1C13 the TxPDOs, as for a device with SM2 outputs, SM3 inputs.
    assignments: Vec<(u16, PdoMapping)>,
}

/// The name of subindex 0 of an ARRAY or RECORD (CiA 301 §7.4.3).
pub const SUB0_NAME: &str = "highest sub-index supported";

/// The result of an SDO-side lookup that failed, as an abort code.
pub type AbortCode = u32;

impl ObjectDictionary {
    /// An empty dictionary.
    pub fn new() -> Self {
        ObjectDictionary::default()
    }

    /// Declares that assignment object `index` (0x1C10 + SM index) lists PDOs of direction `dir`
    /// — for a device whose inputs are on SM2, 0x1C12 lists TxPDOs.
    pub fn set_assignment_direction(&mut self, index: u16, dir: PdoMapping) {
        self.assignments.retain(|(i, _)| *i != index);
        self.assignments.push((index, dir));
    }

    /// The direction of the PDOs assignment object `index` lists, `None` if it is not one.
    pub fn assignment_direction(&self, index: u16) -> Option<PdoMapping> {
        if let Some((_, d)) = self.assignments.iter().find(|(i, _)| *i == index) {
            return Some(*d);
        }
        match index {
            0x1C12 => Some(PdoMapping::Rx),
            0x1C13 => Some(PdoMapping::Tx),
            _ => None,
        }
    }

    /// Declares object `index` with its name and code before its entries are inserted; refuses
    /// a second declaration. Entries of an undeclared index make it a VAR named after its entry.
    pub fn declare(
        &mut self,
        index: u16,
        name: &'static str,
        code: ObjectCode,
        record_type: u16,
    ) -> Result<(), AppError> {
        match self.objects.binary_search_by_key(&index, |o| o.index) {
            Ok(_) => Err(AppError::DuplicateObject { index, sub: 0 }),
            Err(at) => {
                let object = Object {
                    index,
                    name,
                    code,
                    record_type,
                };
                self.objects.insert(at, object);
                Ok(())
            }
        }
    }

    /// All objects in index order.
    pub fn objects(&self) -> &[Object] {
        &self.objects
    }

    /// The object at `index`.
    pub fn object(&self, index: u16) -> Option<&Object> {
        let at = self
            .objects
            .binary_search_by_key(&index, |o| o.index)
            .ok()?;
        Some(&self.objects[at])
    }

    /// The entries of object `index`, in subindex order.
    pub fn entries_of(&self, index: u16) -> &[Entry] {
        let start = self.entries.partition_point(|e| e.index < index);
        let end = self.entries.partition_point(|e| e.index <= index);
        &self.entries[start..end]
    }

    /// Adds an entry; refuses a duplicate (index, subindex).
    pub fn insert(&mut self, entry: Entry) -> Result<(), AppError> {
        if self.object(entry.index).is_none() {
            self.declare(entry.index, entry.name, ObjectCode::Var, 0)?;
        }
        match self
            .entries
            .binary_search_by_key(&(entry.index, entry.sub), |e| (e.index, e.sub))
        {
            Ok(_) => Err(AppError::DuplicateObject {
                index: entry.index,
                sub: entry.sub,
            }),
            Err(at) => {
                self.entries.insert(at, entry);
                Ok(())
            }
        }
    }

    /// Adds a RECORD object of structure type `record_type` (see [`Object::record_type`]):
    /// subindex 0 (UNSIGNED8, the number of subentries, read-only unless `sub0_access` says
    /// otherwise) and the given subentries numbered from 1.
    pub fn insert_record(
        &mut self,
        index: u16,
        name: &'static str,
        record_type: u16,
        sub0_access: Access,
        subs: Vec<Entry>,
    ) -> Result<(), AppError> {
        self.declare(index, name, ObjectCode::Record, record_type)?;
        self.insert_subentries(index, sub0_access, subs)
    }

    /// Adds an ARRAY object (subentries of one type), laid out as [`Self::insert_record`].
    pub fn insert_array(
        &mut self,
        index: u16,
        name: &'static str,
        sub0_access: Access,
        subs: Vec<Entry>,
    ) -> Result<(), AppError> {
        self.declare(index, name, ObjectCode::Array, 0)?;
        self.insert_subentries(index, sub0_access, subs)
    }

    fn insert_subentries(
        &mut self,
        index: u16,
        sub0_access: Access,
        subs: Vec<Entry>,
    ) -> Result<(), AppError> {
        let n = subs.len() as i64;
        self.insert(
            Entry::new(index, 0, SUB0_NAME, DataType::U8, sub0_access, n).with_range(0, n),
        )?;
        for (i, mut e) in subs.into_iter().enumerate() {
            e.index = index;
            e.sub = (i + 1) as u8;
            self.insert(e)?;
        }
        Ok(())
    }

    /// The handle of an entry. Handles stay valid as long as no entry is inserted afterwards;
    /// devices take them once the dictionary is complete.
    pub fn slot(&self, index: u16, sub: u8) -> Result<Slot, AppError> {
        self.entries
            .binary_search_by_key(&(index, sub), |e| (e.index, e.sub))
            .map(Slot)
            .map_err(|_| AppError::NoSuchObject { index, sub })
    }

    /// The entry behind a handle.
    pub fn entry(&self, slot: Slot) -> &Entry {
        &self.entries[slot.0]
    }

    /// All entries in (index, subindex) order.
    pub fn entries(&self) -> &[Entry] {
        &self.entries
    }

    /// The value of a numeric entry, sign-extended from its type.
    pub fn value(&self, slot: Slot) -> i64 {
        let e = &self.entries[slot.0];
        let mut b = [0u8; 8];
        let n = e.len.min(8);
        b[..n].copy_from_slice(&e.data[..n]);
        let v = i64::from_le_bytes(b);
        if e.data_type.signed() {
            let shift = 64 - 8 * n as u32;
            (v << shift) >> shift
        } else {
            v
        }
    }

    /// Sets a numeric entry (truncated to its size), bypassing access rights: the device side.
    pub fn set_value(&mut self, slot: Slot, value: i64) {
        let e = &mut self.entries[slot.0];
        let n = e.len.min(8);
        e.data[..n].copy_from_slice(&value.to_le_bytes()[..n]);
    }

    /// The value of a REAL32 entry.
    pub fn real32(&self, slot: Slot) -> f32 {
        f32::from_bits(self.value(slot) as u32)
    }

    /// Sets a REAL32 entry.
    pub fn set_real32(&mut self, slot: Slot, value: f32) {
        self.set_value(slot, i64::from(value.to_bits()));
    }

    fn find(&self, index: u16, sub: u8) -> Result<usize, AbortCode> {
        match self
            .entries
            .binary_search_by_key(&(index, sub), |e| (e.index, e.sub))
        {
            Ok(i) => Ok(i),
            Err(i) => {
                let index_exists = self.entries.get(i).is_some_and(|e| e.index == index)
                    || (i > 0 && self.entries[i - 1].index == index);
                Err(if index_exists {
                    abort::NO_SUBINDEX
                } else {
                    abort::NO_OBJECT
                })
            }
        }
    }

    /// An SDO upload: the entry's bytes, or the abort code (0x06020000 no object, 0x06090011 no
    /// subindex, 0x06010001 write-only).
    pub fn sdo_read(&self, index: u16, sub: u8) -> Result<&[u8], AbortCode> {
        let e = &self.entries[self.find(index, sub)?];
        if e.access == Access::WriteOnly {
            return Err(abort::WRITE_ONLY);
        }
        Ok(e.bytes())
    }

    /// An SDO download in AL state `state`: checks existence, access, length (0x06070010 for a
    /// numeric entry given the wrong length, 0x06070012/13 when too long/short), range
    /// (0x06090030), the mapping rules (subindex 0 must be 0 before subentries change; a mapping
    /// or assignment is validated when its subindex 0 is set) and stores the value.
    pub fn sdo_write(
        &mut self,
        index: u16,
        sub: u8,
        data: &[u8],
        state: AlState,
    ) -> Result<(), AbortCode> {
        let i = self.find(index, sub)?;
        let e = &self.entries[i];
        match e.access {
            Access::ReadOnly => return Err(abort::READ_ONLY),
            Access::ReadWritePreOp if state != AlState::PreOp => return Err(abort::DEVICE_STATE),
            _ => {}
        }
        match e.data_type {
            DataType::String(max) => {
                if data.len() > max {
                    return Err(abort::LENGTH_TOO_HIGH);
                }
            }
            t => {
                // Say which way the length is off; the generic 0x06070010 is for transfers whose
                // segments disagree with their announced size (the SDO server's business).
                if data.len() > t.size() {
                    return Err(abort::LENGTH_TOO_HIGH);
                }
                if data.len() < t.size() {
                    return Err(abort::LENGTH_TOO_LOW);
                }
            }
        }
        let is_pdo_object = matches!(index, 0x1600..=0x17FF | 0x1A00..=0x1BFF)
            || self.assignment_direction(index).is_some();
        if is_pdo_object && sub > 0 {
            let sub0 = self.entries[self.find(index, 0)?].data[0];
            if sub0 != 0 {
                return Err(abort::SUB0_MUST_BE_ZERO);
            }
        }
        let mut raw = [0u8; 8];
        let n = data.len().min(8);
        raw[..n].copy_from_slice(&data[..n]);
        let e = &self.entries[i];
        if !matches!(e.data_type, DataType::String(_)) {
            let v = i64::from_le_bytes(raw);
            let v = if e.data_type.signed() {
                let shift = 64 - 8 * n as u32;
                (v << shift) >> shift
            } else {
                v
            };
            let in_range = e.range.is_none_or(|(lo, hi)| (lo..=hi).contains(&v));
            let allowed = e.allowed.is_none_or(|set| set.contains(&v));
            if !in_range || !allowed {
                return Err(abort::VALUE_RANGE);
            }
        }
        if is_pdo_object && sub == 0 && data[0] > 0 {
            self.check_pdo_object(index, data[0])?;
        }
        let e = &mut self.entries[i];
        e.data[..data.len()].copy_from_slice(data);
        // Numeric lengths were checked equal above; a string takes the length written.
        e.len = data.len();
        Ok(())
    }

    /// Validates a mapping (0x16xx/0x1Axx) or assignment (0x1C12/0x1C13) about to be activated
    /// with `count` entries.
    fn check_pdo_object(&self, index: u16, count: u8) -> Result<(), AbortCode> {
        if let Some(want) = self.assignment_direction(index) {
            let mut total = 0;
            for s in 1..=count {
                let pdo = self.value(Slot(self.find(index, s)?)) as u16;
                let dir_ok = match want {
                    PdoMapping::Rx => (0x1600..=0x17FF).contains(&pdo),
                    _ => (0x1A00..=0x1BFF).contains(&pdo),
                };
                if !dir_ok || self.find(pdo, 0).is_err() {
                    return Err(abort::VALUE_RANGE);
                }
                total += self.mapping_len(pdo)?;
            }
            if total > MAX_PDO_BYTES {
                return Err(abort::PDO_TOO_LONG);
            }
            return Ok(());
        }
        let want = if index < 0x1A00 {
            PdoMapping::Rx
        } else {
            PdoMapping::Tx
        };
        let mut total = 0;
        for s in 1..=count {
            let raw = self.value(Slot(self.find(index, s)?)) as u32;
            total += self.check_mapping_entry(raw, want)?;
        }
        if total > MAX_PDO_BYTES {
            return Err(abort::PDO_TOO_LONG);
        }
        Ok(())
    }

    /// Checks one mapping entry; returns its length in bytes.
    fn check_mapping_entry(&self, raw: u32, want: PdoMapping) -> Result<usize, AbortCode> {
        let (index, sub, bits) = ((raw >> 16) as u16, (raw >> 8) as u8, (raw & 0xFF) as usize);
        let e = self
            .find(index, sub)
            .map(|i| &self.entries[i])
            .map_err(|_| abort::CANNOT_MAP)?;
        if e.pdo != want || bits != 8 * e.data_type.size() {
            return Err(abort::CANNOT_MAP);
        }
        Ok(bits / 8)
    }

    fn mapping_len(&self, pdo: u16) -> Result<usize, AbortCode> {
        let want = if pdo < 0x1A00 {
            PdoMapping::Rx
        } else {
            PdoMapping::Tx
        };
        let n = self.entries[self.find(pdo, 0)?].data[0];
        let mut total = 0;
        for s in 1..=n {
            total += self.check_mapping_entry(self.value(Slot(self.find(pdo, s)?)) as u32, want)?;
        }
        Ok(total)
    }

    /// Compiles the image of an SM's PDO assignment object (0x1C10 + SM index; by default 0x1C12
    /// for the outputs, 0x1C13 for the inputs): the assigned PDOs in order, each one's mapped
    /// entries in order.
    pub fn compile_pdo(&self, assign_index: u16) -> Result<PdoImage, AbortCode> {
        let want = self
            .assignment_direction(assign_index)
            .ok_or(abort::NO_OBJECT)?;
        let mut image = PdoImage::default();
        let n = self.entries[self.find(assign_index, 0)?].data[0];
        for s in 1..=n {
            let pdo = self.value(Slot(self.find(assign_index, s)?)) as u16;
            let m = self.entries[self.find(pdo, 0)?].data[0];
            for ms in 1..=m {
                let raw = self.value(Slot(self.find(pdo, ms)?)) as u32;
                let len = self.check_mapping_entry(raw, want)?;
                let slot = Slot(self.find((raw >> 16) as u16, (raw >> 8) as u8)?);
                image.mapped.push(Mapped {
                    slot,
                    offset: image.len,
                    len,
                });
                image.len += len;
            }
        }
        if image.len > MAX_PDO_BYTES {
            return Err(abort::PDO_TOO_LONG);
        }
        Ok(image)
    }
}

/// The mapping-entry value of an object: `index << 16 | sub << 8 | bits`.
pub fn mapping_entry(index: u16, sub: u8, bits: u8) -> i64 {
    i64::from((u32::from(index) << 16) | (u32::from(sub) << 8) | u32::from(bits))
}

#[cfg(test)]
mod tests;
