//! The force path: this cycle's raw reading from the force source, the wrench in the task frame
//! (`f = sign · R_flange · R_sensor · (raw − bias)`), its filter, and the bias the tare sets.

use iaac_core::Vector6;
use iaac_core::filter::{Filter6, FirFilter6, FirLowPass, FirstOrderLowPass, FirstOrderLowPass6};
use iaac_core::stability::Feedback;
use nalgebra::{Matrix3, Rotation3, Vector3};

use super::{CycleConfig, CycleInputs, FilterConfig, ForceSource};
use crate::pdi::Scales;

/// The force filter, built from [`FilterConfig`] at the cycle's rate.
pub(super) enum Filter {
    None,
    First(FirstOrderLowPass6),
    Fir(FirFilter6),
}

impl Filter {
    /// The filter `config` asks for.
    ///
    /// # Errors
    /// A cutoff or tap count the filter's design refuses.
    pub(super) fn build(config: &CycleConfig) -> crate::Result<Self> {
        let rate = 1e9 / config.period_ns as f64;
        Ok(match config.filter {
            FilterConfig::None => Self::None,
            FilterConfig::FirstOrder { cutoff_hz } => {
                Self::First(FirstOrderLowPass6::new(cutoff_hz, rate)?)
            }
            FilterConfig::Fir {
                cutoff_hz,
                taps,
                window,
            } => Self::Fir(FirLowPass::design(cutoff_hz, rate, taps, window)?.filter6()),
        })
    }

    fn step(&mut self, x: &Vector6) -> Vector6 {
        match self {
            Self::None => *x,
            Self::First(f) => f.step(x),
            Self::Fir(f) => f.step(x),
        }
    }

    fn reset_to(&mut self, x: &Vector6) {
        match self {
            Self::None => {}
            Self::First(f) => f.reset_to(x),
            Self::Fir(f) => f.reset_to(x),
        }
    }
}

/// The cycle's force filter as the stability analysis puts it in the loop's feedback (the
/// designed taps or the smoothing factor: exactly what [`Filter::build`] runs).
///
/// # Errors
/// A design the filter or the analysis refuses.
pub(super) fn feedback(config: &CycleConfig) -> crate::Result<Feedback> {
    let rate = 1e9 / config.period_ns as f64;
    Ok(match config.filter {
        FilterConfig::None => Feedback::DIRECT,
        FilterConfig::FirstOrder { cutoff_hz } => {
            Feedback::first_order(FirstOrderLowPass::new(cutoff_hz, rate)?.alpha())?
        }
        FilterConfig::Fir {
            cutoff_hz,
            taps,
            window,
        } => Feedback::fir(FirLowPass::design(cutoff_hz, rate, taps, window)?.taps())?,
    })
}

/// This cycle's raw reading, as [`Force::read`] took it.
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

/// The wrench from the source to the law.
pub(super) struct Force {
    source: ForceSource,
    /// The sensor's orientation in the flange frame.
    rotation: Matrix3<f64>,
    /// ±1 on the reading.
    sign: f64,
    /// Sensor-frame bias: configured, or the tare's.
    bias: Vector6,
    filter: Filter,
    /// The raw reading (sensor frame), held until a new one.
    raw: Vector6,
    /// The calibrated wrench in the task frame.
    task: Vector6,
    /// The filtered task-frame wrench: the `f` of the law.
    filtered: Vector6,
    /// External source: the counter of the last sample taken and when it was measured.
    ext_counter: Option<u64>,
    ext_stamp_ns: u64,
    /// The EtherCAT sensor's counter of the last new sample.
    sensor_counter: Option<u16>,
}

impl Force {
    /// The force path of `config`: its source, calibration and filter, nothing read yet.
    ///
    /// # Errors
    /// As [`Filter::build`].
    pub(super) fn new(config: &CycleConfig) -> crate::Result<Self> {
        Ok(Self {
            source: config.force_source,
            rotation: config.sensor.rotation,
            sign: config.sensor.sign,
            bias: Vector6::from_column_slice(&config.sensor.bias),
            filter: Filter::build(config)?,
            raw: Vector6::zeros(),
            task: Vector6::zeros(),
            filtered: Vector6::zeros(),
            ext_counter: None,
            ext_stamp_ns: 0,
            sensor_counter: None,
        })
    }

    /// The raw reading (sensor frame, N and N·m).
    pub(super) const fn raw(&self) -> &Vector6 {
        &self.raw
    }

    /// The calibrated, unfiltered wrench in the task frame.
    pub(super) const fn task(&self) -> &Vector6 {
        &self.task
    }

    /// The filtered task-frame wrench.
    pub(super) const fn filtered(&self) -> &Vector6 {
        &self.filtered
    }

    /// The sensor-frame bias in use.
    pub(super) const fn bias(&self) -> &Vector6 {
        &self.bias
    }

    /// Takes this cycle's raw reading: the EtherCAT sensor's PDO when the frame came back
    /// (`bus_fresh`), or the external source's sample when its counter moved.
    pub(super) fn read(
        &mut self,
        bus_fresh: bool,
        inputs: &CycleInputs,
        scales: &Scales,
    ) -> Reading {
        match self.source {
            ForceSource::EtherCat => self.read_ethercat(bus_fresh, inputs, scales),
            ForceSource::External => self.read_external(inputs),
        }
    }

    fn read_ethercat(&mut self, bus_fresh: bool, inputs: &CycleInputs, scales: &Scales) -> Reading {
        // A sample is new when its counter moved (every good frame for a sensor that maps
        // none): a sensor slower than the cycle repeats its sample, which is neither a new
        // reading for the tare nor a stuck sensor.
        let counter = inputs.sensor.counter;
        let new = bus_fresh && (counter.is_none() || counter != self.sensor_counter);
        if bus_fresh {
            let w = scales.wrench(&inputs.sensor.counts);
            self.raw = Vector6::from_column_slice(&w);
            self.sensor_counter = counter;
        }
        Reading {
            available: bus_fresh,
            new,
            status: u32::from(inputs.sensor.status),
            age_ns: None,
            counter,
        }
    }

    /// A repeated counter is old data: the wrench is kept and the age keeps growing from the
    /// last new sample's stamp, so a source that repeats itself goes stale.
    fn read_external(&mut self, inputs: &CycleInputs) -> Reading {
        let e = &inputs.external;
        let new = e.publications > 0 && self.ext_counter != Some(e.sample.counter);
        if new {
            self.ext_counter = Some(e.sample.counter);
            self.ext_stamp_ns = e.stamp_ns;
            self.raw = Vector6::from_column_slice(&e.sample.wrench);
        }
        let available = self.ext_counter.is_some();
        Reading {
            // Held between samples: the filter runs at the cycle rate on a zero-order hold of
            // the source.
            available,
            new,
            // An error report is never old news: the newest sample's status counts.
            status: if e.publications > 0 {
                e.sample.status
            } else {
                0
            },
            age_ns: Some(if available {
                e.wake_ns.saturating_sub(self.ext_stamp_ns)
            } else {
                u64::MAX
            }),
            counter: None,
        }
    }

    /// The task-frame wrench of a sensor-frame reading at the flange rotation `r_flange`.
    pub(super) fn to_task(&self, raw: &Vector6, r_flange: &Rotation3<f64>) -> Vector6 {
        let r = r_flange.matrix() * self.rotation * self.sign;
        let d = raw - self.bias;
        let f = r * Vector3::new(d[0], d[1], d[2]);
        let t = r * Vector3::new(d[3], d[4], d[5]);
        Vector6::new(f.x, f.y, f.z, t.x, t.y, t.z)
    }

    /// This cycle's task-frame wrench at the flange rotation `r_flange`, filtered when a reading
    /// is available; whether it is finite (the law trusts it).
    pub(super) fn calibrate(&mut self, reading: &Reading, r_flange: &Rotation3<f64>) -> bool {
        self.task = self.to_task(&self.raw, r_flange);
        let finite = self.task.iter().all(|v| v.is_finite());
        if finite && reading.available {
            self.filtered = self.filter.step(&self.task);
        }
        finite
    }

    /// Ends the tare: the new `bias` if there is one (none when the tare takes no samples), and
    /// the filter restarted at the current reading with it.
    pub(super) fn tared(&mut self, bias: Option<Vector6>, r_flange: &Rotation3<f64>) {
        if let Some(b) = bias {
            self.bias = b;
        }
        let w = self.to_task(&self.raw, r_flange);
        self.filter.reset_to(&w);
    }
}
