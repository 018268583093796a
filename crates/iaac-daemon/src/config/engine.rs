//! From a validated run to what the engine runs: its configuration, the transport (the emulated
//! arm in-process, or a raw socket on a network card), and the emulator's configuration.

use std::time::Duration;

use ethercrab::Timeouts;
use iaac_engine::bringup::BusConfig;
use iaac_engine::bus::Transport;
use iaac_engine::cycle::{CycleConfig, ForceSource, SensorConfig, StopConfig};
use iaac_engine::engine::{ClockMode, EngineConfig};
use iaac_engine::limiter::ReferenceLimits;
use iaac_engine::ring::MAX_CAPACITY;
use iaac_engine::rt::RtOptions;
use iaac_engine::safety::SafetyConfig;

use super::RunConfig;
use super::cycle::Clock;
use super::error::{ConfigError, ConfigResult};
use crate::emulated::{EmulatedEnd, WorldReader};

/// Stack the cycle thread prefaults when memory is locked (far more than one cycle touches).
const PREFAULT_STACK: usize = 512 * 1024;

/// Telemetry ring of a real-time run, samples: 32 s at 1 kHz (the supervisor drains every
/// 20 ms, so this is slack for a stalled drain, not storage).
const REALTIME_CAPACITY: usize = 1 << 15;

/// The engine's configuration, its transport, and (emulated bus only) the channel on which the
/// emulator reports its final state when the engine lets go of it, and the reading end of the
/// emulated world's contact wrench.
pub struct EngineParts {
    /// The engine's configuration.
    pub config: EngineConfig,
    /// The transport.
    pub transport: Transport,
    /// The emulator's end state (`None` on a network interface).
    pub emulator_end: Option<std::sync::mpsc::Receiver<EmulatedEnd>>,
    /// The emulated world's newest contact wrench (`None` on a network interface).
    pub world: Option<WorldReader>,
}

fn engine_error(e: iaac_engine::Error) -> ConfigError {
    ConfigError::with_message(
        "(engine)",
        "",
        "what the engine accepts",
        format!("the engine refused the configuration: {e}"),
    )
}

impl RunConfig {
    /// An upper bound of the run's bus time, s: the task (or the duration), the stop, and the
    /// bring-up, enabling and tare before the task.
    pub fn longest_run_s(&self) -> f64 {
        let task = if self.cycle.duration > 0.0 {
            self.cycle.duration
        } else {
            self.task
                .phases
                .iter()
                .map(super::task::Phase::longest)
                .sum()
        };
        let s = &self.safety;
        task + self.longest_stop_s()
            + s.enable_timeout
            + self.sensor.tare_samples as f64 / self.cycle.rate()
    }

    /// The longest a stop takes once decided, s: the force ramp, the retract (at most
    /// [`iaac_engine::cycle::MAX_RETRACT_S`]), and the drives' timeouts for a quick stop and the
    /// disable. What a supervisor waits for before it calls the engine stuck.
    pub fn longest_stop_s(&self) -> f64 {
        let drives =
            2.0 * f64::from(StopConfig::default().drive_timeout_cycles) / self.cycle.rate();
        self.safety.force_ramp_time + self.safety.retract_time() + drives
    }

    /// The engine's configuration.
    ///
    /// # Errors
    /// What the engine's own validation refuses.
    pub fn engine_config(&self) -> ConfigResult<EngineConfig> {
        let rate = self.cycle.rate();
        let dt = self.cycle.dt();
        let c = &self.controller;
        let mut axes = [None; 6];
        for i in c.axis_indices() {
            axes[i] = Some(c.params(i));
        }
        let cycle = CycleConfig {
            period_ns: self.cycle.period_ns(),
            arm: self.arm.model()?,
            axes,
            realization: c.realization(),
            filter: c.filter.engine(),
            sensor: SensorConfig {
                rotation: self.sensor.rotation_matrix(),
                sign: self.sensor.sign,
                bias: self.sensor.bias.0,
                tare_samples: self.sensor.tare_samples as u32,
            },
            force_source: if self.force_sensor.can() {
                ForceSource::External
            } else {
                ForceSource::EtherCat
            },
            joint_speed_limit: self.arm.joint_speed_limit_deg_s.map(f64::to_radians),
            reference: ReferenceLimits {
                speed: self.safety.reference_speed,
                acceleration: self.safety.reference_acceleration,
                angular_speed: self.safety.reference_angular_speed_deg_s.to_radians(),
                angular_acceleration: self
                    .safety
                    .reference_angular_acceleration_deg_s2
                    .to_radians(),
            },
            stop: StopConfig {
                force_ramp_s: self.safety.force_ramp_time,
                retract_distance: self.safety.retract_distance,
                retract_speed: self.safety.retract_speed,
                drive_timeout_cycles: StopConfig::default().drive_timeout_cycles,
            },
            safety: self.safety_config(),
            enable_timeout_cycles: (self.safety.enable_timeout / dt).ceil().max(1.0) as u32,
            ik_failures_tolerated: self.safety.ik_failures_tolerated as u32,
            autostart: self.task.autostart,
            command_ramp_s: self.command_ramp_time(),
            guard: self.guard.engine(self.bus.sync_mode().loop_delay_samples()),
        };
        let config = EngineConfig {
            cycle,
            task: self.task.engine(self.force_axis()?)?,
            bus: self.bus_config(),
            clock: match self.cycle.clock {
                Clock::Realtime => ClockMode::RealTime,
                Clock::Virtual => ClockMode::Virtual,
            },
            rt: self.rt_options(),
            telemetry_capacity: self.telemetry_capacity(),
            command_capacity: 64,
            max_cycles: (self.cycle.duration > 0.0)
                .then(|| (self.cycle.duration * rate - 1e-9).ceil().max(1.0) as u64),
            bringup_frame_ns: 50_000,
            stats_every: (rate / 100.0).ceil().max(1.0) as u64,
        };
        config.validate().map_err(engine_error)?;
        Ok(config)
    }

    fn safety_config(&self) -> SafetyConfig {
        let s = &self.safety;
        let margin = s.joint_limit_margin_deg.to_radians();
        let stuck = s.stuck_samples(self.noise_free_sensor());
        SafetyConfig {
            max_lost_frames: s.max_lost_frames as u32,
            max_wkc_errors: s.max_wkc_errors as u32,
            force_limit: s.force_limit,
            sensor_range: s.sensor_range,
            stuck_samples: (stuck >= 2).then_some(stuck as u32),
            sensor_counter_timeout_cycles: (s.sensor_counter_timeout > 0.0).then(|| {
                (s.sensor_counter_timeout * self.cycle.rate())
                    .ceil()
                    .clamp(1.0, f64::from(u32::MAX)) as u32
            }),
            joint_lower: self.arm.lower_rad().map(|l| l + margin),
            joint_upper: self.arm.upper_rad().map(|u| u - margin),
            // The watchdog judges the supervisor's heartbeats on the wall clock; a virtual run
            // has no wall-clock period to judge them against.
            watchdog_ns: (self.cycle.clock == Clock::Realtime)
                .then(|| (s.watchdog_timeout * 1e9).round() as u64),
            source_max_age_ns: self
                .force_sensor
                .can()
                .then(|| ((self.force_sensor.max_age * 1e9).round() as u64).max(1)),
        }
    }

    /// Whether the F/T reading is noise-free: the emulated EtherCAT sensor with its noise off
    /// (a real sensor's reading always moves).
    pub fn noise_free_sensor(&self) -> bool {
        let s = &self.bus.emulator.sensor;
        self.bus.emulated()
            && !self.force_sensor.can()
            && s.force_noise == Some(0.0)
            && s.torque_noise.unwrap_or(0.0) == 0.0
    }

    fn bus_config(&self) -> BusConfig {
        let mut bus = BusConfig {
            sync: self.bus.sync_mode(),
            dc_shift: self.bus.dc_shift,
            // Checked to 1..=65535 by Bus::check; saturating keeps an unchecked value in range.
            sync_error_limit: u16::try_from(self.bus.sync_error_limit).unwrap_or(u16::MAX),
            ..BusConfig::default()
        };
        if self.bus.pdu_timeout > 0.0 {
            bus.timeouts = Some(Timeouts {
                pdu: Duration::from_secs_f64(self.bus.pdu_timeout),
                ..bus.raw_socket_timeouts()
            });
        }
        bus
    }

    fn rt_options(&self) -> Option<RtOptions> {
        let c = &self.cycle;
        let rt = RtOptions {
            fifo_priority: (c.fifo_priority > 0).then_some(c.fifo_priority as i32),
            cpus: (!c.cpus.is_empty()).then(|| c.cpus.iter().map(|&x| x as usize).collect()),
            lock_memory: c.lock_memory.then_some(PREFAULT_STACK),
            timer_slack_ns: (c.timer_slack_ns > 0).then_some(c.timer_slack_ns),
        };
        (rt != RtOptions::default()).then_some(rt)
    }

    /// The telemetry ring's capacity: the whole run on the virtual clock (nobody drains it at a
    /// pace), a fixed slack in real time.
    pub fn telemetry_capacity(&self) -> usize {
        match self.cycle.clock {
            Clock::Virtual => {
                let n = (self.longest_run_s() * self.cycle.rate()).ceil() as usize + 1024;
                n.min(MAX_CAPACITY)
            }
            Clock::Realtime => REALTIME_CAPACITY,
        }
    }

    /// ecat-sim's configuration of the emulated arm: `[bus.emulator]` with the run's clock and
    /// the arm's probe.
    ///
    /// # Errors
    /// What ecat-sim refuses, by the run's key (`bus.emulator.…`).
    pub fn emulator_config(&self) -> ConfigResult<ecat_sim::config::Config> {
        let mut sim = self.bus.emulator.clone();
        sim.clock = Some(match self.cycle.clock {
            Clock::Realtime => ecat_sim::config::ClockKind::Realtime,
            Clock::Virtual => ecat_sim::config::ClockKind::Virtual,
        });
        sim.world.tool = Some(self.arm.tool);
        sim.validate().map_err(|e| sim_error(&e))?;
        sim.world_model().map_err(|e| sim_error(&e))?;
        Ok(sim)
    }

    /// The engine's configuration and transport, with the emulator's end state and world
    /// wrench when the bus is emulated.
    ///
    /// # Errors
    /// As [`RunConfig::engine_config`] and [`RunConfig::emulator_config`].
    pub fn engine_parts(&self) -> ConfigResult<EngineParts> {
        let config = self.engine_config()?;
        if self.bus.emulated() {
            let (transport, rx, world) = crate::emulated::transport(self.emulator_config()?);
            Ok(EngineParts {
                config,
                transport,
                emulator_end: Some(rx),
                world: Some(world),
            })
        } else {
            Ok(EngineParts {
                config,
                transport: Transport::RawSocket {
                    interface: self.bus.interface.clone(),
                },
                emulator_end: None,
                world: None,
            })
        }
    }
}

/// ecat-sim's refusal, under the run's key: its keys are relative to `[bus.emulator]`, except
/// the probe, which is `arm.tool` in a run.
fn sim_error(e: &ecat_sim::config::ConfigError) -> ConfigError {
    let key = |k: &str| {
        if k == "world.tool" {
            "arm.tool".to_string()
        } else {
            format!("bus.emulator.{k}")
        }
    };
    match e {
        ecat_sim::config::ConfigError::Invalid {
            key: k,
            value,
            expected,
        } => ConfigError::new(key(k), value, *expected),
        ecat_sim::config::ConfigError::Model { key: k, message } => ConfigError::with_message(
            key(k),
            "",
            "what the emulated arm accepts",
            format!("{}: {message}", key(k)),
        ),
        other => ConfigError::new("bus.emulator", other, "a valid emulator configuration"),
    }
}
