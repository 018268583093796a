//! The emulated arm behind the engine's [`FrameLink`]: ecat-sim's bus of seven CiA 402 drives
//! and the F/T sensor, the world at the configured pose with the configured tool, surface,
//! contact stiffness and sensor, and application faults scheduled in bus time.
//!
//! Clocks: on [`Clock::Virtual`] the bus runs on ecat-sim's [`VirtualClock`], which the engine
//! advances by one period per cycle (and by the bring-up frame time per bring-up frame), so a
//! run is deterministic; on [`Clock::Realtime`] it runs on ecat-sim's [`RealClock`] and each
//! exchange advances it by the real time elapsed.
//!
//! ecat-sim's own TOML configuration does not describe the arm on `main` yet (branch `ecat` is
//! adding it), so the emulator's parameters live in [`EmulatorConfig`] here.

use std::sync::mpsc;

use ecat_sim::bus::{Bus, Outcome};
use ecat_sim::clock::{Clock as SimClock, RealClock, VirtualClock};
use ecat_sim::device::{AlState, Application};
use ecat_sim::devices::{AppFault, ArmDevice, arm_devices};
use ecat_sim::esc::EscConfig;
use ecat_sim::fault::{FaultEvent, FaultKind, FaultPlan};
use ecat_sim::ft_sensor::{FtFault, FtParams};
use ecat_sim::subdevice::SubDevice;
use ecat_sim::world::{ArmModel, Plane, ProfileSurface, Scene, SurfaceModel, World};
use iaac_core::kinematics::SrsArm;
use iaac_core::profile::Profile;
use iaac_engine::bus::{FrameLink, Transport};
use serde::{Deserialize, Serialize};

use crate::config::{Clock, ProfileSpec};
use crate::error::{Result, finite, invalid, non_negative, positive};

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
    /// `h(s) = −gap + profile(s)`: an iaac-core profile with its time axis read as distance.
    Profile {
        /// Depth under the tip where the profile is 0, m.
        gap: f64,
        /// The profile, m over m.
        profile: ProfileSpec,
        /// Horizontal direction along which `s` runs.
        #[serde(default = "x_direction")]
        direction: [f64; 2],
    },
}

fn x_direction() -> [f64; 2] {
    [1.0, 0.0]
}

/// A link fault in bus time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum LinkEvent {
    /// No frame passes.
    LinkDown {
        /// Start, s of bus time.
        at_s: f64,
        /// Duration, s.
        duration_s: f64,
    },
    /// Every frame gets a wrong working counter.
    WkcError {
        /// Start, s.
        at_s: f64,
        /// Duration, s.
        duration_s: f64,
    },
    /// A device (line position) loses power.
    PowerLoss {
        /// Line position (0–6 drives, 7 sensor).
        device: usize,
        /// Start, s.
        at_s: f64,
        /// Duration, s.
        duration_s: f64,
    },
}

/// An application fault.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum AppFaultSpec {
    /// A drive faults (CiA 402 error code; 0 → generic).
    DriveFault {
        /// Error code (0x603F).
        #[serde(default)]
        code: u16,
    },
    /// A drive's encoder reads `offset` counts off for `duration_ms`.
    EncoderGlitch {
        /// Counts added.
        offset: i32,
        /// How long, ms.
        duration_ms: u64,
    },
    /// The sensor's readings freeze.
    SensorStuck {
        /// Whether its sample counter stops too.
        #[serde(default)]
        counter_frozen: bool,
    },
    /// The sensor reads the NaN-like pattern.
    SensorNan,
    /// The sensor saturates.
    SensorSaturated,
    /// The sensor reports overload.
    SensorOverRange,
    /// The sensor heals.
    SensorHealthy,
}

impl AppFaultSpec {
    fn fault(self) -> AppFault {
        match self {
            Self::DriveFault { code } => AppFault::DriveFault { code },
            Self::EncoderGlitch {
                offset,
                duration_ms,
            } => AppFault::EncoderGlitch {
                offset,
                duration_ns: duration_ms.saturating_mul(1_000_000),
            },
            Self::SensorStuck { counter_frozen } => {
                AppFault::Sensor(FtFault::Stuck { counter_frozen })
            }
            Self::SensorNan => AppFault::Sensor(FtFault::NanLike),
            Self::SensorSaturated => AppFault::Sensor(FtFault::Saturated),
            Self::SensorOverRange => AppFault::Sensor(FtFault::OverRange),
            Self::SensorHealthy => AppFault::Sensor(FtFault::None),
        }
    }

    const fn for_sensor(self) -> bool {
        !matches!(self, Self::DriveFault { .. } | Self::EncoderGlitch { .. })
    }
}

/// An application fault at a bus time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScheduledFault {
    /// Line position (0–6 drives, 7 sensor).
    pub device: usize,
    /// Bus time, s.
    pub at_s: f64,
    /// The fault.
    pub fault: AppFaultSpec,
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
    /// Scheduled link faults.
    pub events: Vec<LinkEvent>,
    /// Scheduled application faults.
    pub app: Vec<ScheduledFault>,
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
            faults: FaultSpec::default(),
        }
    }
}

/// A surface moved down by a constant.
#[derive(Debug)]
struct Shifted<S> {
    inner: S,
    dz: f64,
}

impl<S: SurfaceModel> SurfaceModel for Shifted<S> {
    fn height(&self, x: f64, y: f64) -> f64 {
        self.inner.height(x, y) + self.dz
    }
    fn gradient(&self, x: f64, y: f64) -> (f64, f64) {
        self.inner.gradient(x, y)
    }
}

/// An arm device that injects its scheduled faults when bus time reaches them.
struct Faulty {
    inner: ArmDevice,
    /// (bus time ns, fault), sorted by time.
    pending: Vec<(u64, AppFault)>,
    next: usize,
}

impl Application for Faulty {
    fn process_data_len(&self) -> (usize, usize) {
        self.inner.process_data_len()
    }
    fn mailbox_write(&mut self, message: &[u8], world: &mut World) {
        self.inner.mailbox_write(message, world)
    }
    fn next_mailbox_reply(&self) -> Option<&[u8]> {
        self.inner.next_mailbox_reply()
    }
    fn mailbox_reply_taken(&mut self) {
        self.inner.mailbox_reply_taken()
    }
    fn request_state(&mut self, from: AlState, to: AlState) -> Result<(), u16> {
        self.inner.request_state(from, to)
    }
    fn write_outputs(&mut self, outputs: &[u8], state: AlState, world: &mut World) {
        self.inner.write_outputs(outputs, state, world)
    }
    fn read_inputs(&mut self, inputs: &mut [u8], world: &World) {
        self.inner.read_inputs(inputs, world)
    }
    fn watchdog_expired(&mut self, world: &mut World) {
        self.inner.watchdog_expired(world)
    }
    fn advance(&mut self, now_ns: u64, world: &mut World) {
        // An index, not a removal: nothing moves or frees per cycle.
        while let Some(&(at, fault)) = self.pending.get(self.next) {
            if at > now_ns {
                break;
            }
            self.inner.inject(fault);
            self.next += 1;
        }
        self.inner.advance(now_ns, world)
    }
    fn power_on(&mut self) {
        self.inner.power_on()
    }
    fn inject_fault(&mut self, fault: AppFault) -> bool {
        self.inner.inject(fault)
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

/// The emulated bus behind the engine's [`FrameLink`].
pub struct EmulatedLink {
    bus: Bus,
    /// The virtual clock's handle (`None` on real time).
    clock: Option<VirtualClock>,
    end: Option<mpsc::Sender<EmulatedEnd>>,
}

impl EmulatedLink {
    /// The bus (for inspection).
    pub fn bus(&self) -> &Bus {
        &self.bus
    }

    /// The emulator's state now.
    pub fn end_state(&self) -> EmulatedEnd {
        EmulatedEnd {
            al: self.bus.devices().iter().map(SubDevice::al_state).collect(),
            frames: self.bus.frames(),
            q: *self.bus.world().joints(),
            time_ns: self.bus.now_ns(),
        }
    }
}

impl FrameLink for EmulatedLink {
    fn exchange(&mut self, frame: &mut [u8]) -> bool {
        self.bus.process(frame) == Outcome::Reply
    }

    fn advance(&mut self, ns: u64) {
        // Virtual: one period (or one bring-up frame) of bus time. Real time: the clock has
        // moved by itself; the tick brings every device's dynamics up to it.
        if let Some(c) = &self.clock {
            c.advance(ns);
        }
        self.bus.tick();
    }
}

impl Drop for EmulatedLink {
    fn drop(&mut self) {
        if let Some(tx) = self.end.take() {
            let _ = tx.send(self.end_state());
        }
    }
}

fn seconds_ns(key: &str, s: f64) -> Result<u64> {
    Ok((non_negative(key, s)? * 1e9).round() as u64)
}

fn direction(key: &str, d: [f64; 2]) -> Result<(f64, f64)> {
    finite(&format!("{key}[0]"), d[0])?;
    finite(&format!("{key}[1]"), d[1])?;
    if d[0] == 0.0 && d[1] == 0.0 {
        return Err(invalid(key, "[0, 0]", "a non-zero horizontal direction"));
    }
    Ok((d[0], d[1]))
}

impl EmulatorConfig {
    /// The surface model for a probe tip at `tip` (base frame) at the initial pose.
    ///
    /// # Errors
    /// A refused value, named under `key` (`emulator`).
    pub fn surface_model(&self, key: &str, tip: [f64; 3]) -> Result<Box<dyn SurfaceModel>> {
        let k = |s: &str| format!("{key}.surface.{s}");
        let bad = |e: ecat_sim::app_error::AppError| {
            invalid(format!("{key}.surface"), e, "a valid surface")
        };
        Ok(match &self.surface {
            SurfaceSpec::Flat {
                gap,
                slope_x,
                slope_y,
            } => {
                let gap = finite(&k("gap"), *gap)?;
                let sx = finite(&k("slope_x"), *slope_x)?;
                let sy = finite(&k("slope_y"), *slope_y)?;
                // Through (tip.x, tip.y, tip.z − gap).
                let z0 = tip[2] - gap - sx * tip[0] - sy * tip[1];
                Box::new(Plane::new(z0, sx, sy).map_err(bad)?)
            }
            SurfaceSpec::Curved {
                gap,
                amplitude,
                wavelength,
                direction: d,
            } => {
                let gap = finite(&k("gap"), *gap)?;
                let a = non_negative(&k("amplitude"), *amplitude)?;
                let l = positive(&k("wavelength"), *wavelength)?;
                let d = direction(&k("direction"), *d)?;
                // cos = sin(· + π/2): the crest at s = 0, under the tip.
                let profile = Profile::sinusoid(0.0, a, 1.0 / l, core::f64::consts::FRAC_PI_2)
                    .map_err(|e| invalid(k("wavelength"), e, "a valid ridge"))?;
                Box::new(Shifted {
                    inner: ProfileSurface::new(profile, (tip[0], tip[1]), d).map_err(bad)?,
                    dz: tip[2] - gap,
                })
            }
            SurfaceSpec::Profile {
                gap,
                profile,
                direction: d,
            } => {
                let gap = finite(&k("gap"), *gap)?;
                let d = direction(&k("direction"), *d)?;
                let p = profile.build(&k("profile"))?;
                Box::new(Shifted {
                    inner: ProfileSurface::new(p, (tip[0], tip[1]), d).map_err(bad)?,
                    dz: tip[2] - gap,
                })
            }
        })
    }

    /// The sensor's parameters.
    ///
    /// # Errors
    /// A refused value, named under `key`.
    pub fn ft_params(&self, key: &str, period_ns: Option<u64>) -> Result<FtParams> {
        let mut ft = FtParams {
            force_noise: non_negative(&format!("{key}.force_noise"), self.force_noise)?,
            torque_noise: non_negative(&format!("{key}.torque_noise"), self.torque_noise)?,
            seed: self.seed,
            ..FtParams::default()
        };
        for i in 0..6 {
            ft.bias[i] = finite(&format!("{key}.bias[{i}]"), self.bias[i])?;
        }
        if let Some(p) = period_ns {
            ft.sample_period_ns = p;
        }
        ft.validate()
            .map_err(|e| invalid(key, e, "valid sensor parameters"))?;
        Ok(ft)
    }

    fn fault_plan(&self, key: &str) -> Result<Option<FaultPlan>> {
        let f = &self.faults;
        let rate = |name: &str, v: f64| -> Result<f64> {
            let k = format!("{key}.faults.{name}");
            if (0.0..=1.0).contains(&v) {
                Ok(v)
            } else {
                Err(invalid(k, v, "a probability from 0 to 1"))
            }
        };
        let drop_rate = rate("drop_rate", f.drop_rate)?;
        let corrupt_rate = rate("corrupt_rate", f.corrupt_rate)?;
        let wkc_error_rate = rate("wkc_error_rate", f.wkc_error_rate)?;
        let mut events = Vec::with_capacity(f.events.len());
        for (i, e) in f.events.iter().enumerate() {
            let k = |s: &str| format!("{key}.faults.events[{i}].{s}");
            let (at_s, duration_s, kind) = match *e {
                LinkEvent::LinkDown { at_s, duration_s } => (at_s, duration_s, FaultKind::LinkDown),
                LinkEvent::WkcError { at_s, duration_s } => (at_s, duration_s, FaultKind::WkcError),
                LinkEvent::PowerLoss {
                    device,
                    at_s,
                    duration_s,
                } => {
                    if device > 7 {
                        return Err(invalid(k("device"), device, "0 to 7 (line position)"));
                    }
                    (at_s, duration_s, FaultKind::PowerLoss { device })
                }
            };
            events.push(FaultEvent {
                at_ns: seconds_ns(&k("at_s"), at_s)?,
                duration_ns: seconds_ns(&k("duration_s"), duration_s)?,
                kind,
            });
        }
        let any =
            drop_rate > 0.0 || corrupt_rate > 0.0 || wkc_error_rate > 0.0 || !events.is_empty();
        Ok(any.then_some(FaultPlan {
            seed: f.seed,
            drop_rate,
            corrupt_rate,
            wkc_error_rate,
            events,
        }))
    }

    fn app_faults(&self, key: &str) -> Result<[Vec<(u64, AppFault)>; 8]> {
        let mut per: [Vec<(u64, AppFault)>; 8] = Default::default();
        for (i, s) in self.faults.app.iter().enumerate() {
            let k = |n: &str| format!("{key}.faults.app[{i}].{n}");
            if s.device > 7 {
                return Err(invalid(
                    k("device"),
                    s.device,
                    "0 to 7 (0-6 drives, 7 the sensor)",
                ));
            }
            if s.fault.for_sensor() != (s.device == 7) {
                return Err(invalid(
                    k("fault"),
                    format!("{:?}", s.fault),
                    "a drive fault on devices 0-6, a sensor fault on device 7",
                ));
            }
            per[s.device].push((seconds_ns(&k("at_s"), s.at_s)?, s.fault.fault()));
        }
        for v in &mut per {
            v.sort_by_key(|p| p.0);
        }
        Ok(per)
    }

    /// Builds the emulated bus: the arm `arm` at `q0` (rad), this world and sensor, the
    /// scheduled faults; on a virtual clock (returned) or on real time.
    ///
    /// # Errors
    /// A refused value, named under `key`.
    pub fn build_bus(
        &self,
        key: &str,
        arm: SrsArm,
        q0: [f64; 7],
        clock: Clock,
    ) -> Result<(Bus, Option<VirtualClock>)> {
        Ok(self.parts(key, arm, q0)?.assemble(clock))
    }

    /// Everything the bus is made of, validated.
    fn parts(&self, key: &str, arm: SrsArm, q0: [f64; 7]) -> Result<Parts> {
        let ke = positive(&format!("{key}.ke"), self.ke)?;
        let tip = ArmModel::tcp(&arm, &q0).translation.vector;
        let surface = self.surface_model(key, [tip.x, tip.y, tip.z])?;
        let ft = self.ft_params(key, None)?;
        let plan = self.fault_plan(key)?;
        let faults = self.app_faults(key)?;
        let scene = Scene::new(Box::new(arm), surface, ke)
            .map_err(|e| invalid(format!("{key}.ke"), e, "a finite number > 0"))?;
        let devices = arm_devices(q0, ft)
            .map_err(|e| invalid(key, e, "valid sensor parameters"))?
            .into_iter()
            .zip(faults)
            .collect();
        Ok(Parts {
            world: World::new(scene, q0),
            devices,
            plan,
        })
    }

    /// The engine's in-process transport on this emulator (the bus is assembled on the cycle
    /// thread), and the receiver of its end state. Everything is validated here, before the
    /// engine starts.
    ///
    /// # Errors
    /// A refused value, named under `key`.
    pub fn transport(
        &self,
        arm: SrsArm,
        q0: [f64; 7],
        clock: Clock,
        key: &str,
    ) -> Result<(Transport, mpsc::Receiver<EmulatedEnd>)> {
        let parts = self.parts(key, arm, q0)?;
        let (tx, rx) = mpsc::channel();
        let make = move || -> Box<dyn FrameLink> {
            let (bus, vclock) = parts.assemble(clock);
            Box::new(EmulatedLink {
                bus,
                clock: vclock,
                end: Some(tx),
            })
        };
        Ok((Transport::InProcess(Box::new(make)), rx))
    }
}

/// The validated pieces of the emulated bus.
struct Parts {
    world: World,
    /// Line order: the seven drives, then the sensor, each with its scheduled faults.
    devices: Vec<(ArmDevice, Vec<(u64, AppFault)>)>,
    plan: Option<FaultPlan>,
}

impl Parts {
    fn assemble(self, clock: Clock) -> (Bus, Option<VirtualClock>) {
        let subs: Vec<SubDevice> = self
            .devices
            .into_iter()
            .map(|(d, pending)| {
                SubDevice::new(
                    EscConfig::new(d.sii()),
                    Box::new(Faulty {
                        inner: d,
                        pending,
                        next: 0,
                    }),
                )
            })
            .collect();
        let (sim_clock, handle): (Box<dyn SimClock>, _) = match clock {
            Clock::Virtual => {
                let c = VirtualClock::new();
                (Box::new(c.clone()), Some(c))
            }
            Clock::Realtime => (Box::new(RealClock::new()), None),
        };
        let mut bus = Bus::new(subs, self.world, sim_clock);
        if let Some(plan) = self.plan {
            bus = bus.with_faults(plan);
        }
        (bus, handle)
    }
}
