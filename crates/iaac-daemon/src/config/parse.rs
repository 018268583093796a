//! From text to the typed run: TOML syntax, the merge over the default, and serde's refusals
//! (unknown keys, wrong types) turned into errors that name the key, the value and what is
//! allowed.

use iaac_core::profile::{PieceSpec, ProfileSpec};
use serde::Deserialize;
use serde::de::DeserializeOwned;
use toml::{Table, Value};

use super::error::{ConfigError, ConfigResult, MAX_MESSAGE, nearest, preview};

/// Parses TOML text into a table.
///
/// # Errors
/// A syntax error, as `(file)` with the parser's line, column and reason in one line.
pub(super) fn table(text: &str) -> ConfigResult<Table> {
    text.parse::<Table>().map_err(|e| {
        let why = e.message().to_string();
        let at = e
            .span()
            .map(|s| {
                let line = text[..s.start.min(text.len())].matches('\n').count() + 1;
                format!(" at line {line}")
            })
            .unwrap_or_default();
        ConfigError::with_message(
            "(file)",
            "",
            "valid TOML",
            format!("the file is not valid TOML{at}: {}", preview(why.trim())),
        )
    })
}

/// Merges `user` into `base`: tables key by key, arrays and scalars replaced, and a table whose
/// `kind` differs from the base's (a tagged union: filter, surface, profile) replaced whole.
pub(super) fn merge(base: &mut Table, user: Table) {
    for (key, value) in user {
        match (base.get_mut(&key), value) {
            (Some(Value::Table(b)), Value::Table(u)) if same_kind(b, &u) => merge(b, u),
            (_, value) => {
                base.insert(key, value);
            }
        }
    }
}

fn same_kind(base: &Table, user: &Table) -> bool {
    match (base.get("kind"), user.get("kind")) {
        (Some(b), Some(u)) => b == u,
        _ => true,
    }
}

/// The typed run from the merged document.
///
/// # Errors
/// An unknown key (with the nearest known one), a wrong type or a missing key, by path.
pub(super) fn deserialize<T: DeserializeOwned>(doc: Table) -> ConfigResult<T> {
    let shown = doc.clone();
    serde_path_to_error::deserialize(doc).map_err(|e| {
        let path = e.path().to_string();
        // serde's own sentence; the parser may add where it was on a line of its own.
        let why = e.into_inner().to_string();
        let why = why.lines().next().unwrap_or_default().trim();
        locate(&shown, &path, refusal(&shown, &path, why))
    })
}

/// serde's message as one of ours.
fn refusal(doc: &Table, path: &str, why: &str) -> ConfigError {
    let path = if path == "." {
        String::new()
    } else {
        path.to_string()
    };
    if let Some(rest) = why.strip_prefix("unknown field `") {
        return unknown_field(&path, rest);
    }
    if let Some(rest) = why.strip_prefix("missing field `") {
        let name = rest.split('`').next().unwrap_or(rest);
        let key = join(&path, name);
        return ConfigError::with_message(&key, "missing", "a value", format!("{key} is missing"));
    }
    if let Some(rest) = why.strip_prefix("unknown variant `") {
        let (given, expected) = split_expected(rest);
        let allowed = format!("one of {}", quoted(&expected));
        // A table where a name belongs: serde reads its key as the name.
        if let Some((key, table)) = table_for_name(doc, &path, &given) {
            return ConfigError::with_message(
                &key,
                &table,
                &allowed,
                format!("{key} = {table} is a table, not a name; allowed: {allowed}"),
            );
        }
        let key = variant_key(doc, &path, &given);
        let hint = nearest(
            &given,
            &expected.iter().map(String::as_str).collect::<Vec<_>>(),
        )
        .map(|n| format!(" (did you mean {n:?}?)"))
        .unwrap_or_default();
        return ConfigError::with_message(
            &key,
            format!("{given:?}"),
            &allowed,
            format!("{key} = {given:?} is unknown{hint}; allowed: {allowed}"),
        );
    }
    let value = lookup(doc, &path).map_or_else(|| "?".to_string(), render);
    let allowed = why
        .rsplit_once(", expected ")
        .map_or(why.to_string(), |(_, e)| e.to_string());
    ConfigError::new(
        if path.is_empty() { "(file)" } else { &path },
        value,
        allowed,
    )
}

fn unknown_field(path: &str, rest: &str) -> ConfigError {
    let (given, expected) = split_expected(rest);
    // The path names the unknown key itself, or (inside a tagged table) the table.
    let (key, path) = match path.rsplit_once('.') {
        Some((table, last)) if last == given => (path.to_string(), table.to_string()),
        None if path == given => (path.to_string(), String::new()),
        _ => (join(path, &given), path.to_string()),
    };
    let path = path.as_str();
    let names: Vec<&str> = expected.iter().map(String::as_str).collect();
    let hint = nearest(&given, &names)
        .map(|n| format!(" (did you mean `{n}`?)"))
        .unwrap_or_default();
    let hint = MOVED
        .iter()
        .find(|(old, _)| *old == key)
        .map_or(hint, |(_, new)| format!(" (it is {new} now)"));
    let section = if path.is_empty() {
        "the file".to_string()
    } else {
        format!("[{path}]")
    };
    let allowed = if names.is_empty() {
        "no keys".to_string()
    } else {
        names.join(", ")
    };
    let head = format!("{key} is not a key of {section}{hint}; allowed: ");
    // A large table's keys would make a long line: the message lists what fits (all of them
    // are in `allowed`).
    let mut listed = String::new();
    for (n, name) in names.iter().enumerate() {
        let sep = if n == 0 { "" } else { ", " };
        if head.len() + listed.len() + sep.len() + name.len() + 4 > MAX_MESSAGE {
            listed.push_str(", …");
            break;
        }
        listed.push_str(sep);
        listed.push_str(name);
    }
    let shown = if names.is_empty() {
        allowed.clone()
    } else {
        listed
    };
    ConfigError::with_message(&key, "", &allowed, format!("{head}{shown}"))
}

/// Keys of earlier files that have another name now (one name per quantity).
const MOVED: [(&str, &str); 4] = [
    ("arm.initial_deg", "bus.emulator.world.initial_deg"),
    (
        "bus.world",
        "bus.emulator (ecat-sim's tables: world, sensor, drives, faults)",
    ),
    (
        "sensor.scale",
        "the sensor's own calibration (the engine has no scale: remove it)",
    ),
    ("controller.filter.phase_rad", "phase"),
];

/// `X`, expected one of `a`, `b` → ("X", ["a", "b"]); also "expected `a` or `b`".
fn split_expected(rest: &str) -> (String, Vec<String>) {
    let given = rest.split('`').next().unwrap_or(rest).to_string();
    let expected = rest
        .split_once("expected")
        .map(|(_, tail)| {
            tail.split('`')
                .enumerate()
                .filter(|(i, _)| i % 2 == 1)
                .map(|(_, s)| s.to_string())
                .collect()
        })
        .unwrap_or_default();
    (given, expected)
}

/// Which key holds an unknown variant: the path itself when it is the string, else the key of
/// the table at the path whose value it is (`kind` first: inside a tagged table serde reports
/// the table).
fn variant_key(doc: &Table, path: &str, given: &str) -> String {
    let is_given = |v: &Value| v.as_str() == Some(given);
    match lookup(doc, path) {
        Some(v) if is_given(v) => path.to_string(),
        Some(Value::Table(t)) => {
            let hit = if t.get("kind").is_some_and(is_given) {
                Some("kind")
            } else {
                t.iter().find(|(_, v)| is_given(v)).map(|(k, _)| k.as_str())
            };
            hit.map_or_else(|| path.to_string(), |k| join(path, k))
        }
        _ => path.to_string(),
    }
}

/// Where a table stands for a name (`window = { x = 1 }`, read by serde as the name `x`): the
/// path itself, or its key whose value is a table with a key `given` (inside a tagged table
/// serde reports the table), with that table as TOML writes it.
fn table_for_name(doc: &Table, path: &str, given: &str) -> Option<(String, String)> {
    let holds = |v: &Value| v.as_table().is_some_and(|t| t.contains_key(given));
    let v = lookup(doc, path)?;
    if holds(v) && v.as_table().is_some_and(|t| !t.contains_key("kind")) {
        return Some((path.to_string(), render(v)));
    }
    let (k, inner) = v.as_table()?.iter().find(|(_, inner)| holds(inner))?;
    Some((join(path, k), render(inner)))
}

fn quoted(names: &[String]) -> String {
    names
        .iter()
        .map(|n| format!("{n:?}"))
        .collect::<Vec<_>>()
        .join(", ")
}

fn join(path: &str, name: &str) -> String {
    if path.is_empty() {
        name.to_string()
    } else {
        format!("{path}.{name}")
    }
}

/// The value at a path like `controller.ki[2]` (or `task.phases[1].fd`).
fn lookup<'a>(doc: &'a Table, path: &str) -> Option<&'a Value> {
    let mut parts = path.split('.');
    let first = parts.next()?;
    let mut cur = index(doc.get(name_of(first))?, first)?;
    for part in parts {
        cur = index(cur.as_table()?.get(name_of(part))?, part)?;
    }
    Some(cur)
}

fn name_of(part: &str) -> &str {
    part.split('[').next().unwrap_or(part)
}

fn index<'a>(mut v: &'a Value, part: &str) -> Option<&'a Value> {
    for idx in part.split('[').skip(1) {
        let i: usize = idx.trim_end_matches(']').parse().ok()?;
        v = v.as_array()?.get(i)?;
    }
    Some(v)
}

/// A value as TOML writes it, shortened.
fn render(v: &Value) -> String {
    preview(&v.to_string())
}

// ---- refusals inside a profile: serde reads a tagged table whole, so its error stops at the
// table; the piece or the profile that is wrong is found by reading each alone.

/// Keys whose value is a profile inside a tagged table (a task phase's `fd`).
const PROFILE_KEYS: [&str; 1] = ["fd"];

/// The refusal `error` at `path` of `doc`, located further when serde stopped at a tagged
/// table: in a profile of the table (a phase's `fd`), or in a piece of a piecewise profile (the
/// first refused alone is where it is).
pub(super) fn locate(doc: &Table, path: &str, error: ConfigError) -> ConfigError {
    let Some(Value::Table(t)) = lookup(doc, path) else {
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
    deserialize::<T>(doc)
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
