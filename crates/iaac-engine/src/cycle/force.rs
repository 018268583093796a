//! The force path: this cycle's raw reading and the filter of the task-frame wrench.

use iaac_core::Vector6;
use iaac_core::filter::{Filter6, FirFilter6, FirstOrderLowPass6};

pub(super) enum Filter {
    None,
    First(FirstOrderLowPass6),
    Fir(FirFilter6),
}

impl Filter {
    pub(super) fn step(&mut self, x: &Vector6) -> Vector6 {
        match self {
            Self::None => *x,
            Self::First(f) => f.step(x),
            Self::Fir(f) => f.step(x),
        }
    }

    pub(super) fn reset_to(&mut self, x: &Vector6) {
        match self {
            Self::None => {}
            Self::First(f) => f.reset_to(x),
            Self::Fir(f) => f.reset_to(x),
        }
    }
}

/// This cycle's raw reading, as `Controller::read_force` took it.
#[derive(Clone, Copy)]
pub(super) struct Reading {
    /// A reading exists (the filter steps on it).
    pub(super) available: bool,
    /// It is new this cycle (it counts toward the tare and the stuck check).
    pub(super) new: bool,
    /// The source's status (0 valid).
    pub(super) status: u32,
    /// The external sample's age, ns (`u64::MAX`: none yet); `None` for the EtherCAT sensor.
    pub(super) age_ns: Option<u64>,
    /// The EtherCAT sensor's sample counter, when it maps one.
    pub(super) counter: Option<u16>,
}
