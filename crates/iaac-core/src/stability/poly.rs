//! A real polynomial of bounded degree on the stack: the loop's characteristic polynomial and the
//! pieces it is built from.

use super::CAPACITY;

/// Coefficients in ascending powers (`c[i]` multiplies xⁱ), `len` of them in use (degree
/// `len − 1`). The capacity is fixed, so building and combining never allocates; the callers keep
/// the degrees within it (the loop's degree is bounded by construction, see
/// [`super::MAX_DEGREE`]).
#[derive(Clone, Copy, PartialEq)]
pub(crate) struct Poly {
    c: [f64; CAPACITY],
    len: usize,
}

impl core::fmt::Debug for Poly {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_list().entries(self.coefficients()).finish()
    }
}

impl Poly {
    /// The constant 1.
    pub(crate) const ONE: Self = {
        let mut c = [0.0; CAPACITY];
        c[0] = 1.0;
        Self { c, len: 1 }
    };

    /// The constant `value`.
    pub(crate) fn constant(value: f64) -> Self {
        let mut c = [0.0; CAPACITY];
        c[0] = value;
        Self { c, len: 1 }
    }

    /// The polynomial of degree `len − 1` whose coefficient of xⁱ is `f(i)`.
    pub(crate) fn from_fn(len: usize, mut f: impl FnMut(usize) -> f64) -> Self {
        debug_assert!(
            (1..=CAPACITY).contains(&len),
            "polynomial capacity exceeded"
        );
        let mut c = [0.0; CAPACITY];
        for (i, v) in c[..len].iter_mut().enumerate() {
            *v = f(i);
        }
        Self { c, len }
    }

    /// The coefficient of xⁱ (0 beyond the degree).
    pub(crate) fn get(&self, i: usize) -> f64 {
        if i < self.len { self.c[i] } else { 0.0 }
    }

    /// The coefficients in use, ascending powers.
    pub(crate) fn coefficients(&self) -> &[f64] {
        &self.c[..self.len]
    }

    /// The degree (the highest power held, even when its coefficient is 0).
    pub(crate) fn degree(&self) -> usize {
        self.len - 1
    }

    /// Multiplies in place by the linear factor `a + b x`.
    pub(crate) fn mul_linear(&mut self, a: f64, b: f64) {
        let n = self.len;
        debug_assert!(n < CAPACITY, "polynomial capacity exceeded");
        self.c[n] = b * self.c[n - 1];
        for i in (1..n).rev() {
            self.c[i] = a * self.c[i] + b * self.c[i - 1];
        }
        self.c[0] *= a;
        self.len = n + 1;
    }

    /// Adds `scale · other · x^shift` in place, growing the degree when needed.
    pub(crate) fn add_scaled(&mut self, other: &Self, scale: f64, shift: usize) {
        let end = other.len + shift;
        debug_assert!(end <= CAPACITY, "polynomial capacity exceeded");
        if end > self.len {
            // The slots beyond `len` are kept at 0 by every operation, so they can be summed into.
            self.len = end;
        }
        for (i, v) in other.coefficients().iter().enumerate() {
            self.c[i + shift] += scale * v;
        }
    }

    /// `Σ a_i xⁱ yⁿ⁻ⁱ` for the linear factors x = `x0 + x1 t` and y = `y0 + y1 t`, a polynomial
    /// in t of degree n = `a.len() − 1` (at most; its top coefficient may vanish).
    ///
    /// This is how a rational substitution enters a polynomial without dividing: the FIR's
    /// `Σ g_i z⁻ⁱ` with z⁻¹ = (1 − p)/(1 + p), multiplied through by (1 + p)ⁿ, and the Möbius map
    /// of [`super::hurwitz`] that moves a circle |z| = ρ onto the imaginary axis. Evaluated by
    /// Horner's rule in homogeneous form, S ← S·x + a_i yⁿ⁻ⁱ from the top: n products by a
    /// linear factor, each O(n).
    pub(crate) fn homogeneous(a: &[f64], x: (f64, f64), y: (f64, f64)) -> Self {
        let n = a.len() - 1;
        let mut s = Self::constant(a[n]);
        let mut y_power = Self::constant(1.0);
        for &ai in a[..n].iter().rev() {
            s.mul_linear(x.0, x.1);
            y_power.mul_linear(y.0, y.1);
            s.add_scaled(&y_power, ai, 0);
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn products_and_sums_are_exact_for_small_integers() {
        let mut p = Poly::constant(1.0);
        for _ in 0..4 {
            p.mul_linear(1.0, 1.0);
        }
        assert_eq!(p.coefficients(), &[1.0, 4.0, 6.0, 4.0, 1.0]);
        let mut q = Poly::constant(2.0);
        q.add_scaled(&p, -1.0, 1);
        assert_eq!(q.coefficients(), &[2.0, -1.0, -4.0, -6.0, -4.0, -1.0]);
        assert_eq!(q.degree(), 5);
    }

    #[test]
    fn the_homogeneous_form_is_the_substitution() {
        // 1 + 2 x + 3 x² with x = 1 − t, y = 1 + t: (1+t)² + 2 (1−t)(1+t) + 3 (1−t)².
        let s = Poly::homogeneous(&[1.0, 2.0, 3.0], (1.0, -1.0), (1.0, 1.0));
        assert_eq!(s.coefficients(), &[6.0, -4.0, 2.0]);
        // The identity map (x = t, y = 1) returns the polynomial itself, bit for bit.
        let a = [0.3, -1.7, 2.9, 1e-9];
        assert_eq!(
            Poly::homogeneous(&a, (0.0, 1.0), (1.0, 0.0)).coefficients(),
            &a
        );
    }
}
