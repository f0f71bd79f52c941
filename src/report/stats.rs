//! Statistics over values that may be missing (a case that did not finish),
//! shared by the sections' tables.

/// Mean of the present values, `None` if there are none.
pub(super) fn mean(values: impl IntoIterator<Item = Option<f64>>) -> Option<f64> {
    let v: Vec<f64> = values
        .into_iter()
        .flatten()
        .filter(|x| x.is_finite())
        .collect();
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

/// Population standard deviation of the present values.
pub(super) fn std_dev(values: impl IntoIterator<Item = Option<f64>>) -> Option<f64> {
    let v: Vec<f64> = values
        .into_iter()
        .flatten()
        .filter(|x| x.is_finite())
        .collect();
    let m = mean(v.iter().copied().map(Some))?;
    Some((v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64).sqrt())
}

/// Relative change of `x` against `base` [%].
pub(super) fn change_pct(x: Option<f64>, base: Option<f64>) -> Option<f64> {
    match (x, base) {
        (Some(x), Some(b)) if b.abs() > 0.0 => Some(100.0 * (x - b) / b),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statistics_skip_missing_values() {
        assert_eq!(mean([Some(1.0), None, Some(3.0)]), Some(2.0));
        assert_eq!(mean([None, None]), None);
        assert_eq!(std_dev([Some(1.0), Some(3.0)]), Some(1.0));
        assert_eq!(change_pct(Some(90.0), Some(100.0)), Some(-10.0));
        assert_eq!(change_pct(Some(1.0), Some(0.0)), None);
    }
}
