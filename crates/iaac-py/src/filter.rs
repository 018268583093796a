//! `iaac._core.FirFilter` and `FirstOrderLowPass`: the force filters, on six channels.

use iaac_core::filter::{Filter6, FirFilter6, FirLowPass, FirstOrderLowPass6, Window};
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;

use crate::convert::{batch6, vector, vector6, vector6_to_py};
use crate::errors::{IntoPyResult, value_error};

fn window(name: &str, attenuation_db: Option<f64>) -> PyResult<Window> {
    Ok(match (name, attenuation_db) {
        ("rectangular", None) => Window::Rectangular,
        ("hann", None) => Window::Hann,
        ("hamming", None) => Window::Hamming,
        ("blackman", None) => Window::Blackman,
        ("kaiser", Some(a)) => Window::Kaiser { attenuation_db: a },
        ("kaiser", None) => {
            return Err(value_error(
                "attenuation_db",
                "is required with window=\"kaiser\" (21 to 200 dB)",
            ));
        }
        (_, Some(_)) if ["rectangular", "hann", "hamming", "blackman"].contains(&name) => {
            return Err(value_error(
                "attenuation_db",
                "applies to window=\"kaiser\" only",
            ));
        }
        (other, _) => {
            return Err(value_error(
                "window",
                format!(
                    "= {other:?} is not known; allowed: \"hamming\" (default), \"blackman\", \"hann\", \"rectangular\", \"kaiser\""
                ),
            ));
        }
    })
}

fn window_name(w: Window) -> &'static str {
    match w {
        Window::Rectangular => "rectangular",
        Window::Hann => "hann",
        Window::Hamming => "hamming",
        Window::Blackman => "blackman",
        Window::Kaiser { .. } => "kaiser",
    }
}

/// Runs a six-channel filter over (N, 6) rows with the GIL released.
fn filter_rows<'py, F: Filter6 + Clone + Send>(
    f: &mut F,
    py: Python<'py>,
    x: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    batch6(py, "x", x, f, |f, input, output| {
        for (i, o) in input.iter().zip(output.iter_mut()) {
            *o = f.step(i);
        }
    })
}

/// step, filter and reset of a six-channel filter class (its field `state: impl Filter6`).
macro_rules! six_channel_filter_methods {
    ($class:ty) => {
        #[pymethods]
        impl $class {
            /// One sample on six channels: (6,) → (6,).
            fn step<'py>(
                &mut self,
                py: Python<'py>,
                x: &Bound<'py, PyAny>,
            ) -> PyResult<Bound<'py, PyArray1<f64>>> {
                let x = vector6("x", x)?;
                Ok(vector6_to_py(py, &self.state.step(&x)))
            }

            /// (N, 6) → (N, 6), continuing from the current state.
            fn filter<'py>(
                &mut self,
                py: Python<'py>,
                x: &Bound<'py, PyAny>,
            ) -> PyResult<Bound<'py, PyArray2<f64>>> {
                filter_rows(&mut self.state, py, x)
            }

            /// Returns the filter to rest.
            fn reset(&mut self) {
                self.state.reset();
            }
        }
    };
}

six_channel_filter_methods!(PyFirFilter);
six_channel_filter_methods!(PyFirstOrderLowPass);

/// A windowed-sinc FIR low-pass (unit DC gain, linear phase) on six channels.
#[pyclass(name = "FirFilter", module = "iaac._core")]
pub struct PyFirFilter {
    pub(crate) design: FirLowPass,
    state: FirFilter6,
}

#[pymethods]
impl PyFirFilter {
    #[new]
    #[pyo3(signature = (cutoff_hz, sample_rate_hz, taps, window = "hamming", attenuation_db = None))]
    fn new(
        cutoff_hz: f64,
        sample_rate_hz: f64,
        taps: i64,
        window: &str,
        attenuation_db: Option<f64>,
    ) -> PyResult<Self> {
        if taps < 0 {
            return Err(value_error(
                "taps",
                format!("= {taps} is out of range; allowed: an integer >= 3"),
            ));
        }
        let design = FirLowPass::design(
            cutoff_hz,
            sample_rate_hz,
            taps as usize,
            self::window(window, attenuation_db)?,
        )
        .py()?;
        let state = design.filter6();
        Ok(Self { design, state })
    }

    /// The filter coefficients (taps,), summing to 1.
    #[getter]
    fn taps<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.design.taps())
    }

    #[getter]
    fn cutoff_hz(&self) -> f64 {
        self.design.cutoff_hz()
    }

    #[getter]
    fn sample_rate_hz(&self) -> f64 {
        self.design.sample_rate_hz()
    }

    #[getter]
    fn window(&self) -> &'static str {
        window_name(self.design.window())
    }

    /// The stop-band attenuation the design reaches, in dB (measured on the design).
    #[getter]
    fn stopband_attenuation_db(&self) -> f64 {
        self.design.stopband_attenuation_db()
    }

    /// Frequency where the stop band begins, Hz.
    #[getter]
    fn stopband_edge_hz(&self) -> f64 {
        self.design.stopband_edge_hz()
    }

    /// Width of the transition band, Hz.
    #[getter]
    fn transition_width_hz(&self) -> f64 {
        self.design.transition_width_hz()
    }

    /// Group delay, (taps − 1)/2 samples.
    #[getter]
    fn group_delay_samples(&self) -> f64 {
        self.design.group_delay_samples()
    }

    /// |H(f)| at each frequency (Hz).
    fn gain<'py>(
        &self,
        py: Python<'py>,
        freq_hz: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let f = vector("freq_hz", freq_hz)?;
        Ok(PyArray1::from_vec(
            py,
            f.iter().map(|&f| self.design.gain_at(f)).collect(),
        ))
    }

    fn __repr__(&self) -> String {
        format!(
            "FirFilter(cutoff_hz={}, sample_rate_hz={}, taps={}, window={:?})",
            self.design.cutoff_hz(),
            self.design.sample_rate_hz(),
            self.design.len(),
            self.window()
        )
    }
}

/// A first-order low-pass y += α(x − y), α = 1 − exp(−2π fc / fs), on six channels.
#[pyclass(name = "FirstOrderLowPass", module = "iaac._core")]
pub struct PyFirstOrderLowPass {
    pub(crate) cutoff_hz: f64,
    pub(crate) sample_rate_hz: f64,
    state: FirstOrderLowPass6,
}

#[pymethods]
impl PyFirstOrderLowPass {
    #[new]
    fn new(cutoff_hz: f64, sample_rate_hz: f64) -> PyResult<Self> {
        let state = FirstOrderLowPass6::new(cutoff_hz, sample_rate_hz).py()?;
        Ok(Self {
            cutoff_hz,
            sample_rate_hz,
            state,
        })
    }

    #[getter]
    fn cutoff_hz(&self) -> f64 {
        self.cutoff_hz
    }

    #[getter]
    fn sample_rate_hz(&self) -> f64 {
        self.sample_rate_hz
    }
}
