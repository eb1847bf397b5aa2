//! Seeded measurement noise: the measured joints are the true ones plus independent zero-mean
//! Gaussian noise of standard deviation `σ` per joint and cycle, drawn from a seeded
//! [`StdRng`] (Box–Muller), so a noisy run reproduces exactly.
//!
//! The controller starts every OCP from its command state, not from the measurement
//! (`docs/ocp.md`); the measurement only enters its deviation check (`flags::DEVIATION`). Noise
//! therefore tests that check and the robustness of the interface, not the tracking.

use nalgebra::Vector6;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// Standard deviation and seed of the measurement noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoiseSettings {
    /// Standard deviation per joint, rad (non-negative).
    pub std_dev: f64,
    /// Seed of the random number generator.
    pub seed: u64,
}

/// A seeded source of measurement noise.
#[derive(Debug, Clone)]
pub struct MeasurementNoise {
    std_dev: f64,
    rng: StdRng,
}

impl MeasurementNoise {
    /// Noise with the given settings.
    pub fn new(settings: NoiseSettings) -> Self {
        Self {
            std_dev: settings.std_dev,
            rng: StdRng::seed_from_u64(settings.seed),
        }
    }

    /// The measurement of the true joints `q`.
    pub fn measure(&mut self, q: &Vector6<f64>) -> Vector6<f64> {
        if self.std_dev == 0.0 {
            return *q;
        }
        q + Vector6::from_fn(|_, _| self.std_dev * self.standard_normal())
    }

    /// One standard normal sample (Box–Muller; `1 - u` keeps the logarithm finite).
    fn standard_normal(&mut self) -> f64 {
        let u1: f64 = self.rng.random();
        let u2: f64 = self.rng.random();
        (-2.0 * (1.0 - u1).ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_noise_other_seed_other_noise() {
        let q = Vector6::new(0.1, 0.2, 0.3, 0.4, 0.5, 0.6);
        let settings = NoiseSettings {
            std_dev: 1e-3,
            seed: 42,
        };
        let (mut a, mut b) = (MeasurementNoise::new(settings), MeasurementNoise::new(settings));
        let mut c = MeasurementNoise::new(NoiseSettings { seed: 43, ..settings });
        for _ in 0..10 {
            let (ma, mb, mc) = (a.measure(&q), b.measure(&q), c.measure(&q));
            assert_eq!(ma, mb);
            assert_ne!(ma, mc);
            assert_ne!(ma, q);
        }
    }

    #[test]
    fn zero_noise_is_the_true_value() {
        let q = Vector6::new(0.1, 0.2, 0.3, 0.4, 0.5, 0.6);
        let mut n = MeasurementNoise::new(NoiseSettings { std_dev: 0.0, seed: 1 });
        assert_eq!(n.measure(&q), q);
    }

    #[test]
    fn noise_has_the_requested_mean_and_standard_deviation() {
        let sigma = 2e-3;
        let mut n = MeasurementNoise::new(NoiseSettings {
            std_dev: sigma,
            seed: 7,
        });
        let samples = 20_000;
        let (mut sum, mut sum2) = (0.0, 0.0);
        for _ in 0..samples {
            for e in n.measure(&Vector6::zeros()).iter() {
                sum += e;
                sum2 += e * e;
            }
        }
        let count = (samples * 6) as f64;
        let mean = sum / count;
        let std = (sum2 / count - mean * mean).sqrt();
        // 120 000 samples: the standard error of the mean is σ/346 and of σ about σ/490.
        assert!(mean.abs() < 4.0 * sigma / 346.0, "mean {mean}");
        assert!((std / sigma - 1.0).abs() < 0.01, "std {std}");
    }
}
