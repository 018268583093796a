//! One cycle's time per stage, measured on `CLOCK_MONOTONIC` as the cycle goes.

use super::{STAGES, Stage};
use crate::clock::monotonic_ns;

/// One cycle's time in each [`Stage`], ns, from the boundaries the cycle marks.
///
/// [`StageLaps::start`] at the wake-up; then [`StageLaps::lap`] at the end of each stage adds
/// the time since the previous boundary to that stage, and [`StageLaps::mark`] before work that
/// belongs to no stage sets a boundary without adding it anywhere. A stage entered twice in a
/// cycle (the safety checks before and the gain guard after the mode's step) adds up. Each lap
/// or mark is one clock read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StageLaps {
    stage_ns: [u64; STAGES],
    start_ns: u64,
    last_ns: u64,
}

impl StageLaps {
    /// Laps started now.
    pub fn new() -> Self {
        let mut laps = Self::default();
        laps.start(monotonic_ns());
        laps
    }

    /// A new cycle's laps from `now_ns` (`CLOCK_MONOTONIC`, the wake-up's reading): every
    /// stage back to 0.
    #[inline]
    pub fn start(&mut self, now_ns: u64) {
        self.stage_ns = [0; STAGES];
        self.start_ns = now_ns;
        self.last_ns = now_ns;
    }

    /// A boundary: the time since the last one belongs to no stage.
    #[inline]
    pub fn mark(&mut self) {
        self.last_ns = monotonic_ns();
    }

    /// The end of `stage`: the time since the last boundary is added to it.
    #[inline]
    pub fn lap(&mut self, stage: Stage) {
        let now = monotonic_ns();
        self.stage_ns[stage as usize] += now.saturating_sub(self.last_ns);
        self.last_ns = now;
    }

    /// The time in `stage` this cycle, ns.
    pub const fn stage_ns(&self, stage: Stage) -> u64 {
        self.stage_ns[stage as usize]
    }

    /// The time in each stage this cycle, ns, in [`Stage::ALL`]'s order.
    pub const fn stages_ns(&self) -> &[u64; STAGES] {
        &self.stage_ns
    }

    /// The cycle's work so far: from the start to the last boundary, ns.
    pub const fn work_ns(&self) -> u64 {
        self.last_ns.saturating_sub(self.start_ns)
    }

    /// The last boundary, ns on `CLOCK_MONOTONIC`.
    pub const fn last_ns(&self) -> u64 {
        self.last_ns
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn laps_add_to_their_stage_marks_to_none_and_all_within_the_work() {
        let mut laps = StageLaps::new();
        laps.start(monotonic_ns());
        let spin = |ns: u64| {
            let until = monotonic_ns() + ns;
            while monotonic_ns() < until {
                std::hint::spin_loop();
            }
        };
        spin(20_000);
        laps.lap(Stage::Exchange);
        spin(20_000); // belongs to no stage
        laps.mark();
        spin(10_000);
        laps.lap(Stage::Safety);
        spin(10_000);
        laps.lap(Stage::Safety);
        assert!(laps.stage_ns(Stage::Exchange) >= 20_000);
        assert!(laps.stage_ns(Stage::Safety) >= 20_000);
        assert_eq!(laps.stage_ns(Stage::Law), 0);
        let sum: u64 = laps.stages_ns().iter().sum();
        assert!(laps.work_ns() >= sum + 20_000, "{laps:?}");
        laps.start(laps.last_ns());
        assert_eq!((laps.stages_ns(), laps.work_ns()), (&[0; STAGES], 0));
    }
}
