//! The emulated world: a spring contact and seeded sensor noise.
//!
//! Signs (docs/design.md §2.6): the surface sits at height xe, the tool at x; the contact force is
//! f = ke·(xe − x), positive in compression (x below xe), so a positive position correction ex
//! raises x and relieves the force. The paper's spring is bilateral; a real surface is not — it
//! pushes but never pulls (docs/design.md §2.7) — so [`Contact::Unilateral`] is the default and
//! [`Contact::Bilateral`] exists for the paper's linear analysis, eqs. (15)–(18).

use crate::Vector6;
use crate::error::non_negative;
use rand_core::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

/// Whether the spring can pull.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum Contact {
    /// f = ke·max(0, xe − x): the surface pushes back when compressed and lets go when the tool
    /// leaves it. The default.
    #[default]
    Unilateral,
    /// f = ke·(xe − x): the linear spring of the paper's analysis, pulling when x > xe.
    Bilateral,
}

/// A spring contact of stiffness ke (N/m) on one axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spring {
    ke: f64,
    contact: Contact,
}

impl Spring {
    /// A spring of stiffness `ke` ≥ 0 (0 is free space: no force ever).
    ///
    /// # Errors
    /// `ke` negative or not finite.
    pub fn new(ke: f64, contact: Contact) -> crate::Result<Self> {
        Ok(Self {
            ke: non_negative("ke", ke)?,
            contact,
        })
    }

    /// The stiffness ke, N/m.
    pub fn ke(&self) -> f64 {
        self.ke
    }

    /// Unilateral or bilateral.
    pub fn contact(&self) -> Contact {
        self.contact
    }

    /// The contact force for the surface at `xe` and the tool at `x`, positive in compression.
    #[inline]
    pub fn force(&self, xe: f64, x: f64) -> f64 {
        let penetration = xe - x;
        match self.contact {
            Contact::Unilateral => self.ke * penetration.max(0.0),
            Contact::Bilateral => self.ke * penetration,
        }
    }
}

/// Six independent springs, one per Cartesian axis (diagonal stiffness), one contact kind.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spring6 {
    ke: Vector6,
    contact: Contact,
}

impl Spring6 {
    /// Springs of per-axis stiffness `ke` (each ≥ 0; 0 for an axis in free space).
    ///
    /// # Errors
    /// A stiffness negative or not finite.
    pub fn new(ke: Vector6, contact: Contact) -> crate::Result<Self> {
        for &k in ke.iter() {
            non_negative("ke", k)?;
        }
        Ok(Self { ke, contact })
    }

    /// The per-axis stiffness.
    pub fn ke(&self) -> Vector6 {
        self.ke
    }

    /// Unilateral or bilateral.
    pub fn contact(&self) -> Contact {
        self.contact
    }

    /// The per-axis contact force, positive in compression.
    #[inline]
    pub fn force(&self, xe: &Vector6, x: &Vector6) -> Vector6 {
        let penetration = xe - x;
        match self.contact {
            Contact::Unilateral => self.ke.component_mul(&penetration.map(|p| p.max(0.0))),
            Contact::Bilateral => self.ke.component_mul(&penetration),
        }
    }
}

/// Uniform noise on [−a, a), deterministic for a seed (xoshiro256++, seeded through SplitMix64
/// as `SeedableRng::seed_from_u64` does). Models the paper's "random ±0.2 N noise".
#[derive(Debug, Clone, PartialEq)]
pub struct UniformNoise {
    amplitude: f64,
    rng: Xoshiro256PlusPlus,
}

impl UniformNoise {
    /// Noise of half-width `amplitude` ≥ 0 (0 gives exact zeros), from `seed`.
    ///
    /// # Errors
    /// `amplitude` negative or not finite.
    pub fn new(amplitude: f64, seed: u64) -> crate::Result<Self> {
        Ok(Self {
            amplitude: non_negative("amplitude", amplitude)?,
            rng: Xoshiro256PlusPlus::seed_from_u64(seed),
        })
    }

    /// The half-width a.
    pub fn amplitude(&self) -> f64 {
        self.amplitude
    }

    /// The next sample, in [−a, a). Never allocates.
    #[inline]
    pub fn sample(&mut self) -> f64 {
        // The top 53 bits as a uniform double in [0, 1), exact, then mapped to [−a, a).
        let u = (self.rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
        self.amplitude * (2.0 * u - 1.0)
    }

    /// Six independent samples, one per axis, drawn in axis order from the same stream.
    #[inline]
    pub fn sample6(&mut self) -> Vector6 {
        Vector6::from_fn(|_, _| self.sample())
    }
}

/// Uniform noise with a half-width per axis: sample i lies in [−aᵢ, aᵢ).
#[derive(Debug, Clone, PartialEq)]
pub struct UniformNoise6 {
    amplitude: Vector6,
    unit: UniformNoise,
}

impl UniformNoise6 {
    /// Noise of per-axis half-width `amplitude` (each ≥ 0), from `seed`.
    ///
    /// # Errors
    /// A half-width negative or not finite.
    pub fn new(amplitude: Vector6, seed: u64) -> crate::Result<Self> {
        for &a in amplitude.iter() {
            non_negative("amplitude", a)?;
        }
        Ok(Self {
            amplitude,
            unit: UniformNoise::new(1.0, seed)?,
        })
    }

    /// The per-axis half-widths.
    pub fn amplitude(&self) -> Vector6 {
        self.amplitude
    }

    /// The next six samples. Never allocates.
    #[inline]
    pub fn sample(&mut self) -> Vector6 {
        self.unit.sample6().component_mul(&self.amplitude)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Error;
    use proptest::prelude::*;

    #[test]
    fn signs_compression_is_positive() {
        let s = Spring::new(27_000.0, Contact::Unilateral).unwrap();
        // The tool 1 mm below the surface: 27 N of compression.
        assert!((s.force(0.0, -0.001) - 27.0).abs() < 1e-12);
        // 1 mm above: no contact, no force (a bilateral spring would pull with −27 N).
        assert_eq!(s.force(0.0, 0.001), 0.0);
        let b = Spring::new(27_000.0, Contact::Bilateral).unwrap();
        assert!((b.force(0.0, 0.001) + 27.0).abs() < 1e-12);
        assert!((b.force(0.0, -0.001) - 27.0).abs() < 1e-12);
        assert_eq!(
            Spring::new(0.0, Contact::default())
                .unwrap()
                .force(1.0, 0.0),
            0.0
        );
        assert_eq!(Contact::default(), Contact::Unilateral);
    }

    #[test]
    fn six_axis_springs_are_diagonal() {
        let ke = Vector6::new(1000.0, 2000.0, 27_000.0, 0.0, 10.0, 20.0);
        let s = Spring6::new(ke, Contact::Unilateral).unwrap();
        let x = Vector6::new(-0.001, 0.001, -0.002, -1.0, -0.1, 0.0);
        let f = s.force(&Vector6::zeros(), &x);
        let expect = Vector6::new(1.0, 0.0, 54.0, 0.0, 1.0, 0.0);
        assert!((f - expect).norm() < 1e-12, "{f}");
        let b = Spring6::new(ke, Contact::Bilateral).unwrap();
        assert!((b.force(&Vector6::zeros(), &x)[1] + 2.0).abs() < 1e-12);
    }

    #[test]
    fn noise_is_bounded_centered_and_deterministic() {
        let mut a = UniformNoise::new(0.2, 42).unwrap();
        let mut b = UniformNoise::new(0.2, 42).unwrap();
        let mut c = UniformNoise::new(0.2, 43).unwrap();
        let n = 200_000;
        let (mut sum, mut sq, mut differs) = (0.0, 0.0, false);
        for _ in 0..n {
            let x = a.sample();
            assert_eq!(x, b.sample());
            differs |= x != c.sample();
            assert!((-0.2..0.2).contains(&x));
            sum += x;
            sq += x * x;
        }
        assert!(differs);
        let mean = sum / n as f64;
        let var = sq / n as f64 - mean * mean;
        // Uniform on [−a, a): mean 0, variance a²/3 (0.01333…); 5 standard errors of slack.
        assert!(
            mean.abs() < 5.0 * (0.04f64 / 3.0 / n as f64).sqrt(),
            "{mean}"
        );
        assert!((var - 0.04 / 3.0).abs() < 2e-4, "{var}");
        let mut z = UniformNoise::new(0.0, 1).unwrap();
        assert_eq!(z.sample(), 0.0);
    }

    #[test]
    fn six_axis_noise_per_axis_amplitude() {
        let amp = Vector6::new(0.2, 0.0, 1.0, 0.01, 0.02, 0.03);
        let mut n = UniformNoise6::new(amp, 7).unwrap();
        let mut m = UniformNoise6::new(amp, 7).unwrap();
        assert_eq!(n.amplitude(), amp);
        let mut max = Vector6::zeros();
        for _ in 0..10_000 {
            let s = n.sample();
            assert_eq!(s, m.sample());
            max = max.zip_map(&s, |m, v| m.max(v.abs()));
        }
        for i in 0..6 {
            assert!(max[i] <= amp[i]);
            assert!(max[i] >= 0.99 * amp[i]); // and it fills its range
        }
    }

    #[test]
    fn construction_refuses_bad_values() {
        assert!(matches!(
            Spring::new(-1.0, Contact::Unilateral).unwrap_err(),
            Error::OutOfRange {
                parameter: "ke",
                ..
            }
        ));
        assert!(matches!(
            Spring6::new(Vector6::repeat(f64::NAN), Contact::Bilateral).unwrap_err(),
            Error::NotFinite {
                parameter: "ke",
                ..
            }
        ));
        assert!(matches!(
            UniformNoise::new(-0.1, 0).unwrap_err(),
            Error::OutOfRange {
                parameter: "amplitude",
                ..
            }
        ));
        assert!(UniformNoise6::new(Vector6::repeat(f64::INFINITY), 0).is_err());
    }

    proptest! {
        #[test]
        fn unilateral_never_pulls_and_agrees_with_bilateral_in_compression(
            ke in 0.0f64..1e6, xe in -1.0f64..1.0, x in -1.0f64..1.0,
        ) {
            let u = Spring::new(ke, Contact::Unilateral).unwrap().force(xe, x);
            let b = Spring::new(ke, Contact::Bilateral).unwrap().force(xe, x);
            prop_assert!(u >= 0.0);
            prop_assert_eq!(u, b.max(0.0));
        }
    }
}
