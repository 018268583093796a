//! Profiles as the file writes them: read alone from JSON, and built with a refusal named by the
//! parameter's key (`task.phases[1].fd.pieces[0].profile.t1`). Serde's own refusals inside a
//! profile are located by `parse` (a tagged table is read whole).

use iaac_core::profile::{Profile, ProfileSpec};
use serde::Deserialize;
use toml::Table;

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
