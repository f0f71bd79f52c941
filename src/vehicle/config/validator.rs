//! The checks every section shares: each names its field in the error and
//! says what is expected.

use crate::error::VehicleError;

/// Largest torque of any machine [N·m]: far above any road vehicle's, so only a
/// typo (or a unit slip) reaches it.
pub(super) const MAX_TORQUE_NM: f64 = 1e5;
/// Largest machine speed [rpm].
pub(super) const MAX_SPEED_RPM: f64 = 1e5;
/// Largest generated map (grid points), about 64 MB of f64.
const MAX_MAP_POINTS: f64 = 8e6;

/// The checks of one file; `file` names it in the errors.
pub(super) struct Validator<'a> {
    pub(super) file: &'a str,
}

impl Validator<'_> {
    pub(super) fn invalid(&self, field: &str, reason: String) -> VehicleError {
        VehicleError::Invalid {
            file: self.file.to_string(),
            field: field.to_string(),
            reason,
        }
    }
    pub(super) fn finite(&self, field: &str, x: f64) -> Result<(), VehicleError> {
        if x.is_finite() {
            Ok(())
        } else {
            Err(self.invalid(field, format!("{x} is not a finite number")))
        }
    }
    /// A generated map of `speeds × torques` intervals stays within
    /// [`MAX_MAP_POINTS`] grid points.
    pub(super) fn map_size(
        &self,
        name: &str,
        speeds: f64,
        torques: f64,
    ) -> Result<(), VehicleError> {
        let points = (speeds.floor() + 2.0) * (torques.floor() + 2.0);
        if points.is_finite() && points <= MAX_MAP_POINTS {
            return Ok(());
        }
        Err(self.invalid(
            &format!("{name}.map_speed_step_rpm"),
            format!(
                "the generated {name} map would have {points:.3e} grid points (limit {MAX_MAP_POINTS:.0e}); use larger map_speed_step_rpm / map_torque_step_nm"
            ),
        ))
    }
    pub(super) fn positive(&self, field: &str, x: f64) -> Result<(), VehicleError> {
        self.finite(field, x)?;
        if x > 0.0 {
            Ok(())
        } else {
            Err(self.invalid(field, format!("{x} must be > 0")))
        }
    }
    pub(super) fn non_negative(&self, field: &str, x: f64) -> Result<(), VehicleError> {
        self.finite(field, x)?;
        if x >= 0.0 {
            Ok(())
        } else {
            Err(self.invalid(field, format!("{x} must be ≥ 0")))
        }
    }
    pub(super) fn range(&self, field: &str, x: f64, lo: f64, hi: f64) -> Result<(), VehicleError> {
        self.finite(field, x)?;
        if (lo..=hi).contains(&x) {
            Ok(())
        } else {
            let shown = if x.abs() >= 1e9 {
                format!("{x:e}")
            } else {
                x.to_string()
            };
            Err(self.invalid(field, format!("{shown} must lie in [{lo}, {hi}]")))
        }
    }
    pub(super) fn efficiency(&self, field: &str, x: f64) -> Result<(), VehicleError> {
        self.finite(field, x)?;
        if x > 0.0 && x <= 1.0 {
            Ok(())
        } else {
            Err(self.invalid(field, format!("{x} must lie in (0, 1]")))
        }
    }
    pub(super) fn increasing(&self, field: &str, xs: &[f64]) -> Result<(), VehicleError> {
        if xs.len() < 2 {
            return Err(self.invalid(
                field,
                format!("needs at least 2 breakpoints, has {}", xs.len()),
            ));
        }
        for &x in xs {
            self.finite(field, x)?;
        }
        if let Some(i) = xs.windows(2).position(|w| w[1] <= w[0]) {
            return Err(self.invalid(
                field,
                format!(
                    "must increase strictly; entry {} ({}) is not above entry {} ({})",
                    i + 1,
                    xs[i + 1],
                    i,
                    xs[i]
                ),
            ));
        }
        Ok(())
    }
    pub(super) fn same_len(
        &self,
        field: &str,
        xs: &[f64],
        other: &str,
        n: usize,
    ) -> Result<(), VehicleError> {
        for &x in xs {
            self.finite(field, x)?;
        }
        if xs.len() == n {
            Ok(())
        } else {
            Err(self.invalid(
                field,
                format!("has {} entries but `{other}` has {n}", xs.len()),
            ))
        }
    }
}
