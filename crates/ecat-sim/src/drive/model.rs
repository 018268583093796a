//! A CiA 402 (IEC 61800-7-201) servo drive in cyclic synchronous position mode (CSP, mode 8):
//! the power state machine driven by the controlword 0x6040 and shown in the statusword 0x6041,
//! the position loop with velocity and torque limits, the motor, the harmonic reducer and the link
//! inertia the arm presents, the absolute encoder, the following-error fault and the software
//! position limits.
//!
//! The model is independent of the object dictionary: [`crate::drive::Drive`] copies the OD
//! values in and out. Units at this interface are the drive's: positions in encoder counts at the
//! joint output, velocities in counts/s, torque in per mille of the motor's rated torque.
//!
//! # The emulated joint
//! - Harmonic reducer: 100:1 on the shoulder and elbow joints (0–3), 50:1 on the wrist (4–6), no
//!   backlash, efficiency 1 (friction is the viscous term below).
//! - Encoder: absolute, 2^19 = 524 288 counts per revolution of the joint *output* (12 µrad) unless
//!   [`JointParams::counts_per_rev`] says otherwise, the unit of 0x607A/0x6064, reported in 0x608F.
//!   (The paper mounts it at the motor end; the drive reports the output.)
//! - Motor: rated torque 0.64 N·m (0–3) / 0.32 N·m (4–6) at the motor shaft, peak 0x6072 = 300 %
//!   of rated, max speed 0x6080 = 3000 rpm at the motor (3.14 rad/s at 100:1, 6.28 rad/s at 50:1),
//!   rotor inertia 2.0e-5 / 0.6e-5 kg·m².
//! - Link inertia the arm presents at the output (a constant for the 9.23 kg, 800 mm arm near the
//!   paper's pose): 0.9, 0.9, 0.35, 0.35, 0.05, 0.05, 0.01 kg·m² for joints 0..6.
//! - Loop: velocity-feed-forward P position loop (125 1/s) inside a P velocity loop (628 1/s,
//!   about 100 Hz), integrated with a semi-implicit Euler step of at most 100 µs. When the drive is
//!   not enabled the holding brake holds the joint still.

use iaac_proto::cia402::controlword::bit;
use iaac_proto::cia402::error_code::{
    FOLLOWING_ERROR as ERROR_FOLLOWING, GENERIC as ERROR_GENERIC,
};
use iaac_proto::cia402::statusword as sw;

use crate::error::{AppError, non_negative, positive};

pub use iaac_proto::cia402::{MODE_CSP, PowerState};
/// Encoder counts per revolution of the joint output, by default.
pub const COUNTS_PER_REV: u32 = 1 << 19;
/// The encoder resolutions a drive accepts, counts per output revolution: from 1024 (6 mrad,
/// coarser than any servo encoder) to 2^28 (the position range, velocities and the quick-stop
/// deceleration in counts still fit their 32-bit objects).
pub const COUNTS_PER_REV_RANGE: (u32, u32) = (1 << 10, 1 << 28);

/// Checks an encoder resolution against [`COUNTS_PER_REV_RANGE`].
///
/// # Errors
/// [`AppError::OutOfRange`] naming `counts_per_rev`.
pub fn check_counts_per_rev(counts_per_rev: u32) -> Result<(), AppError> {
    let (lo, hi) = COUNTS_PER_REV_RANGE;
    if (lo..=hi).contains(&counts_per_rev) {
        Ok(())
    } else {
        Err(AppError::OutOfRange {
            parameter: "counts_per_rev",
            value: f64::from(counts_per_rev),
            allowed: "1024 to 268435456 (2^10 to 2^28)",
        })
    }
}

/// The statusword bits of `state` as this drive shows them: the state's pattern, with voltage
/// enabled wherever the power stage has its supply (ready to switch on and every state above it,
/// and the fault reaction).
fn state_word(state: PowerState) -> u16 {
    use PowerState::*;
    let powered = matches!(
        state,
        ReadyToSwitchOn | SwitchedOn | OperationEnabled | QuickStopActive | FaultReactionActive
    );
    state.state_bits() | if powered { sw::VOLTAGE_ENABLED } else { 0 }
}

/// The mechanical and electrical parameters of one joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointParams {
    /// Reducer ratio N (motor turns per output turn).
    pub gear_ratio: f64,
    /// Rotor inertia at the motor shaft, kg·m².
    pub motor_inertia: f64,
    /// Inertia the arm presents at the joint output, kg·m².
    pub link_inertia: f64,
    /// Viscous friction at the output, N·m·s/rad.
    pub viscous: f64,
    /// Rated motor torque (0x6076), N·m at the motor shaft.
    pub rated_torque: f64,
    /// Position loop gain, 1/s.
    pub position_gain: f64,
    /// Velocity loop gain, 1/s (an acceleration per velocity error).
    pub velocity_gain: f64,
    /// Encoder counts per revolution of the joint output, in [`COUNTS_PER_REV_RANGE`]; the OD
    /// reports it as 0x608F:01 increments per 0x608F:02 motor revolutions (the gear ratio).
    pub counts_per_rev: u32,
}

impl JointParams {
    /// A shoulder or elbow joint (0–3): 100:1.
    pub fn shoulder_elbow(link_inertia: f64) -> Self {
        JointParams {
            gear_ratio: 100.0,
            motor_inertia: 2.0e-5,
            link_inertia,
            viscous: 2.0,
            rated_torque: 0.64,
            position_gain: 125.0,
            velocity_gain: 628.0,
            counts_per_rev: COUNTS_PER_REV,
        }
    }

    /// A wrist joint (4–6): 50:1.
    pub fn wrist(link_inertia: f64) -> Self {
        JointParams {
            gear_ratio: 50.0,
            motor_inertia: 0.6e-5,
            link_inertia,
            viscous: 0.3,
            rated_torque: 0.32,
            position_gain: 125.0,
            velocity_gain: 628.0,
            counts_per_rev: COUNTS_PER_REV,
        }
    }

    /// The documented joint `j` (0..7) of the iaac arm.
    pub fn of_joint(j: usize) -> Result<Self, AppError> {
        const LINK: [f64; 7] = [0.9, 0.9, 0.35, 0.35, 0.05, 0.05, 0.01];
        match j {
            0..=3 => Ok(Self::shoulder_elbow(LINK[j])),
            4..=6 => Ok(Self::wrist(LINK[j])),
            _ => Err(AppError::OutOfRange {
                parameter: "joint",
                value: j as f64,
                allowed: "0 to 6",
            }),
        }
    }

    /// Checks every parameter.
    pub fn validate(&self) -> Result<(), AppError> {
        positive("gear_ratio", self.gear_ratio)?;
        non_negative("motor_inertia", self.motor_inertia)?;
        non_negative("link_inertia", self.link_inertia)?;
        positive(
            "motor_inertia + link_inertia",
            self.motor_inertia + self.link_inertia,
        )?;
        non_negative("viscous", self.viscous)?;
        positive("rated_torque", self.rated_torque)?;
        positive("position_gain", self.position_gain)?;
        positive("velocity_gain", self.velocity_gain)?;
        check_counts_per_rev(self.counts_per_rev)
    }

    /// Encoder counts per radian of the joint output.
    pub fn counts_per_rad(&self) -> f64 {
        f64::from(self.counts_per_rev) / TAU
    }

    /// Inertia at the output: rotor reflected through N² plus the link.
    pub fn output_inertia(&self) -> f64 {
        self.motor_inertia * self.gear_ratio * self.gear_ratio + self.link_inertia
    }
}

/// The drive's settable parameters (the OD objects behind them in brackets).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveSettings {
    /// Following error window, counts (0x6065); `u32::MAX` disables the check.
    pub following_error_window: u32,
    /// Following error time-out, ms (0x6066).
    pub following_error_timeout_ms: u16,
    /// Software position limits, counts (0x607D:01 min, :02 max); inactive when min >= max.
    pub position_limits: (i32, i32),
    /// Max motor speed, rpm (0x6080).
    pub max_motor_speed_rpm: u32,
    /// Max torque, per mille of rated (0x6072).
    pub max_torque_permille: u16,
    /// Interpolation period (0x60C2:01 value, :02 index): value·10^index s.
    pub interpolation_period: (u8, i8),
    /// Quick stop option code (0x605A): 1/2 → switch on disabled after stopping, 5/6 → stay in
    /// quick stop active.
    pub quick_stop_option: i16,
    /// Quick stop deceleration, counts/s² (0x6085).
    pub quick_stop_deceleration: u32,
    /// Position window for "target reached", counts (0x6067).
    pub position_window: u32,
}

impl Default for DriveSettings {
    /// [`DriveSettings::for_encoder`] of the default encoder, [`COUNTS_PER_REV`].
    fn default() -> Self {
        Self::for_encoder(COUNTS_PER_REV)
    }
}

impl DriveSettings {
    /// The drive's power-on settings for an encoder of `counts_per_rev` (in
    /// [`COUNTS_PER_REV_RANGE`]): the same angles whatever the resolution, to the nearest whole
    /// count below — a following error window of 0.06 rad (3.4°) for 10 ms, limits at ±half a
    /// turn, a 5 rev/s² quick stop and a 1.2 mrad "target reached" window (at least one count:
    /// 6.1 mrad on the coarsest, 1024-count encoder).
    pub fn for_encoder(counts_per_rev: u32) -> Self {
        // An angle as counts of this encoder, from its count at the default one.
        let scaled = |at_default: u64| -> u32 {
            let c = at_default * u64::from(counts_per_rev) / u64::from(COUNTS_PER_REV);
            u32::try_from(c.max(1)).unwrap_or(u32::MAX)
        };
        let half = i32::try_from(counts_per_rev / 2).unwrap_or(i32::MAX);
        DriveSettings {
            following_error_window: scaled(5_000),
            following_error_timeout_ms: 10,
            position_limits: (-half, half),
            max_motor_speed_rpm: 3000,
            max_torque_permille: 3000,
            interpolation_period: (1, -3),
            quick_stop_option: 2,
            quick_stop_deceleration: counts_per_rev.saturating_mul(5),
            position_window: scaled(100),
        }
    }
}

/// A one-off corruption of the encoder reading.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Glitch {
    offset: i32,
    remaining_ns: u64,
}

/// Longest time one `advance` integrates; a larger jump of the clock is integrated only up to
/// this (protects the frame path from a clock that leaps by hours).
pub const MAX_ADVANCE_NS: u64 = 10_000_000_000;
/// Integration step of the joint dynamics.
pub const SUBSTEP_NS: u64 = 100_000;

/// One CiA 402 CSP drive and the joint it moves.
#[derive(Debug, Clone)]
pub struct Cia402Drive {
    params: JointParams,
    settings: DriveSettings,
    state: PowerState,
    controlword: u16,
    mode: i8,
    mode_display: i8,
    error_code: u16,
    // Joint output state, rad, rad/s, N·m.
    q: f64,
    qd: f64,
    torque: f64,
    external_torque: f64,
    // CSP interpolation: the segment from `seg_start` to `seg_end` (counts) begun at `seg_t0`.
    target: i32,
    seg_start: f64,
    seg_end: f64,
    seg_t0: u64,
    demand: f64,
    // Quick stop / fault reaction: the ramped velocity, counts/s.
    stop_velocity: f64,
    following_ns: u64,
    following_error: bool,
    internal_limit: bool,
    glitch: Option<Glitch>,
    now: u64,
    started: bool,
}

const TAU: f64 = std::f64::consts::TAU;

impl Cia402Drive {
    /// A drive of a joint at position `q0` rad, in switch on disabled, mode 0 (none).
    pub fn new(params: JointParams, settings: DriveSettings, q0: f64) -> Result<Self, AppError> {
        params.validate()?;
        crate::error::finite("q0", q0)?;
        let c = q0 * params.counts_per_rad();
        Ok(Cia402Drive {
            params,
            settings,
            // Not ready to switch on is left as soon as the self test is done: at construction.
            state: PowerState::SwitchOnDisabled,
            controlword: 0,
            mode: 0,
            mode_display: 0,
            error_code: 0,
            q: q0,
            qd: 0.0,
            torque: 0.0,
            external_torque: 0.0,
            target: c.round() as i32,
            seg_start: c,
            seg_end: c,
            seg_t0: 0,
            demand: c,
            stop_velocity: 0.0,
            following_ns: 0,
            following_error: false,
            internal_limit: false,
            glitch: None,
            now: 0,
            started: false,
        })
    }

    /// The power state.
    pub fn state(&self) -> PowerState {
        self.state
    }

    /// The joint parameters.
    pub fn params(&self) -> &JointParams {
        &self.params
    }

    /// The settings in force.
    pub fn settings(&self) -> &DriveSettings {
        &self.settings
    }

    /// Replaces the settings (after an SDO download).
    pub fn set_settings(&mut self, settings: DriveSettings) {
        self.settings = settings;
    }

    /// Joint output position, rad (the truth, not the encoder).
    pub fn joint_position(&self) -> f64 {
        self.q
    }

    /// Joint output velocity, rad/s.
    pub fn joint_velocity(&self) -> f64 {
        self.qd
    }

    /// The external torque the world applies at the output (contact, gravity not modelled), N·m.
    pub fn set_external_torque(&mut self, torque: f64) {
        self.external_torque = if torque.is_finite() { torque } else { 0.0 };
    }

    /// The interpolation period in ns (0x60C2), at least 100 µs.
    fn interpolation_ns(&self) -> u64 {
        let (v, i) = self.settings.interpolation_period;
        let s = f64::from(v.max(1)) * 10f64.powi(i32::from(i));
        ((s * 1e9) as u64).clamp(100_000, 1_000_000_000)
    }

    /// The controlword (0x6040) the MainDevice wrote. The state machine reacts at once; a
    /// command that implies several transitions (enable operation from ready to switch on) takes
    /// them in sequence, as the drive would within one cycle.
    pub fn set_controlword(&mut self, word: u16) {
        let rising_reset = word & bit::FAULT_RESET != 0 && self.controlword & bit::FAULT_RESET == 0;
        self.controlword = word;
        if rising_reset && self.state == PowerState::Fault {
            // Transition 15: the fault is acknowledged.
            self.state = PowerState::SwitchOnDisabled;
            self.error_code = 0;
            self.following_error = false;
            self.following_ns = 0;
            return;
        }
        for _ in 0..3 {
            let next = self.transition(word);
            if next == self.state {
                break;
            }
            self.enter(next);
        }
    }

    /// The controlword last written.
    pub fn controlword(&self) -> u16 {
        self.controlword
    }

    fn transition(&self, w: u16) -> PowerState {
        use PowerState::*;
        let voltage = w & bit::ENABLE_VOLTAGE != 0;
        let quick_stop = w & bit::QUICK_STOP == 0; // active low
        let shutdown = voltage && !quick_stop && w & bit::SWITCH_ON == 0;
        let switch_on = voltage && !quick_stop && w & bit::SWITCH_ON != 0;
        let enable = switch_on && w & bit::ENABLE_OPERATION != 0;
        match self.state {
            NotReadyToSwitchOn | FaultReactionActive | Fault | Unknown(_) => self.state,
            SwitchOnDisabled if shutdown => ReadyToSwitchOn, // 2
            SwitchOnDisabled => SwitchOnDisabled,
            ReadyToSwitchOn if !voltage || quick_stop => SwitchOnDisabled, // 7
            ReadyToSwitchOn if switch_on => SwitchedOn,                    // 3
            ReadyToSwitchOn => ReadyToSwitchOn,
            SwitchedOn if !voltage || quick_stop => SwitchOnDisabled, // 10
            SwitchedOn if shutdown => ReadyToSwitchOn,                // 6
            SwitchedOn if enable => OperationEnabled,                 // 4
            SwitchedOn => SwitchedOn,
            OperationEnabled if !voltage => SwitchOnDisabled, // 9
            OperationEnabled if quick_stop => QuickStopActive, // 11
            OperationEnabled if shutdown => ReadyToSwitchOn,  // 8
            OperationEnabled if switch_on && !enable => SwitchedOn, // 5
            OperationEnabled => OperationEnabled,
            QuickStopActive if !voltage => SwitchOnDisabled, // 12
            QuickStopActive if enable && self.stays_in_quick_stop() => OperationEnabled, // 16
            QuickStopActive => QuickStopActive,
        }
    }

    fn stays_in_quick_stop(&self) -> bool {
        matches!(self.settings.quick_stop_option, 5..=8)
    }

    fn enter(&mut self, next: PowerState) {
        match next {
            PowerState::OperationEnabled => {
                // Start from where the joint is: no jump on enable.
                let c = self.encoder_counts_f64();
                self.seg_start = c;
                self.seg_end = c;
                self.demand = c;
                self.following_ns = 0;
            }
            PowerState::QuickStopActive | PowerState::FaultReactionActive => {
                self.stop_velocity = self.qd * self.params.counts_per_rad();
                self.demand = self.encoder_counts_f64();
            }
            _ => {}
        }
        self.state = next;
    }

    /// The modes of operation (0x6060) the MainDevice asks for. Returns false (and keeps the
    /// displayed mode) for a mode this drive does not support; only 0 (none) and 8 (CSP) are.
    pub fn set_mode(&mut self, mode: i8) -> bool {
        self.mode = mode;
        if mode == 0 || mode == MODE_CSP {
            self.mode_display = mode;
            true
        } else {
            false
        }
    }

    /// Modes of operation display (0x6061).
    pub fn mode_display(&self) -> i8 {
        self.mode_display
    }

    /// The target position (0x607A) for the current interpolation period, counts.
    pub fn set_target(&mut self, counts: i32) {
        let end = f64::from(self.clamp_to_limits(counts));
        // The same target again within a segment changes nothing (the MainDevice repeats it
        // every cycle); after an enable the segment was reset and must be rebuilt.
        if self.started && counts == self.target && end == self.seg_end {
            return;
        }
        self.target = counts;
        // A new interpolation segment from the present demand to the new target.
        self.seg_start = self.demand;
        self.seg_end = end;
        self.seg_t0 = self.now;
    }

    /// The target last written.
    pub fn target(&self) -> i32 {
        self.target
    }

    fn clamp_to_limits(&self, counts: i32) -> i32 {
        let (lo, hi) = self.settings.position_limits;
        if lo < hi {
            counts.clamp(lo, hi)
        } else {
            counts
        }
    }

    /// Puts the drive in fault with `code` (0x603F) — a drive fault injected from outside, or the
    /// drive's own detection. The fault reaction brings the joint to a stop first.
    pub fn inject_fault(&mut self, code: u16) {
        if matches!(
            self.state,
            PowerState::Fault | PowerState::FaultReactionActive
        ) {
            return;
        }
        self.error_code = if code == 0 { ERROR_GENERIC } else { code };
        if self.state.is_torque_on() {
            self.enter(PowerState::FaultReactionActive);
        } else {
            self.state = PowerState::Fault;
        }
    }

    /// Adds `offset` counts to the encoder reading for `duration_ns`: what the loop and the
    /// MainDevice see, not where the joint is.
    pub fn inject_encoder_glitch(&mut self, offset: i32, duration_ns: u64) {
        self.glitch = Some(Glitch {
            offset,
            remaining_ns: duration_ns,
        });
    }

    /// The error code (0x603F).
    pub fn error_code(&self) -> u16 {
        self.error_code
    }

    fn encoder_counts_f64(&self) -> f64 {
        let g = self.glitch.map_or(0, |g| g.offset);
        (self.q * self.params.counts_per_rad()).round() + f64::from(g)
    }

    /// Position actual value (0x6064), counts: the encoder reading.
    pub fn position_actual(&self) -> i32 {
        self.encoder_counts_f64()
            .clamp(f64::from(i32::MIN), f64::from(i32::MAX)) as i32
    }

    /// Velocity actual value (0x606C), counts/s.
    pub fn velocity_actual(&self) -> i32 {
        (self.qd * self.params.counts_per_rad()).round() as i32
    }

    /// Torque actual value (0x6077), per mille of the rated motor torque.
    pub fn torque_actual(&self) -> i16 {
        let motor = self.torque / self.params.gear_ratio;
        (motor / self.params.rated_torque * 1000.0)
            .round()
            .clamp(-32768.0, 32767.0) as i16
    }

    /// Position demand value (0x6062), counts.
    pub fn position_demand(&self) -> i32 {
        self.demand.round() as i32
    }

    /// The statusword (0x6041).
    pub fn statusword(&self) -> u16 {
        let mut w = state_word(self.state) | sw::REMOTE;
        if self.state == PowerState::OperationEnabled && self.mode_display == MODE_CSP {
            w |= sw::FOLLOWS_COMMAND;
            let err = (f64::from(self.target) - f64::from(self.position_actual())).abs();
            if err <= f64::from(self.settings.position_window) {
                w |= sw::TARGET_REACHED;
            }
        }
        if self.following_error {
            w |= sw::FOLLOWING_ERROR;
        }
        if self.internal_limit {
            w |= sw::INTERNAL_LIMIT;
        }
        w
    }

    /// Advances the drive and its joint to `now_ns`. The dynamics run on a fixed grid of
    /// [`SUBSTEP_NS`] steps from the first call, whatever the call pattern: a time short of the
    /// next grid point waits for a later call, so a busy-polling link costs nothing and the
    /// trajectory does not depend on how often the ESC calls.
    pub fn advance(&mut self, now_ns: u64) {
        if !self.started {
            self.started = true;
            self.now = now_ns;
            self.seg_t0 = now_ns;
            return;
        }
        if now_ns <= self.now {
            return;
        }
        // A clock leap is integrated only up to MAX_ADVANCE_NS; the grid moves on past it.
        if now_ns - self.now > MAX_ADVANCE_NS {
            let skip = (now_ns - self.now - MAX_ADVANCE_NS) / SUBSTEP_NS * SUBSTEP_NS;
            self.now += skip;
        }
        while self.now + SUBSTEP_NS <= now_ns {
            self.substep(SUBSTEP_NS);
            self.now += SUBSTEP_NS;
        }
    }

    fn substep(&mut self, dt_ns: u64) {
        let dt = dt_ns as f64 * 1e-9;
        let k = self.params.counts_per_rad();
        let n = self.params.gear_ratio;
        let v_max = f64::from(self.settings.max_motor_speed_rpm) * TAU / 60.0 / n; // rad/s at output
        let tau_max =
            self.params.rated_torque * n * f64::from(self.settings.max_torque_permille) / 1000.0;
        let j = self.params.output_inertia();
        let measured = self.encoder_counts_f64();
        let mut limited = false;

        let tau_cmd = match self.state {
            PowerState::OperationEnabled => {
                let (v_ff, demand) = if self.mode_display == MODE_CSP {
                    // Linear interpolation over one interpolation period (CSP).
                    let t_int = self.interpolation_ns();
                    let elapsed = self.now.saturating_sub(self.seg_t0);
                    let frac = (elapsed as f64 / t_int as f64).min(1.0);
                    let d = self.seg_start + (self.seg_end - self.seg_start) * frac;
                    let v = if elapsed < t_int {
                        (self.seg_end - self.seg_start) / (t_int as f64 * 1e-9)
                    } else {
                        0.0
                    };
                    (v / k, d)
                } else {
                    (0.0, self.demand)
                };
                limited |= f64::from(self.target) != self.seg_end;
                self.demand = demand;
                let mut v_des = v_ff + self.params.position_gain * (demand - measured) / k;
                if v_des.abs() > v_max {
                    v_des = v_max.copysign(v_des);
                    limited = true;
                }
                // Friction feed-forward, then the velocity loop as an acceleration demand.
                self.params.viscous * self.qd + j * self.params.velocity_gain * (v_des - self.qd)
            }
            PowerState::QuickStopActive | PowerState::FaultReactionActive => {
                // Ramp the velocity down at the quick stop deceleration and hold where it stops.
                let dec = f64::from(self.settings.quick_stop_deceleration.max(1)) / k;
                let v = self.stop_velocity / k;
                let v_new = if v.abs() <= dec * dt {
                    0.0
                } else {
                    v - dec * dt * v.signum()
                };
                self.stop_velocity = v_new * k;
                self.demand += v_new * k * dt;
                let v_des = v_new + self.params.position_gain * (self.demand - measured) / k;
                let v_des = v_des.clamp(-v_max, v_max);
                self.params.viscous * self.qd + j * self.params.velocity_gain * (v_des - self.qd)
            }
            _ => 0.0,
        };

        if self.state.is_torque_on() {
            let tau = if tau_cmd.abs() > tau_max {
                limited = true;
                tau_max.copysign(tau_cmd)
            } else {
                tau_cmd
            };
            self.torque = tau;
            let qdd = (tau - self.params.viscous * self.qd + self.external_torque) / j;
            self.qd += qdd * dt;
            self.q += self.qd * dt;
        } else {
            // Holding brake: the joint stands still, the motor gives no torque.
            self.torque = 0.0;
            self.qd = 0.0;
        }
        self.internal_limit = limited && self.state == PowerState::OperationEnabled;

        if let Some(g) = &mut self.glitch {
            g.remaining_ns = g.remaining_ns.saturating_sub(dt_ns);
            if g.remaining_ns == 0 {
                self.glitch = None;
            }
        }

        // Following error (0x6065/0x6066) in operation enabled.
        if self.state == PowerState::OperationEnabled {
            let err = (self.demand - self.encoder_counts_f64()).abs();
            if self.settings.following_error_window != u32::MAX
                && err > f64::from(self.settings.following_error_window)
            {
                self.following_ns += dt_ns;
                if self.following_ns
                    > u64::from(self.settings.following_error_timeout_ms) * 1_000_000
                {
                    self.following_error = true;
                    self.inject_fault(ERROR_FOLLOWING);
                }
            } else {
                self.following_ns = 0;
            }
        }

        // End of a stop ramp.
        if self.stop_velocity == 0.0 {
            match self.state {
                PowerState::FaultReactionActive => self.state = PowerState::Fault,
                PowerState::QuickStopActive if !self.stays_in_quick_stop() => {
                    self.state = PowerState::SwitchOnDisabled;
                }
                _ => {}
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use iaac_proto::cia402::controlword::command;

    const MS: u64 = 1_000_000;

    fn drive(j: usize) -> Cia402Drive {
        Cia402Drive::new(
            JointParams::of_joint(j).unwrap(),
            DriveSettings::default(),
            0.0,
        )
        .unwrap()
    }

    fn enable(d: &mut Cia402Drive) {
        d.set_mode(MODE_CSP);
        d.set_controlword(command::SHUTDOWN);
        d.set_controlword(command::SWITCH_ON);
        d.set_controlword(command::ENABLE_OPERATION);
        assert_eq!(d.state(), PowerState::OperationEnabled);
    }

    /// Runs `ms` cycles of 1 ms, with `target(t_ms)` written at the start of each.
    fn run(d: &mut Cia402Drive, t0: &mut u64, ms: u64, target: impl Fn(u64) -> i32) {
        for _ in 0..ms {
            d.set_target(target(*t0 / MS));
            *t0 += MS;
            d.advance(*t0);
        }
    }

    #[test]
    fn a_finer_encoder_moves_the_joint_the_same_angle_in_more_counts() {
        let angle = 0.1; // rad at the output
        let mut moved = Vec::new();
        for counts in [COUNTS_PER_REV, 1 << 24] {
            let params = JointParams {
                counts_per_rev: counts,
                ..JointParams::of_joint(2).unwrap()
            };
            let mut d = Cia402Drive::new(params, DriveSettings::for_encoder(counts), 0.0).unwrap();
            enable(&mut d);
            let goal = (angle * params.counts_per_rad()).round() as i32;
            let mut t = 0;
            // A ramp well inside the speed limit, then a hold.
            run(&mut d, &mut t, 1500, |ms| {
                (goal as f64 * (ms as f64 / 1000.0).min(1.0)) as i32
            });
            assert_eq!(
                d.error_code(),
                0,
                "no following error at {counts} counts/rev"
            );
            let reading = f64::from(d.position_actual()) / params.counts_per_rad();
            assert!((reading - angle).abs() < 1e-4, "{counts}: {reading} rad");
            moved.push(d.joint_position());
        }
        assert!((moved[0] - moved[1]).abs() < 1e-4, "{moved:?}");
        // The windows are the same angles at any resolution (exactly, on powers of two).
        let (a, b) = (
            DriveSettings::default(),
            DriveSettings::for_encoder(1 << 24),
        );
        assert_eq!(b.following_error_window, 32 * a.following_error_window);
        assert_eq!(b.position_window, 32 * a.position_window);
        assert_eq!(b.position_limits, (-(1 << 23), 1 << 23));
        let coarse = JointParams {
            counts_per_rev: 1000,
            ..JointParams::of_joint(0).unwrap()
        };
        let e = Cia402Drive::new(coarse, DriveSettings::for_encoder(1000), 0.0).unwrap_err();
        assert!(e.to_string().contains("counts_per_rev"), "{e}");
    }

    #[test]
    fn statusword_over_the_full_controlword_sequence() {
        let mut d = drive(0);
        let s = |d: &Cia402Drive| d.statusword() & 0x006F;
        assert_eq!(s(&d), 0x0040, "switch on disabled");
        d.set_controlword(command::SHUTDOWN);
        assert_eq!(d.state(), PowerState::ReadyToSwitchOn);
        assert_eq!(s(&d), 0x0021);
        d.set_controlword(command::SWITCH_ON);
        assert_eq!(s(&d), 0x0023);
        d.set_controlword(command::ENABLE_OPERATION);
        assert_eq!(s(&d), 0x0027);
        assert_ne!(d.statusword() & sw::REMOTE, 0);
        d.set_controlword(command::SWITCH_ON); // disable operation (5)
        assert_eq!(d.state(), PowerState::SwitchedOn);
        d.set_controlword(command::SHUTDOWN); // (6)
        assert_eq!(d.state(), PowerState::ReadyToSwitchOn);
        d.set_controlword(command::DISABLE_VOLTAGE); // (7)
        assert_eq!(d.state(), PowerState::SwitchOnDisabled);
        // Enable operation is ignored in switch on disabled: a shutdown must come first.
        d.set_controlword(command::ENABLE_OPERATION);
        assert_eq!(d.state(), PowerState::SwitchOnDisabled);
        // From ready to switch on, "enable operation" takes transitions 3 and 4.
        d.set_controlword(command::SHUTDOWN);
        d.set_controlword(command::ENABLE_OPERATION);
        assert_eq!(d.state(), PowerState::OperationEnabled);
        d.set_controlword(command::SHUTDOWN); // (8)
        assert_eq!(d.state(), PowerState::ReadyToSwitchOn);
        d.set_controlword(command::ENABLE_OPERATION);
        d.set_controlword(command::DISABLE_VOLTAGE); // (9)
        assert_eq!(d.state(), PowerState::SwitchOnDisabled);
        d.set_controlword(command::SHUTDOWN);
        d.set_controlword(command::SWITCH_ON);
        d.set_controlword(command::QUICK_STOP); // (10)
        assert_eq!(d.state(), PowerState::SwitchOnDisabled);
    }

    #[test]
    fn quick_stop_decelerates_then_follows_the_option_code() {
        for (option, end) in [
            (2, PowerState::SwitchOnDisabled),
            (6, PowerState::QuickStopActive),
        ] {
            let mut d = drive(2);
            d.set_settings(DriveSettings {
                quick_stop_option: option,
                ..DriveSettings::default()
            });
            let mut t = 0;
            d.advance(t);
            enable(&mut d);
            // Move at a steady speed, then quick stop.
            run(&mut d, &mut t, 200, |ms| (ms * 100) as i32);
            assert!(d.velocity_actual() > 50_000);
            d.set_controlword(command::QUICK_STOP | bit::SWITCH_ON | bit::ENABLE_OPERATION);
            assert_eq!(d.state(), PowerState::QuickStopActive);
            assert_eq!(
                d.statusword() & 0x006F,
                0x0007,
                "quick stop active: bit 5 clear"
            );
            let p0 = d.position_actual();
            run(&mut d, &mut t, 100, |_| 0);
            assert_eq!(d.state(), end, "option {option}");
            assert!(d.velocity_actual().abs() < 200);
            // It stopped by ramping, not by jumping back to the (ignored) target 0.
            assert!(d.position_actual() > p0);
            if option == 6 {
                d.set_controlword(command::ENABLE_OPERATION); // (16)
                assert_eq!(d.state(), PowerState::OperationEnabled);
            }
        }
    }

    #[test]
    fn fault_reaction_then_fault_then_reset_on_the_rising_edge_only() {
        let mut d = drive(1);
        let mut t = 0;
        d.advance(t);
        enable(&mut d);
        d.inject_fault(0x2310);
        assert_eq!(d.state(), PowerState::FaultReactionActive);
        assert_eq!(d.statusword() & 0x004F, 0x000F);
        run(&mut d, &mut t, 5, |_| 0);
        assert_eq!(d.state(), PowerState::Fault);
        assert_eq!(d.statusword() & 0x004F, 0x0008);
        assert_eq!(d.error_code(), 0x2310);
        // Commands are ignored in fault.
        d.set_controlword(command::ENABLE_OPERATION);
        assert_eq!(d.state(), PowerState::Fault);
        // Bit 7 goes 0 → 1 here (0x0F → 0x8F): a rising edge.
        d.set_controlword(bit::FAULT_RESET | command::ENABLE_OPERATION);
        assert_eq!(d.state(), PowerState::SwitchOnDisabled);
        assert_eq!(d.error_code(), 0);
        // Fault again while the reset bit stays high: no edge, no reset.
        d.inject_fault(0);
        assert_eq!(
            d.state(),
            PowerState::Fault,
            "not enabled: straight to fault"
        );
        assert_eq!(d.error_code(), ERROR_GENERIC);
        d.set_controlword(command::FAULT_RESET);
        assert_eq!(d.state(), PowerState::Fault);
        d.set_controlword(0);
        d.set_controlword(command::FAULT_RESET);
        assert_eq!(d.state(), PowerState::SwitchOnDisabled);
    }

    #[test]
    fn csp_tracks_a_smooth_trajectory_closely() {
        for j in [0, 5] {
            let mut d = drive(j);
            let mut t = 0;
            d.advance(t);
            enable(&mut d);
            // 0.2 rad amplitude, 0.5 Hz: 0.63 rad/s peak, below either joint's speed limit.
            let amp = 0.2 * f64::from(COUNTS_PER_REV) / TAU;
            let traj = move |ms: u64| (amp * (TAU * 0.5 * ms as f64 * 1e-3).sin()).round() as i32;
            let mut worst = 0i64;
            for _ in 0..3000 {
                run(&mut d, &mut t, 1, traj);
                if t > 100 * MS {
                    let want = traj(t / MS - 1);
                    worst = worst.max(i64::from(d.position_actual() - want).abs());
                }
            }
            // Measured 44 counts (0.5 mrad) for both joints: velocity feed-forward keeps the lag
            // well inside one interpolation period's motion (330 counts at peak speed).
            assert!(
                worst < 100,
                "joint {j}: worst tracking error {worst} counts"
            );
            assert_eq!(d.state(), PowerState::OperationEnabled);
            assert_ne!(d.statusword() & sw::FOLLOWS_COMMAND, 0);
        }
    }

    #[test]
    fn velocity_and_torque_limits_bound_a_large_step() {
        let mut d = drive(0);
        d.set_settings(DriveSettings {
            following_error_window: u32::MAX,
            ..DriveSettings::default()
        });
        let mut t = 0;
        d.advance(t);
        enable(&mut d);
        let step = (COUNTS_PER_REV / 8) as i32; // 45°
        let mut peak_v = 0i32;
        let mut peak_tq = 0i16;
        for _ in 0..1500 {
            run(&mut d, &mut t, 1, |_| step);
            peak_v = peak_v.max(d.velocity_actual().abs());
            peak_tq = peak_tq.max(d.torque_actual().abs());
        }
        let v_max = 3000.0 / 60.0 / 100.0 * f64::from(COUNTS_PER_REV); // counts/s at the output
        assert!(
            f64::from(peak_v) <= v_max * 1.02,
            "peak {peak_v} vs limit {v_max}"
        );
        assert!(
            f64::from(peak_v) > v_max * 0.9,
            "the move runs at the limit"
        );
        assert!(
            peak_tq <= 3000,
            "torque limited to 300 % of rated: {peak_tq}"
        );
        assert_eq!(peak_tq, 3000, "the step saturates the torque");
        assert!((d.position_actual() - step).abs() < 5);
        assert_ne!(d.statusword() & sw::TARGET_REACHED, 0);
    }

    #[test]
    fn software_limits_clamp_the_target() {
        let mut d = drive(3);
        d.set_settings(DriveSettings {
            position_limits: (-1000, 20_000),
            ..DriveSettings::default()
        });
        let mut t = 0;
        d.advance(t);
        enable(&mut d);
        run(&mut d, &mut t, 300, |ms| (ms as i32 * 200).min(40_000));
        assert!(
            (d.position_actual() - 20_000).abs() < 5,
            "{}",
            d.position_actual()
        );
        assert_ne!(d.statusword() & sw::INTERNAL_LIMIT, 0);
        assert_eq!(
            d.state(),
            PowerState::OperationEnabled,
            "a clamped target is no following error"
        );
    }

    #[test]
    fn following_error_faults_with_0x8611() {
        let mut d = drive(0);
        let mut t = 0;
        d.advance(t);
        enable(&mut d);
        // A jump the speed limit cannot follow: the error exceeds the window past the timeout.
        run(&mut d, &mut t, 50, |_| 200_000);
        assert_eq!(d.error_code(), ERROR_FOLLOWING);
        assert!(matches!(
            d.state(),
            PowerState::Fault | PowerState::FaultReactionActive
        ));
        assert_ne!(d.statusword() & sw::FOLLOWING_ERROR, 0);
        run(&mut d, &mut t, 50, |_| 0);
        assert_eq!(d.state(), PowerState::Fault);
        d.set_controlword(command::FAULT_RESET);
        assert_eq!(d.statusword() & sw::FOLLOWING_ERROR, 0);
    }

    #[test]
    fn encoder_glitch_shows_in_the_reading_and_trips_the_loop() {
        let mut d = drive(4);
        let mut t = 0;
        d.advance(t);
        enable(&mut d);
        run(&mut d, &mut t, 10, |_| 0);
        d.inject_encoder_glitch(50_000, 30 * MS);
        assert!(d.position_actual() >= 49_990);
        run(&mut d, &mut t, 40, |_| 0);
        assert_eq!(
            d.error_code(),
            ERROR_FOLLOWING,
            "the loop chased the false reading"
        );
    }

    #[test]
    fn the_trajectory_does_not_depend_on_how_often_advance_is_called() {
        let mut a = drive(1);
        let mut b = drive(1);
        for d in [&mut a, &mut b] {
            d.advance(0);
            enable(d);
        }
        for ms in 0..200u64 {
            let target = (ms * 150) as i32;
            a.set_target(target);
            b.set_target(target);
            a.advance((ms + 1) * MS);
            // b is polled every 7 µs, as a busy in-process link would.
            let mut t = ms * MS;
            while t < (ms + 1) * MS {
                t = (t + 7_000).min((ms + 1) * MS);
                b.advance(t);
            }
            assert_eq!(
                a.joint_position().to_bits(),
                b.joint_position().to_bits(),
                "ms {ms}"
            );
        }
        // A leap of the clock is bounded, and the drive keeps working after it.
        a.advance(3_600_000_000_000);
        a.advance(3_600_001_000_000);
        assert_eq!(a.state(), PowerState::OperationEnabled);
    }

    #[test]
    fn unsupported_modes_are_not_displayed_and_nothing_moves_outside_csp() {
        let mut d = drive(0);
        assert!(!d.set_mode(1));
        assert_eq!(d.mode_display(), 0);
        let mut t = 0;
        d.advance(t);
        d.set_controlword(command::SHUTDOWN);
        d.set_controlword(command::ENABLE_OPERATION);
        run(&mut d, &mut t, 100, |_| 50_000);
        assert!(d.position_actual().abs() < 3, "mode 0 holds position");
        assert!(
            Cia402Drive::new(
                JointParams {
                    gear_ratio: 0.0,
                    ..JointParams::of_joint(0).unwrap()
                },
                DriveSettings::default(),
                0.0
            )
            .is_err()
        );
        assert!(JointParams::of_joint(7).is_err());
    }
}
