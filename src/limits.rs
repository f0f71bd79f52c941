//! The ranges the library accepts, each defined once, and the memory guard.
//!
//! Every command and every library entry point that takes one of these values
//! checks it here, so `dp`, `run`, `convex`, `export` and the study files agree on
//! what a valid SoC step or equivalence-factor range is, and a value out of range
//! is a typed error that names the setting and says what to do.

/// A setting outside its range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{setting} must {rule}, got {}{hint}", shown(*.value))]
pub struct RangeError {
    /// The setting, as the user wrote it (`--soc-step`, `soc_start`).
    pub setting: String,
    /// The rule it breaks.
    pub rule: String,
    /// The value given.
    pub value: f64,
    /// What to do instead (empty, or starting with "; ").
    pub hint: String,
}

/// A value as a person reads it: no 300-digit integers.
fn shown(x: f64) -> String {
    if x != 0.0 && (x.abs() >= 1e9 || x.abs() < 1e-6) {
        format!("{x:e}")
    } else {
        x.to_string()
    }
}

fn range_error(setting: &str, rule: String, value: f64, hint: &str) -> RangeError {
    RangeError {
        setting: setting.to_string(),
        rule,
        value,
        hint: hint.to_string(),
    }
}

/// The DP's grid tolerance above which a solve warns: the optimum on a grid this
/// coarse may lie more than 1 % above the true one.
pub const GRID_TOLERANCE_WARN: f64 = 0.01;

/// The SoC step of the DP grid: finite, positive, and at least two grid points
/// over the SoC window `[soc_min, soc_max]`.
pub fn check_soc_step(
    setting: &str,
    step: f64,
    soc_min: f64,
    soc_max: f64,
) -> Result<(), RangeError> {
    let window = soc_max - soc_min;
    if step.is_finite() && step > 0.0 && step <= window {
        return Ok(());
    }
    let hint = if step >= 1.0 {
        "; the step is a fraction of the battery's capacity (0.001 = 0.1 %), not a percentage"
    } else {
        "; the default is 0.001 (0.1 % SoC)"
    };
    Err(range_error(
        setting,
        format!("be a number in (0, {window}] (the SoC window {soc_min}–{soc_max} must hold two grid points)"),
        step,
        hint,
    ))
}

/// A SoC the vehicle may start at: finite, within `[soc_min, soc_max]`.
pub fn check_soc(setting: &str, soc: f64, soc_min: f64, soc_max: f64) -> Result<(), RangeError> {
    if soc.is_finite() && (soc_min..=soc_max).contains(&soc) {
        return Ok(());
    }
    Err(range_error(
        setting,
        format!("be a state of charge within the battery's window [{soc_min}, {soc_max}]"),
        soc,
        "; a fraction such as 0.35, not a percentage",
    ))
}

/// Most points of an equivalence-factor sweep (each is a full simulation).
pub const MAX_SWEEP_POINTS: usize = 100_000;

/// An equivalence-factor range `s_min:s_step:s_max`: finite, `0 ≤ s_min < s_max`,
/// `s_step > 0`, at most [`MAX_SWEEP_POINTS`] points. Returns the point count.
pub fn check_s_range(s_min: f64, s_max: f64, s_step: f64) -> Result<usize, RangeError> {
    if !(s_min.is_finite() && s_min >= 0.0) {
        return Err(range_error(
            "--s-min",
            "be a finite number ≥ 0".into(),
            s_min,
            "",
        ));
    }
    if !(s_max.is_finite() && s_max > s_min) {
        return Err(range_error(
            "--s-max",
            format!("be a finite number above --s-min ({s_min})"),
            s_max,
            "",
        ));
    }
    if !(s_step.is_finite() && s_step > 0.0) {
        return Err(range_error(
            "--s-step",
            "be a finite number > 0".into(),
            s_step,
            "",
        ));
    }
    let count = ((s_max - s_min) / s_step + 1e-9).floor() + 1.0;
    if count > MAX_SWEEP_POINTS as f64 {
        return Err(range_error(
            "--s-step",
            format!(
                "give at most {MAX_SWEEP_POINTS} points over [{s_min}, {s_max}] (this step gives {}, one simulation each)",
                shown(count)
            ),
            s_step,
            "; use a coarser step",
        ));
    }
    Ok(count as usize)
}

/// Largest vehicle or settings file read \[bytes\]: 64 MB (a vehicle with every
/// map written out is about 1 MB).
pub const MAX_TEXT_INPUT_BYTES: u64 = 64 << 20;

/// Largest problem file read \[bytes\]: 4 GiB (a 10⁶-step problem is about 2 GB).
pub const MAX_PROBLEM_BYTES: u64 = 4 << 30;

/// Default memory a single solve may allocate \[bytes\]: 8 GiB, a third of this
/// project's 24 GB machines. `--max-memory` raises or lowers it.
pub const DEFAULT_MAX_MEMORY_BYTES: u64 = 8 << 30;

/// An allocation larger than the limit, refused before it is made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "{what} would need {} (limit {}); {way_out}, or raise the limit with --max-memory GB",
    human_bytes(*.needed_bytes),
    human_bytes(*.limit_bytes)
)]
pub struct MemoryError {
    /// What would be allocated.
    pub what: String,
    /// Its estimated size \[bytes\].
    pub needed_bytes: u64,
    /// The limit \[bytes\].
    pub limit_bytes: u64,
    /// How to make it smaller.
    pub way_out: String,
}

/// Checks an estimate against the limit.
pub fn check_memory(
    what: impl Into<String>,
    needed_bytes: u64,
    limit_bytes: u64,
    way_out: &str,
) -> Result<(), MemoryError> {
    if needed_bytes <= limit_bytes {
        return Ok(());
    }
    Err(MemoryError {
        what: what.into(),
        needed_bytes,
        limit_bytes,
        way_out: way_out.to_string(),
    })
}

/// `bytes` as MB or GB for messages.
pub fn human_bytes(bytes: u64) -> String {
    let b = bytes as f64;
    if b >= 1e9 {
        format!("{:.1} GB", b / 1e9)
    } else {
        format!("{:.0} MB", (b / 1e6).max(1.0))
    }
}

/// `--max-memory` in GB to bytes: finite and positive.
pub fn max_memory_bytes(gb: f64) -> Result<u64, RangeError> {
    if gb.is_finite() && (1e-6..=1e6).contains(&gb) {
        return Ok((gb * 1e9) as u64);
    }
    Err(range_error(
        "--max-memory",
        "be a positive number of GB".into(),
        gb,
        "",
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges() {
        assert!(check_soc_step("--soc-step", 0.001, 0.1, 0.95).is_ok());
        for bad in [0.0, -0.001, f64::NAN, f64::INFINITY, 0.9, 5.0] {
            let e = check_soc_step("--soc-step", bad, 0.1, 0.95).unwrap_err();
            assert!(e.to_string().contains("--soc-step"), "{e}");
        }
        assert!(check_soc_step("--soc-step", 5.0, 0.1, 0.95)
            .unwrap_err()
            .to_string()
            .contains("not a percentage"));
        assert!(check_soc("--soc-start", f64::NAN, 0.1, 0.95).is_err());
        assert!(check_soc("--soc-start", 0.35, 0.1, 0.95).is_ok());
        assert_eq!(check_s_range(1.0, 4.5, 0.05), Ok(71));
        assert!(check_s_range(1.0, 4.5, 1e-12).is_err());
        assert!(check_s_range(f64::NAN, 4.5, 0.05).is_err());
        assert!(check_s_range(1.0, 1.0, 0.05).is_err());
        let m = check_memory("the DP", 10 << 30, 8 << 30, "use a coarser --soc-step").unwrap_err();
        assert!(
            m.to_string().contains("10.7 GB") && m.to_string().contains("--max-memory"),
            "{m}"
        );
        assert!(max_memory_bytes(f64::NAN).is_err());
        assert_eq!(max_memory_bytes(2.0), Ok(2_000_000_000));
    }
}
