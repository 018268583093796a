use super::*;

fn image() -> SiiImage {
    SiiImage {
        vendor_id: 0x000A_1AAC,
        product_code: 0x402,
        revision: 1,
        serial: 7,
        rx_mailbox: (0x1000, 128),
        tx_mailbox: (0x1080, 128),
        mailbox_protocols: MBX_PROTO_COE,
        eeprom_kbit: 16,
        name: "IAAC-JD7 joint drive".into(),
        group: "IAAC".into(),
        coe_details: COE_ENABLE_SDO | COE_ENABLE_PDO_ASSIGN | COE_ENABLE_PDO_CONFIG,
        sync_managers: vec![
            SiiSyncManager {
                start: 0x1000,
                len: 128,
                kind: SmKind::MailboxOut,
            },
            SiiSyncManager {
                start: 0x1080,
                len: 128,
                kind: SmKind::MailboxIn,
            },
            SiiSyncManager {
                start: 0x1100,
                len: 6,
                kind: SmKind::Outputs,
            },
            SiiSyncManager {
                start: 0x1180,
                len: 6,
                kind: SmKind::Inputs,
            },
        ],
        fmmus: vec![
            FmmuUsage::Outputs,
            FmmuUsage::Inputs,
            FmmuUsage::SyncManagerStatus,
        ],
        tx_pdos: vec![SiiPdo {
            index: 0x1A00,
            sm: 3,
            name: "TxPDO 1".into(),
            entries: vec![
                SiiPdoEntry {
                    index: 0x6041,
                    sub: 0,
                    data_type: 6,
                    bits: 16,
                    name: "statusword".into(),
                },
                SiiPdoEntry {
                    index: 0x6064,
                    sub: 0,
                    data_type: 4,
                    bits: 32,
                    name: "position actual value".into(),
                },
            ],
        }],
        rx_pdos: vec![SiiPdo {
            index: 0x1600,
            sm: 2,
            name: "RxPDO 1".into(),
            entries: vec![
                SiiPdoEntry {
                    index: 0x6040,
                    sub: 0,
                    data_type: 6,
                    bits: 16,
                    name: "controlword".into(),
                },
                SiiPdoEntry {
                    index: 0x607A,
                    sub: 0,
                    data_type: 4,
                    bits: 32,
                    name: "target position".into(),
                },
            ],
        }],
        dc_modes: Vec::new(),
    }
}

#[test]
fn crc8_matches_a_real_eeprom_and_has_zero_residue() {
    // A real configuration area (a Kollmorgen AKD's header with station alias 0xABCD, the
    // vector ethercrab's own tests use) and its checksum 0x04.
    let akd = [0x09u8, 0x00, 0x00, 0x08, 0, 0, 0, 0, 0xCD, 0xAB, 0, 0, 0, 0];
    assert_eq!(crc8(&akd), 0x04);
    assert_eq!(crc8(b"123456789"), 0xFB);
    let data = [0x01u8, 0x0E, 0x03, 0x44, 0x0A, 0, 0, 0, 0, 0, 0, 0, 0, 0];
    let mut with = data.to_vec();
    with.push(crc8(&data));
    assert_eq!(
        crc8(&with),
        0,
        "a non-reflected CRC without final XOR has residue 0"
    );
}

#[test]
fn image_parses_back_with_valid_checksum_and_categories() {
    let w = image().build().unwrap();
    let p = reader::parse(&w);
    assert!(p.checksum_ok);
    assert_eq!(
        (p.vendor, p.product, p.revision, p.serial),
        (0x000A_1AAC, 0x402, 1, 7)
    );
    assert_eq!(p.rx_mbx, (0x1000, 128));
    assert_eq!(p.tx_mbx, (0x1080, 128));
    assert_eq!(p.protocols, MBX_PROTO_COE);
    assert_eq!(p.size_kbit, 16);
    assert_eq!(p.version, 1);
    assert!(p.ended);
    assert_eq!(
        p.categories,
        vec![
            CAT_STRINGS,
            CAT_GENERAL,
            CAT_FMMU,
            CAT_SYNCM,
            CAT_TXPDO,
            CAT_RXPDO
        ]
    );
    // Name and group first, then the PDOs' and their entries' names, each once.
    let strings = [
        "IAAC-JD7 joint drive",
        "IAAC",
        "TxPDO 1",
        "statusword",
        "position actual value",
        "RxPDO 1",
        "controlword",
        "target position",
    ];
    assert_eq!(p.strings, strings);
    let names =
        |pdo: &str, entries: [&str; 2]| (pdo.to_owned(), entries.map(String::from).to_vec());
    assert_eq!(
        p.pdo_names,
        vec![
            names("TxPDO 1", ["statusword", "position actual value"]),
            names("RxPDO 1", ["controlword", "target position"]),
        ]
    );
    assert_eq!(p.general.len(), 32);
    // Order and name index both name string 1; CoE details without complete access.
    assert_eq!((p.general[2], p.general[3]), (1, 1));
    assert_eq!(p.general[5] & 0x20, 0);
    assert_eq!(p.fmmu[..3], [1, 2, 3]);
    assert_eq!(p.sms.len(), 4);
    assert_eq!(p.sms[2], (0x1100, 6, 0x64, 1, 3));
    assert_eq!(p.sms[3].4, 4);
    assert_eq!(
        p.tx,
        vec![(0x1A00, 3, vec![(0x6041, 0, 16), (0x6064, 0, 32)])]
    );
    assert_eq!(
        p.rx,
        vec![(0x1600, 2, vec![(0x6040, 0, 16), (0x607A, 0, 32)])]
    );
}

#[test]
fn device_without_outputs_lists_no_outputs_sm_and_no_rxpdo_category() {
    let mut i = image();
    i.sync_managers.remove(2);
    i.rx_pdos.clear();
    i.tx_pdos[0].sm = 2;
    i.fmmus = vec![FmmuUsage::Inputs, FmmuUsage::SyncManagerStatus];
    let p = reader::parse(&i.build().unwrap());
    assert!(p.sms.iter().all(|s| s.4 != 3));
    assert!(!p.categories.contains(&CAT_RXPDO));
}

#[test]
fn refusals_name_the_parameter() {
    let mut i = image();
    i.name = "x".repeat(65);
    assert!(matches!(
        i.build(),
        Err(AppError::InvalidText {
            parameter: "name",
            ..
        })
    ));
    let mut i = image();
    i.coe_details |= 0x20;
    assert!(matches!(
        i.build(),
        Err(AppError::OutOfRange {
            parameter: "coe_details",
            ..
        })
    ));
    let mut i = image();
    i.mailbox_protocols = 0x0040;
    assert!(i.build().is_err());
    let mut i = image();
    i.rx_pdos[0].sm = 3; // an inputs SM
    assert!(matches!(
        i.build(),
        Err(AppError::OutOfRange {
            parameter: "rx_pdos",
            ..
        })
    ));
    let mut i = image();
    i.eeprom_kbit = 1; // 64 words cannot hold header + categories
    assert!(matches!(
        i.build(),
        Err(AppError::OutOfRange {
            parameter: "eeprom_kbit",
            ..
        })
    ));
}

#[test]
fn the_dc_category_carries_the_op_modes_with_their_names() {
    let mut i = image();
    i.dc_modes = vec![SiiDcMode {
        name: "DC".into(),
        description: "DC-synchronous".into(),
        assign_activate: 0x0300,
        cycle_time_sync0: 0,
        shift_time_sync0: 250_000,
    }];
    let p = reader::parse(&i.build().unwrap());
    assert!(p.categories.contains(&CAT_DC));
    assert_eq!(
        p.dc,
        vec![(0x0300, 0, 250_000, "DC".into(), "DC-synchronous".into())]
    );
    let plain = reader::parse(&image().build().unwrap());
    assert!(
        !plain.categories.contains(&CAT_DC),
        "no op-modes, no category"
    );
}
