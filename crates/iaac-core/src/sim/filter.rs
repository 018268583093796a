//! The force filter of a scenario, as given and as resolved at the scenario's sample rate.

use crate::error::Error;
use crate::filter::{FirLowPass, FirstOrderLowPass};

/// The force filter of a scenario, between the noisy measurement and the law.
#[derive(Debug, Clone, PartialEq)]
pub enum FilterSpec {
    /// No filter: the law sees the noisy measurement.
    None,
    /// A designed FIR low-pass; its sample rate must be 1/dt. Design it once and clone it into
    /// many scenarios: the design (which measures its stop band) is the costly part.
    Fir(FirLowPass),
    /// A first-order low-pass of this cutoff, designed at the scenario's sample rate.
    FirstOrder {
        /// The cutoff in Hz, below the Nyquist frequency 1/(2 dt).
        cutoff_hz: f64,
    },
}

/// The filter resolved at the scenario's sample rate.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum ResolvedFilter {
    None,
    Fir(FirLowPass),
    FirstOrder { cutoff_hz: f64, sample_rate_hz: f64 },
}

impl ResolvedFilter {
    pub(super) fn spec(&self) -> FilterSpec {
        match self {
            ResolvedFilter::None => FilterSpec::None,
            ResolvedFilter::Fir(d) => FilterSpec::Fir(d.clone()),
            ResolvedFilter::FirstOrder { cutoff_hz, .. } => FilterSpec::FirstOrder {
                cutoff_hz: *cutoff_hz,
            },
        }
    }

    pub(super) fn resolve(spec: &FilterSpec, dt: f64) -> crate::Result<Self> {
        let fs = 1.0 / dt;
        Ok(match spec {
            FilterSpec::None => ResolvedFilter::None,
            FilterSpec::Fir(d) => {
                if ((d.sample_rate_hz() - fs) / fs).abs() > 1e-9 {
                    return Err(Error::Conflict {
                        parameter: "filter",
                        other: "dt",
                        reason: "the FIR design's sample rate must be 1/dt",
                    });
                }
                ResolvedFilter::Fir(d.clone())
            }
            FilterSpec::FirstOrder { cutoff_hz } => {
                FirstOrderLowPass::new(*cutoff_hz, fs)?;
                ResolvedFilter::FirstOrder {
                    cutoff_hz: *cutoff_hz,
                    sample_rate_hz: fs,
                }
            }
        })
    }
}
