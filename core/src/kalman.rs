//! A constant-velocity Kalman filter in two dimensions, over fixed sizes.
//!
//! The state is `[x, y, vx, vy]` and the measurement `[x, y]`. Between two
//! frames the velocity takes a random walk driven by white acceleration noise
//! (the continuous white-noise acceleration model), so a fingertip that speeds
//! up, slows down or turns is followed without a manoeuvre model, and its
//! prediction bridges a few frames in which it was not detected (TR-459 §3.4).
//!
//! Modelled on adskalman-rs: fixed-size `nalgebra` matrices, no allocation,
//! and numerical trouble is a [`KalmanError`], never a panic. A step that
//! fails leaves the filter as it was, so the caller can decide to reset it.
//! The covariance update is the Joseph form, symmetrised, which stays positive
//! semi-definite in `f32` where the textbook `(I - KH)P` drifts.

use nalgebra::{SMatrix, SVector, Vector2};

/// The state `[x, y, vx, vy]`.
pub type State = SVector<f32, 4>;
/// The covariance of [`State`].
pub type Covariance = SMatrix<f32, 4, 4>;

/// Why a filter step or a filter was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum KalmanError {
    /// A noise parameter is not finite and positive.
    BadNoise,
    /// The time step is NaN, infinite or negative.
    BadTimeStep,
    /// The measurement (or initial position) is not finite.
    BadMeasurement,
    /// The innovation covariance cannot be inverted.
    SingularInnovation,
    /// The step produced NaN or infinity in the state or covariance.
    NotFinite,
}

impl core::fmt::Display for KalmanError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            Self::BadNoise => "noise parameter is not finite and positive",
            Self::BadTimeStep => "time step is not finite and non-negative",
            Self::BadMeasurement => "measurement is not finite",
            Self::SingularInnovation => "innovation covariance is singular",
            Self::NotFinite => "filter state became non-finite",
        })
    }
}

impl core::error::Error for KalmanError {}

/// The noise model, in the units of the measurement (display pixels for the
/// tracker) and seconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Noise {
    /// Spectral density `q` of the white acceleration, units²/s³. Over a step
    /// `dt` it adds `q·dt` to the velocity variance; larger follows sharper
    /// manoeuvres with less lag, smaller smooths more.
    pub acceleration_density: f32,
    /// Standard deviation of one position measurement, units.
    pub measurement_sigma: f32,
    /// Standard deviation of the unknown velocity of a new filter, units/s.
    /// Large enough that the second measurement sets the velocity.
    pub initial_velocity_sigma: f32,
}

impl Noise {
    /// Checks every parameter is finite and positive.
    pub fn new_checked(self) -> Result<Self, KalmanError> {
        let ok = |v: f32| v.is_finite() && v > 0.0;
        if ok(self.acceleration_density)
            && ok(self.measurement_sigma)
            && ok(self.initial_velocity_sigma)
        {
            Ok(self)
        } else {
            Err(KalmanError::BadNoise)
        }
    }
}

/// A 2D constant-velocity Kalman filter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConstantVelocity {
    state: State,
    covariance: Covariance,
    noise: Noise,
}

/// H: the measurement is the position part of the state.
fn observation() -> SMatrix<f32, 2, 4> {
    SMatrix::<f32, 2, 4>::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0)
}

fn finite(v: Vector2<f32>) -> bool {
    v.x.is_finite() && v.y.is_finite()
}

impl ConstantVelocity {
    /// A filter at rest at `position`, known to the measurement noise, with
    /// an unknown velocity. Checks the noise and that `position` is finite.
    pub fn new_checked(position: Vector2<f32>, noise: Noise) -> Result<Self, KalmanError> {
        let noise = noise.new_checked()?;
        if !finite(position) {
            return Err(KalmanError::BadMeasurement);
        }
        let r = noise.measurement_sigma * noise.measurement_sigma;
        let w = noise.initial_velocity_sigma * noise.initial_velocity_sigma;
        Ok(Self {
            state: State::new(position.x, position.y, 0.0, 0.0),
            covariance: Covariance::from_diagonal(&SVector::<f32, 4>::new(r, r, w, w)),
            noise,
        })
    }

    /// Starts again at `position`, as [`new_checked`](Self::new_checked)
    /// with the same noise: the way out after a [`KalmanError`].
    pub fn reset(&mut self, position: Vector2<f32>) -> Result<(), KalmanError> {
        *self = Self::new_checked(position, self.noise)?;
        Ok(())
    }

    /// Advances the state by `dt_s` seconds. `dt_s = 0` changes nothing.
    pub fn predict(&mut self, dt_s: f32) -> Result<(), KalmanError> {
        if !dt_s.is_finite() || dt_s < 0.0 {
            return Err(KalmanError::BadTimeStep);
        }
        #[rustfmt::skip]
        let f = Covariance::new(
            1.0, 0.0, dt_s, 0.0,
            0.0, 1.0, 0.0, dt_s,
            0.0, 0.0, 1.0, 0.0,
            0.0, 0.0, 0.0, 1.0,
        );
        // Continuous white-noise acceleration, integrated over the step.
        let q = self.noise.acceleration_density;
        let (pp, pv, vv) = (
            q * dt_s * dt_s * dt_s / 3.0,
            q * dt_s * dt_s / 2.0,
            q * dt_s,
        );
        #[rustfmt::skip]
        let process = Covariance::new(
            pp, 0.0, pv, 0.0,
            0.0, pp, 0.0, pv,
            pv, 0.0, vv, 0.0,
            0.0, pv, 0.0, vv,
        );
        let state = f * self.state;
        let covariance = symmetric(f * self.covariance * f.transpose() + process);
        self.commit(state, covariance)
    }

    /// Corrects the state with a measured position.
    pub fn update(&mut self, measurement: Vector2<f32>) -> Result<(), KalmanError> {
        if !finite(measurement) {
            return Err(KalmanError::BadMeasurement);
        }
        let h = observation();
        let r = self.measurement_covariance();
        let s_inv = self
            .innovation_covariance()
            .try_inverse()
            .ok_or(KalmanError::SingularInnovation)?;
        let gain = self.covariance * h.transpose() * s_inv;
        let innovation = measurement - self.position();
        let state = self.state + gain * innovation;
        let i_kh = Covariance::identity() - gain * h;
        let joseph = i_kh * self.covariance * i_kh.transpose() + gain * r * gain.transpose();
        self.commit(state, symmetric(joseph))
    }

    /// The estimated position.
    pub fn position(&self) -> Vector2<f32> {
        Vector2::new(self.state.x, self.state.y)
    }

    /// The estimated velocity, units/s.
    pub fn velocity(&self) -> Vector2<f32> {
        Vector2::new(self.state.z, self.state.w)
    }

    /// The whole state `[x, y, vx, vy]`.
    pub fn state(&self) -> &State {
        &self.state
    }

    /// The covariance of the state.
    pub fn covariance(&self) -> &Covariance {
        &self.covariance
    }

    /// The noise model the filter was made with.
    pub fn noise(&self) -> &Noise {
        &self.noise
    }

    /// Euclidean distance from the (predicted) position to `measurement`.
    pub fn distance(&self, measurement: Vector2<f32>) -> f32 {
        let d = measurement - self.position();
        libm::sqrtf(d.x * d.x + d.y * d.y)
    }

    /// Squared Mahalanobis distance of `measurement` under the innovation
    /// covariance: about chi-squared with 2 degrees of freedom for a
    /// measurement that belongs to this filter.
    pub fn mahalanobis_squared(&self, measurement: Vector2<f32>) -> Result<f32, KalmanError> {
        if !finite(measurement) {
            return Err(KalmanError::BadMeasurement);
        }
        let s_inv = self
            .innovation_covariance()
            .try_inverse()
            .ok_or(KalmanError::SingularInnovation)?;
        let d = measurement - self.position();
        let m = d.dot(&(s_inv * d));
        if m.is_finite() {
            Ok(m)
        } else {
            Err(KalmanError::NotFinite)
        }
    }

    fn measurement_covariance(&self) -> SMatrix<f32, 2, 2> {
        let r = self.noise.measurement_sigma * self.noise.measurement_sigma;
        SMatrix::<f32, 2, 2>::from_diagonal_element(r)
    }

    /// S = H P Hᵀ + R.
    fn innovation_covariance(&self) -> SMatrix<f32, 2, 2> {
        let h = observation();
        h * self.covariance * h.transpose() + self.measurement_covariance()
    }

    /// Keeps a step only if it is finite, so a failed step changes nothing.
    fn commit(&mut self, state: State, covariance: Covariance) -> Result<(), KalmanError> {
        if state.iter().chain(covariance.iter()).all(|v| v.is_finite()) {
            self.state = state;
            self.covariance = covariance;
            Ok(())
        } else {
            Err(KalmanError::NotFinite)
        }
    }
}

/// (P + Pᵀ) / 2: removes the asymmetry rounding leaves behind.
fn symmetric(p: Covariance) -> Covariance {
    (p + p.transpose()) * 0.5
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f32 = 1.0 / 30.0;

    fn noise() -> Noise {
        Noise {
            acceleration_density: 1.0e4,
            measurement_sigma: 2.0,
            initial_velocity_sigma: 1000.0,
        }
    }

    fn filter_at(x: f32, y: f32) -> Result<ConstantVelocity, KalmanError> {
        ConstantVelocity::new_checked(Vector2::new(x, y), noise())
    }

    /// A tiny LCG (Numerical Recipes constants): noise in [-1, 1), reproducible.
    struct Lcg(u32);

    impl Lcg {
        fn next(&mut self) -> f32 {
            self.0 = self.0.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (self.0 >> 8) as f32 / (1u32 << 23) as f32 - 1.0
        }
    }

    #[test]
    fn converges_on_a_noisy_constant_velocity_track() -> Result<(), KalmanError> {
        let mut rng = Lcg(7);
        let (p0, v) = (Vector2::new(100.0, 50.0), Vector2::new(240.0, -90.0));
        let mut kf = filter_at(p0.x, p0.y)?;
        // Sums of squared errors over the last 50 frames: filtered, measured.
        let (mut filtered, mut measured) = (0.0f32, 0.0f32);
        for k in 1..=150 {
            let truth = p0 + v * (k as f32 * DT);
            let z = truth + Vector2::new(rng.next(), rng.next()) * 3.0;
            kf.predict(DT)?;
            kf.update(z)?;
            if k > 100 {
                filtered += (kf.position() - truth).norm_squared();
                measured += (z - truth).norm_squared();
            }
        }
        assert!(
            filtered < 0.5 * measured,
            "filtered {filtered}, measured {measured}"
        );
        assert!(
            (kf.velocity() - v).norm() < 15.0,
            "velocity {:?}",
            kf.velocity()
        );
        let p = kf.covariance();
        assert!(
            (p - p.transpose()).abs().max() < 1e-9,
            "covariance stays symmetric"
        );
        assert!(p.diagonal().iter().all(|&d| d > 0.0));
        Ok(())
    }

    #[test]
    fn prediction_alone_moves_by_velocity_times_dt() -> Result<(), KalmanError> {
        let mut kf = filter_at(0.0, 0.0)?;
        for k in 1..=20 {
            let t = k as f32 * DT;
            kf.predict(DT)?;
            kf.update(Vector2::new(300.0 * t, 60.0 * t))?;
        }
        let (p, v) = (kf.position(), kf.velocity());
        assert!((v - Vector2::new(300.0, 60.0)).norm() < 1.0, "{v:?}");
        let before = kf.covariance().m11;
        for _ in 0..5 {
            kf.predict(DT)?;
        }
        assert!((kf.position() - (p + v * (5.0 * DT))).norm() < 1e-3);
        assert_eq!(kf.velocity(), v);
        assert!(
            kf.covariance().m11 > before,
            "uncertainty grows while coasting"
        );
        Ok(())
    }

    #[test]
    fn bad_time_steps_are_refused_and_change_nothing() -> Result<(), KalmanError> {
        let mut kf = filter_at(1.0, 2.0)?;
        let before = kf;
        for dt in [f32::NAN, -DT, f32::INFINITY, f32::NEG_INFINITY] {
            assert_eq!(kf.predict(dt), Err(KalmanError::BadTimeStep));
        }
        assert_eq!(kf, before);
        kf.predict(0.0)?;
        assert_eq!(kf.position(), before.position());
        Ok(())
    }

    #[test]
    fn overflow_is_an_error_that_changes_nothing_and_reset_recovers() -> Result<(), KalmanError> {
        let mut kf = filter_at(0.0, 0.0)?;
        let before = kf;
        // The position variance grows with dt²: 1e30² overflows f32.
        assert_eq!(kf.predict(1.0e30), Err(KalmanError::NotFinite));
        assert_eq!(kf, before);
        assert_eq!(
            kf.update(Vector2::new(f32::NAN, 0.0)),
            Err(KalmanError::BadMeasurement)
        );
        kf.update(Vector2::new(2.0, 0.0))?;
        kf.reset(Vector2::new(5.0, 6.0))?;
        assert_eq!(kf.position(), Vector2::new(5.0, 6.0));
        assert_eq!(kf.velocity(), Vector2::zeros());
        assert_eq!(
            kf.reset(Vector2::new(f32::INFINITY, 6.0)),
            Err(KalmanError::BadMeasurement)
        );
        Ok(())
    }

    #[test]
    fn bad_noise_and_positions_are_refused() {
        let bad = Noise {
            measurement_sigma: 0.0,
            ..noise()
        };
        assert_eq!(
            ConstantVelocity::new_checked(Vector2::zeros(), bad),
            Err(KalmanError::BadNoise)
        );
        let bad = Noise {
            acceleration_density: f32::NAN,
            ..noise()
        };
        assert_eq!(bad.new_checked(), Err(KalmanError::BadNoise));
        assert_eq!(filter_at(f32::NAN, 0.0), Err(KalmanError::BadMeasurement));
    }

    #[test]
    fn distances_to_a_measurement() -> Result<(), KalmanError> {
        let kf = filter_at(0.0, 0.0)?;
        assert!((kf.distance(Vector2::new(3.0, 4.0)) - 5.0).abs() < 1e-6);
        // S = 2σ²·I for a new filter: d² / (2σ²) = 25 / 8.
        let m = kf.mahalanobis_squared(Vector2::new(3.0, 4.0))?;
        assert!((m - 25.0 / 8.0).abs() < 1e-4, "{m}");
        let inf = Vector2::new(0.0, f32::INFINITY);
        assert_eq!(
            kf.mahalanobis_squared(inf),
            Err(KalmanError::BadMeasurement)
        );
        Ok(())
    }
}
