//! A compensated dot product (Ogita, Rump & Oishi, "Accurate sum and dot product", SIAM J. Sci.
//! Comput. 26(6), 2005, algorithm Dot2) for the direct form (14).
//!
//! Each product is split exactly into its rounded value and its error (Dekker's TwoProduct, with
//! Veltkamp's splitting — no FMA needed, so the result is the same on every target), and the sum
//! is accumulated with Knuth's TwoSum. The result is as accurate as if computed in twice the
//! working precision and then rounded once. The coefficients never change between samples, so
//! their splits are computed once, at construction.

/// Veltkamp's constant 2^27 + 1 for splitting a float64 into two 26-bit halves.
const SPLITTER: f64 = 134_217_729.0;

/// A float64 and its exact split into a high and a low half (hi + lo = value, exactly).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct Split {
    pub(crate) value: f64,
    hi: f64,
    lo: f64,
}

impl Split {
    #[inline(always)]
    pub(crate) fn new(value: f64) -> Self {
        let c = SPLITTER * value;
        let hi = c - (c - value);
        Self {
            value,
            hi,
            lo: value - hi,
        }
    }
}

/// a·b as (rounded product, exact error): p + e = a·b exactly (Dekker's TwoProduct).
#[inline(always)]
fn two_product(a: &Split, b: &Split) -> (f64, f64) {
    let p = a.value * b.value;
    let e = ((a.hi * b.hi - p) + a.hi * b.lo + a.lo * b.hi) + a.lo * b.lo;
    (p, e)
}

/// a + b as (rounded sum, exact error): s + e = a + b exactly (Knuth's TwoSum).
#[inline(always)]
fn two_sum(a: f64, b: f64) -> (f64, f64) {
    let s = a + b;
    let bb = s - a;
    (s, (a - (s - bb)) + (b - bb))
}

/// Σ a_i·b_i over paired splits, as accurate as twice the working precision, rounded once.
#[inline(always)]
pub(crate) fn dot2<const N: usize>(a: &[Split; N], b: &[Split; N]) -> f64 {
    let (mut p, mut s) = two_product(&a[0], &b[0]);
    for i in 1..N {
        let (h, r) = two_product(&a[i], &b[i]);
        let (sum, q) = two_sum(p, h);
        p = sum;
        s += q + r;
    }
    p + s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn split_is_exact_and_dot2_recovers_what_naive_summation_cancels() {
        let x = 0.1_f64;
        let s = Split::new(x);
        assert_eq!(s.hi + s.lo, x);
        // 1e16·1 + 1·1 − 1e16·1: the naive sum loses the 1 entirely, Dot2 keeps it.
        let a = [Split::new(1e16), Split::new(1.0), Split::new(-1e16)];
        let b = [Split::new(1.0); 3];
        let naive: f64 = a.iter().zip(&b).map(|(a, b)| a.value * b.value).sum();
        assert_eq!(naive, 0.0);
        assert_eq!(dot2(&a, &b), 1.0);
        // The product error is recovered too: (1 + 2^-30)² has a 2^-60 term float64 drops.
        let u = 1.0 + 2f64.powi(-30);
        let a = [Split::new(u), Split::new(-1.0)];
        let b = [Split::new(u), Split::new(1.0 + 2f64.powi(-29))];
        assert_eq!(dot2(&a, &b), 2f64.powi(-60));
    }
}
