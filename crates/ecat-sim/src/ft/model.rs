//! A six-axis force/torque sensor: calibration matrix, counts per N and per N·m, tare (bias
//! command), seeded noise and bias, and the faults a real sensor shows — stuck readings,
//! NaN-like and saturated patterns, over range.
//!
//! The sensor samples the wrench it is given (in its own frame, [Fx Fy Fz Tx Ty Tz] in N and N·m)
//! every sample period and reports integer counts, a status word and a sample counter, the TxPDO
//! of [`crate::ft::ForceTorqueSensor`]. Reading = C · (w + bias + noise) − tare, clamped to
//! the rated range; noise is uniform in ±noise per channel (the paper's section 4 noise model),
//! drawn from a xoshiro256++ stream seeded at construction, so a run is reproducible.

use iaac_core::Vector6;
use nalgebra::Matrix6;
use rand_core::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::app::FtFault;
use crate::error::{AppError, non_negative, positive};

/// The status word's bits (a healthy sensor reports 0: the engine treats any other value as a
/// sensor error, so the status carries faults only; whether a tare is active is in
/// [`FtSensorModel::tared`]) and the NaN-like count pattern of an invalid sample, as the engine
/// reads them.
pub use iaac_proto::ft::{INVALID_COUNTS, status};

/// The sensor's parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FtParams {
    /// Counts per N of the force channels (object 0x2001).
    pub counts_per_newton: u32,
    /// Counts per N·m of the torque channels (object 0x2002).
    pub counts_per_newton_metre: u32,
    /// Rated force range, ± N.
    pub force_range: f64,
    /// Rated torque range, ± N·m.
    pub torque_range: f64,
    /// Noise half-width on the force channels, N (uniform).
    pub force_noise: f64,
    /// Noise half-width on the torque channels, N·m (uniform).
    pub torque_noise: f64,
    /// The sensor's own offset (zero drift) before tare, per channel.
    pub bias: Vector6,
    /// Sample period, ns.
    pub sample_period_ns: u64,
    /// Seed of the noise stream.
    pub seed: u64,
}

impl Default for FtParams {
    /// 1000 counts per N and per N·m (1 mN resolution, ±2.1 MN before i32 overflows), ±500 N and
    /// ±50 N·m rated, ±0.2 N / ±0.02 N·m noise, no bias, 1 kHz, seed 1.
    fn default() -> Self {
        FtParams {
            counts_per_newton: 1000,
            counts_per_newton_metre: 1000,
            force_range: 500.0,
            torque_range: 50.0,
            force_noise: 0.2,
            torque_noise: 0.02,
            bias: Vector6::zeros(),
            sample_period_ns: 1_000_000,
            seed: 1,
        }
    }
}

impl FtParams {
    /// Checks every parameter.
    pub fn validate(&self) -> Result<(), AppError> {
        positive("counts_per_newton", f64::from(self.counts_per_newton))?;
        positive(
            "counts_per_newton_metre",
            f64::from(self.counts_per_newton_metre),
        )?;
        positive("force_range", self.force_range)?;
        positive("torque_range", self.torque_range)?;
        non_negative("force_noise", self.force_noise)?;
        non_negative("torque_noise", self.torque_noise)?;
        for b in self.bias.iter() {
            crate::error::finite("bias", *b)?;
        }
        positive("sample_period_ns", self.sample_period_ns as f64)?;
        // Full scale must fit the i32 counts.
        let fs = (self.force_range * f64::from(self.counts_per_newton))
            .max(self.torque_range * f64::from(self.counts_per_newton_metre));
        if fs >= f64::from(i32::MAX) {
            return Err(AppError::OutOfRange {
                parameter: "force_range * counts_per_newton",
                value: fs,
                allowed: "full scale below 2^31 counts",
            });
        }
        Ok(())
    }
}

/// Longest run of samples one `advance` generates (a clock leap is not worth hours of noise).
pub const MAX_SAMPLES_PER_ADVANCE: u64 = 1_000_000;

/// The sensor.
#[derive(Debug, Clone)]
pub struct FtSensorModel {
    params: FtParams,
    calibration: Matrix6<f64>,
    tare: Vector6,
    tared: bool,
    rng: Xoshiro256PlusPlus,
    /// The last calibrated reading before tare, N and N·m.
    untared: Vector6,
    counts: [i32; 6],
    status: u16,
    counter: u16,
    fault: FtFault,
    next_sample_ns: u64,
    started: bool,
}

impl FtSensorModel {
    /// A sensor with identity calibration and no tare.
    pub fn new(params: FtParams) -> Result<Self, AppError> {
        params.validate()?;
        Ok(FtSensorModel {
            params,
            calibration: Matrix6::identity(),
            tare: Vector6::zeros(),
            tared: false,
            rng: Xoshiro256PlusPlus::seed_from_u64(params.seed),
            untared: Vector6::zeros(),
            counts: [0; 6],
            status: 0,
            counter: 0,
            fault: FtFault::None,
            next_sample_ns: 0,
            started: false,
        })
    }

    /// The parameters.
    pub fn params(&self) -> &FtParams {
        &self.params
    }

    /// The calibration matrix applied to the gauge wrench.
    pub fn calibration(&self) -> &Matrix6<f64> {
        &self.calibration
    }

    /// Replaces the calibration matrix (objects 0x2000:01..36, row-major). Non-finite entries
    /// are refused.
    pub fn set_calibration(&mut self, c: Matrix6<f64>) -> Result<(), AppError> {
        for v in c.iter() {
            crate::error::finite("calibration", *v)?;
        }
        self.calibration = c;
        Ok(())
    }

    /// Sets counts per N and per N·m (objects 0x2001/0x2002); refuses 0 and a full scale that
    /// would not fit 32 bits.
    pub fn set_scale(
        &mut self,
        counts_per_newton: u32,
        counts_per_newton_metre: u32,
    ) -> Result<(), AppError> {
        let p = FtParams {
            counts_per_newton,
            counts_per_newton_metre,
            ..self.params
        };
        p.validate()?;
        self.params = p;
        Ok(())
    }

    /// The bias command: from now on subtract the present reading, so an unloaded sensor reads 0.
    pub fn tare(&mut self) {
        self.tare = self.untared;
        self.tared = true;
    }

    /// Forgets the tare.
    pub fn clear_tare(&mut self) {
        self.tare = Vector6::zeros();
        self.tared = false;
    }

    /// Whether a tare is being subtracted.
    pub fn tared(&self) -> bool {
        self.tared
    }

    /// The tare being subtracted, N and N·m.
    pub fn tare_value(&self) -> &Vector6 {
        &self.tare
    }

    /// Makes the sensor show a fault (or heals it with [`FtFault::None`]).
    pub fn inject(&mut self, fault: FtFault) {
        self.fault = fault;
    }

    /// The fault shown.
    pub fn fault(&self) -> FtFault {
        self.fault
    }

    /// The six channels, counts.
    pub fn counts(&self) -> [i32; 6] {
        self.counts
    }

    /// The status word.
    pub fn status(&self) -> u16 {
        self.status
    }

    /// The sample counter (wraps at 2^16).
    pub fn counter(&self) -> u16 {
        self.counter
    }

    /// The last reading in N and N·m (counts divided by the scale).
    pub fn reading(&self) -> Vector6 {
        let mut r = Vector6::zeros();
        for i in 0..6 {
            r[i] = f64::from(self.counts[i]) / f64::from(self.scale(i));
        }
        r
    }

    fn scale(&self, channel: usize) -> u32 {
        if channel < 3 {
            self.params.counts_per_newton
        } else {
            self.params.counts_per_newton_metre
        }
    }

    fn range(&self, channel: usize) -> f64 {
        if channel < 3 {
            self.params.force_range
        } else {
            self.params.torque_range
        }
    }

    fn uniform(&mut self) -> f64 {
        // 53 random bits → [0, 1) → [−1, 1).
        ((self.rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)) * 2.0 - 1.0
    }

    /// Takes one sample of the true wrench `w` (sensor frame).
    pub fn sample(&mut self, w: &Vector6) {
        let mut noisy = *w + self.params.bias;
        for i in 0..6 {
            let amp = if i < 3 {
                self.params.force_noise
            } else {
                self.params.torque_noise
            };
            noisy[i] += amp * self.uniform();
        }
        self.untared = self.calibration * noisy;
        match self.fault {
            FtFault::Stuck { counter_frozen } => {
                if !counter_frozen {
                    self.counter = self.counter.wrapping_add(1);
                }
                return;
            }
            FtFault::NanLike => {
                self.counts = [INVALID_COUNTS; 6];
                self.status = status::INVALID | status::ERROR;
            }
            FtFault::Saturated => {
                for i in 0..6 {
                    self.counts[i] = if self.untared[i] < 0.0 {
                        -i32::MAX
                    } else {
                        i32::MAX
                    };
                }
                self.status = status::SATURATED | status::ERROR;
            }
            FtFault::OverRange => {
                for i in 0..6 {
                    let fs = self.range(i) * f64::from(self.scale(i));
                    self.counts[i] = (if self.untared[i] < 0.0 { -fs } else { fs }) as i32;
                }
                self.status = status::OVER_RANGE | status::ERROR;
            }
            FtFault::None => {
                let out = self.untared - self.tare;
                let mut st = 0;
                for i in 0..6 {
                    let range = self.range(i);
                    self.counts[i] = if out[i].is_nan() {
                        st |= status::INVALID;
                        INVALID_COUNTS
                    } else if out[i].abs() > range {
                        st |= status::OVER_RANGE;
                        (range.copysign(out[i]) * f64::from(self.scale(i))).round() as i32
                    } else {
                        (out[i] * f64::from(self.scale(i))).round() as i32
                    };
                }
                if st != 0 {
                    st |= status::ERROR;
                }
                self.status = st;
            }
        }
        self.counter = self.counter.wrapping_add(1);
    }

    /// Whether a sample is due at `now_ns` (so a caller can skip computing the wrench).
    pub fn due(&self, now_ns: u64) -> bool {
        !self.started || self.next_sample_ns <= now_ns
    }

    /// Takes the samples due up to `now_ns`, all of the wrench `w` (the world as it is now).
    pub fn advance(&mut self, now_ns: u64, w: &Vector6) {
        if !self.started {
            self.started = true;
            self.sample(w);
            self.next_sample_ns = now_ns + self.params.sample_period_ns;
            return;
        }
        let mut n = 0;
        while self.next_sample_ns <= now_ns && n < MAX_SAMPLES_PER_ADVANCE {
            self.sample(w);
            self.next_sample_ns += self.params.sample_period_ns;
            n += 1;
        }
        if self.next_sample_ns <= now_ns {
            // Skip the rest of a clock leap without sampling it.
            self.next_sample_ns = now_ns + self.params.sample_period_ns;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quiet() -> FtParams {
        FtParams {
            force_noise: 0.0,
            torque_noise: 0.0,
            ..FtParams::default()
        }
    }

    #[test]
    fn counts_scale_and_sign_follow_the_wrench() {
        let mut s = FtSensorModel::new(quiet()).unwrap();
        s.sample(&Vector6::new(1.5, -2.0, -10.0, 0.25, 0.0, -0.125));
        assert_eq!(s.counts(), [1500, -2000, -10_000, 250, 0, -125]);
        assert_eq!(s.status(), 0);
        assert_eq!(s.counter(), 1);
        s.set_scale(10_000, 100_000).unwrap();
        s.sample(&Vector6::new(1.0, 0.0, 0.0, 0.1, 0.0, 0.0));
        assert_eq!(s.counts()[0], 10_000);
        assert_eq!(s.counts()[3], 10_000);
        assert!(s.set_scale(0, 1).is_err());
        assert!(
            s.set_scale(10_000_000, 1).is_err(),
            "500 N · 1e7 counts/N overflows i32"
        );
    }

    #[test]
    fn calibration_matrix_mixes_channels() {
        let mut s = FtSensorModel::new(quiet()).unwrap();
        let mut c = Matrix6::identity();
        c[(0, 1)] = 0.5; // Fx picks up half of Fy
        c[(2, 2)] = -1.0; // Fz inverted
        s.set_calibration(c).unwrap();
        s.sample(&Vector6::new(1.0, 2.0, 3.0, 0.0, 0.0, 0.0));
        assert_eq!(&s.counts()[..3], &[2000, 2000, -3000]);
        c[(0, 0)] = f64::NAN;
        assert!(s.set_calibration(c).is_err());
    }

    #[test]
    fn tare_removes_bias_and_leaves_the_status_clean() {
        let p = FtParams {
            bias: Vector6::new(3.0, 0.0, -7.0, 0.1, 0.0, 0.0),
            ..FtParams::default()
        };
        let mut s = FtSensorModel::new(p).unwrap();
        s.sample(&Vector6::zeros());
        assert!(
            (s.reading()[2] + 7.0).abs() < 0.21,
            "bias shows before tare"
        );
        s.tare();
        let mut worst: f64 = 0.0;
        for _ in 0..1000 {
            s.sample(&Vector6::zeros());
            worst = worst.max(s.reading()[2].abs());
        }
        // What remains is noise: two uniform draws of ±0.2 N (the tared sample's and this one's).
        assert!(worst <= 0.4 + 1e-3, "{worst}");
        assert!(worst > 0.1, "noise is there");
        assert!(s.tared());
        assert_eq!(s.status(), 0, "a tare is no fault");
        s.clear_tare();
        s.sample(&Vector6::zeros());
        assert!(!s.tared());
    }

    #[test]
    fn noise_is_uniform_within_bounds_and_deterministic_under_a_seed() {
        let run = |seed| {
            let mut s = FtSensorModel::new(FtParams {
                seed,
                ..FtParams::default()
            })
            .unwrap();
            (0..2000)
                .map(|_| {
                    s.sample(&Vector6::new(0.0, 0.0, -5.0, 0.0, 0.0, 0.0));
                    s.counts()
                })
                .collect::<Vec<_>>()
        };
        let a = run(7);
        assert_eq!(a, run(7));
        assert_ne!(a, run(8));
        let z: Vec<f64> = a.iter().map(|c| f64::from(c[2]) / 1000.0 + 5.0).collect();
        assert!(z.iter().all(|e| e.abs() <= 0.2005));
        let mean = z.iter().sum::<f64>() / z.len() as f64;
        let var = z.iter().map(|e| (e - mean) * (e - mean)).sum::<f64>() / z.len() as f64;
        assert!(mean.abs() < 0.01, "{mean}");
        // Uniform ±a has variance a²/3 = 0.01333.
        assert!((var - 0.04 / 3.0).abs() < 0.0015, "{var}");
    }

    #[test]
    fn faults_show_their_patterns() {
        let mut s = FtSensorModel::new(quiet()).unwrap();
        let w = Vector6::new(10.0, -10.0, -20.0, 1.0, -1.0, 0.5);
        s.sample(&w);
        let before = s.counts();
        s.inject(FtFault::Stuck {
            counter_frozen: false,
        });
        s.sample(&(w * 2.0));
        assert_eq!(s.counts(), before);
        assert_eq!(s.status(), 0, "a stuck sensor does not say so");
        assert_eq!(s.counter(), 2);
        s.inject(FtFault::Stuck {
            counter_frozen: true,
        });
        s.sample(&w);
        assert_eq!(s.counter(), 2);
        s.inject(FtFault::NanLike);
        s.sample(&w);
        assert_eq!(s.counts(), [i32::MIN; 6]);
        assert_eq!(s.status(), status::INVALID | status::ERROR);
        s.inject(FtFault::Saturated);
        s.sample(&w);
        assert_eq!(
            s.counts(),
            [
                i32::MAX,
                -i32::MAX,
                -i32::MAX,
                i32::MAX,
                -i32::MAX,
                i32::MAX
            ]
        );
        assert_ne!(s.status() & status::SATURATED, 0);
        s.inject(FtFault::OverRange);
        s.sample(&w);
        assert_eq!(s.counts()[2], -500_000);
        assert_eq!(s.counts()[3], 50_000);
        s.inject(FtFault::None);
        s.sample(&w);
        assert_eq!(s.counts(), before);
        assert_eq!(s.status(), 0);
    }

    #[test]
    fn a_real_overload_clamps_and_flags() {
        let mut s = FtSensorModel::new(quiet()).unwrap();
        s.sample(&Vector6::new(0.0, 0.0, -800.0, 0.0, 0.0, 0.0));
        assert_eq!(s.counts()[2], -500_000);
        assert_eq!(s.status(), status::OVER_RANGE | status::ERROR);
        s.sample(&Vector6::new(0.0, 0.0, f64::NAN, 0.0, 0.0, 0.0));
        assert_eq!(s.counts()[2], INVALID_COUNTS);
        assert_ne!(s.status() & status::INVALID, 0);
    }

    #[test]
    fn advance_samples_at_the_sample_period() {
        let mut s = FtSensorModel::new(quiet()).unwrap();
        let w = Vector6::new(0.0, 0.0, -1.0, 0.0, 0.0, 0.0);
        s.advance(5_000_000, &w);
        assert_eq!(s.counter(), 1);
        assert!(!s.due(5_999_999));
        s.advance(5_999_999, &w);
        assert_eq!(s.counter(), 1);
        assert!(s.due(6_000_000));
        s.advance(6_000_000, &w);
        assert_eq!(s.counter(), 2);
        s.advance(16_000_000, &w);
        assert_eq!(s.counter(), 12);
        assert!(
            FtSensorModel::new(FtParams {
                force_range: -1.0,
                ..FtParams::default()
            })
            .is_err()
        );
    }
}
