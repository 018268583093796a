//! The timing's own cost as the stage statistics see it: an empty stage (two boundaries with
//! nothing between them) timed over many cycles, at the bins of a 20 kHz cycle (50 ns), and
//! its statistics printed — what each stage's numbers carry of the clock itself.
//!
//! ```text
//! cargo run -p iaac-engine --release --example stage_cost -- [--cycles N]
//! ```

use iaac_engine::clock::monotonic_ns;
use iaac_engine::stage::{Stage, StageLaps, StageStats};

fn main() {
    let mut cycles = 1_000_000u64;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match (a.as_str(), args.next().map(|v| v.parse::<u64>())) {
            ("--cycles", Some(Ok(n))) if n > 0 => cycles = n,
            _ => {
                eprintln!("stage_cost: `{a}` not understood; allowed: --cycles N (N ≥ 1)");
                std::process::exit(2);
            }
        }
    }
    let mut stats = StageStats::new(50_000);
    let mut laps = StageLaps::new();
    for _ in 0..cycles {
        laps.start(monotonic_ns());
        laps.mark();
        laps.lap(Stage::Law);
        stats.record(&laps);
    }
    let s = stats.snapshot();
    let t = s.stage(Stage::Law);
    println!(
        "empty stage over {} cycles (bins {} ns): min {} ns, mean {:.1} ns, p50 {} ns, \
         p99 {} ns, p99.9 {} ns, max {} ns",
        t.count, s.bin_ns, t.min_ns, t.mean_ns, t.p50_ns, t.p99_ns, t.p999_ns, t.max_ns
    );
}
