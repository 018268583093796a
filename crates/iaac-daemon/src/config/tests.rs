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
    assert!(matches!(c.controller.filter, Filter::Fir { cutoff_hz, taps: 15, .. } if cutoff_hz == 40.0));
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
    assert!(e.message.contains("\"high\"") && e.message.contains("one number or six"), "{}", e.message);
    let e = refused("[controller]\nki = -1\n");
    assert_eq!(e.key, "controller.ki[0]");
    let e = refused("[safety]\nforce_limit = [50, 50, -1, 5, 5, 5]\n");
    assert_eq!(e.key, "safety.force_limit[2]");
    let e = refused("not toml [");
    assert_eq!(e.key, "(file)");
}

#[test]
fn ranges_are_given_in_the_units_the_file_writes() {
    for (text, message) in [
        ("[safety]\nretract_speed = 1\n", "safety.retract_speed = 1 is invalid; allowed: (0, 0.25] m/s"),
        (
            "[arm]\njoint_speed_limit_deg_s = [90, 90, 90, 90, 90, 0, 90]\n",
            "arm.joint_speed_limit_deg_s[5] = 0 is invalid; allowed: (0, 3600] deg/s",
        ),
        ("[safety]\nforce_limit = [50, 50, -1, 5, 5, 5]\n", "safety.force_limit[2] = -1 is invalid; allowed: (0, inf) N"),
        ("[safety]\nforce_limit = [50, 50, 50, 5, 0, 5]\n", "safety.force_limit[4] = 0 is invalid; allowed: (0, inf) N·m"),
        ("[safety]\njoint_limit_margin_deg = 50\n", "safety.joint_limit_margin_deg = 50 is invalid; allowed: [0, 45] deg"),
        ("[cycle]\nrate_hz = 0.5\n", "cycle.rate_hz = 0.5 is invalid; allowed: [1, 20000] Hz"),
    ] {
        assert_eq!(refused(text).message, message);
    }
    // Joints as the file counts them: joint 2 is the second entry, arm.lower_deg[1].
    let e = refused("[bus.emulator.world]\ninitial_deg = [0, 150, 0, 60, 0, 60, 0]\n");
    assert!(e.message.ends_with("[-120, 120] deg (arm.lower_deg, arm.upper_deg of joint 2)"), "{}", e.message);
}

#[test]
fn the_rate_must_have_a_whole_number_of_microseconds() {
    let e = refused("[cycle]\nrate_hz = 3200.0\n");
    assert_eq!(e.key, "cycle.rate_hz");
    assert!(e.allowed.contains("whole number of microseconds"), "{}", e.message);
    assert!(RunConfig::from_toml("[cycle]\nrate_hz = 20000.0\nclock = \"virtual\"\n[controller]\nb = 300.0\n").is_ok());
    assert_eq!(refused("[cycle]\nrate_hz = 25000.0\n").key, "cycle.rate_hz");
}

#[test]
fn the_filter_the_interface_and_the_task_forces_are_checked_as_the_engine_would() {
    assert_eq!(refused("[controller.filter]\ntaps = 16\n").key, "controller.filter.taps");
    assert_eq!(refused("[controller.filter]\nwindow = \"kaiser\"\n").key, "controller.filter.window");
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
    assert!(e.message.contains("15-tap FIR delays the loop 28 ms"), "{}", e.message);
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
    assert_eq!(refused("[bus.emulator]\nclock = \"virtual\"\n").key, "bus.emulator.clock");
    assert_eq!(refused("[bus.emulator.world]\ntool = 0.1\n").key, "bus.emulator.world.tool");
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
    assert_eq!(refused(&kind).key, "task.phases[0].fd.pieces[1].profile.kind");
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
