//! Output files: atomic writes, trajectory CSV.

use std::io::Write;
use std::path::Path;

use crate::sim::Trajectory;

/// A temporary path beside `path` (same directory, created if missing), hidden,
/// tagged with the process id and a counter, ending in `ext` (for writers that infer the format
/// from the extension). Rename it over `path` to finish an atomic write.
pub fn temp_sibling(path: &Path, ext: &str) -> std::io::Result<std::path::PathBuf> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir)?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    // Unique per process and per call: threads writing at once never share one.
    static COUNTER: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    Ok(dir.join(format!(".{name}.tmp{}-{n}{ext}", std::process::id())))
}

/// Renames the finished temporary file `tmp` over `path`; removes `tmp` if that
/// fails.
pub fn commit_temp(tmp: &Path, path: &Path) -> std::io::Result<()> {
    std::fs::rename(tmp, path).inspect_err(|_| {
        let _ = std::fs::remove_file(tmp);
    })
}

/// Writes `bytes` to `path` atomically: a temporary file in the same directory,
/// flushed, then renamed over the target, so a reader never sees half a file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let tmp = temp_sibling(path, "")?;
    {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    commit_temp(&tmp, path)
}

/// Column names of the trajectory CSV.
pub const TRAJECTORY_COLUMNS: [&str; 23] = [
    "time_s",
    "distance_m",
    "speed_mps",
    "soc",
    "current_a",
    "fuel_gps",
    "engine_on",
    "gear",
    "battery_w",
    "battery_loss_w",
    "s",
    "lambda",
    "u1",
    "u2",
    "engine_rpm",
    "engine_torque_nm",
    "em_rpm",
    "em_torque_nm",
    "isg_rpm",
    "isg_torque_nm",
    "front_wheel_w",
    "rear_wheel_w",
    "friction_brake_w",
];

/// The trajectory as CSV: one row per sample `t_k`, with the state at `t_k` and the
/// control applied over `[t_k, t_{k+1}]` (the last row's step columns are zero).
pub fn trajectory_csv(t: &Trajectory) -> String {
    let mut out = TRAJECTORY_COLUMNS.join(",");
    out.push('\n');
    let rpm = |w: f64| w / crate::vehicle::RPM;
    for (k, s) in t.samples.iter().enumerate() {
        let p = t.points.get(k).copied().unwrap_or_default();
        let sval = s.s.map_or(String::new(), |x| x.to_string());
        let row = format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
            s.time_s,
            s.distance_m,
            s.speed_mps,
            s.soc,
            s.current_a,
            s.fuel_gps,
            u8::from(s.engine_on),
            s.gear,
            s.battery_w,
            s.battery_loss_w,
            sval,
            s.lambda.map_or(String::new(), |x| x.to_string()),
            p.u1,
            p.u2,
            rpm(p.engine_radps),
            p.engine_torque_nm,
            rpm(p.em_radps),
            p.em_torque_nm,
            rpm(p.isg_radps),
            p.isg_torque_nm,
            p.front_wheel_w,
            p.rear_wheel_w,
            p.friction_brake_w,
        );
        out.push_str(&row);
    }
    out
}
