//! Making symmetric taps sum to exactly 1.0.

/// Makes the symmetric taps `h` sum to exactly 1.0 (in sequential order, as `iter().sum()` adds)
/// while keeping them symmetric.
///
/// After dividing by the sum, the sum is still a few ulps off 1. The bulk of the residue goes to
/// the middle tap(s) (halving is exact); then symmetric pairs are moved in steps of an eighth of
/// an ulp of 1.0, one pair and then two pairs at a time, until the sum lands on 1.0. A single
/// pair can fail: its change is rounded at every later addition, so the sum can step over 1.0.
/// The taps move by at most a few 1e-16, far below anything the response could show.
pub(super) fn normalize_exactly(h: &mut [f64]) {
    let n = h.len();
    let sum: f64 = h.iter().sum();
    for v in h.iter_mut() {
        *v /= sum;
    }
    let mid = (n - 1) / 2;
    for _ in 0..4 {
        let residue = 1.0 - h.iter().sum::<f64>();
        if n % 2 == 1 {
            h[mid] += residue;
        } else {
            h[mid] += 0.5 * residue;
            h[mid + 1] += 0.5 * residue;
        }
    }
    let exact = |h: &[f64]| h.iter().sum::<f64>() == 1.0;
    if exact(h) {
        return;
    }
    fn set(h: &mut [f64], k: usize, v: f64) {
        let n = h.len();
        h[k] = v;
        h[n - 1 - k] = v;
    }
    let delta = f64::EPSILON / 8.0;
    let offsets = (0..=32i32).map(|j| if j % 2 == 0 { j / 2 } else { -(j + 1) / 2 });
    // One pair at a time, outermost first (it is added last, so the final rounding sees it best).
    for k in 0..=mid {
        let base = h[k];
        for o in offsets.clone() {
            set(h, k, base + f64::from(o) * delta);
            if exact(h) {
                return;
            }
        }
        set(h, k, base);
    }
    // Two pairs at a time: the inner pair shifts where the outer pair's steps land.
    for k in 0..mid.min(4) {
        for k2 in (k + 1)..=mid.min(8) {
            let (b1, b2) = (h[k], h[k2]);
            for o1 in offsets.clone() {
                set(h, k, b1 + f64::from(o1) * delta);
                for o2 in offsets.clone() {
                    set(h, k2, b2 + f64::from(o2) * delta);
                    if exact(h) {
                        return;
                    }
                }
            }
            set(h, k, b1);
            set(h, k2, b2);
        }
    }
}
