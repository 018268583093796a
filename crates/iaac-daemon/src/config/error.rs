//! A refused configuration: the key path, the value found (a short prefix of it) and what is
//! allowed, with one sentence that says it all.

use core::fmt::Display;

/// Longest part of a value an error quotes: a 300 000-element array must not become a 6 MB line.
const PREVIEW_CHARS: usize = 48;

/// Longest message a refusal writes, bytes: one line a terminal shows whole.
pub const MAX_MESSAGE: usize = 300;

/// Why a run configuration was refused. Every refusal names its key path as the file writes it
/// (`controller.ki[2]`, `task.phases[1].fd`), the value (at most a short prefix) and the allowed
/// range or choices; `message` is the one line a user reads.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{message}")]
pub struct ConfigError {
    /// Dotted key path with indices; `(file)` when the text is not TOML at all.
    pub key: String,
    /// The value found, as TOML writes it (shortened), or `missing`.
    pub value: String,
    /// What is allowed there.
    pub allowed: String,
    /// The whole sentence.
    pub message: String,
    /// Whether the refusal is the stability check's (the gains are in range; their sampled
    /// loop is unstable).
    pub unstable: bool,
}

impl ConfigError {
    /// `key = value is invalid; allowed: allowed`.
    pub fn new(key: impl Into<String>, value: impl Display, allowed: impl Into<String>) -> Self {
        let (key, value, allowed) = (key.into(), preview(&value.to_string()), allowed.into());
        let message = format!("{key} = {value} is invalid; allowed: {allowed}");
        Self {
            key,
            value,
            allowed,
            message,
            unstable: false,
        }
    }

    /// The same fields with a sentence of its own (which should name the key and the value).
    pub fn with_message(
        key: impl Into<String>,
        value: impl Display,
        allowed: impl Into<String>,
        message: impl Into<String>,
    ) -> Self {
        Self {
            key: key.into(),
            value: preview(&value.to_string()),
            allowed: allowed.into(),
            message: message.into(),
            unstable: false,
        }
    }

    /// The same refusal with the leading key `from` read as `to`: a profile checked on its own
    /// (as `profile`) is reported at the place it came from (`scenario.fd`).
    pub fn rekeyed(mut self, from: &str, to: &str) -> Self {
        if let Some(rest) = self.key.strip_prefix(from) {
            self.key = format!("{to}{rest}");
            if let Some(rest) = self.message.strip_prefix(from) {
                self.message = format!("{to}{rest}");
            }
        }
        self
    }

    /// The same refusal, marked as the stability check's.
    pub fn unstable(self) -> Self {
        Self {
            unstable: true,
            ..self
        }
    }
}

/// Result with a [`ConfigError`].
pub type ConfigResult<T> = Result<T, ConfigError>;

/// At most [`PREVIEW_CHARS`] characters of `text`, an ellipsis after a cut.
pub fn preview(text: &str) -> String {
    let mut chars = text.chars();
    let head: String = chars.by_ref().take(PREVIEW_CHARS).collect();
    if chars.next().is_some() {
        format!("{head}…")
    } else {
        head
    }
}

/// A number as messages print it: six significant digits like C's `%g` (`1e+12`, `0.005`,
/// `3200.5`), `inf`, `-inf`, `nan`.
pub fn num(x: f64) -> String {
    if x.is_nan() {
        return "nan".into();
    }
    if x.is_infinite() {
        return if x > 0.0 { "inf" } else { "-inf" }.into();
    }
    if x == 0.0 {
        return "0".into();
    }
    // Six significant digits, rounded once; the exponent after rounding decides the form.
    let sci = format!("{x:.5e}");
    let (mantissa, exp) = sci.split_once('e').unwrap_or((&sci, "0"));
    let exp: i32 = exp.parse().unwrap_or(0);
    let trim = |s: &str| {
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s.to_string()
        }
    };
    if !(-4..6).contains(&exp) {
        let sign = if exp < 0 { '-' } else { '+' };
        format!("{}e{sign}{:02}", trim(mantissa), exp.abs())
    } else {
        trim(&format!("{x:.*}", (5 - exp).max(0) as usize))
    }
}

/// The allowed name nearest to `given` for "did you mean": case-insensitive equality first (a
/// user who wrote `kI` means `ki`, not `k`), then the smallest edit distance (a swap of two neighbours counts one) within a third of
/// the name's length.
pub fn nearest<'a>(given: &str, allowed: &[&'a str]) -> Option<&'a str> {
    let lower = given.to_lowercase();
    if let Some(a) = allowed.iter().find(|a| a.to_lowercase() == lower) {
        return Some(a);
    }
    let close = allowed
        .iter()
        .map(|a| (strsim::osa_distance(&lower, &a.to_lowercase()), *a))
        .filter(|(d, a)| *d <= (a.len().max(given.len()) / 3).max(1))
        .min_by_key(|(d, _)| *d)
        .map(|(_, a)| a);
    // Else a name cut short or run on (`rate` for `rate_hz`).
    close.or_else(|| {
        allowed
            .iter()
            .filter(|a| {
                let a = a.to_lowercase();
                a.len() >= 3 && lower.len() >= 3 && (a.starts_with(&lower) || lower.starts_with(&a))
            })
            .min_by_key(|a| a.len().abs_diff(given.len()))
            .copied()
    })
}

/// A numeric range a check holds a key to, as the check states it: what [`RunConfig::ranges`]
/// reports, so that nothing outside the checks restates a range.
///
/// [`RunConfig::ranges`]: super::RunConfig::ranges
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Range {
    /// The key path, as a refusal names it (`controller.m[2]`).
    pub key: String,
    /// Lower end.
    pub low: f64,
    /// Upper end (`inf` for none).
    pub high: f64,
    /// Whether the lower end itself is refused.
    pub low_open: bool,
    /// Whether the upper end itself is refused.
    pub high_open: bool,
    /// Whether the value is a whole number.
    pub integer: bool,
}

std::thread_local! {
    /// The ranges the checks met on this thread while [`recording`] runs.
    static RECORDED: core::cell::RefCell<Option<Vec<Range>>> = const { core::cell::RefCell::new(None) };
}

/// Runs `f` and returns it with every range the checks it ran held a key to, in order.
pub(super) fn recording<T>(f: impl FnOnce() -> T) -> (T, Vec<Range>) {
    let outer = RECORDED.with(|r| r.replace(Some(Vec::new())));
    let out = f();
    let ranges = RECORDED.with(|r| r.replace(outer)).unwrap_or_default();
    (out, ranges)
}

/// Notes the range of `key` for [`recording`] (nothing when not recording).
pub(super) fn note(key: &str, low: f64, high: f64, open: (bool, bool), integer: bool) {
    RECORDED.with(|r| {
        if let Some(v) = r.borrow_mut().as_mut() {
            v.push(Range {
                key: key.to_string(),
                low,
                high,
                low_open: open.0,
                high_open: open.1,
                integer,
            });
        }
    });
}

/// Refuses a value that is not finite or outside [`lo`, `hi`] (either end open), by key.
/// The range is given in the key's `unit` as the file writes it (`"m/s"`, `"deg"`; `""` for
/// none).
pub fn ranged(
    key: &str,
    x: f64,
    lo: f64,
    hi: f64,
    open: (bool, bool),
    unit: &str,
) -> ConfigResult<f64> {
    note(key, lo, hi, open, false);
    let above = if open.0 { x > lo } else { x >= lo };
    let below = if open.1 { x < hi } else { x <= hi };
    if x.is_finite() && above && below {
        return Ok(x);
    }
    let left = if open.0 { '(' } else { '[' };
    let right = if open.1 || hi.is_infinite() { ')' } else { ']' };
    let unit = if unit.is_empty() {
        String::new()
    } else {
        format!(" {unit}")
    };
    Err(ConfigError::new(
        key,
        num(x),
        format!("{left}{}, {}{right}{unit}", num(lo), num(hi)),
    ))
}

/// Refuses an angular quantity in degrees (a speed, an acceleration: `unit`) outside (0, `hi`],
/// or so small that it is 0 in radians, the unit the engine takes it in.
pub fn positive_degrees(key: &str, x: f64, hi: f64, unit: &str) -> ConfigResult<f64> {
    ranged(key, x, 0.0, hi, (true, false), unit)?;
    if x.to_radians() > 0.0 {
        return Ok(x);
    }
    Err(ConfigError::new(
        key,
        num(x),
        format!(
            "(0, {}] {unit}, and not 0 once in radians (the engine's unit)",
            num(hi)
        ),
    ))
}

/// Refuses a value that is not finite and > 0 (in `unit`, as [`ranged`]).
pub fn positive(key: &str, x: f64, unit: &str) -> ConfigResult<f64> {
    ranged(key, x, 0.0, f64::INFINITY, (true, true), unit)
}

/// Refuses a whole number outside [`lo`, `hi`].
pub fn whole(key: &str, n: u64, lo: u64, hi: u64) -> ConfigResult<u64> {
    note(key, lo as f64, hi as f64, (false, false), true);
    if (lo..=hi).contains(&n) {
        Ok(n)
    } else {
        Err(ConfigError::new(
            key,
            n,
            format!("an integer from {lo} to {hi}"),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_print_as_percent_g() {
        for (x, want) in [
            (1e12, "1e+12"),
            (0.005, "0.005"),
            (3200.5, "3200.5"),
            (27000.0, "27000"),
            (1.0 / 3.0, "0.333333"),
            (-2.5e-7, "-2.5e-07"),
            (999999.5, "1e+06"),
            (f64::INFINITY, "inf"),
        ] {
            assert_eq!(num(x), want, "{x}");
        }
    }

    #[test]
    fn a_long_value_is_quoted_by_its_prefix() {
        let e = ConfigError::new("controller.m", "[1, 1, 1, ".repeat(10_000), "a number");
        assert!(e.message.len() < 200, "{}", e.message);
        assert!(e.value.ends_with('…'));
    }

    #[test]
    fn the_nearest_name_prefers_the_same_letters_in_another_case() {
        let gains = ["m", "b", "k", "ki", "u_max"];
        assert_eq!(nearest("kI", &gains), Some("ki"));
        assert_eq!(nearest("u_mx", &gains), Some("u_max"));
        assert_eq!(
            nearest("durration", &["duration", "rate_hz"]),
            Some("duration")
        );
        assert_eq!(nearest("rate", &["duration", "rate_hz"]), Some("rate_hz"));
        assert_eq!(nearest("zzzz", &gains), None);
    }
}
