use super::*;

fn od() -> ObjectDictionary {
    let mut od = ObjectDictionary::new();
    od.insert(Entry::new(
        0x1000,
        0,
        "device type",
        DataType::U32,
        Access::ReadOnly,
        0x0002_0192,
    ))
    .unwrap();
    od.insert(Entry::string(0x1008, 0, "name", "IAAC-JD7 joint drive"))
        .unwrap();
    od.insert(
        Entry::new(
            0x6040,
            0,
            "controlword",
            DataType::U16,
            Access::ReadWrite,
            0,
        )
        .mappable(PdoMapping::Rx),
    )
    .unwrap();
    od.insert(
        Entry::new(0x607A, 0, "target", DataType::I32, Access::ReadWrite, 0)
            .mappable(PdoMapping::Rx),
    )
    .unwrap();
    od.insert(
        Entry::new(
            0x6041,
            0,
            "statusword",
            DataType::U16,
            Access::ReadOnly,
            0x0250,
        )
        .mappable(PdoMapping::Tx),
    )
    .unwrap();
    od.insert(
        Entry::new(0x6064, 0, "position", DataType::I32, Access::ReadOnly, -5)
            .mappable(PdoMapping::Tx),
    )
    .unwrap();
    od.insert(Entry::new(0x6060, 0, "mode", DataType::I8, Access::ReadWrite, 8).with_range(0, 8))
        .unwrap();
    od.insert(
        Entry::new(0x6061, 0, "modes", DataType::I8, Access::ReadWrite, 8).with_values(&[0, 8]),
    )
    .unwrap();
    od.insert(Entry::new(
        0x2000,
        0,
        "cmd",
        DataType::U8,
        Access::WriteOnly,
        0,
    ))
    .unwrap();
    od.insert_record(
        0x1600,
        "rxpdo",
        0,
        Access::ReadWritePreOp,
        vec![
            Entry::new(
                0,
                0,
                "e",
                DataType::U32,
                Access::ReadWritePreOp,
                mapping_entry(0x6040, 0, 16),
            ),
            Entry::new(
                0,
                0,
                "e",
                DataType::U32,
                Access::ReadWritePreOp,
                mapping_entry(0x607A, 0, 32),
            ),
            Entry::new(0, 0, "e", DataType::U32, Access::ReadWritePreOp, 0),
        ],
    )
    .unwrap();
    od.insert_record(
        0x1A00,
        "txpdo",
        0,
        Access::ReadWritePreOp,
        vec![
            Entry::new(
                0,
                0,
                "e",
                DataType::U32,
                Access::ReadWritePreOp,
                mapping_entry(0x6041, 0, 16),
            ),
            Entry::new(
                0,
                0,
                "e",
                DataType::U32,
                Access::ReadWritePreOp,
                mapping_entry(0x6064, 0, 32),
            ),
        ],
    )
    .unwrap();
    od.insert_array(
        0x1C12,
        "rx assign",
        Access::ReadWritePreOp,
        vec![Entry::new(
            0,
            0,
            "a",
            DataType::U16,
            Access::ReadWritePreOp,
            0x1600,
        )],
    )
    .unwrap();
    od.insert_array(
        0x1C13,
        "tx assign",
        Access::ReadWritePreOp,
        vec![Entry::new(
            0,
            0,
            "a",
            DataType::U16,
            Access::ReadWritePreOp,
            0x1A00,
        )],
    )
    .unwrap();
    // 0x1600 has capacity 3 but maps 2.
    let s = od.slot(0x1600, 0).unwrap();
    od.set_value(s, 2);
    od
}

#[test]
fn reads_return_bytes_and_abort_codes() {
    let od = od();
    assert_eq!(
        od.sdo_read(0x1000, 0).unwrap(),
        0x0002_0192u32.to_le_bytes()
    );
    assert_eq!(od.sdo_read(0x1008, 0).unwrap(), b"IAAC-JD7 joint drive");
    assert_eq!(od.sdo_read(0x1234, 0), Err(abort::NO_OBJECT));
    assert_eq!(od.sdo_read(0x1000, 1), Err(abort::NO_SUBINDEX));
    assert_eq!(od.sdo_read(0x1600, 9), Err(abort::NO_SUBINDEX));
    assert_eq!(od.sdo_read(0x2000, 0), Err(abort::WRITE_ONLY));
    assert_eq!(
        od.value(od.slot(0x6064, 0).unwrap()),
        -5,
        "signed values sign-extend"
    );
}

#[test]
fn writes_check_access_length_range_and_state() {
    let mut od = od();
    let op = AlState::Op;
    assert_eq!(od.sdo_write(0x6041, 0, &[0, 0], op), Err(abort::READ_ONLY));
    assert_eq!(
        od.sdo_write(0x6040, 0, &[1, 2, 3], op),
        Err(abort::LENGTH_TOO_HIGH)
    );
    assert_eq!(
        od.sdo_write(0x6040, 0, &[1], op),
        Err(abort::LENGTH_TOO_LOW)
    );
    assert_eq!(od.sdo_write(0x6060, 0, &[9], op), Err(abort::VALUE_RANGE));
    assert_eq!(
        od.sdo_write(0x6060, 0, &[0xFF], op),
        Err(abort::VALUE_RANGE),
        "-1 is below 0"
    );
    assert_eq!(od.sdo_write(0x1008, 0, b"x", op), Err(abort::READ_ONLY));
    assert_eq!(od.sdo_write(0x1600, 0, &[0], op), Err(abort::DEVICE_STATE));
    assert_eq!(
        od.sdo_write(0x6061, 0, &[1], op),
        Err(abort::VALUE_RANGE),
        "not an allowed value"
    );
    od.sdo_write(0x6061, 0, &[0], op).unwrap();
    od.sdo_write(0x6040, 0, &0x000Fu16.to_le_bytes(), op)
        .unwrap();
    assert_eq!(od.value(od.slot(0x6040, 0).unwrap()), 0x000F);
    od.sdo_write(0x2000, 0, &[1], op).unwrap();
}

#[test]
fn mapping_changes_need_sub0_zero_and_are_validated_on_activation() {
    let mut od = od();
    let pre = AlState::PreOp;
    let e = |v: i64| (v as u32).to_le_bytes();
    assert_eq!(
        od.sdo_write(0x1600, 3, &e(0), pre),
        Err(abort::SUB0_MUST_BE_ZERO)
    );
    od.sdo_write(0x1600, 0, &[0], pre).unwrap();
    // A TxPDO object cannot go into an RxPDO, nor a wrong bit length.
    od.sdo_write(0x1600, 3, &e(mapping_entry(0x6041, 0, 16)), pre)
        .unwrap();
    assert_eq!(od.sdo_write(0x1600, 0, &[3], pre), Err(abort::CANNOT_MAP));
    od.sdo_write(0x1600, 3, &e(mapping_entry(0x6040, 0, 8)), pre)
        .unwrap();
    assert_eq!(od.sdo_write(0x1600, 0, &[3], pre), Err(abort::CANNOT_MAP));
    od.sdo_write(0x1600, 3, &e(mapping_entry(0x6040, 0, 16)), pre)
        .unwrap();
    od.sdo_write(0x1600, 0, &[3], pre).unwrap();
    assert_eq!(od.compile_pdo(0x1C12).unwrap().len(), 8);
    // Assigning a TxPDO to the outputs is refused.
    od.sdo_write(0x1C12, 0, &[0], pre).unwrap();
    od.sdo_write(0x1C12, 1, &0x1A00u16.to_le_bytes(), pre)
        .unwrap();
    assert_eq!(od.sdo_write(0x1C12, 0, &[1], pre), Err(abort::VALUE_RANGE));
}

#[test]
fn pdo_images_follow_the_mapping() {
    let mut od = od();
    let tx = od.compile_pdo(0x1C13).unwrap();
    assert_eq!(tx.len(), 6);
    let layout: Vec<_> = tx.layout(&od).collect();
    assert_eq!(layout, vec![(0x6041, 0, 0, 2), (0x6064, 0, 2, 4)]);
    let mut img = [0u8; 6];
    tx.pack(&od, &mut img);
    assert_eq!(img, [0x50, 0x02, 0xFB, 0xFF, 0xFF, 0xFF]);
    let rx = od.compile_pdo(0x1C12).unwrap();
    rx.unpack(&mut od, &[0x0F, 0x00, 0x10, 0x27, 0, 0]);
    assert_eq!(od.value(od.slot(0x6040, 0).unwrap()), 0x000F);
    assert_eq!(od.value(od.slot(0x607A, 0).unwrap()), 10_000);
    // A short image packs what fits and never panics.
    let mut short = [0u8; 3];
    tx.pack(&od, &mut short);
    assert_eq!(short, [0x50, 0x02, 0]);
}

#[test]
fn an_inputs_only_device_assigns_txpdos_through_0x1c12() {
    let mut od = od();
    od.set_assignment_direction(0x1C12, PdoMapping::Tx);
    let pre = AlState::PreOp;
    od.sdo_write(0x1C12, 0, &[0], pre).unwrap();
    assert_eq!(
        od.sdo_write(0x1C12, 0, &[1], pre),
        Err(abort::VALUE_RANGE),
        "0x1600 is an RxPDO"
    );
    od.sdo_write(0x1C12, 1, &0x1A00u16.to_le_bytes(), pre)
        .unwrap();
    od.sdo_write(0x1C12, 0, &[1], pre).unwrap();
    assert_eq!(od.compile_pdo(0x1C12).unwrap().len(), 6);
    assert_eq!(od.compile_pdo(0x1C14), Err(abort::NO_OBJECT));
}

#[test]
fn duplicates_are_refused_and_missing_slots_named() {
    let mut od = od();
    assert_eq!(
        od.insert(Entry::new(
            0x1000,
            0,
            "again",
            DataType::U32,
            Access::ReadOnly,
            0
        )),
        Err(AppError::DuplicateObject {
            index: 0x1000,
            sub: 0
        })
    );
    assert_eq!(
        od.slot(0x7000, 1),
        Err(AppError::NoSuchObject {
            index: 0x7000,
            sub: 1
        })
    );
}
