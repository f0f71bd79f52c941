//! Linear least squares (faer, column-pivoted QR) with fit-error figures.

use faer::linalg::solvers::SolveLstsq;
use faer::Mat;
use serde::Serialize;

/// A least-squares fit `y ≈ Σ_j c_j·x_j` and its errors.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Fit {
    /// Coefficients, one per column of the design matrix.
    pub coefficients: Vec<f64>,
    /// Rows fitted.
    pub points: usize,
    /// Root-mean-square residual.
    pub rms: f64,
    /// Largest absolute residual.
    pub max_abs: f64,
}

/// Fits `y` to the rows of `x` (each row a list of regressors of equal length).
/// `None` when there are fewer rows than columns or the result is not finite
/// (a rank-deficient design).
pub fn lstsq(x: &[Vec<f64>], y: &[f64]) -> Option<Fit> {
    let n = x.len();
    let m = x.first().map_or(0, Vec::len);
    if n < m || m == 0 || y.len() != n || x.iter().any(|r| r.len() != m) {
        return None;
    }
    let a = Mat::from_fn(n, m, |i, j| x[i][j]);
    let b = Mat::from_fn(n, 1, |i, _| y[i]);
    let sol = a.col_piv_qr().solve_lstsq(&b);
    let coefficients: Vec<f64> = (0..m).map(|j| sol[(j, 0)]).collect();
    if coefficients.iter().any(|c| !c.is_finite()) {
        return None;
    }
    let residuals: Vec<f64> = x
        .iter()
        .zip(y)
        .map(|(row, &yi)| {
            yi - row
                .iter()
                .zip(&coefficients)
                .map(|(a, c)| a * c)
                .sum::<f64>()
        })
        .collect();
    let rms = (residuals.iter().map(|r| r * r).sum::<f64>() / n as f64).sqrt();
    let max_abs = residuals.iter().fold(0.0f64, |m, r| m.max(r.abs()));
    Some(Fit {
        coefficients,
        points: n,
        rms,
        max_abs,
    })
}

/// Fits the line `y = a + b·x`; coefficients `[a, b]`.
pub fn line(x: &[f64], y: &[f64]) -> Option<Fit> {
    let rows: Vec<Vec<f64>> = x.iter().map(|&xi| vec![1.0, xi]).collect();
    lstsq(&rows, y)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_through_exact_points_is_recovered() {
        let x = [0.0, 1.0, 2.0, 3.0];
        let y: Vec<f64> = x.iter().map(|v| 1.5 - 2.0 * v).collect();
        let f = line(&x, &y).unwrap();
        assert!((f.coefficients[0] - 1.5).abs() < 1e-12);
        assert!((f.coefficients[1] + 2.0).abs() < 1e-12);
        assert!(f.max_abs < 1e-12);
    }

    #[test]
    fn noisy_line_minimises_the_squares() {
        // y = x with residuals +1, −1, −1, +1: the fit is y = x exactly.
        let x = [0.0, 1.0, 2.0, 3.0];
        let y = [1.0, 0.0, 1.0, 4.0];
        let f = line(&x, &y).unwrap();
        assert!((f.coefficients[0]).abs() < 1e-12, "{f:?}");
        assert!((f.coefficients[1] - 1.0).abs() < 1e-12);
        assert!((f.rms - 1.0).abs() < 1e-12);
    }

    #[test]
    fn too_few_points_are_refused() {
        assert!(line(&[1.0], &[2.0]).is_none());
        assert!(lstsq(&[], &[]).is_none());
    }
}
