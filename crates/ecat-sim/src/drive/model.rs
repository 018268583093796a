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
//!
//! Its parameters are in [`super::params`].

use iaac_proto::cia402::controlword::bit;
use iaac_proto::cia402::error_code::{
    FOLLOWING_ERROR as ERROR_FOLLOWING, GENERIC as ERROR_GENERIC,
};
use iaac_proto::cia402::statusword as sw;
use iaac_proto::cia402::{MODE_CSP, PowerState};

use super::params::{DriveSettings, JointParams};
use crate::error::AppError;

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
    /// `SUBSTEP_NS` (100 µs) steps from the first call, whatever the call pattern: a time short of
    /// the next grid point waits for a later call, so a busy-polling link costs nothing and the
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
mod tests;
