//! A digest of whole runs on the emulated arm (virtual clock): every telemetry sample, bit for
//! bit, and the run report, for the paper's task and for runs that end in each kind of stop.
//!
//! A tool for refactors that must not change behaviour: run it before and after
//! (`cargo test -p iaac-engine --test telemetry_digest -- --ignored --nocapture`) and compare
//! the printed digests. The digests depend on the platform's libm, so they are printed, not
//! pinned.

mod common;

use common::{Scheduled, Sim, Wave, config, drain, tip0};
use ecat_sim::{AppFault, FaultEvent, FaultKind, FaultPlan, FtFault};
use iaac_engine::cycle::FilterConfig;
use iaac_engine::engine::{Engine, EngineConfig};
use iaac_engine::ring::TelemetrySample;
use iaac_engine::task::Task;

/// 64-bit FNV-1a.
struct Fnv(u64);

impl Fnv {
    fn new() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
    fn bytes(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.0 ^= u64::from(*b);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    fn u64(&mut self, v: u64) {
        self.bytes(&v.to_le_bytes());
    }
    fn f64s(&mut self, v: &[f64]) {
        v.iter().for_each(|x| self.u64(x.to_bits()));
    }
}

/// Every field of the sample but `busy_ns`, the wall time the cycle's work took.
fn hash_sample(h: &mut Fnv, s: &TelemetrySample) {
    h.u64(s.cycle);
    h.u64(s.time_ns);
    h.u64(s.wake_ns);
    h.u64(u64::from(s.missed));
    h.u64(u64::from(s.faults));
    h.f64s(&s.q);
    h.f64s(&s.q_cmd);
    h.f64s(&s.wrench_raw);
    h.f64s(&s.wrench_filtered);
    h.f64s(&s.fd);
    h.f64s(&s.ex);
    h.f64s(&s.xd);
    h.f64s(&s.xr);
    s.statuswords.iter().for_each(|w| h.u64(u64::from(*w)));
    h.u64(s.force_age_ns);
    h.u64(s.phase as u64);
}

/// The run's digest (samples, then the report's deterministic part), its sample count and how
/// it stopped.
fn digest(cfg: EngineConfig, sim: Sim) -> (u64, usize, String) {
    let (transport, _end) = sim.transport();
    let (report, mut tele) = Engine::start(cfg, transport).unwrap().join().unwrap();
    let samples = drain(&mut tele);
    let mut h = Fnv::new();
    samples.iter().for_each(|s| hash_sample(&mut h, s));
    // Debug prints floats exactly (shortest round trip); the statistics (wall time) are left out.
    let stop = report.stop.map_or("no stop".into(), |s| {
        format!("{:?}: {}", s.reaction, s.reason)
    });
    let report = format!(
        "{:?} {:?} {:?} {:?} {:?} {:?} {:?} {:?}",
        report.stop,
        report.disable,
        report.phases,
        report.contact_ns,
        report.bias,
        report.ik_failures,
        report.limits,
        report.telemetry_dropped,
    );
    h.bytes(report.as_bytes());
    (h.0, samples.len(), stop)
}

/// The curved surface of the paper's task (as in `arm_task`).
fn wave() -> Sim {
    let tip = tip0();
    Sim {
        surface: Box::new(Wave {
            z0: tip.z - 0.003,
            x0: tip.x - 0.05,
            a: 0.002,
            wavelength: 0.2,
        }),
        ..Sim::default()
    }
}

fn paper_task() -> Task {
    Task::paper_surface(5.0, 0.01, -0.1, 4.0).unwrap()
}

fn short_task() -> Task {
    Task::paper_surface(5.0, 0.01, -0.02, 1.0).unwrap()
}

fn app_fault(device: usize, fault: AppFault) -> Sim {
    Sim {
        faults: vec![Scheduled {
            device,
            at_ns: 1_500_000_000,
            fault,
        }],
        ..Sim::default()
    }
}

#[test]
#[ignore = "a tool: prints the digests to compare across a refactor"]
fn print_the_digests_of_the_reference_runs() {
    let mut fir = config(paper_task());
    fir.cycle.filter = FilterConfig::Fir {
        cutoff_hz: 60.0,
        taps: 15,
        window: iaac_core::filter::Window::Hamming,
    };
    let link_down = Sim {
        plan: Some(FaultPlan {
            events: vec![FaultEvent {
                at_ns: 1_500_000_000,
                duration_ns: 20_000_000,
                kind: FaultKind::LinkDown,
            }],
            ..FaultPlan::default()
        }),
        ..Sim::default()
    };
    let runs: [(&str, EngineConfig, Sim); 5] = [
        ("paper_task", config(paper_task()), wave()),
        ("paper_task_fir", fir, wave()),
        ("frames_lost", config(short_task()), link_down),
        (
            "sensor_nan",
            config(short_task()),
            app_fault(7, AppFault::Sensor(FtFault::NanLike)),
        ),
        (
            "drive_fault",
            config(short_task()),
            app_fault(3, AppFault::DriveFault { code: 0x1000 }),
        ),
    ];
    for (name, cfg, sim) in runs {
        let (d, n, stop) = digest(cfg, sim);
        println!("digest {name:<15} {d:016x} ({n} samples; {stop})");
    }
}
