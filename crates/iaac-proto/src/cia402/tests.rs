//! The constants against the CiA 402 tables (CiA 402-2, ETG.6010 §5), written out here as the
//! standard prints them: bit patterns as text (`x` for "any"), state names, transition numbers.
//! Nothing below is computed from the constants it checks, so a wrong constant fails here
//! whatever the code that defines it says.

use super::controlword::{bit as cw_bit, command};
use super::statusword as sw;
use super::{MODE_CSP, PowerState, SUPPORTED_MODES_CSP, object};

/// Statusword bits 15 … 0 of each state (CiA 402-2 Table "state coding").
const STATE_CODING: [(&str, &str); 8] = [
    ("Not ready to switch on", "xxxx xxxx x0xx 0000"),
    ("Switch on disabled", "xxxx xxxx x1xx 0000"),
    ("Ready to switch on", "xxxx xxxx x01x 0001"),
    ("Switched on", "xxxx xxxx x01x 0011"),
    ("Operation enabled", "xxxx xxxx x01x 0111"),
    ("Quick stop active", "xxxx xxxx x00x 0111"),
    ("Fault reaction active", "xxxx xxxx x0xx 1111"),
    ("Fault", "xxxx xxxx x0xx 1000"),
];

/// Controlword bits 7 … 0 of each command (CiA 402-2 Table "command coding"; bit 7 of fault
/// reset is its rising edge) and the transitions it causes.
const COMMAND_CODING: [(&str, &str, &[u8]); 7] = [
    ("Shutdown", "0xxx x110", &[2, 6, 8]),
    ("Switch on", "0xxx 0111", &[3]),
    ("Disable voltage", "0xxx xx0x", &[7, 9, 10, 12]),
    ("Quick stop", "0xxx x01x", &[7, 10, 11]),
    ("Disable operation", "0xxx 0111", &[5]),
    ("Enable operation", "0xxx 1111", &[4, 16]),
    ("Fault reset", "1xxx xxxx", &[15]),
];

/// The commanded transitions of the power state machine (CiA 402-2 Figure "state machine"):
/// number, from, to. 0, 1, 13 and 14 are taken by the drive itself.
const TRANSITIONS: [(u8, &str, &str); 13] = [
    (2, "Switch on disabled", "Ready to switch on"),
    (3, "Ready to switch on", "Switched on"),
    (4, "Switched on", "Operation enabled"),
    (5, "Operation enabled", "Switched on"),
    (6, "Switched on", "Ready to switch on"),
    (7, "Ready to switch on", "Switch on disabled"),
    (8, "Operation enabled", "Ready to switch on"),
    (9, "Operation enabled", "Switch on disabled"),
    (10, "Switched on", "Switch on disabled"),
    (11, "Operation enabled", "Quick stop active"),
    (12, "Quick stop active", "Switch on disabled"),
    (15, "Fault", "Switch on disabled"),
    (16, "Quick stop active", "Operation enabled"),
];

/// Bit positions (CiA 402-2 Tables "controlword" and "statusword").
const CONTROLWORD_BITS: [(u16, u32); 6] = [
    (cw_bit::SWITCH_ON, 0),
    (cw_bit::ENABLE_VOLTAGE, 1),
    (cw_bit::QUICK_STOP, 2),
    (cw_bit::ENABLE_OPERATION, 3),
    (cw_bit::FAULT_RESET, 7),
    (cw_bit::HALT, 8),
];
const STATUSWORD_BITS: [(u16, u32); 13] = [
    (sw::READY_TO_SWITCH_ON, 0),
    (sw::SWITCHED_ON, 1),
    (sw::OPERATION_ENABLED, 2),
    (sw::FAULT, 3),
    (sw::VOLTAGE_ENABLED, 4),
    (sw::QUICK_STOP, 5),
    (sw::SWITCH_ON_DISABLED, 6),
    (sw::WARNING, 7),
    (sw::REMOTE, 9),
    (sw::TARGET_REACHED, 10),
    (sw::INTERNAL_LIMIT, 11),
    (sw::FOLLOWS_COMMAND, 12),
    (sw::FOLLOWING_ERROR, 13),
];

/// A pattern as printed, most significant bit first, into (mask, value).
fn pattern(text: &str) -> (u16, u16) {
    let bits: Vec<char> = text.chars().filter(|c| !c.is_whitespace()).collect();
    assert!(bits.len() <= 16, "{text}");
    let (mut mask, mut value) = (0u16, 0u16);
    for (i, c) in bits.iter().rev().enumerate() {
        match c {
            '0' => mask |= 1 << i,
            '1' => {
                mask |= 1 << i;
                value |= 1 << i;
            }
            'x' => {}
            _ => panic!("{text}"),
        }
    }
    (mask, value)
}

fn matches(word: u16, text: &str) -> bool {
    let (mask, value) = pattern(text);
    word & mask == value
}

fn state_named(name: &str) -> &'static str {
    STATE_CODING
        .iter()
        .find(|(n, _)| *n == name)
        .unwrap_or_else(|| panic!("no state {name}"))
        .1
}

fn command_named(name: &str) -> &'static str {
    COMMAND_CODING
        .iter()
        .find(|(n, ..)| *n == name)
        .unwrap_or_else(|| panic!("no command {name}"))
        .1
}

/// The state the table says a statusword is in, by name (None: no state).
fn table_state(word: u16) -> Option<&'static str> {
    let hits: Vec<_> = STATE_CODING
        .iter()
        .filter(|(_, p)| matches(word, p))
        .collect();
    assert!(hits.len() <= 1, "0x{word:04x} matches {hits:?}");
    hits.first().map(|(n, _)| *n)
}

#[test]
fn every_statusword_decodes_to_the_state_the_table_gives() {
    for word in 0..=u16::MAX {
        let state = PowerState::from_statusword(word);
        match table_state(word) {
            Some(name) => assert!(
                state.to_string().eq_ignore_ascii_case(name),
                "0x{word:04x}: {state} instead of {name}"
            ),
            None => assert_eq!(state, PowerState::Unknown(word), "0x{word:04x}"),
        }
    }
}

#[test]
fn the_bits_a_drive_shows_are_its_states_pattern() {
    for (name, text) in STATE_CODING {
        let (mask, value) = pattern(text);
        // The canonical word of the pattern ("x" as 0) decodes to the state ...
        let state = PowerState::from_statusword(value);
        assert!(state.to_string().eq_ignore_ascii_case(name), "{name}");
        // ... and the bits the state shows are the pattern's, with nothing outside the mask.
        assert_eq!(state.state_bits(), value, "{name}");
        assert_eq!(state.state_bits() & !mask, 0, "{name}");
    }
    assert_eq!(PowerState::Unknown(0x0041).state_bits(), 0x0041);
}

#[test]
fn torque_and_fault_follow_the_state_machine() {
    let on = [
        "Operation enabled",
        "Quick stop active",
        "Fault reaction active",
    ];
    let fault = ["Fault reaction active", "Fault"];
    for (name, text) in STATE_CODING {
        let state = PowerState::from_statusword(pattern(text).1);
        assert_eq!(state.is_torque_on(), on.contains(&name), "{name}");
        assert_eq!(state.is_torque_off(), !on.contains(&name), "{name}");
        assert_eq!(state.is_fault(), fault.contains(&name), "{name}");
    }
    let unknown = PowerState::Unknown(0x0001);
    assert!(!unknown.is_torque_on() && !unknown.is_torque_off() && !unknown.is_fault());
    assert_eq!(unknown.to_string(), "unknown state (statusword 0x0001)");
}

#[test]
fn bits_sit_where_the_standard_puts_them() {
    for (constant, position) in CONTROLWORD_BITS.into_iter().chain(STATUSWORD_BITS) {
        assert_eq!(constant, 1 << position, "bit {position}");
    }
}

#[test]
fn command_words_are_the_standards_codings() {
    let words = [
        ("Shutdown", command::SHUTDOWN),
        ("Switch on", command::SWITCH_ON),
        ("Disable voltage", command::DISABLE_VOLTAGE),
        ("Quick stop", command::QUICK_STOP),
        ("Disable operation", command::DISABLE_OPERATION),
        ("Enable operation", command::ENABLE_OPERATION),
        ("Fault reset", command::FAULT_RESET),
    ];
    for (name, word) in words {
        let text = command_named(name);
        let (mask, value) = pattern(text);
        // The word is the coding with every "x" clear ...
        assert_eq!(word, value, "{name}");
        // ... and means no other command, but for the one with the same coding.
        for (other, other_text, _) in COMMAND_CODING {
            if other != name && other_text != text {
                assert!(!matches(word, other_text), "{name} also reads as {other}");
            }
        }
        assert_eq!(word & !mask, 0, "{name}");
    }
    // The commands are made of the bits.
    use cw_bit::*;
    assert_eq!(command::SHUTDOWN, ENABLE_VOLTAGE | QUICK_STOP);
    assert_eq!(command::SWITCH_ON, ENABLE_VOLTAGE | QUICK_STOP | SWITCH_ON);
    assert_eq!(
        command::ENABLE_OPERATION,
        command::SWITCH_ON | ENABLE_OPERATION
    );
    assert_eq!(command::QUICK_STOP, ENABLE_VOLTAGE);
    assert_eq!(command::FAULT_RESET, FAULT_RESET);
}

/// The state the table moves `from` to under `controlword` (None: no commanded transition).
fn table_transition(from: &str, controlword: u16, previous: u16) -> Option<(u8, &'static str)> {
    let mut hits = TRANSITIONS.iter().filter(|(n, f, _)| {
        *f == from
            && COMMAND_CODING.iter().any(|(name, text, ts)| {
                ts.contains(n)
                    && matches(controlword, text)
                    && (*name != "Fault reset" || previous & 0x80 == 0)
            })
    });
    let hit = hits.next().map(|(n, _, to)| (*n, *to));
    assert!(hits.next().is_none(), "{from} under 0x{controlword:04x}");
    hit
}

#[test]
fn the_commands_take_the_transitions_the_table_numbers() {
    // Every transition is reached by the command words, from the state's canonical word.
    let cases = [
        (command::SHUTDOWN, "Switch on disabled", 2),
        (command::SWITCH_ON, "Ready to switch on", 3),
        (command::ENABLE_OPERATION, "Switched on", 4),
        (command::DISABLE_OPERATION, "Operation enabled", 5),
        (command::SHUTDOWN, "Switched on", 6),
        (command::QUICK_STOP, "Ready to switch on", 7),
        (command::DISABLE_VOLTAGE, "Ready to switch on", 7),
        (command::SHUTDOWN, "Operation enabled", 8),
        (command::DISABLE_VOLTAGE, "Operation enabled", 9),
        (command::QUICK_STOP, "Switched on", 10),
        (command::DISABLE_VOLTAGE, "Switched on", 10),
        (command::QUICK_STOP, "Operation enabled", 11),
        (command::DISABLE_VOLTAGE, "Quick stop active", 12),
        (command::FAULT_RESET, "Fault", 15),
        (command::ENABLE_OPERATION, "Quick stop active", 16),
    ];
    for (word, from, number) in cases {
        let (n, to) = table_transition(from, word, 0).unwrap_or_else(|| panic!("{from}"));
        assert_eq!(n, number, "0x{word:04x} from {from}");
        // The states on both ends decode from their patterns.
        for name in [from, to] {
            let state = PowerState::from_statusword(pattern(state_named(name)).1);
            assert!(state.to_string().eq_ignore_ascii_case(name));
        }
    }
    // The enabling sequence a MainDevice sends, by the table alone.
    let mut state = "Switch on disabled";
    for word in [
        command::SHUTDOWN,
        command::SWITCH_ON,
        command::ENABLE_OPERATION,
    ] {
        state = table_transition(state, word, 0).unwrap().1;
    }
    assert_eq!(state, "Operation enabled");
    // A held fault-reset bit is no rising edge.
    assert_eq!(
        table_transition("Fault", command::FAULT_RESET, command::FAULT_RESET),
        None
    );
}

#[test]
fn objects_and_modes_are_the_profiles_indices() {
    // CiA 402-2 / ETG.6010 Table 6: index and name, as the standard lists them.
    let objects = [
        (object::ERROR_CODE, 0x603F, "Error code"),
        (object::CONTROLWORD, 0x6040, "Controlword"),
        (object::STATUSWORD, 0x6041, "Statusword"),
        (
            object::QUICK_STOP_OPTION_CODE,
            0x605A,
            "Quick stop option code",
        ),
        (object::MODES_OF_OPERATION, 0x6060, "Modes of operation"),
        (
            object::MODES_OF_OPERATION_DISPLAY,
            0x6061,
            "Modes of operation display",
        ),
        (
            object::POSITION_DEMAND_VALUE,
            0x6062,
            "Position demand value",
        ),
        (
            object::POSITION_ACTUAL_VALUE,
            0x6064,
            "Position actual value",
        ),
        (
            object::FOLLOWING_ERROR_WINDOW,
            0x6065,
            "Following error window",
        ),
        (
            object::FOLLOWING_ERROR_TIME_OUT,
            0x6066,
            "Following error time out",
        ),
        (object::POSITION_WINDOW, 0x6067, "Position window"),
        (
            object::VELOCITY_ACTUAL_VALUE,
            0x606C,
            "Velocity actual value",
        ),
        (object::MAX_TORQUE, 0x6072, "Max torque"),
        (object::MOTOR_RATED_TORQUE, 0x6076, "Motor rated torque"),
        (object::TORQUE_ACTUAL_VALUE, 0x6077, "Torque actual value"),
        (object::TARGET_POSITION, 0x607A, "Target position"),
        (
            object::SOFTWARE_POSITION_LIMIT,
            0x607D,
            "Software position limit",
        ),
        (object::MAX_MOTOR_SPEED, 0x6080, "Max motor speed"),
        (
            object::QUICK_STOP_DECELERATION,
            0x6085,
            "Quick stop deceleration",
        ),
        (
            object::POSITION_ENCODER_RESOLUTION,
            0x608F,
            "Position encoder resolution",
        ),
        (object::GEAR_RATIO, 0x6091, "Gear ratio"),
        (
            object::INTERPOLATION_TIME_PERIOD,
            0x60C2,
            "Interpolation time period",
        ),
        (
            object::FOLLOWING_ERROR_ACTUAL_VALUE,
            0x60F4,
            "Following error actual value",
        ),
        (
            object::SUPPORTED_DRIVE_MODES,
            0x6502,
            "Supported drive modes",
        ),
    ];
    for (constant, index, name) in objects {
        assert_eq!(constant, index, "{name}");
    }
    // Modes of operation: 8 is cyclic synchronous position; 0x6502 bit 7 says it is supported.
    assert_eq!(MODE_CSP, 8);
    assert_eq!(SUPPORTED_MODES_CSP, 0x0000_0080);
}
