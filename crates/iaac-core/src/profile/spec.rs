//! A [`Profile`] as data (feature `serde`): the one description that the daemon's JSON run
//! configuration and the emulator's TOML configuration both read, so the profile kinds and
//! their parameters are spelled once.
//!
//! The parameters are named for time (`at`, `t0`, `frequency_hz`); a reader that uses a profile
//! over distance (the emulator's surface heights) reads the same names as metres.
//!
//! A field holding a profile accepts a bare number as a constant when it is declared with
//! `#[serde(deserialize_with = "iaac_core::profile::spec::number_or_spec")]`.

use serde::de::{self, Deserializer, MapAccess, Visitor};
use serde::{Deserialize, Serialize};

use super::Profile;

/// The description of a [`Profile`]: its kind and parameters, as the configuration files
/// write it (`{ kind = "quintic", t0 = 0, t1 = 1, v0 = 0, v1 = 5 }`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum ProfileSpec {
    /// `value` everywhere.
    Constant {
        /// The value.
        value: f64,
    },
    /// `before` until `at`, `after` from then on.
    Step {
        /// Where the step is.
        at: f64,
        /// Value before.
        before: f64,
        /// Value after.
        after: f64,
    },
    /// `v0` until `t0`, then rising by `slope` per unit.
    Ramp {
        /// Start of the ramp.
        t0: f64,
        /// Value before it.
        v0: f64,
        /// Slope per unit of the axis.
        slope: f64,
    },
    /// `offset + amplitude·sin(2π·frequency_hz·t + phase)`.
    Sinusoid {
        /// Mean value.
        offset: f64,
        /// Amplitude.
        amplitude: f64,
        /// Cycles per unit of the axis (Hz over time, cycles per metre over distance), ≥ 0.
        frequency_hz: f64,
        /// Phase, rad.
        #[serde(default)]
        phase: f64,
    },
    /// A quintic (smooth) transition from `v0` at `t0` to `v1` at `t1`.
    Quintic {
        /// Start.
        t0: f64,
        /// End (> t0).
        t1: f64,
        /// Value before.
        v0: f64,
        /// Value after.
        v1: f64,
    },
    /// Pieces, each from its start on (local axis 0 at its start), starts strictly increasing.
    Piecewise {
        /// The pieces.
        pieces: Vec<PieceSpec>,
    },
}

/// One piece of a [`ProfileSpec::Piecewise`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PieceSpec {
    /// Where the piece starts (the first at 0).
    pub start: f64,
    /// Its profile (a bare number is a constant).
    #[serde(deserialize_with = "number_or_spec")]
    pub profile: ProfileSpec,
}

impl ProfileSpec {
    /// The profile it describes.
    ///
    /// # Errors
    /// A parameter [`Profile`]'s constructors refuse (non-finite, `t1 ≤ t0`, pieces not
    /// increasing, ...).
    pub fn build(&self) -> crate::Result<Profile> {
        match self {
            Self::Constant { value } => Profile::constant(*value),
            Self::Step { at, before, after } => Profile::step(*at, *before, *after),
            Self::Ramp { t0, v0, slope } => Profile::ramp(*t0, *v0, *slope),
            Self::Sinusoid {
                offset,
                amplitude,
                frequency_hz,
                phase,
            } => Profile::sinusoid(*offset, *amplitude, *frequency_hz, *phase),
            Self::Quintic { t0, t1, v0, v1 } => Profile::quintic(*t0, *t1, *v0, *v1),
            Self::Piecewise { pieces } => {
                let built = pieces
                    .iter()
                    .map(|p| Ok((p.start, p.profile.build()?)))
                    .collect::<crate::Result<Vec<_>>>()?;
                Profile::piecewise(built)
            }
        }
    }
}

/// Reads a profile field that accepts a bare number (a constant) or a profile table.
///
/// # Errors
/// Anything else, or a table [`ProfileSpec`] refuses.
pub fn number_or_spec<'de, D: Deserializer<'de>>(d: D) -> Result<ProfileSpec, D::Error> {
    struct NumberOrSpec;
    impl<'de> Visitor<'de> for NumberOrSpec {
        type Value = ProfileSpec;
        fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            f.write_str("a number (a constant) or a profile table with a `kind`")
        }
        fn visit_f64<E: de::Error>(self, value: f64) -> Result<ProfileSpec, E> {
            Ok(ProfileSpec::Constant { value })
        }
        fn visit_i64<E: de::Error>(self, v: i64) -> Result<ProfileSpec, E> {
            self.visit_f64(v as f64)
        }
        fn visit_u64<E: de::Error>(self, v: u64) -> Result<ProfileSpec, E> {
            self.visit_f64(v as f64)
        }
        fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<ProfileSpec, A::Error> {
            ProfileSpec::deserialize(de::value::MapAccessDeserializer::new(map))
        }
    }
    d.deserialize_any(NumberOrSpec)
}
