//! Composition of the engine with the emulated arm for the tests: ecat-sim's bus behind the
//! engine's `FrameLink`, on ecat-sim's virtual clock, with application faults scheduled in bus
//! time. (The engine itself never depends on ecat-sim; only its tests do.)

// Each test binary compiles this module and uses only part of it.
#![allow(dead_code)]

use std::sync::mpsc;

use ecat_sim::{
    AlState, AppFault, Application, ArmDevice, Bus, Clock, FaultPlan, FtParams, Outcome, Plane,
    Scene, SubDevice, SurfaceModel, SyncSetup, VirtualClock, World, arm_devices,
    arm_devices_with_encoder, arm_esc_config, paper_arm,
};
use iaac_core::admittance::{AxisParams, Realization};
use iaac_core::kinematics::{JointLimits, PAPER_POSE_DEG, SrsArm, SrsGeometry};
use iaac_engine::bringup::BusConfig;
use iaac_engine::bus::{FrameLink, Transport};
use iaac_engine::cycle::{
    CycleConfig, FilterConfig, ForceSource, GuardConfig, SensorConfig, StopConfig,
};
use iaac_engine::engine::{ClockMode, EngineConfig};
use iaac_engine::limiter::ReferenceLimits;
use iaac_engine::safety::SafetyConfig;
use iaac_engine::task::Task;
use nalgebra::{Isometry3, Translation3, UnitQuaternion};

/// Tool length of the probe, m.
pub const TOOL: f64 = 0.05;
/// Contact stiffness of the surface, N/m (the paper's ke).
pub const KE: f64 = 27_000.0;

/// The paper's joint pose, rad.
pub fn q0() -> [f64; 7] {
    PAPER_POSE_DEG.map(f64::to_radians)
}

/// The engine's model of the arm: the same geometry and probe as the emulated one.
pub fn arm() -> SrsArm {
    let g = SrsGeometry::default()
        .with_tool(Isometry3::from_parts(
            Translation3::new(0.0, 0.0, TOOL),
            UnitQuaternion::identity(),
        ))
        .unwrap();
    SrsArm::new(g, JointLimits::default())
}

/// Tool tip at the paper pose (base frame).
pub fn tip0() -> nalgebra::Vector3<f64> {
    let q = iaac_core::kinematics::Joints::from_column_slice(&q0());
    arm().forward(&q).translation.vector
}

/// A sinusoidal ridge along x: h = z0 + a sin(2π (x − x0) / wavelength).
#[derive(Debug, Clone, Copy)]
pub struct Wave {
    pub z0: f64,
    pub x0: f64,
    pub a: f64,
    pub wavelength: f64,
}

impl SurfaceModel for Wave {
    fn height(&self, x: f64, _y: f64) -> f64 {
        self.z0 + self.a * (std::f64::consts::TAU * (x - self.x0) / self.wavelength).sin()
    }
    fn gradient(&self, x: f64, _y: f64) -> (f64, f64) {
        let k = std::f64::consts::TAU / self.wavelength;
        (self.a * k * (k * (x - self.x0)).cos(), 0.0)
    }
}

/// An application fault to inject at a bus time.
#[derive(Debug, Clone, Copy)]
pub struct Scheduled {
    /// Line position of the device (0–6 drives, 7 sensor).
    pub device: usize,
    /// Bus time, ns.
    pub at_ns: u64,
    /// The fault.
    pub fault: AppFault,
}

/// An arm device that injects its scheduled faults when bus time reaches them.
struct Faulty {
    inner: ArmDevice,
    pending: Vec<(u64, AppFault)>,
    /// Injected as the first mailbox request arrives, before it is served: the emergency is
    /// queued ahead of the reply, where a MainDevice reads it in place of the reply.
    at_first_request: Option<AppFault>,
}

impl Application for Faulty {
    fn process_data_len(&self) -> (usize, usize) {
        self.inner.process_data_len()
    }
    fn mailbox_write(&mut self, message: &[u8], world: &mut World) {
        if let Some(fault) = self.at_first_request.take() {
            self.inner.inject(fault);
        }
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
        while let Some(&(at, fault)) = self.pending.first() {
            if at > now_ns {
                break;
            }
            self.inner.inject(fault);
            self.pending.remove(0);
        }
        self.inner.advance(now_ns, world)
    }
    fn power_on(&mut self) {
        self.inner.power_on()
    }
    fn check_sync(&mut self, setup: &SyncSetup) -> Result<(), u16> {
        self.inner.check_sync(setup)
    }
    fn sync0(
        &mut self,
        bus_ns: u64,
        count: u64,
        cycle_ns: u64,
        world: &mut World,
    ) -> Result<(), u16> {
        self.inner.sync0(bus_ns, count, cycle_ns, world)
    }
}

/// What the emulator looked like when the engine let go of the link.
#[derive(Debug, Clone)]
pub struct SimEnd {
    /// AL state of each device.
    pub al: Vec<AlState>,
    /// Frames the bus processed.
    pub frames: u64,
    /// Final joint positions of the world, rad.
    pub q: [f64; 7],
}

/// Points of bus time (the emulator's clock, ns) at which the cycle thread waits for the test:
/// the link says it reached one and goes on when the test lets it, so what the test sends the
/// engine meanwhile reaches the cycle at a known cycle — deterministic on the virtual clock.
pub struct Rendezvous {
    times: Vec<u64>,
    reached: mpsc::Sender<u64>,
    resume: mpsc::Receiver<()>,
}

/// The test's end of a [`Rendezvous`].
pub struct RendezvousHandle {
    reached: mpsc::Receiver<u64>,
    resume: mpsc::Sender<()>,
}

impl RendezvousHandle {
    /// Waits until the cycle thread is held at the next point: its bus time, or `None` when the
    /// run ended first.
    pub fn wait(&self) -> Option<u64> {
        self.reached.recv().ok()
    }

    /// Lets the held cycle thread go on.
    pub fn resume(&self) {
        let _ = self.resume.send(());
    }
}

/// A rendezvous at `times` (ns of bus time, increasing) and the test's handle on it.
pub fn rendezvous(mut times: Vec<u64>) -> (Rendezvous, RendezvousHandle) {
    times.sort_unstable();
    let (reached_tx, reached_rx) = mpsc::channel();
    let (resume_tx, resume_rx) = mpsc::channel();
    (
        Rendezvous {
            times,
            reached: reached_tx,
            resume: resume_rx,
        },
        RendezvousHandle {
            reached: reached_rx,
            resume: resume_tx,
        },
    )
}

/// The emulated bus behind the engine's link trait.
pub struct SimLink {
    bus: Bus,
    clock: VirtualClock,
    end: mpsc::Sender<SimEnd>,
    rendezvous: Option<Rendezvous>,
}

impl FrameLink for SimLink {
    fn exchange(&mut self, frame: &mut [u8]) -> bool {
        self.bus.process(frame) == Outcome::Reply
    }
    fn advance(&mut self, ns: u64) {
        self.clock.advance(ns);
        self.bus.tick();
        if let Some(r) = &mut self.rendezvous {
            let now = self.clock.now_ns();
            while r.times.first().is_some_and(|t| *t <= now) {
                r.times.remove(0);
                if r.reached.send(now).is_err() || r.resume.recv().is_err() {
                    r.times.clear();
                }
            }
        }
    }
}

impl Drop for SimLink {
    fn drop(&mut self) {
        let _ = self.end.send(SimEnd {
            al: self.bus.devices().iter().map(SubDevice::al_state).collect(),
            frames: self.bus.frames(),
            q: *self.bus.world().joints(),
        });
    }
}

/// The scene and faults of a test run.
pub struct Sim {
    /// The surface (default: a level plane 3 mm under the tip).
    pub surface: Box<dyn SurfaceModel>,
    /// The sensor.
    pub ft: FtParams,
    /// Link faults.
    pub plan: Option<FaultPlan>,
    /// Application faults.
    pub faults: Vec<Scheduled>,
    /// Application faults injected as a device's first mailbox request arrives (device, fault).
    pub at_first_request: Vec<(usize, AppFault)>,
    /// Drop the sensor from the line (a wrong bus).
    pub without_sensor: bool,
    /// Put the sensor first (a wrong order).
    pub sensor_first: bool,
    /// Points where the cycle thread waits for the test ([`rendezvous`]).
    pub rendezvous: Option<Rendezvous>,
    /// The contact stiffness, N/m.
    pub ke: f64,
    /// Where the tip's base-frame x is below the first value, the stiffness is the second.
    pub stiffness_step: Option<(f64, f64)>,
    /// Encoder counts per joint-output turn (`None`: the drives' default).
    pub counts_per_rev: Option<u32>,
}

impl Default for Sim {
    fn default() -> Self {
        Self {
            surface: Box::new(Plane::level(tip0().z - 0.003).unwrap()),
            ft: FtParams::default(),
            plan: None,
            faults: Vec::new(),
            at_first_request: Vec::new(),
            without_sensor: false,
            sensor_first: false,
            rendezvous: None,
            ke: KE,
            stiffness_step: None,
            counts_per_rev: None,
        }
    }
}

impl Sim {
    /// The transport (building the emulator on the cycle thread) and the receiver of its end
    /// state.
    pub fn transport(self) -> (Transport, mpsc::Receiver<SimEnd>) {
        let (tx, rx) = mpsc::channel();
        let make = move || -> Box<dyn FrameLink> {
            let q0 = q0();
            let mut scene =
                Scene::new(Box::new(paper_arm(TOOL).unwrap()), self.surface, self.ke).unwrap();
            if let Some((x, ke)) = self.stiffness_step {
                scene = scene.with_stiffness_below_x(x, ke).unwrap();
            }
            let world = World::new(scene, q0);
            let devices = match self.counts_per_rev {
                Some(c) => arm_devices_with_encoder(q0, self.ft, c),
                None => arm_devices(q0, self.ft),
            };
            let mut devices: Vec<(usize, ArmDevice)> =
                devices.unwrap().into_iter().enumerate().collect();
            if self.without_sensor {
                devices.pop();
            }
            if self.sensor_first {
                let s = devices.pop().unwrap();
                devices.insert(0, s);
            }
            let subs: Vec<SubDevice> = devices
                .into_iter()
                .map(|(position, d)| {
                    let mut pending: Vec<(u64, AppFault)> = self
                        .faults
                        .iter()
                        .filter(|f| f.device == position)
                        .map(|f| (f.at_ns, f.fault))
                        .collect();
                    pending.sort_by_key(|p| p.0);
                    SubDevice::new(
                        arm_esc_config(d.sii(), position as u64),
                        Box::new(Faulty {
                            inner: d,
                            pending,
                            at_first_request: self
                                .at_first_request
                                .iter()
                                .find(|f| f.0 == position)
                                .map(|f| f.1),
                        }),
                    )
                })
                .collect();
            let clock = VirtualClock::new();
            let mut bus = Bus::new(subs, world, Box::new(clock.clone()));
            if let Some(plan) = self.plan {
                bus = bus.with_faults(plan);
            }
            Box::new(SimLink {
                bus,
                clock,
                end: tx,
                rendezvous: self.rendezvous,
            })
        };
        (Transport::InProcess(Box::new(make)), rx)
    }
}

/// The paper's section 5 gains on z: m = 1, b = 300, k = 0, ki = 5, u_max 20 N.
pub fn paper_gains() -> AxisParams {
    AxisParams::new(1.0, 300.0, 0.0, 5.0)
        .unwrap()
        .with_u_max(20.0)
        .unwrap()
}

/// Safety limits for the tests.
pub fn safety() -> SafetyConfig {
    let limits = JointLimits::default();
    SafetyConfig {
        max_lost_frames: 3,
        max_wkc_errors: 3,
        force_limit: [40.0, 40.0, 40.0, 5.0, 5.0, 5.0],
        sensor_range: [500.0, 500.0, 500.0, 50.0, 50.0, 50.0],
        stuck_samples: Some(50),
        sensor_counter_timeout_cycles: Some(20),
        joint_lower: (*limits.lower()).into(),
        joint_upper: (*limits.upper()).into(),
        watchdog_ns: None,
        source_max_age_ns: None,
    }
}

/// The engine configuration of the tests: 1 kHz, virtual clock, IAAC on z.
pub fn config(task: Task) -> EngineConfig {
    let mut axes = [None; 6];
    axes[2] = Some(paper_gains());
    EngineConfig {
        cycle: CycleConfig {
            period_ns: 1_000_000,
            arm: arm(),
            axes,
            realization: Realization::Cascade,
            filter: FilterConfig::FirstOrder { cutoff_hz: 30.0 },
            sensor: SensorConfig::default(),
            force_source: ForceSource::EtherCat,
            joint_speed_limit: [1.0; 7],
            reference: ReferenceLimits::default(),
            stop: StopConfig::default(),
            safety: safety(),
            enable_timeout_cycles: 2000,
            ik_failures_tolerated: 10,
            autostart: true,
            command_ramp_s: 0.5,
            guard: GuardConfig::off(),
        },
        task,
        bus: BusConfig::default(),
        clock: ClockMode::Virtual,
        rt: None,
        telemetry_capacity: 1 << 15,
        command_capacity: 64,
        max_cycles: Some(20_000),
        bringup_frame_ns: 50_000,
        stats_every: 100,
    }
}

/// Every sample left in the ring.
pub fn drain(
    rx: &mut iaac_engine::ring::TelemetryConsumer,
) -> Vec<iaac_engine::ring::TelemetrySample> {
    let mut v = Vec::new();
    while let Some(s) = rx.pop() {
        v.push(s);
    }
    v
}
