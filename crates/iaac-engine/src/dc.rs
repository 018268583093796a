//! Distributed clocks on the MainDevice's side: the sync mode of a run ([`SyncMode`]) and the
//! lock of the cycle onto the DC system time ([`DcLock`]).
//!
//! In DC mode every drive applies its target at its SYNC0 edge (every period, on the system
//! time the drives share), and the cycle's exchange must reach the drives between two edges,
//! always in the same place: `shift` after one edge, so `period − shift` before the next, the one
//! that applies what it carries. Each cycle's FRMW of the reference clock's system time (in
//! ethercrab's `tx_rx_dc`) says where the frame actually passed; [`DcLock::update`] turns the
//! deviation from `shift` into the correction of the next wake-up (a PI loop, the first cycle a
//! full step), counts the frames that reached the drives after the edge they were meant for
//! (an edge was skipped: the drives ran that SYNC0 without new data), and keeps the
//! statistics. Pure arithmetic: nothing allocates, locks or logs.

/// How the drives are synchronised.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SyncMode {
    /// DC-synchronous: SYNC0 every cycle, targets applied at the edge.
    Dc,
    /// Free run: targets applied as the frame passes.
    FreeRun,
}

impl SyncMode {
    /// Samples of delay between a measurement and the target computed from it taking effect,
    /// as the sampled-loop analysis counts them: one in free run; DC-synchronous, the drives
    /// take the target at the next SYNC0 and sample at SYNC0, one period more.
    pub const fn loop_delay_samples(self) -> usize {
        match self {
            SyncMode::Dc => 2,
            SyncMode::FreeRun => 1,
        }
    }

    /// The configuration's name (`"dc"`, `"free_run"`).
    pub fn name(self) -> &'static str {
        match self {
            SyncMode::Dc => "dc",
            SyncMode::FreeRun => "free_run",
        }
    }
}

/// Proportional gain of the lock: 1/`KP_DIV` of the deviation per cycle.
pub const KP_DIV: i64 = 4;
/// Integral gain: 1/`KI_DIV` of the accumulated deviation per cycle.
pub const KI_DIV: i64 = 64;
/// Cycles after the first step before the deviation counts in the statistics (the lock
/// settling).
pub const SETTLE_CYCLES: u64 = 64;

/// The cycle's lock onto the DC system time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DcLock {
    period: u64,
    shift: u64,
    integral: i64,
    updates: u64,
    /// The SYNC0 edge (index, system time / period) the last frame was meant for.
    target_edge: Option<u64>,
    offset: i64,
    offset_max: u64,
    after_sync0: u64,
}

impl DcLock {
    /// A lock for SYNC0 every `period_ns`, the exchange `shift_ns` after an edge (SYNC0 edges at
    /// whole multiples of the period on the system time, as ethercrab's `configure_dc_sync`
    /// starts them).
    pub fn new(period_ns: u64, shift_ns: u64) -> Self {
        Self {
            period: period_ns.max(1),
            shift: shift_ns % period_ns.max(1),
            integral: 0,
            updates: 0,
            target_edge: None,
            offset: 0,
            offset_max: 0,
            after_sync0: 0,
        }
    }

    /// The deviation of `system_time` from the planned place, in (−period/2, period/2]: positive
    /// when the frame passed late.
    pub fn deviation(&self, system_time: u64) -> i64 {
        let p = self.period as i64;
        let mut d = ((system_time % self.period) as i64) - self.shift as i64;
        if d > p / 2 {
            d -= p;
        } else if d <= -p / 2 {
            d += p;
        }
        d
    }

    /// The frame of this cycle passed the reference clock at `system_time`, the cycle having
    /// woken `late_ns` after its deadline; `skipped` deadlines were skipped just before it (their
    /// edges had no frame anyway). Returns the correction of the next wake-up, ns (negative:
    /// earlier). The frame's own deviation (late wake-up included) is what the drives saw and
    /// what the statistics keep; the lock steers the deadlines, so it leaves the wake-up's
    /// lateness out and does not chase the host's jitter.
    pub fn update(&mut self, system_time: u64, late_ns: u64, skipped: u64) -> i64 {
        self.offset = self.deviation(system_time);
        let d = self.deviation(system_time.saturating_sub(late_ns));
        // The edge this frame's outputs take effect at: the first one after it passed.
        let edge = system_time / self.period + 1;
        if let Some(prev) = self.target_edge
            && self.updates > 1
        {
            let expected = prev + 1 + skipped;
            self.after_sync0 += edge.saturating_sub(expected);
        }
        self.target_edge = Some(edge);
        self.updates += 1;
        if self.updates == 1 {
            // The first frame: step straight onto the plan.
            self.target_edge = Some(edge.saturating_sub(u64::from(d < 0)));
            return -d;
        }
        if self.updates > SETTLE_CYCLES {
            self.offset_max = self.offset_max.max(self.offset.unsigned_abs());
        }
        self.integral =
            (self.integral + d).clamp(-(self.period as i64) * KI_DIV, self.period as i64 * KI_DIV);
        let limit = (self.period / 8) as i64;
        (-(d / KP_DIV) - self.integral / KI_DIV).clamp(-limit, limit)
    }

    /// The deviation of the last frame, ns.
    pub fn offset_ns(&self) -> i64 {
        self.offset
    }

    /// The largest |deviation| since the lock settled, ns.
    pub fn offset_max_ns(&self) -> u64 {
        self.offset_max
    }

    /// Frames that reached the drives after the SYNC0 edge they were meant for.
    pub fn frames_after_sync0(&self) -> u64 {
        self.after_sync0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A reference clock running `ppb` off the cycle's clock, the cycle waking `period + adj`
    /// after the last; `late(k)` extra delay of cycle k's frame. Returns the lock.
    fn simulate(ppb: i64, start: u64, cycles: u64, late: impl Fn(u64) -> u64) -> DcLock {
        let period = 1_000_000u64;
        let mut lock = DcLock::new(period, period / 2);
        let mut host = 0i64;
        let mut adj = 0i64;
        for k in 0..cycles {
            host += period as i64 + adj;
            let at = host as u64 + late(k);
            let at = i128::from(at);
            let system = (i128::from(start) + at + at * i128::from(ppb) / 1_000_000_000) as u64;
            adj = lock.update(system, 0, 0);
        }
        lock
    }

    #[test]
    fn the_lock_steps_onto_the_plan_and_holds_against_drift() {
        let lock = simulate(-3_000, 123_456_789, 2_000, |_| 0);
        assert!(lock.offset_ns().abs() <= 5, "{}", lock.offset_ns());
        assert!(lock.offset_max_ns() <= 50, "{}", lock.offset_max_ns());
        assert_eq!(lock.frames_after_sync0(), 0);
        let fast = simulate(80_000, 987_654, 2_000, |_| 0);
        assert!(fast.offset_ns().abs() <= 5, "80 ppm: {}", fast.offset_ns());
    }

    #[test]
    fn a_frame_late_past_the_edge_counts_once() {
        // Cycle 500's frame passes 0.7 period late: past the next edge (half a period away).
        let lock = simulate(0, 5_000_000, 1_000, |k| if k == 500 { 700_000 } else { 0 });
        assert_eq!(lock.frames_after_sync0(), 1);
        assert!(lock.offset_max_ns() >= 299_999);
    }

    #[test]
    fn a_late_wake_up_shows_in_the_deviation_but_does_not_move_the_lock() {
        let period = 1_000_000u64;
        let mut lock = DcLock::new(period, period / 4);
        let mut adj = 0;
        for k in 1..200u64 {
            // The deadline grid sits on the plan; cycle 150 wakes 400 µs late.
            let late = if k == 150 { 400_000 } else { 0 };
            let system = k * period + period / 4 + late;
            adj = lock.update(system, late, 0);
            if k == 150 {
                assert_eq!(lock.offset_ns(), 400_000, "the frame was late");
                assert_eq!(adj, 0, "the grid was not");
            }
        }
        assert_eq!(adj, 0);
        assert_eq!(
            lock.frames_after_sync0(),
            0,
            "400 µs late is still before the edge"
        );
    }

    #[test]
    fn the_deviation_wraps_around_the_period() {
        let lock = DcLock::new(1_000_000, 250_000);
        assert_eq!(lock.deviation(7_250_000), 0);
        assert_eq!(lock.deviation(7_260_000), 10_000);
        assert_eq!(lock.deviation(7_240_000), -10_000);
        assert_eq!(lock.deviation(7_800_000), -450_000);
        assert_eq!(lock.deviation(7_760_000), 510_000 - 1_000_000);
    }
}
