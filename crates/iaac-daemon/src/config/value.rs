//! The value shapes a run file writes besides plain numbers and strings: one number or six for
//! a per-axis quantity, `"inf"` for no saturation, `"auto"` for the stuck-sensor default, a CAN
//! channel that is a name or a number, and the task-frame axis names.

use core::fmt;

use serde::de::{self, Deserializer, SeqAccess, Visitor};
use serde::{Deserialize, Serialize, Serializer};

/// Task-frame axis names, in the order of the six-vectors.
pub const AXIS_NAMES: [&str; 6] = ["x", "y", "z", "rx", "ry", "rz"];

/// A task-frame axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Axis {
    /// Translation along x.
    X,
    /// Translation along y.
    Y,
    /// Translation along z.
    Z,
    /// Rotation about x.
    Rx,
    /// Rotation about y.
    Ry,
    /// Rotation about z.
    Rz,
}

impl Axis {
    /// Its index in a six-vector (x = 0 … rz = 5).
    pub const fn index(self) -> usize {
        self as usize
    }

    /// Its name.
    pub const fn name(self) -> &'static str {
        AXIS_NAMES[self as usize]
    }
}

/// A per-axis quantity: one number for all six axes, or six (x, y, z, rx, ry, rz). Numbers may be
/// `"inf"` where [`PerAxis::INF_ALLOWED`] says so (the saturation `u_max`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PerAxis<const INF: bool = false>(pub [f64; 6]);

/// A per-axis quantity that may be `"inf"`.
pub type PerAxisOrInf = PerAxis<true>;

impl<const INF: bool> PerAxis<INF> {
    /// Whether `"inf"` is a value.
    pub const INF_ALLOWED: bool = INF;

    /// The value of axis `i`.
    pub fn get(&self, i: usize) -> f64 {
        self.0[i]
    }
}

fn number<E: de::Error>(v: f64) -> Result<f64, E> {
    Ok(v)
}

struct PerAxisVisitor<const INF: bool>;

impl<'de, const INF: bool> Visitor<'de> for PerAxisVisitor<INF> {
    type Value = PerAxis<INF>;
    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if INF {
            f.write_str("one number or six (x, y, z, rx, ry, rz), each a number or \"inf\"")
        } else {
            f.write_str("one number or six (x, y, z, rx, ry, rz)")
        }
    }
    fn visit_f64<E: de::Error>(self, v: f64) -> Result<Self::Value, E> {
        Ok(PerAxis([number(v)?; 6]))
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> Result<Self::Value, E> {
        self.visit_f64(v as f64)
    }
    fn visit_u64<E: de::Error>(self, v: u64) -> Result<Self::Value, E> {
        self.visit_f64(v as f64)
    }
    fn visit_str<E: de::Error>(self, v: &str) -> Result<Self::Value, E> {
        match v {
            "inf" if INF => Ok(PerAxis([f64::INFINITY; 6])),
            _ => Err(E::invalid_value(de::Unexpected::Str(v), &self)),
        }
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
        let mut out = [0.0; 6];
        let mut n = 0;
        while let Some(v) = seq.next_element::<Number<INF>>()? {
            if n < 6 {
                out[n] = v.0;
            }
            n += 1;
        }
        if n != 6 {
            return Err(de::Error::invalid_length(n, &self));
        }
        Ok(PerAxis(out))
    }
}

impl<'de, const INF: bool> Deserialize<'de> for PerAxis<INF> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(PerAxisVisitor::<INF>)
    }
}

impl<const INF: bool> Serialize for PerAxis<INF> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let v: Vec<Number<INF>> = self.0.iter().map(|x| Number(*x)).collect();
        v.serialize(s)
    }
}

/// One number, or `"inf"` when `INF`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Number<const INF: bool>(pub f64);

struct NumberVisitor<const INF: bool>;

impl<'de, const INF: bool> Visitor<'de> for NumberVisitor<INF> {
    type Value = Number<INF>;
    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(if INF {
            "a number or \"inf\""
        } else {
            "a number"
        })
    }
    fn visit_f64<E: de::Error>(self, v: f64) -> Result<Self::Value, E> {
        Ok(Number(v))
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> Result<Self::Value, E> {
        Ok(Number(v as f64))
    }
    fn visit_u64<E: de::Error>(self, v: u64) -> Result<Self::Value, E> {
        Ok(Number(v as f64))
    }
    fn visit_str<E: de::Error>(self, v: &str) -> Result<Self::Value, E> {
        match v {
            "inf" if INF => Ok(Number(f64::INFINITY)),
            _ => Err(E::invalid_value(de::Unexpected::Str(v), &self)),
        }
    }
}

impl<'de, const INF: bool> Deserialize<'de> for Number<INF> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(NumberVisitor::<INF>)
    }
}

impl<const INF: bool> Serialize for Number<INF> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        if self.0.is_infinite() && self.0 > 0.0 {
            s.serialize_str("inf")
        } else {
            s.serialize_f64(self.0)
        }
    }
}

/// `"auto"` or a count.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AutoOr {
    /// The default for the situation (the key's docs say which).
    Auto,
    /// This count.
    Count(u64),
}

impl<'de> Deserialize<'de> for AutoOr {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = AutoOr;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("\"auto\" or an integer >= 0")
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<AutoOr, E> {
                u64::try_from(v)
                    .map(AutoOr::Count)
                    .map_err(|_| E::invalid_value(de::Unexpected::Signed(v), &self))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<AutoOr, E> {
                Ok(AutoOr::Count(v))
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<AutoOr, E> {
                match v {
                    "auto" => Ok(AutoOr::Auto),
                    _ => Err(E::invalid_value(de::Unexpected::Str(v), &self)),
                }
            }
        }
        d.deserialize_any(V)
    }
}

impl Serialize for AutoOr {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Self::Auto => s.serialize_str("auto"),
            Self::Count(n) => s.serialize_u64(*n),
        }
    }
}

/// A CAN channel: a name (`"can0"`, `"PCAN_USBBUS1"`, a multicast group) or a number.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Channel {
    /// A number (an adapter's index).
    Index(u64),
    /// A name.
    Name(String),
}

impl fmt::Display for Channel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Index(n) => write!(f, "{n}"),
            Self::Name(s) => write!(f, "{s:?}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, Deserialize)]
    struct T {
        b: PerAxis,
        u: PerAxisOrInf,
    }

    #[test]
    fn a_per_axis_value_is_one_number_or_six() {
        let t: T = toml::from_str("b = 300\nu = \"inf\"").unwrap();
        assert_eq!(t.b.0, [300.0; 6]);
        assert!(t.u.0.iter().all(|v| v.is_infinite()));
        let t: T =
            toml::from_str("b = [1, 2, 3, 4, 5, 6.5]\nu = [1, \"inf\", 1, 1, 1, 1]").unwrap();
        assert_eq!(t.b.0[5], 6.5);
        assert!(t.u.0[1].is_infinite());
        let e = toml::from_str::<T>("b = [1, 2, 3]\nu = 1")
            .unwrap_err()
            .to_string();
        assert!(e.contains("one number or six"), "{e}");
        assert!(toml::from_str::<T>("b = \"inf\"\nu = 1").is_err());
    }
}
