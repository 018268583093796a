//! The supervisor's requests to the control cycle, as the command ring carries them: `Copy`,
//! without heap storage, validated on the sending side so the cycle only sees well-formed ones.

use iaac_core::Error;
use iaac_core::error::{finite, positive};
use iaac_core::profile::InlineProfile;

/// Admittance gains of one axis, as a command carries them (eq. (9): m, b, k, ki; `u_max` the
/// saturation of `u = ef + ki ∫ef`, eq. (10), `f64::INFINITY` for none).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisGains {
    /// Virtual mass, kg (> 0).
    pub m: f64,
    /// Virtual damping, N·s/m (> 0).
    pub b: f64,
    /// Virtual stiffness, N/m (≥ 0).
    pub k: f64,
    /// Integral gain, 1/s (≥ 0).
    pub ki: f64,
    /// Saturation of the PI stage's output, N (> 0, may be infinite).
    pub u_max: f64,
}

/// A request from the supervisor to the cycle.
// The profile makes SetForceProfile the largest variant by far. Boxing it would allocate per
// command and free in the cycle; the ring holds `Copy` items of the largest size instead.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Command {
    /// Set the desired wrench `fd` (task frame, fx … tz).
    SetForce {
        /// The new desired wrench.
        fd: [f64; 6],
    },
    /// Follow the profile fd(t) on one force axis (0 = fx … 5 = tz), t from the cycle that
    /// takes the command (paused with the task); the other axes keep their desired wrench. The
    /// cycle evaluates it every cycle, clamped to the force limit like any fd.
    SetForceProfile {
        /// The axis, 0 to 5.
        axis: u8,
        /// The profile (validated when it was built).
        profile: InlineProfile,
    },
    /// Set the gains of one force axis (0 = x … 5 = rz); the cycle applies them bumplessly.
    SetGains {
        /// The axis, 0 to 5.
        axis: u8,
        /// The new gains.
        gains: AxisGains,
    },
    /// Start (or resume) the task.
    Start,
    /// Pause the task: hold the current reference.
    Pause,
    /// Stop the task: ramp the force down and retract.
    Stop,
    /// The supervisor is alive (feeds the safety watchdog).
    Heartbeat {
        /// Sequence number, increasing.
        seq: u64,
    },
    /// Stop and leave the cycle: drives disabled, bus down.
    Shutdown,
}

impl Command {
    /// Every command's name, in declaration order (what [`Command::name`] returns).
    pub const NAMES: [&'static str; 8] = [
        "set_force",
        "set_force_profile",
        "set_gains",
        "start",
        "pause",
        "stop",
        "heartbeat",
        "shutdown",
    ];

    /// The command's name, snake case (`set_gains`): how logs and the Python classes name it.
    pub const fn name(&self) -> &'static str {
        Self::NAMES[match self {
            Self::SetForce { .. } => 0,
            Self::SetForceProfile { .. } => 1,
            Self::SetGains { .. } => 2,
            Self::Start => 3,
            Self::Pause => 4,
            Self::Stop => 5,
            Self::Heartbeat { .. } => 6,
            Self::Shutdown => 7,
        }]
    }

    /// Checks the command's values: a finite `fd`; an axis 0–5 and gains with m > 0, b > 0,
    /// k ≥ 0, ki ≥ 0 finite and u_max > 0.
    ///
    /// # Errors
    /// [`Error::NotFinite`] or [`Error::OutOfRange`] naming the field.
    pub fn check(&self) -> Result<(), Error> {
        match *self {
            Self::SetForce { fd } => {
                const NAMES: [&str; 6] = ["fd[0]", "fd[1]", "fd[2]", "fd[3]", "fd[4]", "fd[5]"];
                for (name, v) in NAMES.iter().zip(fd) {
                    finite(name, v)?;
                }
                Ok(())
            }
            Self::SetForceProfile { axis, .. } => check_axis(axis),
            Self::SetGains { axis, gains } => {
                check_axis(axis)?;
                positive("m", gains.m)?;
                positive("b", gains.b)?;
                for (name, v) in [("k", gains.k), ("ki", gains.ki)] {
                    if finite(name, v)? < 0.0 {
                        return Err(Error::OutOfRange {
                            parameter: name,
                            value: v,
                            allowed: "a value >= 0",
                        });
                    }
                }
                // Positive infinity is the documented "no saturation"; NaN and <= 0 are not.
                if gains.u_max.is_nan() || gains.u_max <= 0.0 {
                    return Err(Error::OutOfRange {
                        parameter: "u_max",
                        value: gains.u_max,
                        allowed: "a value > 0 (inf for none)",
                    });
                }
                Ok(())
            }
            Self::Start | Self::Pause | Self::Stop | Self::Heartbeat { .. } | Self::Shutdown => {
                Ok(())
            }
        }
    }
}

fn check_axis(axis: u8) -> Result<(), Error> {
    if axis < 6 {
        Ok(())
    } else {
        Err(Error::OutOfRange {
            parameter: "axis",
            value: f64::from(axis),
            allowed: "0 to 5",
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use iaac_core::profile::Profile;

    fn gains() -> AxisGains {
        AxisGains {
            m: 1.0,
            b: 300.0,
            k: 0.0,
            ki: 20.0,
            u_max: f64::INFINITY,
        }
    }

    #[test]
    fn well_formed_commands_pass() {
        let profile = InlineProfile::new(&Profile::constant(5.0).unwrap()).unwrap();
        for c in [
            Command::SetForce {
                fd: [0.0, 0.0, 5.0, 0.0, 0.0, -1.0],
            },
            Command::SetForceProfile { axis: 2, profile },
            Command::SetGains {
                axis: 5,
                gains: gains(),
            },
            Command::SetGains {
                axis: 0,
                gains: AxisGains {
                    k: 1e4,
                    u_max: 80.0,
                    ..gains()
                },
            },
            Command::Start,
            Command::Pause,
            Command::Stop,
            Command::Heartbeat { seq: 7 },
            Command::Shutdown,
        ] {
            assert_eq!(c.check(), Ok(()), "{c:?}");
        }
    }

    #[test]
    fn a_refusal_names_the_field() {
        let profile = InlineProfile::new(&Profile::constant(5.0).unwrap()).unwrap();
        let with = |g: AxisGains| Command::SetGains { axis: 0, gains: g };
        let bad = [
            (
                Command::SetForce {
                    fd: [0.0, f64::NAN, 0.0, 0.0, 0.0, 0.0],
                },
                "fd[1]",
            ),
            (Command::SetForceProfile { axis: 6, profile }, "axis"),
            (
                Command::SetGains {
                    axis: 6,
                    gains: gains(),
                },
                "axis",
            ),
            (with(AxisGains { m: 0.0, ..gains() }), "m"),
            (with(AxisGains { b: -1.0, ..gains() }), "b"),
            (with(AxisGains { k: -1.0, ..gains() }), "k"),
            (
                with(AxisGains {
                    ki: f64::INFINITY,
                    ..gains()
                }),
                "ki",
            ),
            (
                with(AxisGains {
                    u_max: 0.0,
                    ..gains()
                }),
                "u_max",
            ),
            (
                with(AxisGains {
                    u_max: f64::NAN,
                    ..gains()
                }),
                "u_max",
            ),
        ];
        for (cmd, field) in bad {
            let e = cmd.check().unwrap_err();
            assert!(
                e.to_string().contains(&format!("`{field}`")),
                "{field}: {e}"
            );
        }
    }
}
