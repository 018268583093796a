//! Each stage's times over the run, and the whole cycle's work, in histograms whose bins are a
//! thousandth of the period: the percentiles are known to 0.1 % of the period (50 ns at 20 kHz,
//! 1 µs at 1 kHz), the unit in which a stage's share of the period is read; count, min, mean
//! and max are exact.

use super::{STAGES, Stage, StageLaps};
use crate::histogram::{HISTOGRAM_BINS, Histogram};

/// The statistics of one timed piece of the cycle (a stage, or the whole work), ns.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C)]
pub struct TimingSnapshot {
    /// Cycles recorded.
    pub count: u64,
    /// The shortest, ns (exact).
    pub min_ns: u64,
    /// The mean, ns (exact).
    pub mean_ns: f64,
    /// The median, ns (the bin's upper edge: see [`Histogram::quantile_ns`]).
    pub p50_ns: u64,
    /// The 99th percentile, ns.
    pub p99_ns: u64,
    /// The 99.9th percentile, ns.
    pub p999_ns: u64,
    /// The longest, ns (exact).
    pub max_ns: u64,
}

impl TimingSnapshot {
    fn of(h: &Histogram) -> Self {
        let [p50, p99, p999] = h
            .quantiles_ns([0.5, 0.99, 0.999])
            .map(Option::unwrap_or_default);
        Self {
            count: h.count(),
            min_ns: h.min_ns(),
            mean_ns: h.mean_ns(),
            p50_ns: p50,
            p99_ns: p99,
            p999_ns: p999,
            max_ns: h.max_ns(),
        }
    }
}

/// A point-in-time summary of [`StageStats`], `Copy`, inside the engine's statistics.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C)]
pub struct StageSnapshot {
    /// The width of the histograms' bins, ns: the percentiles' resolution.
    pub bin_ns: u64,
    /// Each stage, in [`Stage::ALL`]'s order.
    pub stages: [TimingSnapshot; STAGES],
    /// The whole cycle's work, wake-up to encoded outputs (the telemetry's `busy_ns`).
    pub work: TimingSnapshot,
    /// The work without the exchange: what the cycle computes, the wait for the bus left out
    /// (on a network card the exchange is mostly the line's turnaround).
    pub compute: TimingSnapshot,
}

impl StageSnapshot {
    /// The statistics of `stage`.
    pub const fn stage(&self, stage: Stage) -> &TimingSnapshot {
        &self.stages[stage as usize]
    }
}

/// Each stage's times, and the work's, over a run of cycles. O(1) per cycle, no allocation.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StageStats {
    stages: [Histogram; STAGES],
    work: Histogram,
    compute: Histogram,
}

impl StageStats {
    /// Empty statistics for a cycle of `period_ns`: bins of a thousandth of it, so the
    /// histograms cover one period (longer times fall in the overflow bin, their maximum
    /// exact).
    pub fn new(period_ns: u64) -> Self {
        let bin_ns = period_ns.div_ceil(HISTOGRAM_BINS as u64);
        Self {
            stages: core::array::from_fn(|_| Histogram::new(bin_ns)),
            work: Histogram::new(bin_ns),
            compute: Histogram::new(bin_ns),
        }
    }

    /// Records one cycle: each stage's time in `laps` (0 for a stage it did not enter) and the
    /// work to its last boundary.
    #[inline]
    pub fn record(&mut self, laps: &StageLaps) {
        self.record_ns(laps.stages_ns(), laps.work_ns());
    }

    /// Records one cycle of `stage_ns` per stage ([`Stage::ALL`]'s order) and `work_ns` in
    /// all.
    #[inline]
    pub fn record_ns(&mut self, stage_ns: &[u64; STAGES], work_ns: u64) {
        for (h, &ns) in self.stages.iter_mut().zip(stage_ns) {
            h.record(ns);
        }
        self.work.record(work_ns);
        self.compute
            .record(work_ns.saturating_sub(stage_ns[Stage::Exchange as usize]));
    }

    /// The histogram of `stage`.
    pub const fn stage(&self, stage: Stage) -> &Histogram {
        &self.stages[stage as usize]
    }

    /// The histogram of the whole work.
    pub const fn work(&self) -> &Histogram {
        &self.work
    }

    /// The summary, percentiles included; allocates nothing.
    pub fn snapshot(&self) -> StageSnapshot {
        StageSnapshot {
            bin_ns: self.work.bin_ns(),
            stages: core::array::from_fn(|i| TimingSnapshot::of(&self.stages[i])),
            work: TimingSnapshot::of(&self.work),
            compute: TimingSnapshot::of(&self.compute),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bins_are_a_thousandth_of_the_period() {
        for (period_ns, bin_ns) in [
            (50_000, 50),
            (125_000, 125),
            (1_000_000, 1_000),
            (333_333, 334),
        ] {
            let s = StageStats::new(period_ns);
            assert_eq!(s.snapshot().bin_ns, bin_ns, "{period_ns}");
            assert!(Stage::ALL.iter().all(|&st| s.stage(st).bin_ns() == bin_ns));
        }
    }

    #[test]
    fn no_cycles_report_zeros() {
        let snap = StageStats::new(50_000).snapshot();
        let zero = TimingSnapshot::default();
        assert_eq!((snap.stages, snap.work), ([zero; STAGES], zero));
    }

    #[test]
    fn each_stage_has_its_own_count_min_mean_percentiles_and_max() {
        // 20 kHz: 50 ns bins. The law runs 1000 cycles of 25 ns, 75 ns, ... (one per bin);
        // the filter takes 1 µs each cycle; the others did not run (0).
        let mut s = StageStats::new(50_000);
        for i in 0..1000u64 {
            let mut ns = [0; STAGES];
            ns[Stage::Law as usize] = i * 50 + 25;
            ns[Stage::Filter as usize] = 1_000;
            s.record_ns(&ns, 2_000 + i * 50 + 25);
        }
        let snap = s.snapshot();
        let law = snap.stage(Stage::Law);
        assert_eq!((law.count, law.min_ns, law.max_ns), (1000, 25, 49_975));
        assert_eq!(law.mean_ns, 25.0 + 50.0 * 999.0 / 2.0);
        // Nearest rank, upper bin edges: the 500th sample is in bin 499, edge 25 µs.
        assert_eq!(
            (law.p50_ns, law.p99_ns, law.p999_ns),
            (25_000, 49_500, 49_950)
        );
        let filter = snap.stage(Stage::Filter);
        assert_eq!(
            (filter.min_ns, filter.mean_ns, filter.max_ns),
            (1_000, 1_000.0, 1_000)
        );
        // 1 µs is a bin's lower edge: the percentiles say its upper one, 1.05 µs, capped at
        // the exact maximum.
        assert_eq!((filter.p50_ns, filter.p999_ns), (1_000, 1_000));
        let idle = snap.stage(Stage::Exchange);
        assert_eq!((idle.count, idle.max_ns, idle.p999_ns), (1000, 0, 0));
        assert!(snap.stages.iter().all(|t| t.count == 1000));
        assert_eq!((snap.work.min_ns, snap.work.max_ns), (2_025, 51_975));
    }

    #[test]
    fn the_compute_time_is_the_work_without_the_exchange() {
        let mut s = StageStats::new(1_000_000);
        for i in 0..100u64 {
            let mut ns = [0; STAGES];
            ns[Stage::Exchange as usize] = 30_000 + i * 1_000;
            ns[Stage::Law as usize] = 2_000;
            s.record_ns(&ns, ns[Stage::Exchange as usize] + 5_000 + i * 10);
        }
        let c = s.snapshot().compute;
        assert_eq!((c.count, c.min_ns, c.max_ns), (100, 5_000, 5_990));
    }

    #[test]
    fn a_stage_longer_than_the_period_is_kept_exactly_as_the_maximum() {
        let mut s = StageStats::new(50_000);
        let mut ns = [120; STAGES];
        for _ in 0..999 {
            s.record_ns(&ns, 1_000);
        }
        ns[Stage::Exchange as usize] = 180_000; // a reply 3.6 periods late
        s.record_ns(&ns, 181_000);
        let ex = s.snapshot().stages[Stage::Exchange as usize];
        // 120 ns lies in the bin [100, 150): its percentiles say the upper edge; the one
        // cycle beyond the period is the exact maximum, above the 99.9th percentile.
        assert_eq!(
            (ex.p50_ns, ex.p99_ns, ex.p999_ns, ex.max_ns),
            (150, 150, 150, 180_000)
        );
        assert_eq!(s.stage(Stage::Exchange).overflow(), 1);
        assert_eq!(s.work().quantile_ns(1.0), Some(181_000));
    }
}
