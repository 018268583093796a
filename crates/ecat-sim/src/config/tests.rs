use super::*;
use crate::esc::frame::{Command, FrameBuilder};
use iaac_proto::ft::{INVALID_COUNTS, status};

#[test]
fn parses_a_full_io_file() {
    let c = Config::from_toml(
        r#"
        clock = "virtual"
        [[device]]
        kind = "io"
        outputs = 2
        inputs = 2
        count = 3
        serial = 10
        [[device]]
        kind = "io"
        name = "IN"
        inputs = 4
        dc = true
        [faults]
        seed = 3
        drop_rate = 0.01
        [[faults.event]]
        kind = "power_loss"
        device = 3
        at = 1.5
        duration = 0.25
        "#,
    )
    .unwrap();
    assert_eq!(c.device_count(), 4);
    assert_eq!(c.layout(), vec![Slot::Io; 4]);
    let (bus, clock) = c.build_bus().unwrap();
    assert!(clock.is_some());
    assert_eq!(bus.devices().len(), 4);
    assert_eq!(
        bus.devices()[2].esc().eeprom().word(14),
        12,
        "serials count up"
    );
    let p = c.fault_plan();
    assert_eq!(
        p.events[0],
        FaultEvent {
            at_ns: 1_500_000_000,
            duration_ns: 250_000_000,
            kind: FaultKind::PowerLoss { device: 3 }
        }
    );
}

#[test]
fn the_default_and_an_empty_file_are_the_arm_over_a_surface_1_mm_under_the_probe() {
    for c in [Config::default(), Config::from_toml("").unwrap()] {
        c.validate().unwrap();
        assert_eq!(c.device_count(), 8);
        let mut want: Vec<Slot> = (0..7).map(Slot::Drive).collect();
        want.push(Slot::Sensor);
        assert_eq!(c.layout(), want);
        let (mut bus, clock) = c.build_bus().unwrap();
        assert!(clock.is_none());
        assert_eq!(bus.devices().len(), 8);
        let drive = crate::drive::drive_sii();
        assert!(
            bus.devices()[..7]
                .iter()
                .all(|d| d.esc().eeprom().words() == drive)
        );
        assert_eq!(bus.devices()[7].esc().eeprom().words(), crate::ft::ft_sii());
        // Free at the start pose; 1 mm down touches.
        assert_eq!(bus.world_mut().penetration(), 0.0);
        let tcp = bus.world().tcp().unwrap().translation.vector;
        let want = c.world_model().unwrap().tcp().unwrap().translation.vector;
        assert_eq!(tcp, want);
    }
    assert_eq!(Config::reference_io().device_count(), 3);
    Config::reference_io().validate().unwrap();
}

#[test]
fn world_keys_set_the_pose_the_stiffness_and_the_surface() {
    // A plane 2 mm above the tip at the start pose: 2 mm penetration, ke·d along the normal.
    let c = Config::from_toml(
        "[world]\nke = 10000.0\n[world.surface]\nkind = \"plane\"\nheight = 0.002\n",
    )
    .unwrap();
    let mut w = c.world_model().unwrap();
    assert!((w.penetration() - 0.002).abs() < 1e-12);
    assert!(
        (w.contact_force().z - 20.0).abs() < 1e-9,
        "{}",
        w.contact_force()
    );
    // A profile surface: a step up of 3 mm at 0 m along x — the tip sits on the step (s = 0).
    let c = Config::from_toml(
        r#"
        [world.surface]
        kind = "profile"
        profile = { kind = "piecewise", pieces = [
            { start = -1.0, profile = { kind = "constant", value = -0.01 } },
            { start = -0.001, profile = { kind = "constant", value = 0.003 } },
        ] }
        "#,
    )
    .unwrap();
    let mut w = c.world_model().unwrap();
    assert!(
        (w.penetration() - 0.003).abs() < 1e-9,
        "{}",
        w.penetration()
    );
    // A different pose moves the arm.
    let c = Config::from_toml("[world]\ninitial_deg = [0, 50, 0, 70, 0, 60, 0]\n").unwrap();
    let (bus, _) = c.build_bus().unwrap();
    assert!((bus.world().joint(1) - 50f64.to_radians()).abs() < 1e-12);
}

fn err(text: &str) -> ConfigError {
    Config::from_toml(text).unwrap_err()
}

#[test]
fn errors_name_the_key() {
    let cases: &[(&str, &str)] = &[
        (
            "[[device]]\nkind = \"io\"\noutputs = 999\n",
            "device[0].outputs",
        ),
        ("[faults]\ndrop_rate = 1.5\n", "faults.drop_rate"),
        (
            "[[faults.event]]\nkind = \"power_loss\"\nat = 0\nduration = 1\n",
            "faults.event[0].device",
        ),
        ("[[device]]\nkind = \"io\"\nbogus = 1\n", "bogus"),
        ("[[device]]\nkind = \"drive9\"\n", "drive9"),
        ("eeprom_read_bytes = 6\n", "eeprom_read_bytes"),
        (
            "[[device]]\nkind = \"arm\"\noutputs = 2\n",
            "device[0].outputs",
        ),
        (
            "[[device]]\nkind = \"arm\"\n[[device]]\nkind = \"arm\"\n",
            "device[1].kind",
        ),
        ("[world]\nke = -1.0\n", "world.ke"),
        ("[world]\ntool = -0.1\n", "world.tool"),
        (
            "[world]\ninitial_deg = [0, 60, 0, 60, 0, 60]\n",
            "initial_deg",
        ),
        ("[world]\nwhat = 1\n", "what"),
        ("[world.surface]\nkind = \"plane\"\nslope = 1\n", "slope"),
        ("[world.surface]\nkind = \"sphere\"\n", "sphere"),
        (
            "[world.surface]\nkind = \"profile\"\nprofile = { kind = \"piecewise\", pieces = [] }\n",
            "world.surface.profile",
        ),
        (
            "[world.surface]\nkind = \"profile\"\ndirection = [0.0, 0.0]\nprofile = { kind = \"constant\", value = 0 }\n",
            "world.surface.direction",
        ),
        ("[sensor]\nforce_noise = -1.0\n", "sensor.force_noise"),
        (
            "[sensor]\ncounts_per_newton = 0\n",
            "sensor.counts_per_newton",
        ),
        (
            "[sensor]\ncounts_per_newton = 10000000\n",
            "sensor.force_range",
        ),
        (
            "[[faults.event]]\nkind = \"drive_fault\"\nat = 1\ndevice = 7\n",
            "faults.event[0].device",
        ),
        (
            "[[faults.event]]\nkind = \"drive_fault\"\nat = 1\n",
            "faults.event[0].device",
        ),
        (
            "[[faults.event]]\nkind = \"drive_fault\"\nat = 1\ndevice = 1\nduration = 1\n",
            "faults.event[0].duration",
        ),
        (
            "[[faults.event]]\nkind = \"encoder_glitch\"\nat = 1\ndevice = 1\nduration = 1\n",
            "faults.event[0].offset_counts",
        ),
        (
            "[[faults.event]]\nkind = \"ft_nan\"\nat = 1\ndevice = 2\n",
            "faults.event[0].device",
        ),
        (
            "[[faults.event]]\nkind = \"ft_nan\"\nat = 1\ncode = 5\n",
            "faults.event[0].code",
        ),
        (
            "[[faults.event]]\nkind = \"ft_saturated\"\nat = -1\n",
            "faults.event[0].at",
        ),
        (
            "[[faults.event]]\nkind = \"link_down\"\nat = 1\nduration = 1\ndevice = 0\n",
            "faults.event[0].device",
        ),
        (
            "[[faults.event]]\nkind = \"link_down\"\nat = 1\n",
            "faults.event[0].duration",
        ),
        (
            "[[device]]\nkind = \"io\"\n[[faults.event]]\nkind = \"ft_stuck\"\nat = 1\n",
            "faults.event[0].device",
        ),
    ];
    for (text, key) in cases {
        let e = err(text);
        assert!(e.to_string().contains(key), "{text:?}: {e}");
    }
    assert_eq!(err("[world]\nke = -1.0\n").key(), Some("world.ke"));
    assert!(matches!(
        Config::from_file("/nonexistent/x.toml"),
        Err(ConfigError::Io { .. })
    ));
}

#[test]
fn sensor_keys_reach_the_sensor() {
    let c = Config::from_toml(
        "[sensor]\nforce_noise = 0.0\nbias = [1, 2, 3, 0.1, 0.2, 0.3]\nseed = 9\ncounts_per_newton = 100\n",
    )
    .unwrap();
    let p = c.sensor.params();
    assert_eq!((p.force_noise, p.seed, p.counts_per_newton), (0.0, 9, 100));
    assert_eq!(p.bias[2], 3.0);
    assert_eq!(p.torque_noise, FtParams::default().torque_noise);
}

#[test]
fn the_encoder_resolution_reaches_the_drives_position_actual() {
    // Joint 1 at the paper's pose, read from the drive's TxPDO (0x6064 after the statusword).
    let position = |toml: &str| {
        let (mut bus, _) = Config::from_toml(toml).unwrap().build_bus().unwrap();
        let b = inputs(&mut bus, 1);
        i32::from_le_bytes(b[2..6].try_into().unwrap())
    };
    let q1 = PAPER_POSE_DEG[1].to_radians();
    let coarse = position("");
    let fine = position("[drives]\nencoder_counts_per_rev = 16777216\n");
    assert_eq!(
        coarse,
        (q1 * f64::from(1u32 << 19) / core::f64::consts::TAU).round() as i32
    );
    assert_eq!(
        fine,
        (q1 * f64::from(1u32 << 24) / core::f64::consts::TAU).round() as i32
    );
    for bad in ["1000", "268435457"] {
        let e = Config::from_toml(&format!("[drives]\nencoder_counts_per_rev = {bad}\n"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("drives.encoder_counts_per_rev") && e.contains(bad),
            "{e}"
        );
        assert!(e.contains("1024 to 268435456"), "{e}");
    }
}

fn brd(bus: &mut Bus) {
    let mut f = FrameBuilder::udp()
        .physical(Command::Brd, 0, 0, 0x0130, &[0; 2])
        .build();
    bus.process_ecat(&mut f);
}

fn inputs(bus: &mut Bus, at: usize) -> Vec<u8> {
    let app = bus.devices_mut()[at].app_mut();
    let mut buf = vec![0u8; app.process_data_len().1];
    app.read_inputs(&mut buf, &World::default());
    buf
}

#[test]
fn scheduled_application_faults_reach_the_drives_and_the_sensor_over_time() {
    let c = Config::from_toml(
        r#"
        clock = "virtual"
        [sensor]
        force_noise = 0.0
        torque_noise = 0.0
        [[faults.event]]
        kind = "drive_fault"
        at = 0.010
        device = 3
        code = 0x7500
        [[faults.event]]
        kind = "encoder_glitch"
        at = 0.010
        device = 1
        offset_counts = 500
        duration = 0.005
        [[faults.event]]
        kind = "ft_nan"
        at = 0.020
        duration = 0.010
        [[faults.event]]
        kind = "ft_over_range"
        at = 0.040
        [[faults.event]]
        kind = "ft_heal"
        at = 0.050
        "#,
    )
    .unwrap();
    let (mut bus, clock) = c.build_bus().unwrap();
    let clock = clock.unwrap();
    let sw = |b: &[u8]| u16::from_le_bytes([b[0], b[1]]);
    let pos = |b: &[u8]| i32::from_le_bytes([b[2], b[3], b[4], b[5]]);
    let fz = |b: &[u8]| i32::from_le_bytes([b[8], b[9], b[10], b[11]]);
    let st = |b: &[u8]| u16::from_le_bytes([b[24], b[25]]);
    // A 1 kHz MainDevice: one frame per millisecond of bus time.
    let run = |bus: &mut Bus, ms: u64| {
        for _ in 0..ms {
            clock.advance(1_000_000);
            brd(bus);
        }
    };
    run(&mut bus, 1);
    let p1 = pos(&inputs(&mut bus, 1));
    assert_eq!(sw(&inputs(&mut bus, 3)) & 0x08, 0, "no fault yet");
    run(&mut bus, 10); // t = 11 ms
    assert_ne!(sw(&inputs(&mut bus, 3)) & 0x08, 0, "drive 3 faulted");
    assert_eq!(sw(&inputs(&mut bus, 2)) & 0x08, 0, "drive 2 untouched");
    assert_eq!(pos(&inputs(&mut bus, 1)), p1 + 500, "encoder glitch");
    run(&mut bus, 5); // t = 16 ms
    assert_eq!(pos(&inputs(&mut bus, 1)), p1, "glitch over after 5 ms");
    assert_eq!(st(&inputs(&mut bus, 7)), 0);
    run(&mut bus, 6); // t = 22 ms: the sample after the fault shows it
    let s = inputs(&mut bus, 7);
    assert_eq!(
        (fz(&s), st(&s) & status::INVALID),
        (INVALID_COUNTS, status::INVALID)
    );
    run(&mut bus, 10); // t = 32 ms
    let s = inputs(&mut bus, 7);
    assert_eq!((fz(&s), st(&s)), (0, 0), "healed after its duration");
    run(&mut bus, 10); // t = 42 ms
    assert_ne!(st(&inputs(&mut bus, 7)) & status::OVER_RANGE, 0);
    run(&mut bus, 10); // t = 52 ms
    assert_eq!(st(&inputs(&mut bus, 7)), 0, "ft_heal");
    assert_ne!(sw(&inputs(&mut bus, 3)) & 0x08, 0, "a drive fault latches");
}

#[test]
fn a_power_loss_of_an_arm_device_brings_it_back_in_init() {
    let c = Config::from_toml(
        "clock = \"virtual\"\n[[faults.event]]\nkind = \"power_loss\"\ndevice = 5\nat = 0.001\nduration = 0.002\n",
    )
    .unwrap();
    let (mut bus, clock) = c.build_bus().unwrap();
    let clock = clock.unwrap();
    // Station address 0x1005 written to device 5 by auto-increment.
    let mut f = FrameBuilder::udp()
        .physical(
            Command::Apwr,
            1,
            0u16.wrapping_sub(5),
            0x0010,
            &0x1005u16.to_le_bytes(),
        )
        .build();
    assert_eq!(bus.process_ecat(&mut f), crate::bus::Outcome::Reply);
    let addr = |bus: &Bus| bus.devices()[5].esc().station_address();
    assert_eq!(addr(&bus), 0x1005);
    clock.advance(1_500_000);
    brd(&mut bus);
    clock.advance(2_000_000);
    brd(&mut bus);
    assert_eq!(addr(&bus), 0, "rebooted");
}

#[test]
fn every_toml_example_of_the_documentation_is_valid() {
    let doc = include_str!("../../../../docs/ecat-sim.md");
    let blocks: Vec<&str> = doc
        .split("```toml\n")
        .skip(1)
        .map(|b| b.split("```").next().unwrap())
        .collect();
    assert!(blocks.len() >= 2);
    for b in blocks {
        let c = Config::from_toml(b).unwrap_or_else(|e| panic!("{e}\n{b}"));
        c.build_bus().unwrap();
    }
    // The module doc's example too.
    let module = include_str!("../config.rs");
    let example: String = module
        .lines()
        .take_while(|l| l.starts_with("//!"))
        .skip_while(|l| !l.contains("```toml"))
        .skip(1)
        .take_while(|l| !l.contains("```"))
        .map(|l| format!("{}\n", l.trim_start_matches("//!").trim_start()))
        .collect();
    Config::from_toml(&example).unwrap_or_else(|e| panic!("{e}\n{example}"));
}
