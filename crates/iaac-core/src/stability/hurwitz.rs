//! The exact sign test: Routh–Hurwitz on a polynomial in the bilinear variable, and the Möbius
//! map that turns "every pole inside |z| < ρ" into the same test.

use super::CAPACITY;
use super::poly::Poly;

/// Whether every root of the polynomial (ascending coefficients) lies strictly in the left half
/// plane: the Routh–Hurwitz criterion.
///
/// The Routh array's first column must be strictly positive (after making the leading
/// coefficient positive); each entry comes from the two rows above by one ratio, so the test costs
/// about n²/4 multiply-adds and no root is computed. A zero anywhere in that column — a root on
/// the imaginary axis, or a degree that dropped (a root at infinity) — is a "no", as is any
/// non-finite coefficient: the verdict is "asymptotically stable", never "marginal".
///
/// Strictly positive coefficients are necessary (a Hurwitz polynomial is a product of positive
/// linear and quadratic factors); checking them first rejects most unstable loops in O(n) and
/// makes the exact zero of a pole at the origin (ki = 0, the integrator on z = 1) an explicit
/// "no" rather than a rounding-level first-column entry.
pub(crate) fn is_hurwitz(c: &[f64]) -> bool {
    #[cfg(test)]
    sign_tests::count();
    let n = match c.len() {
        0 => return false,
        len => len - 1,
    };
    let sign = if c[n] < 0.0 { -1.0 } else { 1.0 };
    if !c.iter().all(|&v| sign * v > 0.0) {
        // Also catches NaN (every comparison is false) and a zero leading coefficient.
        return false;
    }
    if n == 0 {
        return true;
    }
    // The two top rows, highest power first: (c_n, c_{n−2}, …) and (c_{n−1}, c_{n−3}, …).
    let mut upper = [0.0; CAPACITY / 2 + 1];
    let mut lower = [0.0; CAPACITY / 2 + 1];
    let mut upper_len = n / 2 + 1;
    let mut lower_len = n.div_ceil(2);
    for j in 0..upper_len {
        upper[j] = sign * c[n - 2 * j];
    }
    for j in 0..lower_len {
        lower[j] = sign * c[n - 1 - 2 * j];
    }
    let (mut upper, mut lower) = (&mut upper, &mut lower);
    // Rows n − 1 .. 0 below the first two: each is "upper − (upper₀/lower₀) · lower" shifted by one
    // column, written over `upper`, after which the two rows swap roles.
    for _ in 1..n {
        let ratio = upper[0] / lower[0];
        for j in 0..upper_len - 1 {
            let below = if j + 1 < lower_len { lower[j + 1] } else { 0.0 };
            upper[j] = upper[j + 1] - ratio * below;
        }
        upper_len -= 1;
        if upper[0].is_nan() || upper[0] <= 0.0 {
            return false;
        }
        core::mem::swap(&mut upper, &mut lower);
        core::mem::swap(&mut upper_len, &mut lower_len);
    }
    true
}

/// The parameter α = (ρ − 1)/(ρ + 1) of the Möbius map for the circle |z| = ρ.
pub(crate) fn circle_parameter(radius: f64) -> f64 {
    (radius - 1.0) / (radius + 1.0)
}

/// The circle radius ρ = (1 + α)/(1 − α) of the map parameter α ∈ (−1, 1).
pub(crate) fn circle_radius(alpha: f64) -> f64 {
    (1.0 + alpha) / (1.0 - alpha)
}

/// Whether every root z of the loop lies strictly inside |z| < ρ, ρ = (1 + α)/(1 − α), given the
/// characteristic polynomial `p_plane` in the bilinear variable p = (z − 1)/(z + 1).
///
/// With z = ρ w and w = (1 + q)/(1 − q), |z| < ρ iff Re q < 0, and p = (α + q)/(1 + α q): the
/// substitution, multiplied through by (1 + α q)ⁿ, is `Σ c_j (α + q)ʲ (1 + α q)ⁿ⁻ʲ`
/// ([`Poly::homogeneous`]), tested by [`is_hurwitz`]. The map is the identity at α = 0 (ρ = 1),
/// where this is the stability verdict bit for bit, and close to it for the radii that matter
/// (near 1), so the p-plane's good conditioning carries over.
pub(crate) fn is_inside_circle(p_plane: &[f64], alpha: f64) -> bool {
    if alpha == 0.0 {
        return is_hurwitz(p_plane);
    }
    is_hurwitz(Poly::homogeneous(p_plane, (alpha, 1.0), (1.0, alpha)).coefficients())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Ascending coefficients of Π (x − r) for real roots r.
    fn from_roots(roots: &[f64]) -> Vec<f64> {
        let mut p = Poly::constant(1.0);
        for &r in roots {
            p.mul_linear(-r, 1.0);
        }
        p.coefficients().to_vec()
    }

    #[test]
    fn routh_agrees_with_known_polynomials() {
        assert!(is_hurwitz(&from_roots(&[-1.0, -2.0, -3.0, -0.001])));
        assert!(!is_hurwitz(&from_roots(&[-1.0, -2.0, 0.5])));
        assert!(!is_hurwitz(&from_roots(&[-1.0, 0.0])));
        // s³ + s² + 2 s + 8: positive coefficients, two roots in the right half plane.
        assert!(!is_hurwitz(&[8.0, 2.0, 1.0, 1.0]));
        // s³ + 2 s² + s + 2 = (s + 2)(s² + 1): roots on the imaginary axis are not stable.
        assert!(!is_hurwitz(&[2.0, 1.0, 2.0, 1.0]));
        // The continuous loop (19): stable iff ki < b (k + ke)/(m ke) (21).
        let (m, b, k, ke) = (1.0, 200.0, 1000.0, 27000.0);
        let bound = b * (k + ke) / (m * ke);
        let d = |ki: f64| [ki * ke, k + ke, b, m];
        assert!(is_hurwitz(&d(bound * (1.0 - 1e-12))));
        assert!(!is_hurwitz(&d(bound * (1.0 + 1e-12))));
        // A negative leading coefficient is the same polynomial.
        assert!(is_hurwitz(&[-2.0, -3.0, -1.0]));
        assert!(!is_hurwitz(&[1.0, f64::NAN, 1.0]));
        assert!(is_hurwitz(&[5.0]));
        assert!(!is_hurwitz(&[]));
    }

    #[test]
    fn circles_map_onto_the_left_half_plane() {
        // Real z-poles 0.9 and −0.5 as p-plane roots p = (z − 1)/(z + 1).
        let p_roots = [0.9_f64, -0.5].map(|z| (z - 1.0) / (z + 1.0));
        let c = from_roots(&p_roots);
        for (radius, inside) in [
            (0.95, true),
            (0.9 + 1e-9, true),
            (0.9 - 1e-9, false),
            (0.6, false),
        ] {
            assert_eq!(
                is_inside_circle(&c, circle_parameter(radius)),
                inside,
                "{radius}"
            );
        }
        assert_eq!(circle_radius(circle_parameter(0.7)), 0.7);
    }
}

/// The sign tests made on this thread, counted for the tests of the resumable searches (which
/// promise a bound on the tests per step).
#[cfg(test)]
pub(crate) mod sign_tests {
    use std::cell::Cell;

    thread_local! {
        static MADE: Cell<usize> = const { Cell::new(0) };
    }

    pub(crate) fn count() {
        MADE.with(|m| m.set(m.get() + 1));
    }

    /// Sign tests made on this thread so far.
    pub(crate) fn made() -> usize {
        MADE.with(Cell::get)
    }
}
