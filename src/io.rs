//! Output files written atomically.

use std::io::Write;
use std::path::Path;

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

/// Writes `bytes` to `path` atomically, so that no reader — and no directory left
/// by a killed process — ever holds half a file under any name. On Linux the
/// bytes go to an unnamed file in the target's directory (`O_TMPFILE`), which
/// is given its name only once it is complete and flushed (`linkat`; over an
/// existing file through a hidden temporary name and a rename). Elsewhere, or on a
/// file system without unnamed files, a hidden temporary file is renamed over the
/// target.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    #[cfg(target_os = "linux")]
    if let Some(done) = unnamed::write(path, bytes)? {
        return Ok(done);
    }
    let tmp = temp_sibling(path, "")?;
    {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    commit_temp(&tmp, path)
}

#[cfg(target_os = "linux")]
mod unnamed {
    use std::io::Write;
    use std::os::fd::AsRawFd;
    use std::path::Path;

    use rustix::fs::{linkat, openat, AtFlags, Mode, OFlags, CWD};
    use rustix::io::Errno;

    /// Writes through an unnamed file; `None` when the file system has none (the
    /// caller then falls back to a named temporary file).
    pub(super) fn write(path: &Path, bytes: &[u8]) -> std::io::Result<Option<()>> {
        let dir = path
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        std::fs::create_dir_all(dir)?;
        let fd = match openat(
            CWD,
            dir,
            OFlags::TMPFILE | OFlags::WRONLY | OFlags::CLOEXEC,
            Mode::from_raw_mode(0o644),
        ) {
            Ok(fd) => fd,
            Err(Errno::OPNOTSUPP | Errno::ISDIR | Errno::INVAL | Errno::NOENT) => return Ok(None),
            Err(e) => return Err(e.into()),
        };
        let mut f = std::fs::File::from(fd);
        f.write_all(bytes)?;
        f.sync_all()?;
        let proc_path = format!("/proc/self/fd/{}", f.as_raw_fd());
        match linkat(CWD, proc_path.as_str(), CWD, path, AtFlags::SYMLINK_FOLLOW) {
            Ok(()) => Ok(Some(())),
            Err(Errno::EXIST) => {
                // Over an existing file: a complete copy under a hidden name, then
                // renamed (a crash in between leaves a whole file, never half).
                let tmp = super::temp_sibling(path, "")?;
                linkat(CWD, proc_path.as_str(), CWD, &tmp, AtFlags::SYMLINK_FOLLOW)?;
                super::commit_temp(&tmp, path).map(Some)
            }
            // No /proc (a chroot): the named fallback.
            Err(Errno::NOENT) => Ok(None),
            Err(e) => Err(e.into()),
        }
    }
}

#[cfg(all(test, target_os = "linux"))]
mod tests {
    use super::*;

    #[test]
    fn atomic_writes_leave_no_temporary_name() {
        let dir = std::env::temp_dir().join(format!("emsbench-io-{}", std::process::id()));
        let path = dir.join("a.csv");
        // This machine's temporary file system has unnamed files: the O_TMPFILE
        // path is the one taken, not the named fallback.
        assert_eq!(unnamed::write(&path, b"x\n").unwrap(), Some(()));
        write_atomic(&path, b"first\n").unwrap();
        write_atomic(&path, b"second\n").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"second\n");
        let names: Vec<String> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names, vec!["a.csv".to_string()]);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
