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

/// The file a write to `path` replaces: `path` itself, or the file a symbolic
/// link there names (followed through chains of links); an existing target that
/// is not a regular file is an error.
fn resolve_target(path: &Path) -> std::io::Result<std::path::PathBuf> {
    let mut p = path.to_path_buf();
    for _ in 0..40 {
        match std::fs::symlink_metadata(&p) {
            Ok(m) if m.file_type().is_symlink() => {
                let target = std::fs::read_link(&p)?;
                p = match p.parent() {
                    Some(dir) if target.is_relative() => dir.join(target),
                    _ => target,
                };
            }
            Ok(m) if !m.is_file() => {
                return Err(std::io::Error::new(
                    std::io::ErrorKind::InvalidInput,
                    format!(
                        "{} exists and is not a regular file (a device, directory or pipe); \
                         give a file name",
                        p.display()
                    ),
                ))
            }
            _ => return Ok(p),
        }
    }
    Err(std::io::Error::new(
        std::io::ErrorKind::InvalidInput,
        format!("{}: too many levels of symbolic links", path.display()),
    ))
}

/// Reads a text file of at most `max_bytes`: a path that is not a regular file
/// (a directory, a device such as `/dev/zero`) or a larger file is an error, not
/// an unbounded read.
pub fn read_text(path: &Path, max_bytes: u64) -> std::io::Result<String> {
    let meta = std::fs::metadata(path)?;
    if !meta.is_file() {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            "not a regular file",
        ));
    }
    if meta.len() > max_bytes {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!(
                "{} bytes, more than the {max_bytes} this input may have",
                meta.len()
            ),
        ));
    }
    let mut text = String::new();
    use std::io::Read;
    std::fs::File::open(path)?
        .take(max_bytes + 1)
        .read_to_string(&mut text)?;
    Ok(text)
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
///
/// A symbolic link is followed (the file it names is replaced, the link kept);
/// a target that exists but is not a regular file (`/dev/null`, a directory, a
/// pipe) is refused rather than replaced.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let resolved = resolve_target(path)?;
    let path = resolved.as_path();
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
