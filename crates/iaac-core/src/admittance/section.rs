//! The second-order admittance 1/(m s² + b s + k) discretized by the trapezoidal rule on its
//! physical states (position, velocity): the building block of the cascade and of the baselines.

/// m ẍ + b ẋ + k x = u integrated by the trapezoidal rule, which is the Tustin map of
/// 1/(m s² + b s + k). The states are the physical x and ẋ (held as p = (T/2)·ẋ, the half-period
/// displacement, which saves a multiplication per sample), so new m, b, k take effect without a
/// jump in x (bumpless), and x is a pure accumulation: the realization adds no root clustering
/// at z = 1 beyond the plant's own, which is what keeps it accurate with k = 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Section {
    /// Half period h = T/2.
    pub(super) h: f64,
    /// Pole of p: (m − h b − h² k) / (m + h b + h² k).
    pub(super) a_p: f64,
    /// Gain of the input sum: h² / (m + h b + h² k).
    pub(super) g_u: f64,
    /// Gain of the position: 2 h² k / (m + h b + h² k).
    pub(super) g_x: f64,
    /// Position state x(n−1).
    pub(super) x: f64,
    /// Scaled velocity state p(n−1) = h ẋ(n−1).
    pub(super) p: f64,
    /// Input u(n−1).
    pub(super) u_prev: f64,
}

impl Section {
    /// A section at rest; the caller has validated m > 0, b ≥ 0, k ≥ 0, dt > 0.
    pub(crate) fn new(m: f64, b: f64, k: f64, dt: f64) -> Self {
        let mut s = Self {
            h: 0.5 * dt,
            a_p: 0.0,
            g_u: 0.0,
            g_x: 0.0,
            x: 0.0,
            p: 0.0,
            u_prev: 0.0,
        };
        s.set(m, b, k);
        s
    }

    /// New m, b, k between samples; x, ẋ and the last input are kept (bumpless).
    pub(crate) fn set(&mut self, m: f64, b: f64, k: f64) {
        let h = self.h;
        let h2k = h * h * k;
        let den = m + h * b + h2k;
        self.a_p = (m - h * b - h2k) / den;
        self.g_u = h * h / den;
        self.g_x = 2.0 * h2k / den;
    }

    /// One trapezoidal step with input u(n); returns x(n).
    ///
    /// From m (v(n) − v(n−1)) = h [u(n) + u(n−1) − b (v(n) + v(n−1)) − k (x(n) + x(n−1))] and
    /// x(n) = x(n−1) + h (v(n) + v(n−1)), solved for v(n) and written in p = h v:
    /// p(n) = a_p p(n−1) + g_u (u(n) + u(n−1)) − g_x x(n−1),  x(n) = x(n−1) + (p(n−1) + p(n)).
    #[inline(always)]
    pub(crate) fn step(&mut self, u: f64) -> f64 {
        let (p, x) = (self.p, self.x);
        let p_new = self.a_p * p + self.g_u * (u + self.u_prev) - self.g_x * x;
        self.x = x + (p + p_new);
        self.p = p_new;
        self.u_prev = u;
        self.x
    }

    /// Velocity ẋ(n−1).
    pub(crate) fn v(&self) -> f64 {
        self.p / self.h
    }

    /// Position x(n−1).
    pub(crate) fn x(&self) -> f64 {
        self.x
    }

    /// Adds `delta` to the last input, as if the previous sample had seen it too (a change of
    /// the law's forces taken up by its integral, which the trapezoid's u(n) + u(n−1) must
    /// not see as a step).
    pub(crate) fn shift_input(&mut self, delta: f64) {
        self.u_prev += delta;
    }

    /// Continues from position `x` and velocity `v` (the last input is kept): what a limit
    /// downstream let the output do becomes the state the next sample starts from.
    pub(crate) fn continue_from(&mut self, x: f64, v: f64) {
        self.x = x;
        self.p = self.h * v;
    }

    /// Back to rest.
    pub(crate) fn reset(&mut self) {
        self.x = 0.0;
        self.p = 0.0;
        self.u_prev = 0.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steady_state_of_a_constant_force_is_u_over_k() {
        let mut s = Section::new(1.0, 200.0, 1000.0, 1e-3);
        let mut x = 0.0;
        for _ in 0..20_000 {
            x = s.step(5.0);
        }
        assert!((x - 5.0 / 1000.0).abs() < 1e-12, "{x}");
    }

    #[test]
    fn without_stiffness_velocity_settles_to_u_over_b() {
        let mut s = Section::new(1.0, 300.0, 0.0, 1e-3);
        for _ in 0..1000 {
            s.step(3.0);
        }
        assert!((s.v() - 3.0 / 300.0).abs() < 1e-14);
        let x0 = s.step(3.0);
        let x1 = s.step(3.0);
        assert!((x1 - x0 - 1e-3 * 0.01).abs() < 1e-15);
    }
}
