//! Convex quadratic models of the powertrain's maps at a given speed (faer least
//! squares), the first half of the convex cross-check (SPEC §2; Murgovski,
//! Johannesson, Sjöberg & Egardt 2012): with the gear and engine on/off fixed,
//! every speed is known, and fuel power and machine electrical power become
//! functions of one power each.
//!
//! - engine: fuel power `P_f = c0 + c1·P_e + c2·P_e²` over `P_e ∈ [0, P_max(ω)]`;
//! - rear motor and ISG: electrical power `P_el = c0 + c1·P_m + c2·P_m²` over the
//!   machine's mechanical range `[−P_lim(ω), P_lim(ω)]` (zero torque excluded: the
//!   map draws nothing there, see [`crate::vehicle::Machine::electrical_w`]).
//!
//! A fit is kept convex (`c2 ≥ 0`): when the unconstrained fit bends the wrong way
//! the best line is used instead. Every fit carries its error against the map
//! (RMS and largest, in W) so the cross-check can state how much of a difference
//! from the DP is modelling.

use serde::Serialize;

use crate::analysis::fit::lstsq;
use crate::vehicle::{Engine, Machine};

/// Map samples per fit.
const SAMPLES: usize = 25;

/// A fitted curvature (in the scaled variable) below this fraction of the
/// samples' magnitude is rounding, not a concave map.
const CURVATURE_NOISE: f64 = 1e-9;

/// A convex quadratic `c0 + c1·x + c2·x²` fitted to a map over `[x_min, x_max]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct QuadFit {
    /// `[c0, c1, c2]`, `c2 ≥ 0`.
    pub coefficients: [f64; 3],
    /// Lower end of the fitted range \[W\].
    pub x_min: f64,
    /// Upper end of the fitted range \[W\].
    pub x_max: f64,
    /// RMS error against the map samples \[W\].
    pub rms_w: f64,
    /// Largest error against the map samples \[W\].
    pub max_abs_w: f64,
    /// Largest magnitude of the samples \[W\] (the scale of relative errors).
    pub y_max_abs: f64,
    /// Whether the quadratic term had to be dropped to keep the fit convex.
    pub convexified: bool,
}

impl QuadFit {
    /// The model's value at `x`.
    pub fn eval(&self, x: f64) -> f64 {
        let [c0, c1, c2] = self.coefficients;
        c0 + x * (c1 + x * c2)
    }
}

/// Fits `y ≈ c0 + c1·x + c2·x²` with `c2 ≥ 0` to the samples; `None` for fewer
/// than three distinct samples or a non-finite value.
pub fn convex_quadratic(x: &[f64], y: &[f64]) -> Option<QuadFit> {
    if x.len() != y.len() || x.len() < 3 || x.iter().chain(y).any(|v| !v.is_finite()) {
        return None;
    }
    // Scale x to O(1) so that the columns 1, x, x² are well conditioned.
    let scale = x.iter().fold(0.0_f64, |m, v| m.max(v.abs())).max(1.0);
    let rows = |deg: usize| -> Vec<Vec<f64>> {
        x.iter()
            .map(|&v| (0..=deg).map(|d| (v / scale).powi(d as i32)).collect())
            .collect()
    };
    let quad = lstsq(&rows(2), y)?;
    let y_scale = y.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    let (c, convexified) = if quad.coefficients[2] >= 0.0 {
        (quad.coefficients, false)
    } else {
        let mut c = lstsq(&rows(1), y)?.coefficients;
        c.push(0.0);
        // An affine map fits with a rounding-sized negative curvature: dropping
        // it is no convexification.
        (c, quad.coefficients[2] < -CURVATURE_NOISE * y_scale)
    };
    let coefficients = [c[0], c[1] / scale, c[2] / (scale * scale)];
    let fit = QuadFit {
        coefficients,
        x_min: x.iter().copied().fold(f64::INFINITY, f64::min),
        x_max: x.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        rms_w: 0.0,
        max_abs_w: 0.0,
        y_max_abs: y_scale,
        convexified,
    };
    let errors: Vec<f64> = x.iter().zip(y).map(|(&a, &b)| fit.eval(a) - b).collect();
    Some(QuadFit {
        rms_w: (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt(),
        max_abs_w: errors.iter().fold(0.0, |m, e| m.max(e.abs())),
        ..fit
    })
}

/// Fuel power against engine power at engine speed `w` [rad/s], from zero to full
/// load; `None` outside the engine's speed range.
pub fn engine_fit(engine: &Engine, w_radps: f64) -> Option<QuadFit> {
    if !(engine.idle_radps..=engine.max_radps).contains(&w_radps) {
        return None;
    }
    let t_max = engine.full_load.eval(w_radps);
    let (x, y): (Vec<f64>, Vec<f64>) = (0..SAMPLES)
        .map(|i| {
            let t = t_max * i as f64 / (SAMPLES - 1) as f64;
            (
                t * w_radps,
                engine.fuel_gps.eval(w_radps, t) * engine.lhv_j_per_g,
            )
        })
        .unzip();
    convex_quadratic(&x, &y)
}

/// Electrical against mechanical power of a machine at its speed `w` [rad/s],
/// over its torque range (zero torque excluded); `None` at rest or above the
/// machine's speed limit, where it exchanges no power.
pub fn machine_fit(m: &Machine, w_radps: f64) -> Option<QuadFit> {
    if w_radps <= 0.0 || w_radps > m.max_radps {
        return None;
    }
    let lim = m.torque_limit(w_radps);
    let half = SAMPLES / 2;
    let (x, y): (Vec<f64>, Vec<f64>) = (0..SAMPLES)
        .filter(|&i| i != half)
        .map(|i| {
            let t = lim * (i as f64 - half as f64) / half as f64;
            (t * w_radps, m.electrical_w(w_radps, t))
        })
        .unzip();
    convex_quadratic(&x, &y)
}

/// RMS and largest error of a set of fits (in W, and the largest relative to
/// its map's scale), for the report.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FitErrors {
    /// Fits.
    pub fits: usize,
    /// Fits that had to drop their quadratic term.
    pub convexified: usize,
    /// RMS over the fits of each fit's RMS error \[W\].
    pub rms_w: f64,
    /// Largest error of any fit \[W\].
    pub max_abs_w: f64,
    /// Largest error of any fit relative to the largest magnitude of its map
    /// samples.
    pub max_rel: f64,
}

impl FitErrors {
    /// Summarises fits.
    pub fn of<'a>(fits: impl IntoIterator<Item = &'a QuadFit>) -> Self {
        let (mut n, mut conv, mut sq, mut max, mut rel) = (0usize, 0usize, 0.0, 0.0_f64, 0.0_f64);
        for f in fits {
            n += 1;
            conv += usize::from(f.convexified);
            sq += f.rms_w * f.rms_w;
            max = max.max(f.max_abs_w);
            if f.y_max_abs > 0.0 {
                rel = rel.max(f.max_abs_w / f.y_max_abs);
            }
        }
        FitErrors {
            fits: n,
            convexified: conv,
            rms_w: if n > 0 { (sq / n as f64).sqrt() } else { 0.0 },
            max_abs_w: max,
            max_rel: rel,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::{Vehicle, RPM};

    #[test]
    fn an_exact_quadratic_is_recovered_and_a_concave_one_is_convexified() {
        let x: Vec<f64> = (0..10).map(|i| 1e4 * f64::from(i)).collect();
        let y: Vec<f64> = x.iter().map(|v| 500.0 + 2.5 * v + 3e-6 * v * v).collect();
        let f = convex_quadratic(&x, &y).unwrap();
        assert!((f.coefficients[0] - 500.0).abs() < 1e-6, "{f:?}");
        assert!((f.coefficients[1] - 2.5).abs() < 1e-9, "{f:?}");
        assert!((f.coefficients[2] - 3e-6).abs() < 1e-15, "{f:?}");
        assert!(f.max_abs_w < 1e-6 && !f.convexified);
        let y: Vec<f64> = x.iter().map(|v| 1.0 + v - 1e-6 * v * v).collect();
        let f = convex_quadratic(&x, &y).unwrap();
        assert!(f.convexified && f.coefficients[2] == 0.0, "{f:?}");
        assert!(f.max_abs_w > 0.0);
        assert!(convex_quadratic(&x[..2], &y[..2]).is_none());
    }

    #[test]
    fn the_builtin_maps_are_close_to_convex_quadratics() {
        let model = crate::model::Model::new(Vehicle::builtin());
        let v = &model.vehicle;
        for rpm in [1000.0, 2000.0, 3500.0] {
            let f = engine_fit(&v.engine, rpm * RPM).unwrap();
            let p_max = f.x_max;
            let fuel_max = f.eval(p_max);
            // The Willans map is affine in power: a near-exact fit.
            assert!(f.max_abs_w < 1e-3 * fuel_max, "{rpm} rpm: {f:?}");
            assert!(
                f.coefficients[1] > 1.0,
                "marginal fuel per engine power: {f:?}"
            );
        }
        let p = model.powertrain.through_the_road().unwrap();
        for (m, w) in [(&p.motor, 300.0), (&p.isg, 400.0)] {
            let f = machine_fit(m, w).unwrap();
            // Driving draws more than the shaft power, generating returns less.
            assert!(
                f.eval(f.x_max) > f.x_max && f.eval(f.x_min) > f.x_min,
                "{f:?}"
            );
            assert!(f.coefficients[2] >= 0.0);
        }
        assert!(machine_fit(&p.motor, 0.0).is_none());
        assert!(engine_fit(&v.engine, 10.0).is_none());
    }
}
