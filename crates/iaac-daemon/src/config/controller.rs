//! `[controller]`: the law, its force axes and gains (eq. (9)–(10)), the realization, the force
//! filter and the stiffness estimate the stability check judges the gains against.

use iaac_core::admittance::{AxisParams, Realization};
use iaac_core::filter::{FirLowPass, FirstOrderLowPass, Window};
use iaac_core::stability::Feedback;
use iaac_engine::cycle::FilterConfig;
use serde::{Deserialize, Serialize};

use super::error::{ConfigError, ConfigResult, note, num, positive, ranged, whole};
use super::value::{Axis, PerAxis, PerAxisOrInf};

/// Longest FIR the stability check can judge (iaac-core's `stability::MAX_TAPS`, odd).
pub const MAX_TAPS: u64 = 63;
/// Longest FIR accepted with `allow_unstable` (the check is then not made).
pub const MAX_TAPS_UNCHECKED: u64 = 1023;

/// The law.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Law {
    /// Integral adaptive admittance, eq. (9)–(14).
    Iaac,
    /// The admittance without integral action (ki is not used).
    Classical,
}

/// The realization of the law.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RealizationName {
    /// Integrator → saturation → Tustin admittance (the default).
    Cascade,
    /// Eq. (14) verbatim.
    Direct,
}

/// FIR windows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum WindowName {
    /// No taper.
    Rectangular,
    /// Hann.
    Hann,
    /// Hamming.
    Hamming,
    /// Blackman.
    Blackman,
    /// Kaiser, shaped for `attenuation_db`.
    Kaiser,
}

impl WindowName {
    /// The core's window; `attenuation_db` shapes the Kaiser window only.
    fn window(self, attenuation_db: f64) -> Window {
        match self {
            Self::Rectangular => Window::Rectangular,
            Self::Hann => Window::Hann,
            Self::Hamming => Window::Hamming,
            Self::Blackman => Window::Blackman,
            Self::Kaiser => Window::Kaiser { attenuation_db },
        }
    }
}

/// The Kaiser window's stop-band attenuation when the file gives none, dB.
pub const DEFAULT_KAISER_ATTENUATION_DB: f64 = 60.0;

fn default_attenuation() -> f64 {
    DEFAULT_KAISER_ATTENUATION_DB
}

/// `[controller.filter]`: the force filter between the wrench and the law.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Filter {
    /// No filter.
    None {},
    /// Windowed-sinc FIR low-pass: (taps − 1)/2 samples of delay.
    Fir {
        /// Cutoff, Hz.
        cutoff_hz: f64,
        /// Odd number of taps.
        taps: u64,
        /// Window.
        window: WindowName,
        /// The stop-band attenuation a Kaiser window is shaped for, dB (21 to 200; the other
        /// windows have their own).
        #[serde(default = "default_attenuation")]
        attenuation_db: f64,
    },
    /// First-order low-pass y += α (x − y).
    FirstOrder {
        /// Cutoff, Hz.
        cutoff_hz: f64,
    },
}

impl Filter {
    /// The filter's delay at low frequency, samples: (taps − 1)/2 for the FIR, (1 − α)/α for the
    /// first-order low-pass.
    pub fn delay_samples(&self, rate_hz: f64) -> f64 {
        match *self {
            Self::None {} => 0.0,
            Self::Fir { taps, .. } => (taps as f64 - 1.0) / 2.0,
            Self::FirstOrder { cutoff_hz } => {
                let alpha = -(-2.0 * core::f64::consts::PI * cutoff_hz / rate_hz).exp_m1();
                (1.0 - alpha) / alpha
            }
        }
    }

    /// The engine's filter.
    pub fn engine(&self) -> FilterConfig {
        match *self {
            Self::None {} => FilterConfig::None,
            Self::Fir {
                cutoff_hz,
                taps,
                window,
                attenuation_db,
            } => FilterConfig::Fir {
                cutoff_hz,
                taps: taps as usize,
                window: window.window(attenuation_db),
            },
            Self::FirstOrder { cutoff_hz } => FilterConfig::FirstOrder { cutoff_hz },
        }
    }

    /// The filter as the stability check puts it in the loop's feedback (the designed taps or
    /// the smoothing factor, exactly what the cycle runs).
    ///
    /// # Errors
    /// A design iaac-core refuses, named by the filter's keys.
    pub fn feedback(&self, rate_hz: f64) -> ConfigResult<Feedback> {
        let design = |e| self.design_error(e, rate_hz);
        match *self {
            Self::None {} => Ok(Feedback::DIRECT),
            Self::Fir {
                cutoff_hz,
                taps,
                window,
                attenuation_db,
            } => {
                let window = window.window(attenuation_db);
                let fir = FirLowPass::design(cutoff_hz, rate_hz, taps as usize, window)
                    .map_err(design)?;
                Feedback::fir(fir.taps()).map_err(design)
            }
            Self::FirstOrder { cutoff_hz } => {
                let lp = FirstOrderLowPass::new(cutoff_hz, rate_hz).map_err(design)?;
                Feedback::first_order(lp.alpha()).map_err(design)
            }
        }
    }

    /// Designs the filter as the engine's cycle does at `rate_hz` (with or without the
    /// stability check, which has its own limits).
    fn design(&self, rate_hz: f64) -> ConfigResult<()> {
        let design = |e| self.design_error(e, rate_hz);
        match *self {
            Self::None {} => Ok(()),
            Self::Fir {
                cutoff_hz,
                taps,
                window,
                attenuation_db,
            } => FirLowPass::design(
                cutoff_hz,
                rate_hz,
                taps as usize,
                window.window(attenuation_db),
            )
            .map(|_| ())
            .map_err(design),
            Self::FirstOrder { cutoff_hz } => FirstOrderLowPass::new(cutoff_hz, rate_hz)
                .map(|_| ())
                .map_err(design),
        }
    }

    /// iaac-core's refusal of the design, by the filter's key it names (`taps`, else the
    /// cutoff), with its value and iaac-core's reason.
    fn design_error(&self, e: iaac_core::Error, rate_hz: f64) -> ConfigError {
        let (name, value) = match (&e, self) {
            (
                iaac_core::Error::OutOfRange {
                    parameter: "taps", ..
                }
                | iaac_core::Error::Empty { parameter: "taps" },
                Self::Fir { taps, .. },
            ) => ("taps", (*taps).to_string()),
            (_, Self::Fir { cutoff_hz, .. } | Self::FirstOrder { cutoff_hz }) => {
                ("cutoff_hz", num(*cutoff_hz))
            }
            _ => ("kind", "\"none\"".to_string()),
        };
        let key = format!("controller.filter.{name}");
        let why = e.to_string();
        ConfigError::with_message(
            &key,
            &value,
            "a filter iaac-core can design",
            format!(
                "{key} = {value} gives no filter iaac-core can design at {} Hz: {why}",
                num(rate_hz)
            ),
        )
    }

    fn check(&self, rate_hz: f64, unchecked: bool) -> ConfigResult<()> {
        let nyquist = rate_hz / 2.0;
        let cutoff = |c: f64| {
            ranged(
                "controller.filter.cutoff_hz",
                c,
                0.0,
                nyquist,
                (true, true),
                "Hz",
            )
        };
        match *self {
            Self::None {} => {}
            Self::FirstOrder { cutoff_hz } => {
                cutoff(cutoff_hz)?;
            }
            Self::Fir {
                cutoff_hz,
                taps,
                attenuation_db,
                ..
            } => {
                cutoff(cutoff_hz)?;
                ranged(
                    "controller.filter.attenuation_db",
                    attenuation_db,
                    21.0,
                    200.0,
                    (false, false),
                    "dB",
                )?;
                let most = if unchecked {
                    MAX_TAPS_UNCHECKED
                } else {
                    MAX_TAPS
                };
                note(
                    "controller.filter.taps",
                    3.0,
                    most as f64,
                    (false, false),
                    true,
                );
                if taps < 3 || taps % 2 == 0 || taps > most {
                    let why = if unchecked {
                        String::new()
                    } else {
                        " (the stability check's reach; allow_unstable lifts it to 1023)".into()
                    };
                    return Err(ConfigError::new(
                        "controller.filter.taps",
                        taps,
                        format!("an odd number from 3 to {most}{why}"),
                    ));
                }
            }
        }
        // The design the cycle makes, which refuses a few more (a FIR whose transition band
        // reaches the Nyquist frequency).
        self.design(rate_hz)
    }
}

/// `[controller]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Controller {
    /// The law.
    pub law: Law,
    /// The force-controlled task axes.
    pub axes: Vec<Axis>,
    /// Virtual mass per axis, kg (or kg·m²).
    pub m: PerAxis,
    /// Virtual damping per axis, N·s/m.
    pub b: PerAxis,
    /// Virtual stiffness per axis, N/m.
    pub k: PerAxis,
    /// Integral gain per axis, 1/s (not used by the classical law).
    pub ki: PerAxis,
    /// Saturation of ef + ki ∫ef per axis, N (`"inf"`: none).
    pub u_max: PerAxisOrInf,
    /// The realization.
    pub realization: RealizationName,
    /// The force filter.
    pub filter: Filter,
    /// Contact stiffness estimate per axis for the stability check, N/m.
    pub ke: PerAxis,
    /// Run gains whose sampled loop is unstable.
    pub allow_unstable: bool,
}

impl Controller {
    /// The realization.
    pub fn realization(&self) -> Realization {
        match self.realization {
            RealizationName::Cascade => Realization::Cascade,
            RealizationName::Direct => Realization::Direct,
        }
    }

    /// The gains of axis `i` as the law takes them (ki = 0 for the classical law; no
    /// saturation for an infinite u_max).
    pub fn params(&self, i: usize) -> AxisParams {
        let u = self.u_max.get(i);
        AxisParams {
            m: self.m.get(i),
            b: self.b.get(i),
            k: self.k.get(i),
            ki: if self.law == Law::Classical {
                0.0
            } else {
                self.ki.get(i)
            },
            u_max: u.is_finite().then_some(u),
        }
    }

    /// The controlled axes' indices, in the file's order.
    pub fn axis_indices(&self) -> Vec<usize> {
        self.axes.iter().map(|a| a.index()).collect()
    }

    pub(super) fn check(&self, rate_hz: f64) -> ConfigResult<()> {
        if self.axes.is_empty() {
            return Err(ConfigError::new(
                "controller.axes",
                "[]",
                "a non-empty list of axis names x, y, z, rx, ry, rz",
            ));
        }
        for (n, a) in self.axes.iter().enumerate() {
            if self.axes[..n].contains(a) {
                return Err(ConfigError::new(
                    format!("controller.axes[{n}]"),
                    format!("{:?}", a.name()),
                    "each axis once",
                ));
            }
        }
        for i in 0..6 {
            positive(&format!("controller.m[{i}]"), self.m.get(i), "")?;
            positive(&format!("controller.b[{i}]"), self.b.get(i), "")?;
            ranged(
                &format!("controller.k[{i}]"),
                self.k.get(i),
                0.0,
                f64::INFINITY,
                (false, true),
                "",
            )?;
            ranged(
                &format!("controller.ki[{i}]"),
                self.ki.get(i),
                0.0,
                f64::INFINITY,
                (false, true),
                "",
            )?;
            let u = self.u_max.get(i);
            note(
                &format!("controller.u_max[{i}]"),
                0.0,
                f64::INFINITY,
                (true, false),
                false,
            );
            if u.is_nan() || u <= 0.0 {
                return Err(ConfigError::new(
                    format!("controller.u_max[{i}]"),
                    num(u),
                    "a number > 0, or \"inf\"",
                ));
            }
            positive(&format!("controller.ke[{i}]"), self.ke.get(i), "N/m")?;
        }
        if self.realization == RealizationName::Direct
            && let Some(i) = (0..6).find(|&i| self.u_max.get(i).is_finite())
        {
            return Err(ConfigError::new(
                format!("controller.u_max[{i}]"),
                num(self.u_max.get(i)),
                "\"inf\" with realization = \"direct\": eq. (14) fuses the PI stage and cannot saturate",
            ));
        }
        self.filter.check(rate_hz, self.allow_unstable)?;
        whole("controller.axes", self.axes.len() as u64, 1, 6)?;
        Ok(())
    }
}
