//! The second-order admittance 1/(m s² + b s + k) discretized by the trapezoidal rule on its
//! physical states (position, velocity): the building block of the cascade and of the baselines.

/// m ẍ + b ẋ + k x = u integrated by the trapezoidal rule, which is the Tustin map of
/// 1/(m s² + b s + k). The states are the physical x and ẋ, so new m, b, k take effect without a
/// jump in x (bumpless) and the realization has no root clustering at z = 1 beyond the plant's own.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Section {
    /// Half period T/2.
    h: f64,
    /// Virtual damping b.
    b: f64,
    /// Virtual stiffness k.
    k: f64,
    /// h / (m + h b + h² k): the gain of the velocity increment.
    g: f64,
    /// Position state x(n−1).
    x: f64,
    /// Velocity state ẋ(n−1).
    v: f64,
    /// Input u(n−1).
    u_prev: f64,
}

impl Section {
    /// A section at rest; the caller has validated m > 0, b ≥ 0, k ≥ 0, dt > 0.
    pub(crate) fn new(m: f64, b: f64, k: f64, dt: f64) -> Self {
        let mut s = Self {
            h: 0.5 * dt,
            b: 0.0,
            k: 0.0,
            g: 0.0,
            x: 0.0,
            v: 0.0,
            u_prev: 0.0,
        };
        s.set(m, b, k);
        s
    }

    /// New m, b, k between samples; x, ẋ and the last input are kept (bumpless).
    pub(crate) fn set(&mut self, m: f64, b: f64, k: f64) {
        let h = self.h;
        self.b = b;
        self.k = k;
        self.g = h / (m + h * b + h * h * k);
    }

    /// One trapezoidal step with input u(n); returns x(n).
    ///
    /// From m (v(n) − v(n−1)) = h [u(n) + u(n−1) − b (v(n) + v(n−1)) − k (x(n) + x(n−1))] and
    /// x(n) = x(n−1) + h (v(n) + v(n−1)), solved for the increment of v.
    #[inline(always)]
    pub(crate) fn step(&mut self, u: f64) -> f64 {
        let (h, v, x) = (self.h, self.v, self.x);
        let dv = self.g * ((u + self.u_prev) - 2.0 * (self.b * v + self.k * (x + h * v)));
        let v_new = v + dv;
        self.x = x + h * (v + v_new);
        self.v = v_new;
        self.u_prev = u;
        self.x
    }

    /// Velocity ẋ(n−1).
    pub(crate) fn v(&self) -> f64 {
        self.v
    }

    /// Back to rest.
    pub(crate) fn reset(&mut self) {
        self.x = 0.0;
        self.v = 0.0;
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
