//! One 30 s simulation at 1 kHz (30 000 samples) of the paper's section 4 scenario, with no
//! filter, a 31-tap FIR and a first-order low-pass; the six-axis loop for comparison.
//!
//! The law is a bench-local integral + first-order admittance (the IAAC law lives in
//! `admittance`, written in parallel): a handful of flops per sample, as IAAC's cascade is.
//!
//! The `sweep_section4` group runs a sweep's batch of the section 4 scenario with the IAAC
//! cascade (`sweep::run_batch`, points in lanes) and, as its baseline in the same run, the same
//! points one at a time through `sweep::run_point` (the one-point simulator); both give the same
//! metrics bit for bit. Throughput is in points (simulations).
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use iaac_core::environment::Contact;
use iaac_core::filter::{FirLowPass, Window};
use iaac_core::profile::Profile;
use iaac_core::sim::{
    FilterSpec, Scenario, Scenario6, Trace, Trace6, simulate_into, simulate6_into,
};
use iaac_core::sweep::{self, Point, Template};
use iaac_core::{AxisLaw, SixAxisLaw, Vector6};
use std::hint::black_box;

/// u = ∫ki·ef (trapezoidal), then b·ẋ = u + ef by backward Euler: ex += T/b · (ef + u).
struct PiAdmittance {
    t: f64,
    ki: f64,
    b: f64,
    integral: f64,
    last: f64,
    ex: f64,
}

impl AxisLaw for PiAdmittance {
    fn step(&mut self, ef: f64) -> f64 {
        self.integral += 0.5 * self.t * self.ki * (ef + self.last);
        self.last = ef;
        self.ex += self.t / self.b * (ef + self.integral);
        self.ex
    }
    fn reset(&mut self) {
        (self.integral, self.last, self.ex) = (0.0, 0.0, 0.0);
    }
}

struct PiAdmittance6([PiAdmittance; 6]);

impl SixAxisLaw for PiAdmittance6 {
    fn step(&mut self, ef: &Vector6) -> Vector6 {
        Vector6::from_fn(|i, _| self.0[i].step(ef[i]))
    }
    fn reset(&mut self) {
        self.0.iter_mut().for_each(AxisLaw::reset);
    }
}

fn law() -> PiAdmittance {
    PiAdmittance {
        t: 1e-3,
        ki: 20.0,
        b: 300.0,
        integral: 0.0,
        last: 0.0,
        ex: 0.0,
    }
}

/// The paper's Fig. 7: surface fixed for 10 s, then a ±10 mm sinusoid; the force loads by a
/// quintic to 10 N over the first 5 s; ±0.2 N noise.
fn paper(filter: FilterSpec) -> Scenario {
    let xe = Profile::piecewise([
        (0.0, Profile::constant(0.0).unwrap()),
        (10.0, Profile::sinusoid(0.0, 0.01, 0.2, 0.0).unwrap()),
    ])
    .unwrap();
    Scenario::builder()
        .dt(1e-3)
        .duration(30.0)
        .ke(27_000.0)
        .contact(Contact::Unilateral)
        .surface(xe)
        .desired_position(Profile::constant(0.0).unwrap())
        .desired_force(Profile::quintic(0.0, 5.0, 0.0, 10.0).unwrap())
        .noise(0.2, 1)
        .filter(filter)
        .build()
        .unwrap()
}

fn sim(c: &mut Criterion) {
    let mut g = c.benchmark_group("sim_30s_1khz");
    let fir = FirLowPass::design(30.0, 1000.0, 31, Window::Hamming).unwrap();
    for (name, spec) in [
        ("unfiltered", FilterSpec::None),
        ("fir31", FilterSpec::Fir(fir.clone())),
        ("first_order", FilterSpec::FirstOrder { cutoff_hz: 30.0 }),
    ] {
        let s = paper(spec);
        let mut l = law();
        let mut trace = Trace::default();
        g.bench_function(name, |b| {
            b.iter(|| {
                simulate_into(&mut l, black_box(&s), &mut trace);
                black_box(trace.f[29_999])
            })
        });
    }
    let s6 = Scenario6::builder()
        .duration(30.0)
        .desired_force(2, Profile::quintic(0.0, 5.0, 0.0, 10.0).unwrap())
        .noise(Vector6::repeat(0.2), 1)
        .filter(FilterSpec::Fir(fir))
        .build()
        .unwrap();
    let mut l6 = PiAdmittance6(core::array::from_fn(|_| law()));
    let mut trace6 = Trace6::default();
    g.bench_function("six_axis_fir31", |b| {
        b.iter(|| {
            simulate6_into(&mut l6, black_box(&s6), &mut trace6);
            black_box(trace6.f[6 * 29_999 + 2])
        })
    });
    g.finish();
}

/// 32 points of a gain sweep around the paper's gains (Fig. 7's environment, 0.2 N noise,
/// the first-order filter of `Template::section4`), each with its own seed.
fn sweep_points() -> Vec<Point> {
    (0..32)
        .map(|i| Point {
            m: 1.0,
            b: 200.0 + 25.0 * (i % 8) as f64,
            k: 0.0,
            ki: 10.0 + 5.0 * (i / 8) as f64,
            u_max: None,
            dt: 1e-3,
            ke: 27_000.0,
            noise: 0.2,
            surface_amplitude: 0.01,
            surface_frequency: 0.2,
            filter_cutoff_hz: 30.0,
            seed: i,
        })
        .collect()
}

fn sweep(c: &mut Criterion) {
    let t = Template::section4();
    let points = sweep_points();
    let mut g = c.benchmark_group("sweep_section4");
    g.throughput(Throughput::Elements(points.len() as u64));
    g.bench_function("run_batch_lanes", |b| {
        b.iter(|| black_box(sweep::run_batch(&t, black_box(&points))))
    });
    let mut trace = Trace::default();
    g.bench_function("run_point_each", |b| {
        b.iter(|| {
            for p in black_box(&points) {
                black_box(sweep::run_point(&t, p, None, &mut trace).unwrap());
            }
        })
    });
    g.finish();
}

criterion_group!(benches, sim, sweep);
criterion_main!(benches);
