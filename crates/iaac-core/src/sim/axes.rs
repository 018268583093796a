//! What the loop is generic over: a sample's value on every axis of a scenario, one `f64` for
//! the single-axis loop or a [`Vector6`] for the six-axis one, with the per-axis pieces that go
//! with it (profiles, springs, noise).

use core::fmt::Debug;
use core::ops::{Add, Sub};

use crate::Vector6;
use crate::environment::{Contact, Spring, Spring6, UniformNoise, UniformNoise6};
use crate::profile::Profile;

/// The constant 0 profile (what an axis follows where no profile is given).
pub(super) fn zero() -> Profile {
    Profile::constant(0.0).expect("0 is finite")
}

/// The axes of a scenario: `f64` (one axis, [`super::Scenario`]) or [`Vector6`] (six,
/// [`super::Scenario6`]). Sealed: the simulator implements it for these two only.
pub trait Axes: Lane {}

impl Axes for f64 {}
impl Axes for Vector6 {}

/// The per-axis operations of the loop and of a scenario's construction. Public in a private
/// module, so [`Axes`] is sealed and these stay out of the crate's API.
pub trait Lane: Copy + Debug + PartialEq + Add<Output = Self> + Sub<Output = Self> {
    /// Values per sample (the width of a trace's arrays per row).
    const WIDTH: usize;
    /// One profile per axis.
    type Profiles: Clone + Debug + PartialEq;
    /// The contact on every axis.
    type Spring: Copy + Debug + PartialEq;
    /// The measurement noise on every axis.
    type Noise;

    /// Profiles all 0.
    fn zero_profiles() -> Self::Profiles;
    /// The profiles' values at time `t`.
    fn eval(profiles: &Self::Profiles, t: f64) -> Self;
    /// The same value on every axis.
    fn splat(v: f64) -> Self;
    /// The axes' values, in order.
    fn values(&self) -> &[f64];
    /// The springs of stiffness `ke`.
    ///
    /// # Errors
    /// A stiffness negative or not finite.
    fn spring(ke: Self, contact: Contact) -> crate::Result<Self::Spring>;
    /// The contact force for the surface at `xe` and the tool at `x`, positive in compression.
    fn force(spring: &Self::Spring, xe: &Self, x: &Self) -> Self;
    /// Noise of half-width `amplitude` from `seed` (validated by the scenario).
    fn noise(amplitude: Self, seed: u64) -> Self::Noise;
    /// The next noise sample on every axis.
    fn sample(noise: &mut Self::Noise) -> Self;
    /// Appends the value to a trace array (within its reserved capacity).
    fn push_to(&self, array: &mut Vec<f64>);
}

impl Lane for f64 {
    const WIDTH: usize = 1;
    type Profiles = Profile;
    type Spring = Spring;
    type Noise = UniformNoise;

    fn zero_profiles() -> Profile {
        zero()
    }
    #[inline(always)]
    fn eval(profiles: &Profile, t: f64) -> f64 {
        profiles.eval(t)
    }
    fn splat(v: f64) -> f64 {
        v
    }
    fn values(&self) -> &[f64] {
        core::slice::from_ref(self)
    }
    fn spring(ke: f64, contact: Contact) -> crate::Result<Spring> {
        Spring::new(ke, contact)
    }
    #[inline(always)]
    fn force(spring: &Spring, xe: &f64, x: &f64) -> f64 {
        spring.force(*xe, *x)
    }
    fn noise(amplitude: f64, seed: u64) -> UniformNoise {
        UniformNoise::new(amplitude, seed).expect("validated")
    }
    #[inline(always)]
    fn sample(noise: &mut UniformNoise) -> f64 {
        noise.sample()
    }
    #[inline(always)]
    fn push_to(&self, array: &mut Vec<f64>) {
        array.push(*self);
    }
}

impl Lane for Vector6 {
    const WIDTH: usize = 6;
    type Profiles = [Profile; 6];
    type Spring = Spring6;
    type Noise = UniformNoise6;

    fn zero_profiles() -> [Profile; 6] {
        core::array::from_fn(|_| zero())
    }
    #[inline(always)]
    fn eval(profiles: &[Profile; 6], t: f64) -> Vector6 {
        Vector6::from_fn(|a, _| profiles[a].eval(t))
    }
    fn splat(v: f64) -> Vector6 {
        Vector6::repeat(v)
    }
    fn values(&self) -> &[f64] {
        self.as_slice()
    }
    fn spring(ke: Vector6, contact: Contact) -> crate::Result<Spring6> {
        Spring6::new(ke, contact)
    }
    #[inline(always)]
    fn force(spring: &Spring6, xe: &Vector6, x: &Vector6) -> Vector6 {
        spring.force(xe, x)
    }
    fn noise(amplitude: Vector6, seed: u64) -> UniformNoise6 {
        UniformNoise6::new(amplitude, seed).expect("validated")
    }
    #[inline(always)]
    fn sample(noise: &mut UniformNoise6) -> Vector6 {
        noise.sample()
    }
    #[inline(always)]
    fn push_to(&self, array: &mut Vec<f64>) {
        array.extend_from_slice(self.as_slice());
    }
}
