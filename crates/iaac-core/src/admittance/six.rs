//! The six-axis law (x, y, z, rx, ry, rz) with diagonal parameters.

use super::cascade::Cascade;
use super::coefficients::Coefficients;
use super::direct::DirectForm;
use super::lanes::CascadeLanes;
use super::params::{AxisParams, ParamNames, check_dt};
use crate::error::{Error, axis as check_axis};
use crate::{AxisLaw, SixAxisLaw, Vector6};

/// Which realization of the single-axis law runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Realization {
    /// Integrator → saturation with anti-windup → second-order Tustin admittance ([`Cascade`]).
    /// Accurate in float64 and able to saturate; the default.
    #[default]
    Cascade,
    /// Eq. (14) verbatim ([`DirectForm`]); no saturation.
    Direct,
}

/// Field names per axis, so that an error says which axis was refused (`"rz.ki"`).
const AXIS_NAMES: [ParamNames; 6] = [
    ["x.m", "x.b", "x.k", "x.ki", "x.u_max"],
    ["y.m", "y.b", "y.k", "y.ki", "y.u_max"],
    ["z.m", "z.b", "z.k", "z.ki", "z.u_max"],
    ["rx.m", "rx.b", "rx.k", "rx.ki", "rx.u_max"],
    ["ry.m", "ry.b", "ry.k", "ry.ki", "ry.u_max"],
    ["rz.m", "rz.b", "rz.k", "rz.ki", "rz.u_max"],
];

// Both variants are a few hundred bytes held inline on purpose: the bank is built once and
// stepped every cycle, and a Box would add an indirection to the hot path.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
enum Bank {
    /// The six cascades in lanes (structure of arrays), stepped together: the per-sample path
    /// is packed SIMD across the axes, bit for bit the six scalar cascades.
    Cascade(CascadeLanes<6>),
    Direct([DirectForm; 6]),
}

/// IAAC on six independent axes, eq. (9) with diagonal M, B, K, Ki, on fixed-size types.
///
/// `step` maps the force error Ef = F − Fd (task frame) to the pose correction Ex = Xr − Xd.
/// Axes can be disabled (a disabled axis outputs 0 and is held at rest) and re-parameterized
/// between samples without a jump in Ex.
#[derive(Debug, Clone, PartialEq)]
pub struct IntegralAdmittance {
    bank: Bank,
    enabled: [bool; 6],
    dt: f64,
}

impl IntegralAdmittance {
    /// Six axes with their own parameters, at rest and all enabled. Refuses `dt` ≤ 0, any
    /// invalid parameter (named per axis, e.g. `z.ki`) and `u_max` with [`Realization::Direct`].
    pub fn new(params: [AxisParams; 6], dt: f64, realization: Realization) -> crate::Result<Self> {
        let dt = check_dt(dt)?;
        let bank = match realization {
            Realization::Cascade => Bank::Cascade(CascadeLanes::from_axes(try_array(|i| {
                Cascade::new_as(params[i], dt, &AXIS_NAMES[i])
            })?)),
            Realization::Direct => Bank::Direct(try_array(|i| {
                DirectForm::new_as(params[i], dt, &AXIS_NAMES[i])
            })?),
        };
        Ok(Self {
            bank,
            enabled: [true; 6],
            dt,
        })
    }

    /// The same parameters on all six axes.
    pub fn uniform(params: AxisParams, dt: f64, realization: Realization) -> crate::Result<Self> {
        Self::new([params; 6], dt, realization)
    }

    /// One sample in place: ex(n) from ef(n). Disabled axes write 0.
    #[inline]
    pub fn step_mut(&mut self, ef: &Vector6, ex: &mut Vector6) {
        match &mut self.bank {
            Bank::Cascade(lanes) => step_lanes(lanes, &self.enabled, ef, ex),
            Bank::Direct(axes) => step_bank(axes, &self.enabled, ef, ex),
        }
    }

    /// Runs a whole record through the law, sample by sample, from the current state.
    /// Refuses slices of different lengths.
    pub fn filter_mut(&mut self, ef: &[Vector6], ex: &mut [Vector6]) -> crate::Result<()> {
        if ef.len() != ex.len() {
            return Err(Error::Length {
                parameter: "ex",
                expected: ef.len(),
                got: ex.len(),
            });
        }
        // One match for the whole record, so the loop body is the bare step.
        let enabled = &self.enabled;
        match &mut self.bank {
            Bank::Cascade(lanes) if *enabled == [true; 6] => {
                // Every axis enabled (the usual case): the whole record in one loop whose
                // state stays in registers. A `Vector6` holds its column as `[[f64; 6]; 1]`.
                let rows = ef.iter().zip(ex.iter_mut());
                lanes.filter(rows.map(|(e, x)| (&e.data.0[0], &mut x.data.0[0])));
            }
            Bank::Cascade(lanes) => {
                for (e, x) in ef.iter().zip(ex.iter_mut()) {
                    step_lanes(lanes, enabled, e, x);
                }
            }
            Bank::Direct(axes) => {
                for (e, x) in ef.iter().zip(ex.iter_mut()) {
                    step_bank(axes, enabled, e, x);
                }
            }
        }
        Ok(())
    }

    /// Enables or disables one axis. Disabling resets that axis to rest; it then outputs 0 until
    /// re-enabled, when it starts from rest (ex continues from 0, so there is no jump).
    pub fn set_enabled(&mut self, axis: usize, enabled: bool) -> crate::Result<()> {
        let axis = check_axis(axis)?;
        if !enabled {
            match &mut self.bank {
                Bank::Cascade(lanes) => lanes.with(axis, AxisLaw::reset),
                Bank::Direct(axes) => axes[axis].reset(),
            }
        }
        self.enabled[axis] = enabled;
        Ok(())
    }

    /// Whether each axis is enabled.
    pub fn enabled(&self) -> [bool; 6] {
        self.enabled
    }

    /// New parameters for one axis, between samples and bumpless: the cascade keeps ex, ėx and
    /// the integral (a lower u_max clamps the integral into it); the direct form keeps its ef and
    /// ex histories, so ex continues without a jump. Refuses invalid parameters and `u_max` with
    /// the direct form; on refusal nothing changes.
    pub fn set_params(&mut self, axis: usize, params: AxisParams) -> crate::Result<()> {
        let axis = check_axis(axis)?;
        let names = &AXIS_NAMES[axis];
        match &mut self.bank {
            Bank::Cascade(lanes) => {
                // On refusal the lane is put back unchanged (set_params_as checks first).
                lanes.with(axis, |c| c.set_params_as(params, names))
            }
            Bank::Direct(axes) => axes[axis].set_params_as(params, names),
        }
    }

    /// Checks one axis' new parameters as [`IntegralAdmittance::set_params`] would, and
    /// against [`AxisParams::check_sampled`] at this law's period, without changing anything.
    pub fn check_sampled(&self, axis: usize, params: &AxisParams) -> crate::Result<()> {
        let axis = check_axis(axis)?;
        params.check_sampled_as(self.dt, &AXIS_NAMES[axis])?;
        if self.realization() == Realization::Direct {
            super::params::refuse_u_max(AXIS_NAMES[axis][4], params)?;
        }
        Ok(())
    }

    /// Continues one axis from ex = `x`, ėx = `v` (back-calculation after a limit downstream:
    /// see [`Cascade::continue_from`]); a disabled axis stays at rest.
    pub fn continue_from(&mut self, axis: usize, x: f64, v: f64) -> crate::Result<()> {
        let axis = check_axis(axis)?;
        if self.enabled[axis] {
            match &mut self.bank {
                Bank::Cascade(lanes) => lanes.with(axis, |c| c.continue_from(x, v)),
                Bank::Direct(axes) => axes[axis].continue_from(x, v),
            }
        }
        Ok(())
    }

    /// The parameters of one axis.
    pub fn params(&self, axis: usize) -> crate::Result<AxisParams> {
        let axis = check_axis(axis)?;
        Ok(match &self.bank {
            Bank::Cascade(lanes) => lanes.get(axis).params(),
            Bank::Direct(axes) => axes[axis].params(),
        })
    }

    /// The coefficients (13) of one axis (the same law in either realization).
    pub fn coefficients(&self, axis: usize) -> crate::Result<Coefficients> {
        Coefficients::of(&self.params(axis)?, self.dt)
    }

    /// The sample period T.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The realization that runs.
    pub fn realization(&self) -> Realization {
        match self.bank {
            Bank::Cascade(_) => Realization::Cascade,
            Bank::Direct(_) => Realization::Direct,
        }
    }

    /// Per axis, the last input sat(ef + z) of the admittance stage (cascade only; the direct
    /// form has no such signal).
    pub fn u(&self) -> Option<Vector6> {
        match &self.bank {
            Bank::Cascade(lanes) => Some(Vector6::from_fn(|i, _| lanes.get(i).u())),
            Bank::Direct(_) => None,
        }
    }

    /// Per axis, the integral state z = ki ∫ ef (cascade only).
    pub fn integral(&self) -> Option<Vector6> {
        match &self.bank {
            Bank::Cascade(lanes) => Some(Vector6::from_fn(|i, _| lanes.get(i).integral())),
            Bank::Direct(_) => None,
        }
    }

    /// Per axis, whether the last sample was clipped by u_max (always false for the direct form).
    pub fn saturated(&self) -> [bool; 6] {
        match &self.bank {
            Bank::Cascade(lanes) => core::array::from_fn(|i| lanes.get(i).saturated()),
            Bank::Direct(_) => [false; 6],
        }
    }
}

impl SixAxisLaw for IntegralAdmittance {
    #[inline]
    fn step(&mut self, ef: &Vector6) -> Vector6 {
        let mut ex = Vector6::zeros();
        self.step_mut(ef, &mut ex);
        ex
    }

    /// All axes back to rest; which axes are enabled is kept.
    fn reset(&mut self) {
        match &mut self.bank {
            Bank::Cascade(lanes) => lanes.reset(),
            Bank::Direct(axes) => axes.iter_mut().for_each(AxisLaw::reset),
        }
    }
}

#[inline(always)]
fn step_bank<L: AxisLaw>(axes: &mut [L; 6], enabled: &[bool; 6], ef: &Vector6, ex: &mut Vector6) {
    for i in 0..6 {
        ex[i] = if enabled[i] { axes[i].step(ef[i]) } else { 0.0 };
    }
}

/// The cascade bank's sample. A disabled axis is stepped with ef = 0 from rest, which keeps it
/// exactly at rest (every product and sum of the step is then +0), and writes 0; with every axis
/// enabled (the usual case) there is nothing to mask.
#[inline(always)]
fn step_lanes(lanes: &mut CascadeLanes<6>, enabled: &[bool; 6], ef: &Vector6, ex: &mut Vector6) {
    let ef = &ef.data.0[0];
    let ex = &mut ex.data.0[0];
    if *enabled == [true; 6] {
        *ex = lanes.step(ef);
        return;
    }
    let input: [f64; 6] = core::array::from_fn(|i| if enabled[i] { ef[i] } else { 0.0 });
    let out = lanes.step(&input);
    for i in 0..6 {
        ex[i] = if enabled[i] { out[i] } else { 0.0 };
    }
}

/// Builds six values, stopping at the first error.
pub(crate) fn try_array<T>(mut f: impl FnMut(usize) -> crate::Result<T>) -> crate::Result<[T; 6]> {
    Ok([f(0)?, f(1)?, f(2)?, f(3)?, f(4)?, f(5)?])
}
