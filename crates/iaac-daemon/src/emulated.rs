//! The emulated arm behind the engine's [`FrameLink`]: ecat-sim's bus of seven CiA 402 drives
//! and the F/T sensor, built from ecat-sim's own configuration ([`ecat_sim::config::Config`]:
//! the world at the configured pose, probe, surface and contact stiffness, the sensor's noise,
//! bias and seed, and the scheduled link and application faults). This module only maps the
//! run configuration's `emulator` section (and the arm's pose and tool) onto it, and names
//! ecat-sim's refusals by the run configuration's keys.
//!
//! Clocks: on [`Clock::Virtual`] the bus runs on ecat-sim's virtual clock, which the engine
//! advances by one period per cycle (and by the bring-up frame time per bring-up frame), so a
//! run is deterministic; on [`Clock::Realtime`] it runs on real time and each exchange brings
//! the emulator up to the real time elapsed.
//!
//! The emulated arm is the paper's SRS geometry (ecat-sim's `paper_arm`) with the configured
//! probe length; `arm.*` lengths other than the paper's change the engine's model only.

use std::sync::mpsc;

use ecat_sim::config::{
    ClockKind, Config as SimConfig, ConfigError, DrivesConfig, EventConfig, EventKind,
    FaultsConfig, SensorConfig as SimSensor, SurfaceConfig, WorldConfig,
};
use ecat_sim::{AlState, Bus, Observer, Outcome, SubDevice, VirtualClock};
use iaac_engine::bus::{FrameLink, Transport};
use iaac_engine::clock::monotonic_ns;
use iaac_engine::ring::{LatestReader, latest_slot};
use serde::{Deserialize, Serialize};

use crate::config::{ArmSpec, Clock};
use crate::error::{Error, Result, finite, invalid, non_negative, positive};
use iaac_core::profile::ProfileSpec;

/// The surface under the probe. Heights are relative to the probe tip at the initial pose;
/// `s` is the distance along `direction` from the tip's (x, y).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum SurfaceSpec {
    /// A plane `gap` m under the tip, with slopes.
    Flat {
        /// Distance under the tip, m.
        gap: f64,
        /// Slope along x.
        #[serde(default)]
        slope_x: f64,
        /// Slope along y.
        #[serde(default)]
        slope_y: f64,
    },
    /// The paper's curved (unknown) surface: a ridge `h(s) = −gap + amplitude cos(2π s /
    /// wavelength)` (crest under the tip, `gap − amplitude` below it).
    Curved {
        /// Mean depth under the tip, m.
        gap: f64,
        /// Half the peak-to-peak height, m (≥ 0).
        amplitude: f64,
        /// Wavelength, m (> 0).
        wavelength: f64,
        /// Horizontal direction of the ridge's variation.
        #[serde(default = "x_direction")]
        direction: [f64; 2],
    },
    /// `h(s) = profile(s)`: an iaac-core profile with its time axis read as distance (m over
    /// m; negative is below the tip).
    Profile {
        /// The profile (a bare number is a constant height).
        #[serde(deserialize_with = "iaac_core::profile::spec::number_or_spec")]
        profile: ProfileSpec,
        /// Horizontal direction along which `s` runs.
        #[serde(default = "x_direction")]
        direction: [f64; 2],
    },
}

fn x_direction() -> [f64; 2] {
    [1.0, 0.0]
}

/// One scheduled fault, in bus time (ecat-sim checks which keys each kind takes).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EventSpec {
    /// What happens.
    pub kind: EventKind,
    /// Start, s of bus time.
    pub at_s: f64,
    /// Duration, s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub duration_s: Option<f64>,
    /// Line position (0–6 drives, 7 the sensor).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub device: Option<usize>,
    /// drive_fault: the CiA 402 error code.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub code: Option<u16>,
    /// encoder_glitch: counts added.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub offset_counts: Option<i32>,
    /// ft_stuck: whether the sample counter stops too.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub counter_frozen: Option<bool>,
}

/// Link and application faults.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FaultSpec {
    /// Seed of the random link faults.
    pub seed: u64,
    /// Probability a frame is dropped (0 to 1).
    pub drop_rate: f64,
    /// Probability a frame is corrupted.
    pub corrupt_rate: f64,
    /// Probability a frame's working counter is wrong.
    pub wkc_error_rate: f64,
    /// Scheduled faults.
    pub event: Vec<EventSpec>,
}

/// The emulated arm's world and sensor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EmulatorConfig {
    /// The surface.
    pub surface: SurfaceSpec,
    /// Contact stiffness, N/m (> 0; the paper's ke).
    pub ke: f64,
    /// Uniform noise half-width on the force channels, N (≥ 0).
    pub force_noise: f64,
    /// Uniform noise half-width on the torque channels, N·m (≥ 0).
    pub torque_noise: f64,
    /// The sensor's own offset before tare (fx … tz).
    pub bias: [f64; 6],
    /// Seed of the sensor noise.
    pub seed: u64,
    /// The drives' encoder counts per revolution of the joint output (2^10 to 2^28; the
    /// engine reads it from 0x608F).
    pub encoder_counts_per_rev: u32,
    /// Faults.
    pub faults: FaultSpec,
}

impl Default for EmulatorConfig {
    /// The paper's curved surface (crest 1 mm under the tip, ±2 mm, 200 mm wavelength),
    /// 27 kN/m, ±0.2 N noise, seed 1, no faults.
    fn default() -> Self {
        Self {
            surface: SurfaceSpec::Curved {
                gap: 0.003,
                amplitude: 0.002,
                wavelength: 0.2,
                direction: x_direction(),
            },
            ke: 27_000.0,
            force_noise: 0.2,
            torque_noise: 0.02,
            bias: [0.0; 6],
            seed: 1,
            encoder_counts_per_rev: ecat_sim::COUNTS_PER_REV,
            faults: FaultSpec::default(),
        }
    }
}

/// What the emulator looked like when the engine let go of the link.
#[derive(Debug, Clone, PartialEq)]
pub struct EmulatedEnd {
    /// AL state of each device, line order.
    pub al: Vec<AlState>,
    /// Frames the bus processed.
    pub frames: u64,
    /// Final joint positions of the world, rad.
    pub q: [f64; 7],
    /// Bus time at the end, ns.
    pub time_ns: u64,
}

/// The reading end of the emulated world's contact wrench: the noise-free wrench the F/T
/// sensor feels (sensor frame, N and N·m), stamped on `CLOCK_MONOTONIC` when the emulator
/// stepped. A CAN sensor emulator publishes it as its measurement.
pub type WorldReader = LatestReader<[f64; 6]>;

/// A world slot: the observer that publishes into it from the bus (install it with
/// [`Bus::observe`]) and its reading end.
pub fn world_slot() -> (Observer, WorldReader) {
    let (mut w, r) = latest_slot::<[f64; 6]>();
    // Wait-free: the world computes the wrench lazily and caches it (the sensor reads the same
    // value), the slot write is one atomic swap.
    let observer = move |world: &mut ecat_sim::World| {
        let wrench: [f64; 6] = world.sensor_wrench().into();
        w.publish(monotonic_ns(), wrench);
    };
    (Box::new(observer), r)
}

/// The emulated bus behind the engine's [`FrameLink`].
pub struct EmulatedLink {
    bus: Option<Bus>,
    /// The virtual clock's handle (`None` on real time).
    clock: Option<VirtualClock>,
    end: Option<mpsc::Sender<EmulatedEnd>>,
}

impl EmulatedLink {
    /// The bus (for inspection); `None` if it could not be built.
    pub fn bus(&self) -> Option<&Bus> {
        self.bus.as_ref()
    }

    /// The emulator's state now.
    pub fn end_state(&self) -> EmulatedEnd {
        match &self.bus {
            Some(bus) => EmulatedEnd {
                al: bus.devices().iter().map(SubDevice::al_state).collect(),
                frames: bus.frames(),
                q: *bus.world().joints(),
                time_ns: bus.now_ns(),
            },
            None => EmulatedEnd {
                al: Vec::new(),
                frames: 0,
                q: [0.0; 7],
                time_ns: 0,
            },
        }
    }
}

impl FrameLink for EmulatedLink {
    fn exchange(&mut self, frame: &mut [u8]) -> bool {
        // No bus (its construction failed after validation, which validation rules out): every
        // frame is lost and the engine's bring-up reports the bus missing.
        self.bus
            .as_mut()
            .is_some_and(|b| b.process(frame) == Outcome::Reply)
    }

    fn advance(&mut self, ns: u64) {
        // Virtual: one period (or one bring-up frame) of bus time. Real time: the clock has
        // moved by itself; the tick brings every device's dynamics up to it.
        if let Some(c) = &self.clock {
            c.advance(ns);
        }
        if let Some(b) = &mut self.bus {
            b.tick();
        }
    }
}

impl Drop for EmulatedLink {
    fn drop(&mut self) {
        if let Some(tx) = self.end.take() {
            let _ = tx.send(self.end_state());
        }
    }
}

/// ecat-sim's key → the run configuration's key.
fn run_key(sim_key: &str) -> String {
    for (from, to) in [
        ("world.pose_deg", "arm.initial_deg"),
        ("world.tool_length_m", "arm.tool"),
        ("world.surface", "emulator.surface"),
        ("world.", "emulator."),
        ("sensor.", "emulator."),
        ("drives.", "emulator."),
        ("faults.", "emulator.faults."),
    ] {
        if let Some(rest) = sim_key.strip_prefix(from) {
            return format!("{to}{rest}");
        }
    }
    format!("emulator.{sim_key}")
}

fn sim_error(e: ConfigError) -> Error {
    match e {
        ConfigError::Invalid {
            key,
            value,
            expected,
        } => Error::Invalid {
            key: run_key(&key),
            value,
            allowed: expected.to_owned(),
        },
        ConfigError::Model { key, message } => Error::Invalid {
            key: run_key(&key),
            value: message,
            allowed: "what the emulator accepts".to_owned(),
        },
        other => invalid("emulator", other, "a valid emulator configuration"),
    }
}

impl EmulatorConfig {
    /// ecat-sim's configuration of this emulator: the arm line (seven drives and the sensor)
    /// at `arm`'s initial pose with its probe, on `clock`.
    ///
    /// # Errors
    /// A refused value, by the run configuration's key.
    pub fn sim_config(&self, arm: &ArmSpec, clock: Clock) -> Result<SimConfig> {
        let surface = match &self.surface {
            SurfaceSpec::Flat {
                gap,
                slope_x,
                slope_y,
            } => SurfaceConfig::Plane {
                height_m: -finite("emulator.surface.gap", *gap)?,
                slope_x: *slope_x,
                slope_y: *slope_y,
            },
            SurfaceSpec::Curved {
                gap,
                amplitude,
                wavelength,
                direction,
            } => {
                let gap = finite("emulator.surface.gap", *gap)?;
                let a = non_negative("emulator.surface.amplitude", *amplitude)?;
                let l = positive("emulator.surface.wavelength", *wavelength)?;
                // cos = sin(· + π/2): the crest at s = 0, under the tip.
                SurfaceConfig::Profile {
                    profile: ProfileSpec::Sinusoid {
                        offset: -gap,
                        amplitude: a,
                        frequency_hz: 1.0 / l,
                        phase_rad: core::f64::consts::FRAC_PI_2,
                    },
                    origin_m: None,
                    direction: *direction,
                }
            }
            SurfaceSpec::Profile { profile, direction } => SurfaceConfig::Profile {
                profile: profile.clone(),
                origin_m: None,
                direction: *direction,
            },
        };
        let config = SimConfig {
            clock: match clock {
                Clock::Virtual => ClockKind::Virtual,
                Clock::Realtime => ClockKind::Real,
            },
            world: WorldConfig {
                pose_deg: arm.initial_deg,
                tool_length_m: arm.tool,
                ke: self.ke,
                surface,
            },
            sensor: SimSensor {
                force_noise: Some(self.force_noise),
                torque_noise: Some(self.torque_noise),
                bias: Some(self.bias),
                seed: Some(self.seed),
                ..SimSensor::default()
            },
            drives: DrivesConfig {
                encoder_counts_per_rev: Some(self.encoder_counts_per_rev),
            },
            faults: FaultsConfig {
                seed: self.faults.seed,
                drop_rate: self.faults.drop_rate,
                corrupt_rate: self.faults.corrupt_rate,
                wkc_error_rate: self.faults.wkc_error_rate,
                event: self
                    .faults
                    .event
                    .iter()
                    .map(|e| EventConfig {
                        kind: e.kind,
                        at_s: e.at_s,
                        duration_s: e.duration_s,
                        device: e.device,
                        code: e.code,
                        offset_counts: e.offset_counts,
                        counter_frozen: e.counter_frozen,
                    })
                    .collect(),
            },
            ..SimConfig::default()
        };
        config.validate().map_err(sim_error)?;
        // The world is built once here so a surface or stiffness the models refuse is named
        // before the engine starts.
        config.world_model().map_err(sim_error)?;
        Ok(config)
    }

    /// Builds the emulated bus (on a virtual clock, returned, or on real time).
    ///
    /// # Errors
    /// A refused value, by the run configuration's key.
    pub fn build_bus(&self, arm: &ArmSpec, clock: Clock) -> Result<(Bus, Option<VirtualClock>)> {
        self.sim_config(arm, clock)?.build_bus().map_err(sim_error)
    }

    /// The engine's in-process transport on this emulator (the bus is built on the cycle
    /// thread), the receiver of its end state and the reading end of its world's contact
    /// wrench. Everything is validated here, before the engine starts.
    ///
    /// # Errors
    /// A refused value, by the run configuration's key.
    pub fn transport(
        &self,
        arm: &ArmSpec,
        clock: Clock,
    ) -> Result<(Transport, mpsc::Receiver<EmulatedEnd>, WorldReader)> {
        let config = self.sim_config(arm, clock)?;
        let (tx, rx) = mpsc::channel();
        let (observer, world_reader) = world_slot();
        let make = move || -> Box<dyn FrameLink> {
            let (bus, clock) = match config.build_bus() {
                Ok((mut b, c)) => {
                    b.observe(observer);
                    (Some(b), c)
                }
                Err(_) => (None, None),
            };
            Box::new(EmulatedLink {
                bus,
                clock,
                end: Some(tx),
            })
        };
        Ok((Transport::InProcess(Box::new(make)), rx, world_reader))
    }
}
