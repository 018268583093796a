//! Profiles as the file writes them, refused at the deepest key that is wrong.
//!
//! A profile is a tagged table (`kind`), and serde reads a tagged table whole: its errors stop at
//! the profile's own key. So a refusal inside a piecewise profile is located again here, piece
//! by piece (`task.phases[1].fd.pieces[2].profile.kind`), and a parameter the core refuses is
//! named by the parameter's key (`….profile.t1`).

use iaac_core::profile::{PieceSpec, Profile, ProfileSpec};
use serde::Deserialize;
use toml::{Table, Value};

use super::error::{ConfigError, ConfigResult};
use super::parse;

/// A profile description from JSON text, its refusals by key under `key`.
pub fn from_json(json: &str, key: &str) -> ConfigResult<ProfileSpec> {
    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Wrapper {
        #[serde(deserialize_with = "iaac_core::profile::spec::number_or_spec")]
        profile: ProfileSpec,
    }
    let value: toml::Value = serde_json::from_str(json)
        .map_err(|e| ConfigError::new(key, json, format!("JSON text ({e})")))?;
    let mut doc = Table::new();
    doc.insert("profile".into(), value);
    let w: Wrapper = parse::deserialize(doc).map_err(|e| e.rekeyed("profile", key))?;
    build(&w.profile, key)?;
    Ok(w.profile)
}

/// Keys whose value is a profile inside a tagged table (a task phase's `fd`).
const PROFILE_KEYS: [&str; 1] = ["fd"];

/// The refusal `error` at `path` of `doc`, located further when serde stopped at a tagged
/// table: in a profile of the table (a phase's `fd`), or in a piece of a piecewise profile (the
/// first refused alone is where it is).
pub(super) fn locate(doc: &Table, path: &str, error: ConfigError) -> ConfigError {
    let Some(Value::Table(t)) = parse::lookup(doc, path) else {
        return error;
    };
    for key in PROFILE_KEYS {
        if let Some(profile) = t.get(key) {
            if let Err(e) = alone::<Alone>(profile) {
                return e.rekeyed("it", &join(path, key));
            }
        }
    }
    let Some(Value::Array(pieces)) = t.get("pieces") else {
        return error;
    };
    if t.get("kind").and_then(Value::as_str) != Some("piecewise") {
        return error;
    }
    for (i, piece) in pieces.iter().enumerate() {
        if let Err(e) = alone::<AlonePiece>(piece) {
            return e.rekeyed("it", &format!("{path}.pieces[{i}]"));
        }
    }
    error
}

/// Reads `value` alone, as the only key `it` of a document.
fn alone<T: serde::de::DeserializeOwned>(value: &Value) -> ConfigResult<T> {
    let mut doc = Table::new();
    doc.insert("it".into(), value.clone());
    parse::deserialize::<T>(doc)
}

fn join(path: &str, key: &str) -> String {
    if path.is_empty() { key.to_string() } else { format!("{path}.{key}") }
}

// Read only to be refused in place.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(dead_code)]
struct Alone {
    #[serde(deserialize_with = "iaac_core::profile::spec::number_or_spec")]
    it: ProfileSpec,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(dead_code)]
struct AlonePiece {
    it: PieceSpec,
}

/// The profile a description gives; a refusal names the piece and the parameter
/// (`task.phases[1].fd.pieces[0].profile.t1`).
pub(super) fn build(spec: &ProfileSpec, key: &str) -> ConfigResult<Profile> {
    if let ProfileSpec::Piecewise { pieces } = spec {
        for (i, piece) in pieces.iter().enumerate() {
            build(&piece.profile, &format!("{key}.pieces[{i}].profile"))?;
        }
    }
    spec.build().map_err(|e| {
        let at = match &e {
            _ if matches!(spec, ProfileSpec::Piecewise { .. }) => format!("{key}.pieces"),
            iaac_core::Error::NotFinite { parameter, .. }
            | iaac_core::Error::OutOfRange { parameter, .. }
            | iaac_core::Error::Conflict { parameter, .. } => format!("{key}.{parameter}"),
            _ => key.to_string(),
        };
        ConfigError::with_message(&at, "", "a valid profile", format!("{at}: {e}"))
    })
}
