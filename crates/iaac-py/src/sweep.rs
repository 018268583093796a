//! `iaac._core.sweep_batch`: many sweep points through one scenario template, reduced to metrics
//! in Rust with the GIL released (iaac_core::sweep). Columns in, columns out, so a batch crosses
//! the Python boundary as a dozen arrays, not as one object per point.

use iaac_core::environment::Contact;
use iaac_core::filter::Window;
use iaac_core::sweep::{FilterKind, Metrics, Point, Template, run_batch};
use numpy::{PyArray1, PyReadonlyArray1, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::errors::{IntoPyResult, value_error};
use crate::profile::PyProfile;

/// The float columns of a batch, in the order of [`Point`]'s fields (u_max: NaN for none).
const COLUMNS: [&str; 11] = [
    "m",
    "b",
    "k",
    "ki",
    "u_max",
    "dt",
    "ke",
    "noise",
    "surface_amplitude",
    "surface_frequency",
    "filter_cutoff",
];

fn filter_kind(filter: &str, taps: i64, window: &str, attenuation_db: f64) -> PyResult<FilterKind> {
    let window = match window {
        "rectangular" => Window::Rectangular,
        "hann" => Window::Hann,
        "hamming" => Window::Hamming,
        "blackman" => Window::Blackman,
        "kaiser" => Window::Kaiser { attenuation_db },
        other => {
            return Err(value_error(
                "fir_window",
                format!(
                    "= {other:?} is not known; allowed: \"rectangular\", \"hann\", \"hamming\", \"blackman\", \"kaiser\""
                ),
            ));
        }
    };
    match filter {
        "none" => Ok(FilterKind::None),
        "first_order" => Ok(FilterKind::FirstOrder),
        "fir" if taps >= 3 => Ok(FilterKind::Fir {
            taps: taps as usize,
            window,
        }),
        "fir" => Err(value_error(
            "fir_taps",
            format!("= {taps} is out of range; allowed: an integer >= 3"),
        )),
        other => Err(value_error(
            "filter",
            format!("= {other:?} is not known; allowed: \"none\", \"first_order\", \"fir\""),
        )),
    }
}

fn contact(name: &str) -> PyResult<Contact> {
    match name {
        "unilateral" => Ok(Contact::Unilateral),
        "bilateral" => Ok(Contact::Bilateral),
        other => Err(value_error(
            "contact",
            format!("= {other:?} is not known; allowed: \"unilateral\", \"bilateral\""),
        )),
    }
}

/// Runs a batch of sweep points through the section 4 loop with the cascade IAAC law and
/// returns their metrics as a dict of arrays (one value per point) plus `"error"`, a list with
/// the message of a refused point (its metrics NaN) or None.
///
/// `points` maps each of m, b, k, ki, u_max (NaN: no saturation), dt, ke, noise,
/// surface_amplitude, surface_frequency, filter_cutoff to a float64 array and `seed` to a uint64
/// array, all of one length. A task profile's scenario gives `fd`, `xd` and/or `surface`
/// (profiles replacing the step, the gap and the section 4 surface) and `phase_ends`; the error
/// bands of its phases come back as `phase_max_error` and `phase_rms_error`, flat float64 arrays
/// of n × len(phase_ends) values, point by point.
#[pyfunction(name = "sweep_batch")]
#[pyo3(signature = (
    points, *, duration = 30.0, force = 10.0, load_time = 0.0, hold_start = 5.0,
    surface_start = 10.0, gap = 0.0, contact = "unilateral", filter = "first_order", fir_taps = 31,
    fir_window = "hamming", fir_attenuation_db = 60.0, divergence_force = 5.0,
    settling_threshold = 0.02, fd = None, xd = None, surface = None, phase_ends = Vec::new(),
))]
// One parameter per argument of the Python signature above.
#[allow(clippy::too_many_arguments)]
pub fn sweep_batch<'py>(
    py: Python<'py>,
    points: &Bound<'py, PyDict>,
    duration: f64,
    force: f64,
    load_time: f64,
    hold_start: f64,
    surface_start: f64,
    gap: f64,
    contact: &str,
    filter: &str,
    fir_taps: i64,
    fir_window: &str,
    fir_attenuation_db: f64,
    divergence_force: f64,
    settling_threshold: f64,
    fd: Option<PyRef<'py, PyProfile>>,
    xd: Option<PyRef<'py, PyProfile>>,
    surface: Option<PyRef<'py, PyProfile>>,
    phase_ends: Vec<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let template = Template {
        duration,
        force,
        load_time,
        hold_start,
        surface_start,
        gap,
        contact: self::contact(contact)?,
        filter: filter_kind(filter, fir_taps, fir_window, fir_attenuation_db)?,
        divergence_force,
        settling_threshold,
        fd: fd.map(|p| p.inner.clone()),
        xd: xd.map(|p| p.inner.clone()),
        surface: surface.map(|p| p.inner.clone()),
        phase_ends,
    };
    template.validate().py()?;

    let mut columns: Vec<Vec<f64>> = Vec::with_capacity(COLUMNS.len());
    for name in COLUMNS {
        let item = points
            .get_item(name)?
            .ok_or_else(|| value_error("points", format!("has no column `{name}`")))?;
        let a: PyReadonlyArray1<'py, f64> = item
            .extract()
            .map_err(|_| value_error(name, "must be a one-dimensional float64 array"))?;
        columns.push(a.as_slice()?.to_vec());
    }
    let seed_item = points
        .get_item("seed")?
        .ok_or_else(|| value_error("points", "has no column `seed`"))?;
    let seeds: PyReadonlyArray1<'py, u64> = seed_item
        .extract()
        .map_err(|_| value_error("seed", "must be a one-dimensional uint64 array"))?;
    let n = seeds.len();
    for (name, c) in COLUMNS.iter().zip(&columns) {
        if c.len() != n {
            return Err(value_error(
                name,
                format!("has {} values; the column `seed` has {n}", c.len()),
            ));
        }
    }
    let seeds = seeds.as_slice()?.to_vec();
    let pts: Vec<Point> = (0..n)
        .map(|i| Point {
            m: columns[0][i],
            b: columns[1][i],
            k: columns[2][i],
            ki: columns[3][i],
            u_max: Some(columns[4][i]).filter(|u| !u.is_nan()),
            dt: columns[5][i],
            ke: columns[6][i],
            noise: columns[7][i],
            surface_amplitude: columns[8][i],
            surface_frequency: columns[9][i],
            filter_cutoff_hz: columns[10][i],
            seed: seeds[i],
        })
        .collect();

    let results = py.detach(|| run_batch(&template, &pts));

    let nan = Metrics {
        rise_time: f64::NAN,
        overshoot: f64::NAN,
        settling_time: f64::NAN,
        steady_state_error: f64::NAN,
        peak_force: f64::NAN,
        contact_time: f64::NAN,
        hold_max_error: f64::NAN,
        hold_rms_error: f64::NAN,
        track_max_error: f64::NAN,
        track_rms_error: f64::NAN,
        final_max_error: f64::NAN,
        diverged: true,
        phases: vec![(f64::NAN, f64::NAN); template.phase_ends.len()],
    };
    let metric = |f: fn(&Metrics) -> f64| -> Vec<f64> {
        results
            .iter()
            .map(|r| f(r.as_ref().unwrap_or(&nan)))
            .collect()
    };
    let out = PyDict::new(py);
    for (name, values) in [
        ("rise_time", metric(|m| m.rise_time)),
        ("overshoot", metric(|m| m.overshoot)),
        ("settling_time", metric(|m| m.settling_time)),
        ("steady_state_error", metric(|m| m.steady_state_error)),
        ("peak_force", metric(|m| m.peak_force)),
        ("contact_time", metric(|m| m.contact_time)),
        ("hold_max_error", metric(|m| m.hold_max_error)),
        ("hold_rms_error", metric(|m| m.hold_rms_error)),
        ("track_max_error", metric(|m| m.track_max_error)),
        ("track_rms_error", metric(|m| m.track_rms_error)),
        ("final_max_error", metric(|m| m.final_max_error)),
    ] {
        out.set_item(name, PyArray1::from_vec(py, values))?;
    }
    let (phase_max, phase_rms): (Vec<f64>, Vec<f64>) = results
        .iter()
        .flat_map(|r| r.as_ref().unwrap_or(&nan).phases.iter().copied())
        .unzip();
    out.set_item("phase_max_error", PyArray1::from_vec(py, phase_max))?;
    out.set_item("phase_rms_error", PyArray1::from_vec(py, phase_rms))?;
    let diverged: Vec<bool> = results
        .iter()
        .map(|r| r.as_ref().map_or(true, |m| m.diverged))
        .collect();
    out.set_item("diverged", PyArray1::from_vec(py, diverged))?;
    let errors = PyList::empty(py);
    for r in &results {
        match r {
            Ok(_) => errors.append(py.None())?,
            Err(e) => errors.append(e.to_string())?,
        }
    }
    out.set_item("error", errors)?;
    Ok(out)
}
