//! Measures the real-time clock: wakes at a fixed rate for a while, with the optional real-time
//! setup, and prints the cycle statistics (period, jitter percentiles, missed deadlines).
//!
//! ```text
//! cargo run -p iaac-engine --release --example jitter -- --rate 8000 --seconds 10 \
//!     [--fifo 80] [--cpu 1] [--mlock] [--slack NS]
//! ```

use iaac_engine::clock::{CycleClock, MonotonicClock, Period};
use iaac_engine::rt::{self, RtOptions};
use iaac_engine::stats::CycleStats;

fn main() {
    if let Err(e) = run() {
        eprintln!("jitter: {e}");
        std::process::exit(2);
    }
}

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let mut rate = 1000.0;
    let mut seconds = 5.0;
    let mut options = RtOptions::default();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut value = || args.next().ok_or_else(|| format!("{a} needs a value"));
        match a.as_str() {
            "--rate" => rate = value()?.parse()?,
            "--seconds" => seconds = value()?.parse()?,
            "--fifo" => options.fifo_priority = Some(value()?.parse()?),
            "--cpu" => options.cpus = Some(vec![value()?.parse()?]),
            "--mlock" => options.lock_memory = Some(256 * 1024),
            "--slack" => options.timer_slack_ns = Some(value()?.parse()?),
            other => return Err(format!("unknown argument {other}").into()),
        }
    }
    let period = Period::from_hz(rate)?;
    let cycles = (seconds * period.rate_hz()).round() as u64;
    rt::apply(&options)?;
    let mut clock = MonotonicClock::new(period)?;
    let mut stats = CycleStats::new(period.as_nanos());
    for _ in 0..cycles {
        stats.record(&clock.wait());
    }
    let s = stats.snapshot();
    let us = |ns: u64| ns as f64 / 1e3;
    println!(
        "rate {:.0} Hz, {} cycles, policy {:?}, cpus {:?}",
        period.rate_hz(),
        s.cycles,
        rt::current_policy()?,
        rt::affinity()?
    );
    println!(
        "period min/mean/max {:.1}/{:.1}/{:.1} µs",
        us(s.period_min_ns),
        s.period_mean_ns / 1e3,
        us(s.period_max_ns)
    );
    println!(
        "jitter p50 {:.0} µs, p99 {:.0} µs, p99.9 {:.0} µs, max {:.1} µs ({} ≥ 1 ms)",
        us(s.jitter_p50_ns),
        us(s.jitter_p99_ns),
        us(s.jitter_p999_ns),
        us(s.jitter_max_ns),
        s.jitter_overflow
    );
    println!(
        "overruns: {} events, {} deadlines missed",
        s.overrun_events, s.missed_deadlines
    );
    Ok(())
}
