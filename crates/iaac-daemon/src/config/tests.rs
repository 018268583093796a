//! The run configuration: the default, merging, refusals by key, the cross-section checks.

use super::*;

fn refused(text: &str) -> ConfigError {
    match RunConfig::from_toml(text) {
        Err(e) => e,
        Ok(_) => panic!("accepted: {text}"),
    }
}

#[test]
fn the_default_parses_and_an_empty_file_is_the_default() {
    let d = RunConfig::default_run();
    assert_eq!(RunConfig::from_toml("").unwrap(), d);
    assert_eq!(d.cycle.period_ns(), 1_000_000);
    assert_eq!(d.controller.axis_indices(), vec![2]);
    assert!(d.bus.emulated());
    // What it writes back reads as itself.
    assert_eq!(RunConfig::from_toml(&d.to_toml()).unwrap(), d);
    let parts = d.engine_parts().unwrap();
    assert_eq!(parts.config.task.phases().len(), 3);
}

#[test]
fn a_file_gives_only_what_differs_and_a_new_kind_replaces_a_table() {
    let c = RunConfig::from_toml(
        "[cycle]\nclock = \"virtual\"\n[controller.filter]\nkind = \"first_order\"\ncutoff_hz = 30.0\n",
    )
    .unwrap();
    assert_eq!(c.cycle.clock, Clock::Virtual);
    assert_eq!(c.cycle.rate_hz, 1000.0);
    assert_eq!(c.controller.filter, Filter::FirstOrder { cutoff_hz: 30.0 });
    let c = RunConfig::from_toml("[controller.filter]\ncutoff_hz = 40.0\n").unwrap();
    assert!(
        matches!(c.controller.filter, Filter::Fir { cutoff_hz, taps: 15, .. } if cutoff_hz == 40.0)
    );
}

#[test]
fn unknown_keys_are_refused_with_the_nearest_name() {
    let e = refused("[controller]\nkI = 5\n");
    assert_eq!(e.key, "controller.kI");
    assert!(e.message.contains("did you mean `ki`?"), "{}", e.message);
    let e = refused("[cycle]\ndurration = 3\n");
    assert!(e.message.contains("`duration`"), "{}", e.message);
    let e = refused("rate = 1000\n");
    assert_eq!(e.key, "rate");
}

#[test]
fn wrong_types_and_values_name_the_key_the_value_and_the_range() {
    let e = refused("[controller]\nb = \"high\"\n");
    assert_eq!(e.key, "controller.b");
    assert!(
        e.message.contains("\"high\"") && e.message.contains("one number or six"),
        "{}",
        e.message
    );
    let e = refused("[controller]\nki = -1\n");
    assert_eq!(e.key, "controller.ki[0]");
    let e = refused("[safety]\nforce_limit = [50, 50, -1, 5, 5, 5]\n");
    assert_eq!(e.key, "safety.force_limit[2]");
    let e = refused("not toml [");
    assert_eq!(e.key, "(file)");
}

/// A validated virtual-clock run changed behind the schema's back by `change`: what the
/// engine's own validation (`engine_config`: EngineConfig::validate, the task, the arm's model)
/// says of it, without the schema's checks.
fn engine_refuses(change: impl FnOnce(&mut RunConfig)) -> bool {
    let mut c = RunConfig::from_toml("[cycle]\nclock = \"virtual\"\n").unwrap();
    change(&mut c);
    c.engine_config().is_err()
}

#[test]
fn ranges_are_given_in_the_units_the_file_writes() {
    for (text, message) in [
        (
            "[safety]\nretract_speed = 1\n",
            "safety.retract_speed = 1 is invalid; allowed: (0, 0.25] m/s",
        ),
        (
            "[arm]\njoint_speed_limit_deg_s = [90, 90, 90, 90, 90, 0, 90]\n",
            "arm.joint_speed_limit_deg_s[5] = 0 is invalid; allowed: (0, 3600] deg/s",
        ),
        (
            "[safety]\nforce_limit = [50, 50, -1, 5, 5, 5]\n",
            "safety.force_limit[2] = -1 is invalid; allowed: (0, inf) N",
        ),
        (
            "[safety]\nforce_limit = [50, 50, 50, 5, 0, 5]\n",
            "safety.force_limit[4] = 0 is invalid; allowed: (0, inf) N·m",
        ),
        (
            "[safety]\njoint_limit_margin_deg = 50\n",
            "safety.joint_limit_margin_deg = 50 is invalid; allowed: [0, 45] deg",
        ),
        (
            "[cycle]\nrate_hz = 0.5\n",
            "cycle.rate_hz = 0.5 is invalid; allowed: [3.92157, 20000] Hz",
        ),
    ] {
        assert_eq!(refused(text).message, message);
    }
    // Joints as the file counts them: joint 2 is the second entry, arm.lower_deg[1].
    let e = refused("[bus.emulator.world]\ninitial_deg = [0, 150, 0, 60, 0, 60, 0]\n");
    assert!(
        e.message
            .ends_with("[-120, 120] deg (arm.lower_deg, arm.upper_deg of joint 2)"),
        "{}",
        e.message
    );
}

#[test]
fn the_rate_has_a_period_the_drives_interpolation_period_expresses() {
    // 312.5 µs: not a whole number of microseconds.
    let e = refused("[cycle]\nrate_hz = 3200.0\n");
    assert_eq!(e.key, "cycle.rate_hz");
    assert!(
        e.allowed.contains("0x60C2") && e.allowed.contains("3125 Hz"),
        "{}",
        e.message
    );
    assert!(engine_refuses(|c| c.cycle.rate_hz = 3200.0));
    // 1001 µs is a whole number of microseconds, but not 1 to 255 of one unit: the engine
    // refused it where the check did not.
    let e = refused("[cycle]\nrate_hz = 999.000999000999\n");
    assert_eq!(e.key, "cycle.rate_hz");
    assert!(
        e.allowed.contains("1001000 ns") && e.allowed.contains("1000 Hz"),
        "{}",
        e.message
    );
    assert!(engine_refuses(|c| c.cycle.rate_hz = 1e6 / 1001.0));
    // The slowest rate is 255 ms's, not 1 Hz (whose 1 s the drives cannot be told).
    const { assert!(MIN_RATE_HZ > 3.9 && MIN_RATE_HZ < 4.0) };
    assert_eq!(refused("[cycle]\nrate_hz = 1.0\n").key, "cycle.rate_hz");
    assert!(engine_refuses(|c| c.cycle.rate_hz = 1.0));
    for ok in [1000.0, 3125.0, 4000.0, 8000.0] {
        assert!(!engine_refuses(|c| c.cycle.rate_hz = ok), "{ok}");
        RunConfig::from_toml(&format!(
            "[cycle]\nrate_hz = {ok:?}\nclock = \"virtual\"\n[controller]\nki = 2.0\n"
        ))
        .unwrap();
    }
    assert!(
        RunConfig::from_toml(
            "[cycle]\nrate_hz = 20000.0\nclock = \"virtual\"\n[controller]\nb = 300.0\n"
        )
        .is_ok()
    );
    assert_eq!(refused("[cycle]\nrate_hz = 25000.0\n").key, "cycle.rate_hz");
}

#[test]
fn what_the_engine_refuses_the_schema_refuses_by_its_key() {
    let virtual_ = "[cycle]\nclock = \"virtual\"\n";
    let tiny = 5e-324;
    // An angular rate that is 0 in radians, the engine's unit.
    let e = refused(&format!(
        "{virtual_}[safety]\nreference_angular_acceleration_deg_s2 = 5e-324\n"
    ));
    assert_eq!(e.key, "safety.reference_angular_acceleration_deg_s2");
    assert!(engine_refuses(|c| c
        .safety
        .reference_angular_acceleration_deg_s2 =
        tiny));
    let e = refused(&format!(
        "{virtual_}[safety]\nreference_angular_speed_deg_s = 5e-324\n"
    ));
    assert_eq!(e.key, "safety.reference_angular_speed_deg_s");
    assert!(engine_refuses(
        |c| c.safety.reference_angular_speed_deg_s = tiny
    ));
    let e = refused(&format!(
        "{virtual_}[arm]\njoint_speed_limit_deg_s = [90, 90, 5e-324, 90, 90, 90, 90]\n"
    ));
    assert_eq!(e.key, "arm.joint_speed_limit_deg_s[2]");
    assert!(engine_refuses(|c| c.arm.joint_speed_limit_deg_s[2] = tiny));
    // An approach whose direction has no length once squared, or whose longest distance
    // (speed × timeout) is 0 m.
    let approach = "[[task.phases]]\nkind = \"approach\"\ncontact_force = 1.0\n";
    let e = refused(&format!(
        "{virtual_}{approach}direction = [0, 0, -1e-200]\nspeed = 0.01\ntimeout = 1.0\n"
    ));
    assert_eq!(e.key, "task.phases[0].direction");
    let e = refused(&format!(
        "{virtual_}{approach}direction = [0, 0, -1]\nspeed = 5e-324\ntimeout = 0.001\n"
    ));
    assert_eq!(e.key, "task.phases[0].timeout");
    let set_approach = |direction: [f64; 3], speed: f64, timeout: f64| {
        move |c: &mut RunConfig| {
            c.task.phases[0] = Phase::Approach {
                direction,
                speed,
                contact_force: 1.0,
                timeout,
            };
        }
    };
    assert!(engine_refuses(set_approach([0.0, 0.0, -1e-200], 0.01, 1.0)));
    assert!(engine_refuses(set_approach([0.0, 0.0, -1.0], tiny, 0.001)));
    // A move whose length (and so its duration) overflows, or to a point that is not finite.
    let e = refused(&format!(
        "{virtual_}[[task.phases]]\nkind = \"move\"\nline = {{ from = [-1e308, 0, 0], to = [1e308, 0, 0] }}\nspeed = 0.01\nfd = 1.0\n"
    ));
    assert_eq!(e.key, "task.phases[0].line.to");
    assert!(engine_refuses(|c| {
        if let Phase::Move { line, .. } = &mut c.task.phases[2] {
            *line = Line {
                from: [-1e308, 0.0, 0.0],
                to: [1e308, 0.0, 0.0],
            };
        }
    }));
    let e = refused(&format!(
        "{virtual_}[[task.phases]]\nkind = \"move\"\nline = {{ from = [0, 0, 0], to = [nan, 0, 0] }}\nspeed = 0.01\nfd = 1.0\n"
    ));
    assert_eq!(e.key, "task.phases[0].line.to[0]");
    // A FIR whose transition band reaches the Nyquist frequency: the cycle's design refuses it,
    // with or without the stability check.
    for unchecked in ["false", "true"] {
        let e = refused(&format!(
            "{virtual_}[controller]\nallow_unstable = {unchecked}\n[controller.filter]\ncutoff_hz = 499.0\n"
        ));
        assert_eq!(e.key, "controller.filter.cutoff_hz", "{}", e.message);
        assert!(e.message.contains("Nyquist"), "{}", e.message);
    }
    assert!(engine_refuses(|c| {
        if let Filter::Fir { cutoff_hz, .. } = &mut c.controller.filter {
            *cutoff_hz = 499.0;
        }
    }));
}

#[test]
fn every_refusal_is_one_line_of_at_most_300_characters() {
    for text in [
        "[controller]\nki = [5.0, 5.0, 0.0, 5.0, 5.0, 5.0]\n",
        "[controller]\nki = 1e6\n",
        "[controller]\nlaw = \"classical\"\nb = 1.23456e-5\nke = 1.23456e+11\n",
        "[cycle]\nrate_hz = 250.0\n",
        "[safety]\nnot_a_key = 1\n",
        "[cycle]\nrate_hz = 3.9999\n",
    ] {
        let e = refused(text);
        assert!(
            !e.message.contains('\n') && e.message.chars().count() <= MAX_MESSAGE,
            "{}",
            e.message
        );
    }
}

#[test]
fn the_filter_the_interface_and_the_task_forces_are_checked_as_the_engine_would() {
    assert_eq!(
        refused("[controller.filter]\ntaps = 16\n").key,
        "controller.filter.taps"
    );
    // The Kaiser window is shaped by its attenuation, a key of its own, held to what the core
    // designs.
    let kaiser = RunConfig::from_toml("[controller.filter]\nwindow = \"kaiser\"\n").unwrap();
    assert!(
        matches!(kaiser.controller.filter, Filter::Fir { attenuation_db, .. }
                     if attenuation_db == DEFAULT_KAISER_ATTENUATION_DB)
    );
    let e = refused("[controller.filter]\nwindow = \"kaiser\"\nattenuation_db = 10.0\n");
    assert_eq!(e.key, "controller.filter.attenuation_db");
    // A table where a name belongs (serde reads its key as the name) is refused by its key, in
    // a tagged table too.
    let e = refused("[controller.filter]\nwindow = { x = \"hamming\" }\n");
    assert_eq!(e.key, "controller.filter.window", "{}", e.message);
    assert!(e.message.contains("a table, not a name"), "{}", e.message);
    assert_eq!(
        refused("[controller]\nlaw = { x = 1 }\n").key,
        "controller.law"
    );
    let e = refused("[bus]\ninterface = \"an-interface-name-of-20\"\n");
    assert_eq!(e.key, "bus.interface");
    let e = refused("[[task.phases]]\nkind = \"hold\"\nduration = 1.0\nfd = 80.0\n");
    assert_eq!(e.key, "task.phases[0].fd");
    assert!(e.message.contains("reaches |fd| = 80"), "{}", e.message);
}

#[test]
fn a_long_fir_at_a_low_rate_says_which_knob_to_turn() {
    let e = refused("[cycle]\nrate_hz = 250.0\n");
    assert_eq!(e.key, "controller.ki[2]");
    assert!(e.message.contains("15-tap FIR's 28 ms"), "{}", e.message);
    assert!(e.message.contains("use kind = "), "{}", e.message);
}

#[test]
fn the_emulated_arm_is_ecat_sims_own_configuration() {
    let c = RunConfig::from_toml(
        "[bus.emulator.world.surface]\nkind = \"plane\"\nheight = -0.002\n[bus.emulator.sensor]\nforce_noise = 0.0\ntorque_noise = 0.0\n",
    )
    .unwrap();
    assert!(c.noise_free_sensor());
    assert_eq!(c.safety.stuck_samples(c.noise_free_sensor()), 0);
    let sim = c.emulator_config().unwrap();
    assert_eq!(sim.world.tool, Some(c.arm.tool));
    assert_eq!(
        refused("[bus.emulator]\nclock = \"virtual\"\n").key,
        "bus.emulator.clock"
    );
    assert_eq!(
        refused("[bus.emulator.world]\ntool = 0.1\n").key,
        "bus.emulator.world.tool"
    );
    let e = refused("[bus.emulator.world]\ninitial_deg = [0, 150, 0, 60, 0, 60, 0]\n");
    assert_eq!(e.key, "bus.emulator.world.initial_deg[1]");
}

#[test]
fn a_refusal_inside_a_piecewise_profile_names_the_piece_and_the_parameter() {
    let phase = "[[task.phases]]\nkind = \"hold\"\nduration = 3.0\n";
    let kind = format!(
        "{phase}fd = {{ kind = \"piecewise\", pieces = [{{ start = 0.0, profile = 1.0 }}, \
         {{ start = 1.0, profile = {{ kind = \"parabola\" }} }}] }}\n"
    );
    assert_eq!(
        refused(&kind).key,
        "task.phases[0].fd.pieces[1].profile.kind"
    );
    let t1 = format!(
        "{phase}fd = {{ kind = \"piecewise\", pieces = [{{ start = 0.0, profile = \
         {{ kind = \"quintic\", t0 = 1.0, t1 = 0.5, v0 = 0.0, v1 = 5.0 }} }}] }}\n"
    );
    assert_eq!(refused(&t1).key, "task.phases[0].fd.pieces[0].profile.t1");
    let starts = format!(
        "{phase}fd = {{ kind = \"piecewise\", pieces = [{{ start = 0.0, profile = 1.0 }}, \
         {{ start = 0.0, profile = 2.0 }}] }}\n"
    );
    assert_eq!(refused(&starts).key, "task.phases[0].fd.pieces");
}

#[test]
fn the_command_ramp_time_is_the_tasks_loading_time_or_the_files() {
    let d = RunConfig::default_run();
    assert_eq!(d.api.command_ramp_time, AutoSeconds::Auto);
    // The default task loads 0 -> 5 N with a quintic over 1 s.
    assert_eq!(d.command_ramp_time(), 1.0);
    assert_eq!(d.engine_config().unwrap().cycle.command_ramp_s, 1.0);
    let c = RunConfig::from_toml("[api]\ncommand_ramp_time = 0.25\n").unwrap();
    assert_eq!(c.command_ramp_time(), 0.25);
    assert_eq!(RunConfig::from_toml(&c.to_toml()).unwrap(), c);
    // A task that loads no other way than a constant: the stop's own fd ramp time.
    let c = RunConfig::from_toml(
        "[[task.phases]]\nkind = \"hold\"\nduration = 1.0\nfd = 5.0\n[safety]\nforce_ramp_time = 0.7\n",
    )
    .unwrap();
    assert_eq!(c.command_ramp_time(), 0.7);
    for bad in ["0", "-1", "61", "\"fast\"", "nan"] {
        let e = refused(&format!("[api]\ncommand_ramp_time = {bad}\n"));
        assert!(
            e.to_string().contains("api.command_ramp_time"),
            "{bad}: {e}"
        );
    }
}

#[test]
fn a_retract_too_slow_to_end_is_refused_by_its_speed() {
    // 10 mm at 2e-14 m/s would take 5e11 s: a stop that never ends.
    let e = refused("[safety]\nretract_speed = 2e-14\n");
    assert_eq!(e.key, "safety.retract_speed");
    assert!(e.allowed.contains("within 60 s"), "{}", e.message);
    assert!(engine_refuses(|c| c.safety.retract_speed = 2e-14));
    // 0.5 m at 0.01 m/s is 50 s: accepted.
    assert!(
        RunConfig::from_toml("[safety]\nretract_distance = 0.5\nretract_speed = 0.01\n").is_ok()
    );
}

#[test]
fn the_guard_is_on_by_default_and_its_keys_are_refused_by_name() {
    let d = RunConfig::default_run();
    let g = d.engine_config().unwrap().cycle.guard;
    assert!(g.enabled);
    assert_eq!(
        (g.fraction, g.b_ratio, g.check_period_s, g.ramp_s),
        (0.5, 10.0, 0.01, 0.05)
    );
    assert_eq!((g.oscillation_rms, g.oscillation_persist_s), (0.5, 0.5));
    let off = RunConfig::from_toml("[guard]\nenabled = false\n").unwrap();
    assert!(!off.engine_config().unwrap().cycle.guard.enabled);
    for (key, value, allowed) in [
        ("fraction", "0.0", "(0, 1]"),
        ("fraction", "1.5", "(0, 1]"),
        ("max_damping_ratio", "0.5", "[1, 100]"),
        ("check_period", "0.0", "[0.001, 1] s"),
        ("ramp_time", "11.0", "[0.001, 10] s"),
        ("oscillation_rms", "-1.0", "N"),
        ("oscillation_persist", "0.0", "[0.01, 10] s"),
    ] {
        let e = refused(&format!("[guard]\n{key} = {value}\n")).to_string();
        assert!(e.starts_with(&format!("guard.{key} = ")), "{e}");
        assert!(e.contains(allowed) && !e.contains('\n'), "{e}");
    }
    let e = refused("[guard]\nfractoin = 0.4\n").to_string();
    assert!(e.contains("fraction"), "{e}");
}

#[test]
fn the_sync_error_limit_defaults_to_the_engines_and_is_refused_outside_1_to_65535() {
    let d = RunConfig::default_run();
    assert_eq!(
        d.engine_config().unwrap().bus.sync_error_limit,
        iaac_engine::bringup::DEFAULT_SYNC_ERROR_LIMIT,
        "default.toml writes the engine's default"
    );
    let c = RunConfig::from_toml("[bus]\nsync_error_limit = 6\n").unwrap();
    assert_eq!(c.engine_config().unwrap().bus.sync_error_limit, 6);
    for bad in ["0", "65536", "-1"] {
        let e = refused(&format!("[bus]\nsync_error_limit = {bad}\n"));
        assert_eq!(e.key, "bus.sync_error_limit", "{}", e.message);
        if bad != "-1" {
            assert!(
                e.message.contains("an integer from 1 to 65535"),
                "{}",
                e.message
            );
        }
    }
}
