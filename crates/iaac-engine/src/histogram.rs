//! A fixed-bin histogram of durations with nearest-rank percentiles, kept without allocation:
//! the cycle's wake-up jitter ([`crate::stats`]) and each stage of the cycle ([`crate::stage`])
//! record into one each.
//!
//! Recording is O(1) (an integer division and four updates). A percentile walks the bins up to
//! its rank, so [`Histogram::quantiles_ns`] costs at most `HISTOGRAM_BINS` additions, far fewer
//! when the samples sit in the first bins.

/// Number of regular bins of a [`Histogram`]; with jitter's 1 µs bins they cover 0 to 1 ms.
/// One overflow bin holds the rest.
pub const HISTOGRAM_BINS: usize = 1_000;

/// Histogram of durations in `HISTOGRAM_BINS` bins of a fixed width from 0, plus an overflow
/// bin, with the exact minimum, sum and maximum beside it: the wake-up jitter's (1 µs bins) and
/// each cycle stage's (bins of a thousandth of the period, [`crate::stage`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Histogram {
    /// `bins[i]` counts samples in `[i·w, (i+1)·w)` for the width `w`; `bins[HISTOGRAM_BINS]`
    /// counts the rest.
    bins: [u64; HISTOGRAM_BINS + 1],
    bin_ns: u64,
    count: u64,
    min_ns: u64,
    max_ns: u64,
    sum_ns: u64,
}

impl Histogram {
    /// An empty histogram of bins `bin_ns` wide (at least 1 ns).
    pub const fn new(bin_ns: u64) -> Self {
        Self {
            bins: [0; HISTOGRAM_BINS + 1],
            bin_ns: if bin_ns == 0 { 1 } else { bin_ns },
            count: 0,
            min_ns: u64::MAX,
            max_ns: 0,
            sum_ns: 0,
        }
    }

    /// Adds one sample, ns. O(1).
    #[inline]
    pub fn record(&mut self, sample_ns: u64) {
        let bin = ((sample_ns / self.bin_ns) as usize).min(HISTOGRAM_BINS);
        self.bins[bin] += 1;
        self.count += 1;
        self.min_ns = self.min_ns.min(sample_ns);
        self.max_ns = self.max_ns.max(sample_ns);
        self.sum_ns = self.sum_ns.saturating_add(sample_ns);
    }

    /// Number of samples.
    pub const fn count(&self) -> u64 {
        self.count
    }

    /// The width of a bin, ns.
    pub const fn bin_ns(&self) -> u64 {
        self.bin_ns
    }

    /// The smallest sample, ns (0 when empty).
    pub const fn min_ns(&self) -> u64 {
        if self.count == 0 { 0 } else { self.min_ns }
    }

    /// The largest sample, ns (0 when empty).
    pub const fn max_ns(&self) -> u64 {
        self.max_ns
    }

    /// The mean of the samples, ns (0 when empty; exact unless the sum saturated).
    pub fn mean_ns(&self) -> f64 {
        if self.count == 0 {
            0.0
        } else {
            self.sum_ns as f64 / self.count as f64
        }
    }

    /// Samples at `HISTOGRAM_BINS` bin widths or more.
    pub const fn overflow(&self) -> u64 {
        self.bins[HISTOGRAM_BINS]
    }

    /// The counts per bin; index `HISTOGRAM_BINS` is the overflow bin.
    pub const fn bins(&self) -> &[u64; HISTOGRAM_BINS + 1] {
        &self.bins
    }

    /// The `q`-quantile (`q` in 0..=1, clamped) by nearest rank, ns, or `None` when empty or
    /// `q` is NaN.
    ///
    /// The histogram knows a sample only to its bin, so this returns the bin's upper edge,
    /// capped at the exact maximum: an upper bound at most one bin width above the true
    /// quantile below the overflow bin, the maximum itself in the overflow bin. It is monotone
    /// in `q` and `quantile_ns(1.0) == max_ns()`.
    pub fn quantile_ns(&self, q: f64) -> Option<u64> {
        self.quantiles_ns([q])[0]
    }

    /// [`Histogram::quantile_ns`] of each of `qs`, in one walk of the bins that ends at the
    /// highest rank asked for (for durations, a few bins past the bulk rather than all of them).
    pub fn quantiles_ns<const N: usize>(&self, qs: [f64; N]) -> [Option<u64>; N] {
        let mut out = [None; N];
        if self.count == 0 {
            return out;
        }
        // Nearest rank: the smallest sample with at least ceil(q·n) samples at or below it.
        let ranks = qs.map(|q| {
            (!q.is_nan()).then(|| {
                ((q.clamp(0.0, 1.0) * self.count as f64).ceil() as u64).clamp(1, self.count)
            })
        });
        let last = ranks.iter().flatten().copied().max().unwrap_or(0);
        let mut seen = 0u64;
        for (i, &n) in self.bins.iter().enumerate() {
            if seen >= last {
                break;
            }
            seen += n;
            let edge = if i == HISTOGRAM_BINS {
                self.max_ns
            } else {
                ((i as u64 + 1) * self.bin_ns).min(self.max_ns)
            };
            for (o, r) in out.iter_mut().zip(ranks) {
                if o.is_none() && r.is_some_and(|r| seen >= r) {
                    *o = Some(edge);
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// 1 µs bins, as the jitter's.
    const BIN: u64 = 1_000;

    #[test]
    fn percentiles_of_a_known_distribution() {
        let mut h = Histogram::new(BIN);
        // 1000 samples: 0.5 µs, 1.5 µs, ..., 999.5 µs — one per bin.
        for i in 0..1000u64 {
            h.record(i * 1000 + 500);
        }
        assert_eq!(h.quantile_ns(0.5), Some(500_000)); // 500th sample, bin 499 → edge 500 µs
        assert_eq!(h.quantile_ns(0.99), Some(990_000));
        assert_eq!(h.quantile_ns(0.999), Some(999_000));
        assert_eq!(h.quantile_ns(1.0), Some(999_500)); // capped at the exact maximum
        assert_eq!(h.quantile_ns(0.0), Some(1_000)); // smallest sample's bin
    }

    proptest! {
        #[test]
        fn percentiles_are_monotone_bounded_and_tight(
            samples in prop::collection::vec(0u64..2_000_000, 1..400),
            qs in prop::collection::vec(0.0f64..=1.0, 2..10),
        ) {
            let mut h = Histogram::new(BIN);
            for &x in &samples { h.record(x); }
            let mut sorted = samples.clone();
            sorted.sort_unstable();
            let mut qs = qs;
            qs.sort_by(f64::total_cmp);
            let mut last = 0;
            for &q in &qs {
                let p = h.quantile_ns(q).unwrap();
                prop_assert!(p >= last, "not monotone at q = {}", q);
                last = p;
                prop_assert!(p <= h.max_ns());
                // Exact nearest-rank quantile.
                let rank = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
                let exact = sorted[rank - 1];
                prop_assert!(p >= exact, "p {} below the exact {}", p, exact);
                if exact < BIN * HISTOGRAM_BINS as u64 {
                    prop_assert!(p - exact <= BIN, "p {} too far above {}", p, exact);
                }
            }
            prop_assert_eq!(h.quantile_ns(1.0), Some(*sorted.last().unwrap()));
            prop_assert_eq!(h.count(), samples.len() as u64);
            prop_assert_eq!(h.bins().iter().sum::<u64>(), samples.len() as u64);
        }
    }
}
