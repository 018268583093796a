//! The safety monitor as pure per-cycle logic: this cycle's inputs (bus status, statuswords,
//! joint positions, the wrench, sensor status, the supervisor's heartbeat age, the age of a
//! second force source's sample) in, a [`Verdict`] out — `Ok`, or a [`Stop`] with its
//! [`Reason`] and the [`Reaction`] the cycle must carry out.
//!
//! Rules:
//!
//! | condition | reaction |
//! |---|---|
//! | replies missing (lost or late) / working-counter errors beyond the configured *consecutive* count | controlled stop |
//! | a drive in fault, or one that leaves operation enabled while it should be enabled | quick stop of all drives |
//! | sensor status error, a NaN/inf reading, over range, stuck, a sample counter that stopped, force over its limit, stale second source | retract and stop |
//! | following error (statusword bit 13 of an enabled drive) | controlled stop |
//! | a joint outside its limits | controlled stop |
//! | supervisor silent longer than the watchdog | controlled stop |
//!
//! A cycle whose frame was lost or came back with a wrong working counter carries stale data,
//! so only the bus count, the watchdog and the second source's age are judged in it.
//!
//! # Late, not lost
//! A frame without a reply by its cycle's deadline counts toward `max_lost_frames` whether its
//! reply never comes or comes late: either way the cycle ran without fresh data, and the arm
//! moved on the last good one. A network link tells the two apart afterwards (a late reply shows
//! up later with the old frame's index, [`SafetyInputs::late_replies`]), so the stop says which:
//! "4 frames lost in a row" (no reply came: the link, the far end) or "4 replies in a row came
//! late (the last 2.3 ms after its deadline): host stalls, not a lost link". A late reply is
//! seen in a later cycle than its frame's, so the reason of a stop is amended with the late
//! replies that still come for the frames of its run (until the first good reply after it: a
//! link delivers in order), and the stop record says what was known at the end of the run.
//!
//! Stops latch: once a stop is decided, every later verdict is a stop until [`SafetyMonitor::reset`].
//! A later, more severe condition escalates the reaction (controlled stop < retract and stop <
//! quick stop); [`SafetyMonitor::first_stop`] keeps what tripped first.

use core::fmt;

use iaac_proto::cia402::{PowerState, statusword};

use crate::JOINTS;
use crate::bus::LateReplies;
use crate::error::Error;

/// Names of the six wrench components, as messages print them.
pub const AXIS_NAMES: [&str; 6] = ["fx", "fy", "fz", "tx", "ty", "tz"];
/// Units of the six wrench components.
const AXIS_UNITS: [&str; 6] = ["N", "N", "N", "N·m", "N·m", "N·m"];

/// This cycle's fault and warning bits, recorded in every telemetry sample; iaac-proto's, with
/// the names the supervisor reads ([`iaac_proto::FAULT_BITS`]). [`Reason::flag`] maps each stop
/// reason to its bit; [`FaultFlags::REFERENCE_LIMITED`] is set by the reference limiter
/// ([`crate::limiter`]).
pub use iaac_proto::FaultFlags;

/// What the bus exchange of this cycle gave.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BusStatus {
    /// The frame came back with the expected working counter.
    #[default]
    Ok,
    /// The frame did not come back in time.
    FrameLost,
    /// The frame came back, with the wrong working counter.
    WkcError {
        /// The working counter received.
        wkc: u16,
        /// The one expected.
        expected: u16,
    },
}

/// How the cycle must stop. Ordered by severity: a more severe reaction overrides a milder one.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Reaction {
    /// Ramp the force down and the motion to rest along the task, then disable the drives.
    ControlledStop,
    /// Retract from the contact along the force axis, then stop and disable.
    RetractAndStop,
    /// Quick stop of all drives (each on its quick-stop ramp), now.
    QuickStop,
}

impl fmt::Display for Reaction {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::ControlledStop => "controlled stop",
            Self::RetractAndStop => "retract and stop",
            Self::QuickStop => "quick stop of all drives",
        })
    }
}

/// Why the monitor stopped the cycle. Joints are the 0-based index into `q`; messages name them
/// as the configuration does, "joint 1" to "joint 7", and give joint angles in degrees (the
/// configuration's `arm.lower_deg`/`upper_deg`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Reason {
    /// Too many frames in a row without a reply by their cycle's deadline (lost, or late).
    FramesLost {
        /// Consecutive frames without a reply in time.
        consecutive: u32,
        /// How many were tolerated.
        tolerated: u32,
        /// Of them, how many replies came late (seen afterwards); the rest never came.
        late: u32,
        /// How long after its deadline the last late reply was seen, ns (0 without one).
        last_late_ns: u64,
    },
    /// Too many working-counter errors in a row.
    WorkingCounter {
        /// Consecutive errors.
        consecutive: u32,
        /// How many were tolerated.
        tolerated: u32,
        /// The last working counter received.
        wkc: u16,
        /// The one expected.
        expected: u16,
    },
    /// A drive is in fault (or fault reaction).
    DriveFault {
        /// Joint index.
        joint: u8,
        /// Its statusword.
        statusword: u16,
    },
    /// A drive left operation enabled while it should have been enabled.
    DriveDisabled {
        /// Joint index.
        joint: u8,
        /// Its statusword.
        statusword: u16,
    },
    /// The force sensor reports an error.
    SensorStatus {
        /// The sensor's status (0 is valid).
        status: u32,
    },
    /// A wrench component is NaN or infinite.
    SensorNotFinite {
        /// Axis 0–5 (fx … tz).
        axis: u8,
        /// The reading.
        value: f64,
    },
    /// A raw wrench component is beyond the sensor's range.
    SensorRange {
        /// Axis 0–5.
        axis: u8,
        /// The reading.
        value: f64,
        /// The range (symmetric, ±).
        range: f64,
    },
    /// A wrench component is over its limit.
    ForceLimit {
        /// Axis 0–5.
        axis: u8,
        /// The wrench component.
        value: f64,
        /// The limit (symmetric, ±).
        limit: f64,
    },
    /// The sensor repeated the bit-identical reading for too many fresh samples.
    SensorStuck {
        /// Consecutive identical fresh readings.
        samples: u32,
    },
    /// The sensor's sample counter has not moved for too many cycles (a hung sensor).
    SensorFrozen {
        /// Cycles with a good frame in which the counter stayed the same.
        cycles: u32,
        /// The counter's value.
        counter: u16,
    },
    /// The second force source's newest sample is too old (or there is none).
    SourceStale {
        /// Its age, ns (`u64::MAX`: nothing was ever published).
        age_ns: u64,
        /// The configured maximum age, ns.
        limit_ns: u64,
    },
    /// A drive reports a following error.
    FollowingError {
        /// Joint index.
        joint: u8,
        /// Its statusword.
        statusword: u16,
    },
    /// A joint is outside its limits (or its position is not a number). Messages print the
    /// angles in degrees.
    JointLimit {
        /// Joint index.
        joint: u8,
        /// The measured position, rad.
        value: f64,
        /// Lower limit, rad.
        lower: f64,
        /// Upper limit, rad.
        upper: f64,
    },
    /// The supervisor's heartbeat is too old.
    Watchdog {
        /// Age of the last heartbeat, ns.
        age_ns: u64,
        /// The watchdog time, ns.
        limit_ns: u64,
    },
}

impl Reason {
    /// The reaction this reason calls for.
    pub const fn reaction(&self) -> Reaction {
        match self {
            Self::DriveFault { .. } | Self::DriveDisabled { .. } => Reaction::QuickStop,
            Self::SensorStatus { .. }
            | Self::SensorNotFinite { .. }
            | Self::SensorRange { .. }
            | Self::ForceLimit { .. }
            | Self::SensorStuck { .. }
            | Self::SensorFrozen { .. }
            | Self::SourceStale { .. } => Reaction::RetractAndStop,
            Self::FramesLost { .. }
            | Self::WorkingCounter { .. }
            | Self::FollowingError { .. }
            | Self::JointLimit { .. }
            | Self::Watchdog { .. } => Reaction::ControlledStop,
        }
    }

    /// The fault bit of this reason.
    pub const fn flag(&self) -> FaultFlags {
        match self {
            Self::FramesLost { .. } => FaultFlags::FRAME_LOST,
            Self::WorkingCounter { .. } => FaultFlags::WKC_ERROR,
            Self::DriveFault { .. } => FaultFlags::DRIVE_FAULT,
            Self::DriveDisabled { .. } => FaultFlags::DRIVE_DISABLED,
            Self::SensorStatus { .. } => FaultFlags::SENSOR_STATUS,
            Self::SensorNotFinite { .. } => FaultFlags::SENSOR_NOT_FINITE,
            Self::SensorRange { .. } => FaultFlags::SENSOR_RANGE,
            Self::ForceLimit { .. } => FaultFlags::FORCE_LIMIT,
            Self::SensorStuck { .. } => FaultFlags::SENSOR_STUCK,
            Self::SensorFrozen { .. } => FaultFlags::SENSOR_FROZEN,
            Self::SourceStale { .. } => FaultFlags::SOURCE_STALE,
            Self::FollowingError { .. } => FaultFlags::FOLLOWING_ERROR,
            Self::JointLimit { .. } => FaultFlags::JOINT_LIMIT,
            Self::Watchdog { .. } => FaultFlags::WATCHDOG,
        }
    }
}

/// Prints a float as messages want it: lowercase `nan`/`inf`, otherwise with `digits` decimals.
struct Num(f64, usize);

impl fmt::Display for Num {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.0.is_nan() {
            f.write_str("nan")
        } else if self.0.is_infinite() {
            f.write_str(if self.0 > 0.0 { "inf" } else { "-inf" })
        } else {
            write!(f, "{:.*}", self.1, self.0)
        }
    }
}

/// Prints nanoseconds as milliseconds.
struct Ms(u64);

impl fmt::Display for Ms {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:.1} ms", self.0 as f64 / 1e6)
    }
}

/// Prints a joint index (0-based, into `q`) as the configuration names the joint: "joint 4" for
/// index 3 (the fourth entry of `arm.lower_deg`).
pub struct Joint(pub u8);

impl fmt::Display for Joint {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "joint {}", u16::from(self.0) + 1)
    }
}

/// Prints an angle given in rad in degrees, as the configuration writes joint angles.
struct Deg(f64);

impl fmt::Display for Deg {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", Num(self.0.to_degrees(), 2))
    }
}

fn axis_name(axis: u8) -> &'static str {
    AXIS_NAMES.get(usize::from(axis)).copied().unwrap_or("?")
}

fn axis_unit(axis: u8) -> &'static str {
    AXIS_UNITS.get(usize::from(axis)).copied().unwrap_or("")
}

impl fmt::Display for Reason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::FramesLost {
                consecutive,
                tolerated,
                late: 0,
                ..
            } => {
                write!(
                    f,
                    "{consecutive} frames lost in a row (tolerated: {tolerated})"
                )
            }
            Self::FramesLost {
                consecutive,
                tolerated,
                late,
                last_late_ns,
            } if late >= consecutive => write!(
                f,
                "{consecutive} replies in a row came late (the last {} after its deadline): \
                 host stalls, not a lost link (tolerated: {tolerated})",
                Ms(last_late_ns)
            ),
            Self::FramesLost {
                consecutive,
                tolerated,
                late,
                last_late_ns,
            } => write!(
                f,
                "{consecutive} frames in a row without a reply in time: {late} replies came late \
                 (the last {} after its deadline), {} never came (tolerated: {tolerated})",
                Ms(last_late_ns),
                consecutive - late
            ),
            Self::WorkingCounter {
                consecutive,
                tolerated,
                wkc,
                expected,
            } => write!(
                f,
                "working counter {wkc} instead of {expected}, {consecutive} cycles in a row \
                 (tolerated: {tolerated})"
            ),
            Self::DriveFault { joint, statusword } => {
                write!(
                    f,
                    "drive of {} in fault (statusword 0x{statusword:04x})",
                    Joint(joint)
                )
            }
            Self::DriveDisabled { joint, statusword } => write!(
                f,
                "drive of {} left operation enabled: {} (statusword 0x{statusword:04x})",
                Joint(joint),
                PowerState::from_statusword(statusword)
            ),
            Self::SensorStatus { status } => {
                write!(f, "force sensor reports an error (status 0x{status:x})")
            }
            Self::SensorNotFinite { axis, value } => write!(
                f,
                "force sensor reading {} is not finite: {}",
                axis_name(axis),
                Num(value, 3)
            ),
            Self::SensorRange { axis, value, range } => write!(
                f,
                "force sensor over range on {}: {} {u}, range ±{} {u}",
                axis_name(axis),
                Num(value, 3),
                Num(range, 3),
                u = axis_unit(axis)
            ),
            Self::ForceLimit { axis, value, limit } => write!(
                f,
                "force over its limit on {}: {} {u}, limit ±{} {u}",
                axis_name(axis),
                Num(value, 3),
                Num(limit, 3),
                u = axis_unit(axis)
            ),
            Self::SensorStuck { samples } => {
                write!(
                    f,
                    "force sensor stuck: identical readings for {samples} samples"
                )
            }
            Self::SensorFrozen { cycles, counter } => write!(
                f,
                "force sensor frozen: its sample counter stayed at {counter} for {cycles} cycles"
            ),
            Self::SourceStale {
                age_ns: u64::MAX,
                limit_ns,
            } => {
                write!(
                    f,
                    "second force source has no sample yet (limit {})",
                    Ms(limit_ns)
                )
            }
            Self::SourceStale { age_ns, limit_ns } => write!(
                f,
                "second force source stale: newest sample {} old (limit {})",
                Ms(age_ns),
                Ms(limit_ns)
            ),
            Self::FollowingError { joint, statusword } => write!(
                f,
                "following error on {} (statusword 0x{statusword:04x})",
                Joint(joint)
            ),
            Self::JointLimit {
                joint,
                value,
                lower,
                upper,
            } => write!(
                f,
                "{} at {} deg, outside its limits [{}, {}] deg",
                Joint(joint),
                Deg(value),
                Deg(lower),
                Deg(upper)
            ),
            Self::Watchdog { age_ns, limit_ns } => write!(
                f,
                "supervisor silent for {} (watchdog {})",
                Ms(age_ns),
                Ms(limit_ns)
            ),
        }
    }
}

/// A stop decision.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stop {
    /// What tripped it.
    pub reason: Reason,
    /// What the cycle must do.
    pub reaction: Reaction,
}

impl fmt::Display for Stop {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.reaction, self.reason)
    }
}

/// The monitor's decision for a cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Verdict {
    /// Carry on.
    Ok,
    /// Stop, this way, for this reason.
    Stop(Stop),
}

impl Verdict {
    /// Whether the cycle may carry on.
    pub const fn is_ok(&self) -> bool {
        matches!(self, Self::Ok)
    }
}

/// Limits and tolerances of the monitor. Validate with [`SafetyMonitor::new`].
#[derive(Debug, Clone, PartialEq)]
pub struct SafetyConfig {
    /// Consecutive frames without a reply by their cycle's deadline tolerated, lost or late
    /// alike (0: the first stops). A late reply counts: its cycle ran without fresh data.
    pub max_lost_frames: u32,
    /// Consecutive working-counter errors tolerated.
    pub max_wkc_errors: u32,
    /// Limit of `|wrench[i]|` (the calibrated wrench the limit is meant for), N and N·m; > 0.
    pub force_limit: [f64; 6],
    /// Measuring range of the raw reading `|wrench_raw[i]|`, N and N·m; ≥ the force limit.
    pub sensor_range: [f64; 6],
    /// Identical fresh raw readings in a row that mean a stuck sensor (≥ 2), or `None` to not
    /// check (an emulated sensor without noise repeats itself legitimately).
    pub stuck_samples: Option<u32>,
    /// Cycles with a good frame in which the sensor's sample counter may stay the same before
    /// the sensor counts as frozen (≥ 1), or `None` to not check. Only a sensor that maps its
    /// counter is checked; set it above the sensor's sample period in cycles.
    pub sensor_counter_timeout_cycles: Option<u32>,
    /// Lower joint limits, rad.
    pub joint_lower: [f64; JOINTS],
    /// Upper joint limits, rad; each above its lower limit.
    pub joint_upper: [f64; JOINTS],
    /// Longest tolerated silence of the supervisor, ns (> 0), or `None` for no watchdog.
    pub watchdog_ns: Option<u64>,
    /// Oldest tolerated sample of a second force source, ns (> 0), or `None`.
    pub source_max_age_ns: Option<u64>,
}

/// This cycle's inputs to the monitor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafetyInputs {
    /// What the bus exchange gave.
    pub bus: BusStatus,
    /// Statuswords of the seven drives.
    pub statuswords: [u16; JOINTS],
    /// Whether the drives should be in operation enabled now (false during bring-up and after
    /// a stop has disabled them).
    pub expect_enabled: bool,
    /// Whether the drives are being enabled now: a drive in fault then is the enabler's to reset
    /// (CiA 402 fault reset); one that stays in fault ends in the enable time-out, not here.
    pub resetting_faults: bool,
    /// Measured joint positions, rad.
    pub q: [f64; JOINTS],
    /// The active force source's raw reading (for NaN, range and stuck checks).
    pub wrench_raw: [f64; 6],
    /// Whether `wrench_raw` is a new reading this cycle (when its sample counter moved, or on
    /// every good frame for a sensor without one). Only fresh readings count toward a stuck
    /// sensor.
    pub wrench_fresh: bool,
    /// The EtherCAT sensor's sample counter this cycle, when it maps one (`None` otherwise, and
    /// for a second source, whose age is judged instead).
    pub sensor_counter: Option<u16>,
    /// The calibrated wrench, for the force limit.
    pub wrench: [f64; 6],
    /// The active force source's status, 0 when valid.
    pub sensor_status: u32,
    /// Age of the supervisor's last heartbeat, ns.
    pub heartbeat_age_ns: u64,
    /// Age of the second force source's newest sample, ns (`u64::MAX` if there is none yet),
    /// or `None` when no second source is in use.
    pub source_age_ns: Option<u64>,
    /// Replies to earlier cycles' frames that the link saw this cycle after their deadline
    /// (none on an in-process link): the frames counted lost were late.
    pub late_replies: LateReplies,
}

/// Parameter names per axis and per joint, so errors name the exact element.
const FORCE_LIMIT_NAMES: [&str; 6] = [
    "force_limit[0]",
    "force_limit[1]",
    "force_limit[2]",
    "force_limit[3]",
    "force_limit[4]",
    "force_limit[5]",
];
const SENSOR_RANGE_NAMES: [&str; 6] = [
    "sensor_range[0]",
    "sensor_range[1]",
    "sensor_range[2]",
    "sensor_range[3]",
    "sensor_range[4]",
    "sensor_range[5]",
];
const JOINT_LOWER_NAMES: [&str; JOINTS] = [
    "joint_lower[0]",
    "joint_lower[1]",
    "joint_lower[2]",
    "joint_lower[3]",
    "joint_lower[4]",
    "joint_lower[5]",
    "joint_lower[6]",
];
const JOINT_UPPER_NAMES: [&str; JOINTS] = [
    "joint_upper[0]",
    "joint_upper[1]",
    "joint_upper[2]",
    "joint_upper[3]",
    "joint_upper[4]",
    "joint_upper[5]",
    "joint_upper[6]",
];

impl SafetyConfig {
    /// Checks every limit.
    ///
    /// # Errors
    /// [`Error::Core`] (`NotFinite` or `OutOfRange`) naming the element (`force_limit[2]`,
    /// `joint_upper[3]`, …), with its value and the valid range.
    pub fn validate(&self) -> crate::Result<()> {
        use crate::error::{finite, positive};
        for i in 0..6 {
            let limit = positive(FORCE_LIMIT_NAMES[i], self.force_limit[i])?;
            let range = positive(SENSOR_RANGE_NAMES[i], self.sensor_range[i])?;
            if range < limit {
                return Err(Error::Core(iaac_core::Error::OutOfRange {
                    parameter: SENSOR_RANGE_NAMES[i],
                    value: range,
                    allowed: "a value >= force_limit of the same axis",
                }));
            }
        }
        for j in 0..JOINTS {
            let lo = finite(JOINT_LOWER_NAMES[j], self.joint_lower[j])?;
            let hi = finite(JOINT_UPPER_NAMES[j], self.joint_upper[j])?;
            if hi <= lo {
                return Err(Error::Core(iaac_core::Error::OutOfRange {
                    parameter: JOINT_UPPER_NAMES[j],
                    value: hi,
                    allowed: "a value > joint_lower of the same joint",
                }));
            }
        }
        if let Some(n) = self.stuck_samples {
            crate::error::in_range_u64(
                "stuck_samples",
                u64::from(n),
                2,
                u64::from(u32::MAX),
                "at least 2",
            )?;
        }
        if let Some(ns) = self.watchdog_ns {
            crate::error::in_range_u64("watchdog_ns", ns, 1, u64::MAX, "a value > 0 ns")?;
        }
        if let Some(n) = self.sensor_counter_timeout_cycles {
            crate::error::in_range_u64(
                "sensor_counter_timeout_cycles",
                u64::from(n),
                1,
                u64::from(u32::MAX),
                "at least 1 cycle",
            )?;
        }
        if let Some(ns) = self.source_max_age_ns {
            crate::error::in_range_u64("source_max_age_ns", ns, 1, u64::MAX, "a value > 0 ns")?;
        }
        Ok(())
    }
}

/// The per-cycle safety monitor. [`check`](Self::check) is O(joints + axes), allocation- and
/// panic-free.
#[derive(Debug, Clone)]
pub struct SafetyMonitor {
    config: SafetyConfig,
    /// Cycles in a row without a reply in time.
    lost_in_row: u32,
    /// Of them, the replies seen late so far, and how late the last was.
    late_in_row: u32,
    last_late_ns: u64,
    /// A frames-lost stop is latched and late replies to its run's frames may still come.
    amending: bool,
    wkc_in_row: u32,
    last_raw: [u64; 6],
    have_last_raw: bool,
    identical_in_row: u32,
    last_counter: Option<u16>,
    counter_unchanged: u32,
    flags: FaultFlags,
    latched: Option<Stop>,
    first: Option<Stop>,
}

/// Keeps the most severe candidate; the first one wins among equals.
fn consider(best: &mut Option<Reason>, flags: &mut FaultFlags, reason: Reason) {
    flags.insert(reason.flag());
    match best {
        Some(b) if b.reaction() >= reason.reaction() => {}
        _ => *best = Some(reason),
    }
}

impl SafetyMonitor {
    /// A monitor with `config`, validated.
    ///
    /// # Errors
    /// As [`SafetyConfig::validate`].
    pub fn new(config: SafetyConfig) -> crate::Result<Self> {
        config.validate()?;
        Ok(Self {
            config,
            lost_in_row: 0,
            late_in_row: 0,
            last_late_ns: 0,
            amending: false,
            wkc_in_row: 0,
            last_raw: [0; 6],
            have_last_raw: false,
            identical_in_row: 0,
            last_counter: None,
            counter_unchanged: 0,
            flags: FaultFlags::NONE,
            latched: None,
            first: None,
        })
    }

    /// The configuration.
    pub const fn config(&self) -> &SafetyConfig {
        &self.config
    }

    /// The fault bits of the last checked cycle (tolerated lost frames included), with
    /// [`FaultFlags::STOPPED`] while a stop is latched.
    pub const fn flags(&self) -> FaultFlags {
        self.flags
    }

    /// The stop that tripped first, if any (kept when a later one escalates the reaction).
    pub const fn first_stop(&self) -> Option<Stop> {
        self.first
    }

    /// Clears a latched stop and every counter (after the cause was dealt with).
    pub fn reset(&mut self) {
        self.lost_in_row = 0;
        self.late_in_row = 0;
        self.last_late_ns = 0;
        self.amending = false;
        self.wkc_in_row = 0;
        self.have_last_raw = false;
        self.identical_in_row = 0;
        self.last_counter = None;
        self.counter_unchanged = 0;
        self.flags = FaultFlags::NONE;
        self.latched = None;
        self.first = None;
    }

    /// Judges one cycle.
    pub fn check(&mut self, input: &SafetyInputs) -> Verdict {
        let mut flags = FaultFlags::NONE;
        let mut best: Option<Reason> = None;

        // Late replies answer frames of the run of missed replies (or of the one that just ended):
        // the link delivers in order, so they come before any later frame's reply.
        let late = input.late_replies;
        if late.count > 0 {
            flags.insert(FaultFlags::REPLY_LATE);
            self.last_late_ns = late.last_after_ns;
            self.late_in_row = self
                .late_in_row
                .saturating_add(late.count)
                .min(self.lost_in_row);
            if self.amending {
                self.amend_frames_lost(late);
            }
        }
        if input.bus == BusStatus::Ok {
            // A good reply: whatever comes late from now on is not the stop's run's.
            self.amending = false;
        }

        let cfg = &self.config;
        // The bus. Data of a cycle without a good frame is stale: judge only what does not
        // come over the bus.
        let data_valid = match input.bus {
            BusStatus::Ok => {
                self.lost_in_row = 0;
                self.late_in_row = 0;
                self.wkc_in_row = 0;
                true
            }
            BusStatus::FrameLost => {
                flags.insert(FaultFlags::FRAME_LOST);
                self.lost_in_row = self.lost_in_row.saturating_add(1);
                if self.lost_in_row > cfg.max_lost_frames {
                    let r = Reason::FramesLost {
                        consecutive: self.lost_in_row,
                        tolerated: cfg.max_lost_frames,
                        late: self.late_in_row,
                        last_late_ns: if self.late_in_row > 0 {
                            self.last_late_ns
                        } else {
                            0
                        },
                    };
                    consider(&mut best, &mut flags, r);
                }
                false
            }
            BusStatus::WkcError { wkc, expected } => {
                flags.insert(FaultFlags::WKC_ERROR);
                self.wkc_in_row = self.wkc_in_row.saturating_add(1);
                if self.wkc_in_row > cfg.max_wkc_errors {
                    let r = Reason::WorkingCounter {
                        consecutive: self.wkc_in_row,
                        tolerated: cfg.max_wkc_errors,
                        wkc,
                        expected,
                    };
                    consider(&mut best, &mut flags, r);
                }
                false
            }
        };

        if data_valid {
            // Drives.
            for (j, &sw) in input.statuswords.iter().enumerate() {
                let joint = j as u8;
                let state = PowerState::from_statusword(sw);
                if state.is_fault() && !input.resetting_faults {
                    consider(
                        &mut best,
                        &mut flags,
                        Reason::DriveFault {
                            joint,
                            statusword: sw,
                        },
                    );
                } else if input.expect_enabled && state != PowerState::OperationEnabled {
                    let r = Reason::DriveDisabled {
                        joint,
                        statusword: sw,
                    };
                    consider(&mut best, &mut flags, r);
                }
                if state == PowerState::OperationEnabled && sw & statusword::FOLLOWING_ERROR != 0 {
                    let r = Reason::FollowingError {
                        joint,
                        statusword: sw,
                    };
                    consider(&mut best, &mut flags, r);
                }
            }

            // The force sensor.
            if input.sensor_status != 0 {
                let r = Reason::SensorStatus {
                    status: input.sensor_status,
                };
                consider(&mut best, &mut flags, r);
            }
            for i in 0..6 {
                let axis = i as u8;
                let raw = input.wrench_raw[i];
                if !raw.is_finite() {
                    consider(
                        &mut best,
                        &mut flags,
                        Reason::SensorNotFinite { axis, value: raw },
                    );
                } else if raw.abs() > cfg.sensor_range[i] {
                    let r = Reason::SensorRange {
                        axis,
                        value: raw,
                        range: cfg.sensor_range[i],
                    };
                    consider(&mut best, &mut flags, r);
                }
                let w = input.wrench[i];
                if !w.is_finite() {
                    consider(
                        &mut best,
                        &mut flags,
                        Reason::SensorNotFinite { axis, value: w },
                    );
                } else if w.abs() > cfg.force_limit[i] {
                    let r = Reason::ForceLimit {
                        axis,
                        value: w,
                        limit: cfg.force_limit[i],
                    };
                    consider(&mut best, &mut flags, r);
                }
            }
            if input.wrench_fresh {
                // Bit-identical comparison: a live sensor's noise changes some bit every sample.
                let bits = input.wrench_raw.map(f64::to_bits);
                if self.have_last_raw && bits == self.last_raw {
                    self.identical_in_row = self.identical_in_row.saturating_add(1);
                } else {
                    self.identical_in_row = 1;
                }
                self.last_raw = bits;
                self.have_last_raw = true;
            }
            if let Some(n) = cfg.stuck_samples
                && self.identical_in_row >= n
            {
                let r = Reason::SensorStuck {
                    samples: self.identical_in_row,
                };
                consider(&mut best, &mut flags, r);
            }

            if let Some(counter) = input.sensor_counter {
                self.counter_unchanged = if self.last_counter == Some(counter) {
                    self.counter_unchanged.saturating_add(1)
                } else {
                    0
                };
                self.last_counter = Some(counter);
                if let Some(n) = cfg.sensor_counter_timeout_cycles
                    && self.counter_unchanged >= n
                {
                    let r = Reason::SensorFrozen {
                        cycles: self.counter_unchanged,
                        counter,
                    };
                    consider(&mut best, &mut flags, r);
                }
            }

            // Joint limits (a NaN position fails the comparison and counts as outside).
            for j in 0..JOINTS {
                let (q, lo, hi) = (input.q[j], cfg.joint_lower[j], cfg.joint_upper[j]);
                if !(q >= lo && q <= hi) {
                    let r = Reason::JointLimit {
                        joint: j as u8,
                        value: q,
                        lower: lo,
                        upper: hi,
                    };
                    consider(&mut best, &mut flags, r);
                }
            }
        }

        // Independent of the bus: the second source and the supervisor.
        if let (Some(limit_ns), Some(age_ns)) = (cfg.source_max_age_ns, input.source_age_ns)
            && age_ns > limit_ns
        {
            consider(
                &mut best,
                &mut flags,
                Reason::SourceStale { age_ns, limit_ns },
            );
        }
        if let Some(limit_ns) = cfg.watchdog_ns
            && input.heartbeat_age_ns > limit_ns
        {
            let r = Reason::Watchdog {
                age_ns: input.heartbeat_age_ns,
                limit_ns,
            };
            consider(&mut best, &mut flags, r);
        }

        if let Some(reason) = best {
            let stop = Stop {
                reason,
                reaction: reason.reaction(),
            };
            if self.first.is_none() {
                self.first = Some(stop);
                self.amending = matches!(reason, Reason::FramesLost { .. });
            }
            match self.latched {
                Some(l) if l.reaction >= stop.reaction => {}
                _ => self.latched = Some(stop),
            }
        }
        if self.latched.is_some() {
            flags.insert(FaultFlags::STOPPED);
        }
        self.flags = flags;
        match self.latched {
            Some(stop) => Verdict::Stop(stop),
            None => Verdict::Ok,
        }
    }

    /// Adds late replies to a latched frames-lost reason (at most one per frame of its run).
    fn amend_frames_lost(&mut self, replies: LateReplies) {
        for stop in [self.first.as_mut(), self.latched.as_mut()]
            .into_iter()
            .flatten()
        {
            if let Reason::FramesLost {
                consecutive,
                late,
                last_late_ns,
                ..
            } = &mut stop.reason
                && *late < *consecutive
            {
                *late = late.saturating_add(replies.count).min(*consecutive);
                *last_late_ns = replies.last_after_ns;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const ENABLED: u16 = 0x0237; // operation enabled, voltage enabled, remote

    pub(crate) fn config() -> SafetyConfig {
        SafetyConfig {
            max_lost_frames: 3,
            max_wkc_errors: 2,
            force_limit: [50.0, 50.0, 50.0, 5.0, 5.0, 5.0],
            sensor_range: [500.0, 500.0, 500.0, 20.0, 20.0, 20.0],
            stuck_samples: Some(10),
            sensor_counter_timeout_cycles: Some(20),
            joint_lower: [-2.8; JOINTS],
            joint_upper: [2.8; JOINTS],
            watchdog_ns: Some(200_000_000),
            source_max_age_ns: Some(5_000_000),
        }
    }

    /// A good cycle; `n` varies the reading so it is never stuck.
    pub(crate) fn good(n: u64) -> SafetyInputs {
        let noise = (n % 97) as f64 * 1e-3;
        SafetyInputs {
            bus: BusStatus::Ok,
            statuswords: [ENABLED; JOINTS],
            expect_enabled: true,
            resetting_faults: false,
            q: [0.0, 1.047, 0.0, 1.047, 0.0, 1.047, 0.0],
            wrench_raw: [0.1 + noise, 0.0, -5.0, 0.0, 0.0, 0.0],
            wrench_fresh: true,
            sensor_counter: Some(n as u16),
            wrench: [0.1, 0.0, 5.0, 0.0, 0.0, 0.0],
            sensor_status: 0,
            heartbeat_age_ns: 1_000_000,
            source_age_ns: None,
            late_replies: LateReplies::default(),
        }
    }

    fn monitor() -> SafetyMonitor {
        SafetyMonitor::new(config()).unwrap()
    }

    fn stop_of(v: Verdict) -> Stop {
        match v {
            Verdict::Stop(s) => s,
            Verdict::Ok => panic!("expected a stop"),
        }
    }

    #[test]
    fn good_cycles_pass() {
        let mut m = monitor();
        for n in 0..1000 {
            assert_eq!(m.check(&good(n)), Verdict::Ok);
            assert!(m.flags().is_empty());
        }
    }

    /// A change to a configuration, for table-driven tests.
    type ConfigEdit = fn(&mut SafetyConfig);
    /// A change to one cycle's inputs, for table-driven tests.
    type InputEdit = fn(&mut SafetyInputs);

    #[test]
    fn configuration_errors_name_the_element() {
        let cases: [(ConfigEdit, &str); 8] = [
            (|c| c.force_limit[2] = 0.0, "force_limit[2]"),
            (|c| c.force_limit[4] = f64::NAN, "force_limit[4]"),
            (|c| c.sensor_range[1] = 10.0, "sensor_range[1]"),
            (|c| c.joint_lower[3] = f64::NEG_INFINITY, "joint_lower[3]"),
            (|c| c.joint_upper[6] = -2.8, "joint_upper[6]"),
            (|c| c.stuck_samples = Some(1), "stuck_samples"),
            (|c| c.watchdog_ns = Some(0), "watchdog_ns"),
            (|c| c.source_max_age_ns = Some(0), "source_max_age_ns"),
        ];
        for (breaks, name) in cases {
            let mut c = config();
            breaks(&mut c);
            let e = SafetyMonitor::new(c).unwrap_err();
            assert!(e.to_string().contains(&format!("`{name}`")), "{name}: {e}");
        }
        let mut c = config();
        c.stuck_samples = None;
        c.watchdog_ns = None;
        c.source_max_age_ns = None;
        assert!(SafetyMonitor::new(c).is_ok());
    }

    #[test]
    fn lost_frames_are_tolerated_up_to_the_consecutive_count_then_a_controlled_stop() {
        let mut m = monitor();
        let lost = SafetyInputs {
            bus: BusStatus::FrameLost,
            ..good(0)
        };
        // Three in a row tolerated, interrupted by a good frame: the count starts over.
        for _ in 0..3 {
            assert!(m.check(&lost).is_ok());
            assert!(m.flags().contains(FaultFlags::FRAME_LOST));
        }
        assert!(m.check(&good(1)).is_ok());
        for _ in 0..3 {
            assert!(m.check(&lost).is_ok());
        }
        let s = stop_of(m.check(&lost));
        assert_eq!(s.reaction, Reaction::ControlledStop);
        assert_eq!(
            s.reason,
            Reason::FramesLost {
                consecutive: 4,
                tolerated: 3,
                late: 0,
                last_late_ns: 0,
            }
        );
        assert_eq!(
            s.to_string(),
            "controlled stop: 4 frames lost in a row (tolerated: 3)"
        );
        // Latched: good cycles do not undo it.
        assert_eq!(m.check(&good(2)), Verdict::Stop(s));
        assert!(m.flags().contains(FaultFlags::STOPPED));
        m.reset();
        assert!(m.check(&good(3)).is_ok());
    }

    #[test]
    fn late_replies_count_as_missing_and_the_stop_says_they_were_late() {
        let lost = SafetyInputs {
            bus: BusStatus::FrameLost,
            ..good(0)
        };
        fn late(after_ns: u64) -> SafetyInputs {
            SafetyInputs {
                bus: BusStatus::FrameLost,
                late_replies: LateReplies {
                    count: 1,
                    last_after_ns: after_ns,
                    max_after_ns: after_ns,
                },
                ..good(0)
            }
        }
        // A host stall: every frame's reply comes, one cycle late (seen in the next cycle).
        let mut m = monitor();
        assert!(m.check(&lost).is_ok());
        for _ in 0..2 {
            assert!(
                m.check(&late(800_000)).is_ok(),
                "late replies count as missing"
            );
            assert!(m.flags().contains(FaultFlags::REPLY_LATE));
            assert!(m.flags().contains(FaultFlags::FRAME_LOST));
        }
        let s = stop_of(m.check(&late(1_500_000)));
        assert_eq!(s.reaction, Reaction::ControlledStop);
        // At the decision the fourth frame's reply cannot have come yet.
        assert_eq!(
            s.reason.to_string(),
            "4 frames in a row without a reply in time: 3 replies came late (the last 1.5 ms \
             after its deadline), 1 never came (tolerated: 3)"
        );
        // It comes in the next cycle, before that cycle's own reply: the stop is amended.
        let after = SafetyInputs {
            bus: BusStatus::Ok,
            ..late(2_300_000)
        };
        let s = stop_of(m.check(&after));
        assert_eq!(
            s.reason,
            Reason::FramesLost {
                consecutive: 4,
                tolerated: 3,
                late: 4,
                last_late_ns: 2_300_000
            }
        );
        assert_eq!(
            s.reason.to_string(),
            "4 replies in a row came late (the last 2.3 ms after its deadline): host stalls, not \
             a lost link (tolerated: 3)"
        );
        assert_eq!(m.first_stop().map(|f| f.reason), Some(s.reason));
        // After a good reply, late replies are another run's: the record stays.
        assert_eq!(stop_of(m.check(&late(9_000_000))).reason, s.reason);

        // Lost, not late: nothing ever comes.
        let mut m = monitor();
        for _ in 0..3 {
            assert!(m.check(&lost).is_ok());
            assert!(!m.flags().contains(FaultFlags::REPLY_LATE));
        }
        let s = stop_of(m.check(&lost));
        assert_eq!(
            s.reason.to_string(),
            "4 frames lost in a row (tolerated: 3)"
        );
        assert_eq!(stop_of(m.check(&good(1))).reason, s.reason);
        // A late reply to a run below the tolerance is forgotten with the run.
        let mut m = monitor();
        assert!(m.check(&lost).is_ok());
        assert!(
            m.check(&SafetyInputs {
                bus: BusStatus::Ok,
                ..late(500_000)
            })
            .is_ok()
        );
        for _ in 0..3 {
            assert!(m.check(&lost).is_ok());
        }
        let s = stop_of(m.check(&lost));
        assert_eq!(
            s.reason.to_string(),
            "4 frames lost in a row (tolerated: 3)"
        );
    }

    #[test]
    fn wkc_errors_are_counted_apart_and_name_the_counter() {
        let mut m = monitor();
        let bad = SafetyInputs {
            bus: BusStatus::WkcError {
                wkc: 13,
                expected: 15,
            },
            ..good(0)
        };
        assert!(m.check(&bad).is_ok());
        assert!(m.check(&bad).is_ok());
        let s = stop_of(m.check(&bad));
        assert_eq!(s.reaction, Reaction::ControlledStop);
        assert_eq!(
            s.reason.to_string(),
            "working counter 13 instead of 15, 3 cycles in a row (tolerated: 2)"
        );
    }

    #[test]
    fn data_of_a_lost_frame_is_not_judged() {
        let mut m = monitor();
        let mut lost = SafetyInputs {
            bus: BusStatus::FrameLost,
            ..good(0)
        };
        lost.wrench_raw[2] = f64::NAN;
        lost.statuswords[0] = 0x0008;
        lost.q[0] = 9.0;
        assert!(m.check(&lost).is_ok());
        // ... but the watchdog still is.
        lost.heartbeat_age_ns = 300_000_000;
        assert_eq!(stop_of(m.check(&lost)).reaction, Reaction::ControlledStop);
    }

    #[test]
    fn a_drive_in_fault_while_enabling_is_left_to_the_fault_reset() {
        let mut m = monitor();
        let mut i = good(0);
        i.statuswords[3] = 0x0218; // fault, voltage enabled, remote
        i.expect_enabled = false;
        i.resetting_faults = true;
        assert_eq!(m.check(&i), Verdict::Ok);
        i.resetting_faults = false; // once enabled (or stopping), a fault is a stop again
        assert_eq!(stop_of(m.check(&i)).reaction, Reaction::QuickStop);
    }

    #[test]
    fn a_drive_fault_quick_stops_all_drives_and_names_the_joint() {
        let mut m = monitor();
        let mut i = good(0);
        i.statuswords[3] = 0x0218; // fault, voltage enabled, remote
        let s = stop_of(m.check(&i));
        assert_eq!(s.reaction, Reaction::QuickStop);
        assert_eq!(
            s.reason,
            Reason::DriveFault {
                joint: 3,
                statusword: 0x0218
            }
        );
        assert_eq!(
            s.reason.to_string(),
            "drive of joint 4 in fault (statusword 0x0218)"
        );
        let mut m = monitor();
        i.statuswords[3] = 0x021F; // fault reaction active
        assert_eq!(stop_of(m.check(&i)).reaction, Reaction::QuickStop);
    }

    #[test]
    fn a_drive_leaving_operation_enabled_quick_stops_only_when_it_should_be_enabled() {
        let mut i = good(0);
        i.statuswords[6] = 0x0250; // switch on disabled
        let s = stop_of(monitor().check(&i));
        assert_eq!(
            (s.reaction, s.reason.flag()),
            (Reaction::QuickStop, FaultFlags::DRIVE_DISABLED)
        );
        assert_eq!(
            s.reason.to_string(),
            "drive of joint 7 left operation enabled: switch on disabled (statusword 0x0250)"
        );
        i.expect_enabled = false;
        assert!(
            monitor().check(&i).is_ok(),
            "during bring-up a disabled drive is fine"
        );
    }

    #[test]
    fn sensor_faults_retract_and_stop() {
        let cases: [(InputEdit, Reason, &str); 6] = [
            (
                |i| i.wrench_raw[2] = f64::NAN,
                Reason::SensorNotFinite {
                    axis: 2,
                    value: f64::NAN,
                },
                "force sensor reading fz is not finite: nan",
            ),
            (
                |i| i.wrench_raw[4] = -20.5,
                Reason::SensorRange {
                    axis: 4,
                    value: -20.5,
                    range: 20.0,
                },
                "force sensor over range on ty: -20.500 N·m, range ±20.000 N·m",
            ),
            (
                |i| i.wrench[2] = 61.25,
                Reason::ForceLimit {
                    axis: 2,
                    value: 61.25,
                    limit: 50.0,
                },
                "force over its limit on fz: 61.250 N, limit ±50.000 N",
            ),
            (
                |i| i.wrench[0] = f64::INFINITY,
                Reason::SensorNotFinite {
                    axis: 0,
                    value: f64::INFINITY,
                },
                "force sensor reading fx is not finite: inf",
            ),
            (
                |i| i.sensor_status = 0x41,
                Reason::SensorStatus { status: 0x41 },
                "force sensor reports an error (status 0x41)",
            ),
            (
                |i| i.source_age_ns = Some(7_500_000),
                Reason::SourceStale {
                    age_ns: 7_500_000,
                    limit_ns: 5_000_000,
                },
                "second force source stale: newest sample 7.5 ms old (limit 5.0 ms)",
            ),
        ];
        for (breaks, reason, text) in cases {
            let mut i = good(0);
            breaks(&mut i);
            let s = stop_of(monitor().check(&i));
            // NaN != NaN, so compare the rendering and the reaction.
            assert_eq!(s.reason.to_string(), reason.to_string());
            assert_eq!(s.reason.to_string(), text);
            assert_eq!(s.reaction, Reaction::RetractAndStop, "{text}");
        }
        let mut i = good(0);
        i.source_age_ns = Some(u64::MAX);
        assert_eq!(
            stop_of(monitor().check(&i)).reason.to_string(),
            "second force source has no sample yet (limit 5.0 ms)"
        );
        // A fresh sample within the age passes.
        i.source_age_ns = Some(4_999_999);
        assert!(monitor().check(&i).is_ok());
    }

    #[test]
    fn a_frozen_sample_counter_is_a_sensor_fault_on_good_frames_only() {
        let mut m = monitor();
        for n in 0..50 {
            assert!(m.check(&good(n)).is_ok());
        }
        // The counter stops at 49 while the readings still change (a hung sensor that repeats
        // its last frame with new noise would be caught the same way).
        let frozen = |n: u64| SafetyInputs {
            sensor_counter: Some(49),
            ..good(n)
        };
        for n in 50..69 {
            assert!(m.check(&frozen(n)).is_ok(), "{n}");
        }
        // Lost frames in between carry no data and do not count.
        let lost = SafetyInputs {
            bus: BusStatus::FrameLost,
            ..frozen(0)
        };
        assert!(m.check(&lost).is_ok());
        let s = stop_of(m.check(&frozen(70)));
        assert_eq!(
            s.reason,
            Reason::SensorFrozen {
                cycles: 20,
                counter: 49
            }
        );
        assert_eq!(s.reaction, Reaction::RetractAndStop);
        assert!(m.flags().contains(FaultFlags::SENSOR_FROZEN));
        assert_eq!(
            s.reason.to_string(),
            "force sensor frozen: its sample counter stayed at 49 for 20 cycles"
        );
        // A sensor without a counter, or the check off: never frozen.
        let mut m = monitor();
        let mut c = config();
        c.sensor_counter_timeout_cycles = None;
        let mut off = SafetyMonitor::new(c).unwrap();
        for n in 0..100 {
            let no_counter = SafetyInputs {
                sensor_counter: None,
                ..good(n)
            };
            assert!(m.check(&no_counter).is_ok());
            assert!(off.check(&frozen(n)).is_ok());
        }
    }

    #[test]
    fn a_stuck_sensor_is_detected_on_fresh_samples_only() {
        let mut m = monitor();
        // Without a sample counter (its own rule), so the identical readings alone tell.
        let same = SafetyInputs {
            sensor_counter: None,
            ..good(5)
        };
        for _ in 0..9 {
            assert!(m.check(&same).is_ok());
        }
        // Repeats of a slower source that are not fresh do not count.
        let stale_repeat = SafetyInputs {
            wrench_fresh: false,
            ..same
        };
        for _ in 0..100 {
            assert!(m.check(&stale_repeat).is_ok());
        }
        let s = stop_of(m.check(&same));
        assert_eq!(s.reason, Reason::SensorStuck { samples: 10 });
        assert_eq!(s.reaction, Reaction::RetractAndStop);
        assert_eq!(
            s.reason.to_string(),
            "force sensor stuck: identical readings for 10 samples"
        );
        // Disabled check: never stuck.
        let mut c = config();
        c.stuck_samples = None;
        let mut m = SafetyMonitor::new(c).unwrap();
        for _ in 0..100 {
            assert!(m.check(&same).is_ok());
        }
    }

    #[test]
    fn following_error_joint_limit_and_watchdog_are_controlled_stops() {
        let mut i = good(0);
        i.statuswords[1] = ENABLED | statusword::FOLLOWING_ERROR;
        let s = stop_of(monitor().check(&i));
        assert_eq!(
            (s.reaction, s.reason.flag()),
            (Reaction::ControlledStop, FaultFlags::FOLLOWING_ERROR)
        );
        assert_eq!(
            s.reason.to_string(),
            "following error on joint 2 (statusword 0x2237)"
        );
        // Bit 13 of a drive that is not enabled means nothing.
        i.statuswords[1] = 0x2250;
        i.expect_enabled = false;
        assert!(monitor().check(&i).is_ok());

        let mut i = good(0);
        i.q[4] = 2.9;
        let s = stop_of(monitor().check(&i));
        assert_eq!(s.reaction, Reaction::ControlledStop);
        assert_eq!(
            s.reason.to_string(),
            "joint 5 at 166.16 deg, outside its limits [-160.43, 160.43] deg"
        );
        i.q[4] = f64::NAN;
        assert_eq!(
            stop_of(monitor().check(&i)).reason.flag(),
            FaultFlags::JOINT_LIMIT
        );
        i.q[4] = 2.8;
        assert!(monitor().check(&i).is_ok(), "the limit itself is allowed");

        let mut i = good(0);
        i.heartbeat_age_ns = 250_000_000;
        let s = stop_of(monitor().check(&i));
        assert_eq!(s.reaction, Reaction::ControlledStop);
        assert_eq!(
            s.reason.to_string(),
            "supervisor silent for 250.0 ms (watchdog 200.0 ms)"
        );
        i.heartbeat_age_ns = 200_000_000;
        assert!(monitor().check(&i).is_ok());
    }

    #[test]
    fn the_most_severe_reaction_wins_and_later_ones_escalate() {
        let mut i = good(0);
        i.q[0] = 3.0; // controlled stop
        i.wrench[2] = 80.0; // retract and stop
        let mut m = monitor();
        let s = stop_of(m.check(&i));
        assert_eq!(s.reaction, Reaction::RetractAndStop);
        assert!(m.flags().contains(FaultFlags::JOINT_LIMIT));
        assert!(m.flags().contains(FaultFlags::FORCE_LIMIT));
        // A drive fault during the retract escalates to a quick stop; the first stop is kept.
        i.statuswords[2] = 0x0008;
        let s2 = stop_of(m.check(&i));
        assert_eq!(s2.reaction, Reaction::QuickStop);
        assert_eq!(m.first_stop(), Some(s));
        // A milder one afterwards does not de-escalate.
        let mut j = good(1);
        j.heartbeat_age_ns = u64::MAX;
        assert_eq!(stop_of(m.check(&j)).reaction, Reaction::QuickStop);
    }

    /// One cycle drawn at random: good, or with one fault among a few kinds.
    fn arb_input() -> impl Strategy<Value = SafetyInputs> {
        (0u64..1000, 0u8..8).prop_map(|(n, kind)| {
            let mut i = good(n);
            match kind {
                0 => i.bus = BusStatus::FrameLost,
                1 => {
                    i.bus = BusStatus::WkcError {
                        wkc: 1,
                        expected: 2,
                    }
                }
                2 => i.wrench[1] = 60.0,
                3 => i.statuswords[0] = 0x0008,
                4 => i.q[2] = -3.0,
                _ => {}
            }
            i
        })
    }

    proptest! {
        /// Once stopped, always stopped, and the reaction never becomes milder.
        #[test]
        fn stops_latch_and_never_de_escalate(inputs in prop::collection::vec(arb_input(), 1..100)) {
            let mut m = monitor();
            let mut last: Option<Reaction> = None;
            for i in &inputs {
                match m.check(i) {
                    Verdict::Ok => prop_assert!(last.is_none()),
                    Verdict::Stop(s) => {
                        prop_assert!(last.is_none_or(|l| s.reaction >= l));
                        last = Some(s.reaction);
                        prop_assert!(m.flags().contains(FaultFlags::STOPPED));
                    }
                }
            }
        }

        /// Lost frames below the tolerance never stop, however they are interleaved.
        #[test]
        fn tolerated_losses_never_stop(pattern in prop::collection::vec(0u32..=3, 1..50)) {
            let mut m = monitor();
            let mut n = 0;
            for run in pattern {
                for _ in 0..run {
                    let lost = SafetyInputs { bus: BusStatus::FrameLost, ..good(n) };
                    prop_assert!(m.check(&lost).is_ok());
                    n += 1;
                }
                prop_assert!(m.check(&good(n)).is_ok());
                n += 1;
            }
        }
    }
}
