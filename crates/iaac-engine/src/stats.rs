//! Cycle statistics, kept by the cycle without allocation: count, period min/mean/max, a
//! fixed-bin wake-up jitter histogram with percentiles, overruns, the longest stall of the cycle
//! thread, lost frames, late replies and working-counter errors, and a `Copy` [`StatsSnapshot`]
//! for the supervisor.
//!
//! A frame without a reply by its cycle's deadline is counted when it happens; if its reply
//! shows up later (a network link tells, [`crate::bus::FrameLink::take_late_replies`]) it is a
//! late reply, not a lost frame: [`StatsSnapshot::lost_frames`] counts the frames whose reply
//! never came (so far), [`StatsSnapshot::late_replies`] the others.
//!
//! The time each stage of the cycle's work took is kept beside them ([`crate::stage`]).
//!
//! Recording a cycle is O(1) (a handful of integer updates). Percentiles walk the histograms
//! (at most ≈ 1000 additions each, [`crate::histogram`]): take [`CycleStats::snapshot`] at the
//! publishing rate (say every 10 ms), not necessarily every cycle.

use crate::clock::Tick;
use crate::histogram::Histogram;
use crate::stage::{StageLaps, StageSnapshot, StageStats};

/// Width of one jitter bin, ns (1 µs).
pub const JITTER_BIN_NS: u64 = 1_000;
/// Statistics of a run of cycles.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CycleStats {
    nominal_period_ns: u64,
    cycles: u64,
    last_wake_ns: Option<u64>,
    period_min_ns: u64,
    period_max_ns: u64,
    period_sum_ns: u64,
    periods: u64,
    jitter: Histogram,
    missed_deadlines: u64,
    overrun_events: u64,
    stall_max_ns: u64,
    unanswered: u64,
    late_replies: u64,
    late_max_ns: u64,
    wkc_errors: u64,
    dc_offset_max_ns: u64,
    frames_after_sync0: u64,
    stages: StageStats,
}

/// A point-in-time summary of [`CycleStats`], small and `Copy`, for the supervisor.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C)]
pub struct StatsSnapshot {
    /// The configured period, ns.
    pub nominal_period_ns: u64,
    /// Cycles run.
    pub cycles: u64,
    /// Shortest wake-to-wake interval, ns (0 before two cycles).
    pub period_min_ns: u64,
    /// Mean wake-to-wake interval, ns (0 before two cycles).
    pub period_mean_ns: f64,
    /// Longest wake-to-wake interval, ns (0 before two cycles).
    pub period_max_ns: u64,
    /// Median wake-up jitter, ns (bin upper edge; see [`Histogram::quantile_ns`]).
    pub jitter_p50_ns: u64,
    /// 99th percentile of the jitter, ns.
    pub jitter_p99_ns: u64,
    /// 99.9th percentile of the jitter, ns.
    pub jitter_p999_ns: u64,
    /// Largest jitter, ns (exact).
    pub jitter_max_ns: u64,
    /// Jitter samples at 1 ms or more.
    pub jitter_overflow: u64,
    /// Deadlines missed (skipped by the overrun policy), in total.
    pub missed_deadlines: u64,
    /// Cycles that found their deadline already passed (each may have missed several).
    pub overrun_events: u64,
    /// Longest time the cycle thread stood still beyond one period (wake-to-wake interval less
    /// the period), ns: a host stall.
    pub stall_max_ns: u64,
    /// Frames whose reply never came (so far: a reply seen later makes it a late one).
    pub lost_frames: u64,
    /// Replies that came after their cycle's reply deadline and were discarded: the frame was
    /// not lost, the cycle ran without fresh data all the same.
    pub late_replies: u64,
    /// The longest a late reply came after its deadline, ns.
    pub late_max_ns: u64,
    /// Frames that came back with a wrong working counter.
    pub wkc_errors: u64,
    /// DC mode: the largest deviation of a frame from its place after SYNC0 once the lock
    /// settled, ns ([`crate::dc::DcLock`]); 0 in free run.
    pub dc_offset_max_ns: u64,
    /// DC mode: frames that reached the drives after the SYNC0 edge they were meant for (the
    /// drives ran that edge on the previous data) — apart from late wake-ups, which skip a
    /// deadline and are counted in `missed_deadlines`.
    pub frames_after_sync0: u64,
    /// Each stage of the cycle's work, and the whole work: count, min, mean, percentiles, max.
    pub stages: StageSnapshot,
}

impl CycleStats {
    /// Empty statistics for a clock of `nominal_period_ns`.
    pub fn new(nominal_period_ns: u64) -> Self {
        Self {
            nominal_period_ns,
            cycles: 0,
            last_wake_ns: None,
            period_min_ns: u64::MAX,
            period_max_ns: 0,
            period_sum_ns: 0,
            periods: 0,
            jitter: Histogram::new(JITTER_BIN_NS),
            missed_deadlines: 0,
            overrun_events: 0,
            stall_max_ns: 0,
            unanswered: 0,
            late_replies: 0,
            late_max_ns: 0,
            wkc_errors: 0,
            dc_offset_max_ns: 0,
            frames_after_sync0: 0,
            stages: StageStats::new(nominal_period_ns),
        }
    }

    /// Records one cycle's tick: its period (from the previous wake), jitter and overruns. O(1).
    #[inline]
    pub fn record(&mut self, tick: &Tick) {
        self.cycles += 1;
        if let Some(last) = self.last_wake_ns {
            let period = tick.wake_ns.saturating_sub(last);
            self.period_min_ns = self.period_min_ns.min(period);
            self.period_max_ns = self.period_max_ns.max(period);
            self.period_sum_ns = self.period_sum_ns.saturating_add(period);
            self.periods += 1;
            self.stall_max_ns = self
                .stall_max_ns
                .max(period.saturating_sub(self.nominal_period_ns));
        }
        self.last_wake_ns = Some(tick.wake_ns);
        self.jitter.record(tick.jitter_ns());
        if tick.missed > 0 {
            self.missed_deadlines += tick.missed;
            self.overrun_events += 1;
        }
    }

    /// Counts a frame that did not come back by its cycle's reply deadline.
    #[inline]
    pub fn record_lost_frame(&mut self) {
        self.unanswered += 1;
    }

    /// Counts `count` replies that came late, the latest of them `max_after_ns` after its
    /// deadline.
    #[inline]
    pub fn record_late_replies(&mut self, count: u32, max_after_ns: u64) {
        self.late_replies += u64::from(count);
        self.late_max_ns = self.late_max_ns.max(max_after_ns);
    }

    /// The DC lock's statistics so far (its largest deviation, its frames after SYNC0).
    #[inline]
    pub fn record_dc(&mut self, offset_max_ns: u64, frames_after_sync0: u64) {
        self.dc_offset_max_ns = offset_max_ns;
        self.frames_after_sync0 = frames_after_sync0;
    }

    /// Records the time of each stage of this cycle's work, and the work's ([`crate::stage`]).
    #[inline]
    pub fn record_stages(&mut self, laps: &StageLaps) {
        self.stages.record(laps);
    }

    /// Counts a frame whose working counter was not the expected one.
    #[inline]
    pub fn record_wkc_error(&mut self) {
        self.wkc_errors += 1;
    }

    /// Cycles recorded.
    pub const fn cycles(&self) -> u64 {
        self.cycles
    }

    /// The stages' statistics.
    pub const fn stages(&self) -> &StageStats {
        &self.stages
    }

    /// The jitter histogram.
    pub const fn jitter(&self) -> &Histogram {
        &self.jitter
    }

    /// Starts over (for example after the bring-up, so warm-up cycles do not count).
    pub fn reset(&mut self) {
        *self = Self::new(self.nominal_period_ns);
    }

    /// The summary, percentiles included. O(bins); allocates nothing.
    pub fn snapshot(&self) -> StatsSnapshot {
        let (min, mean, max) = if self.periods == 0 {
            (0, 0.0, 0)
        } else {
            (
                self.period_min_ns,
                self.period_sum_ns as f64 / self.periods as f64,
                self.period_max_ns,
            )
        };
        let [p50, p99, p999] = self
            .jitter
            .quantiles_ns([0.5, 0.99, 0.999])
            .map(Option::unwrap_or_default);
        StatsSnapshot {
            nominal_period_ns: self.nominal_period_ns,
            cycles: self.cycles,
            period_min_ns: min,
            period_mean_ns: mean,
            period_max_ns: max,
            jitter_p50_ns: p50,
            jitter_p99_ns: p99,
            jitter_p999_ns: p999,
            jitter_max_ns: self.jitter.max_ns(),
            jitter_overflow: self.jitter.overflow(),
            missed_deadlines: self.missed_deadlines,
            overrun_events: self.overrun_events,
            stall_max_ns: self.stall_max_ns,
            lost_frames: self.unanswered.saturating_sub(self.late_replies),
            late_replies: self.late_replies,
            late_max_ns: self.late_max_ns,
            wkc_errors: self.wkc_errors,
            dc_offset_max_ns: self.dc_offset_max_ns,
            frames_after_sync0: self.frames_after_sync0,
            stages: self.stages.snapshot(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::clock::{CycleClock, Period, VirtualClock};

    fn tick(cycle: u64, period: u64, jitter: u64, missed: u64) -> Tick {
        Tick {
            cycle,
            deadline_ns: cycle * period,
            wake_ns: cycle * period + jitter,
            missed,
        }
    }

    #[test]
    fn empty_stats_report_zeros() {
        let s = CycleStats::new(1_000_000).snapshot();
        assert_eq!(
            s,
            StatsSnapshot {
                nominal_period_ns: 1_000_000,
                stages: StageStats::new(1_000_000).snapshot(),
                ..Default::default()
            }
        );
        assert_eq!(s.stages.bin_ns, 1_000);
        assert_eq!(Histogram::new(JITTER_BIN_NS).quantile_ns(0.5), None);
    }

    #[test]
    fn periods_jitter_and_overruns_are_counted() {
        let mut s = CycleStats::new(1_000_000);
        s.record(&tick(1, 1_000_000, 5_000, 0));
        s.record(&tick(2, 1_000_000, 2_000, 0)); // period 997 µs
        s.record(&tick(5, 1_000_000, 1_500_000, 2)); // 2 missed; period 4.498 ms; jitter 1.5 ms
        s.record_lost_frame();
        s.record_lost_frame();
        s.record_lost_frame();
        s.record_late_replies(2, 2_300_000); // two of the three replies came, late
        s.record_wkc_error();
        s.record_wkc_error();
        let snap = s.snapshot();
        assert_eq!(snap.cycles, 3);
        assert_eq!(snap.period_min_ns, 997_000);
        assert_eq!(snap.period_max_ns, 4_498_000);
        assert_eq!(snap.period_mean_ns, (997_000.0 + 4_498_000.0) / 2.0);
        assert_eq!((snap.missed_deadlines, snap.overrun_events), (2, 1));
        assert_eq!((snap.lost_frames, snap.wkc_errors), (1, 2));
        assert_eq!((snap.late_replies, snap.late_max_ns), (2, 2_300_000));
        // The 4.498 ms between the second and third wakes: 3.498 ms beyond the period.
        assert_eq!(snap.stall_max_ns, 3_498_000);
        assert_eq!(snap.jitter_max_ns, 1_500_000);
        assert_eq!(snap.jitter_overflow, 1);
        // Nearest rank over {2 µs, 5 µs, 1.5 ms}: median in the [5, 6) µs bin.
        assert_eq!(snap.jitter_p50_ns, 6_000);
        assert_eq!(snap.jitter_p99_ns, 1_500_000);
        s.reset();
        assert_eq!(s.snapshot().cycles, 0);
    }

    #[test]
    fn virtual_clock_run_has_exact_periods_and_zero_jitter() {
        let p = Period::from_hz(8000.0).unwrap();
        let mut c = VirtualClock::new(p);
        let mut s = CycleStats::new(p.as_nanos());
        for _ in 0..1000 {
            s.record(&c.wait());
        }
        let snap = s.snapshot();
        assert_eq!((snap.period_min_ns, snap.period_max_ns), (125_000, 125_000));
        assert_eq!(snap.period_mean_ns, 125_000.0);
        assert_eq!(
            (
                snap.jitter_p999_ns,
                snap.jitter_max_ns,
                snap.missed_deadlines
            ),
            (0, 0, 0)
        );
    }
}
