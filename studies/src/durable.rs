//! Files that a reader sees whole or not at all, and that survive a crash once written.
//!
//! Every result file (records, trajectories, summaries, reports, figures) is written
//! through [`write_atomic`]: the bytes go to a temporary file in the same folder whose name
//! is unique across hosts and processes, the file is flushed to disk, renamed over the
//! target (a rename within a folder is atomic on POSIX file systems and over NFS), and the
//! folder itself is flushed so the rename survives a power cut. Two workers that write one
//! summary at the same moment each replace it whole; a reader never sees a torn file.

use crate::error::StudyError;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// This machine's name (Linux: the kernel's hostname; else `$HOSTNAME`; else `localhost`).
pub fn hostname() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .or_else(|| std::env::var("HOSTNAME").ok())
        .map(|h| h.trim().to_string())
        .filter(|h| !h.is_empty())
        .unwrap_or_else(|| "localhost".into())
}

/// A name no other writer uses at the same time: host, process, a per-process counter and
/// the clock's nanoseconds (pids repeat across hosts, and across restarts of one host).
pub fn unique_token() -> String {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, Ordering::SeqCst);
    let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.subsec_nanos());
    let host: String =
        hostname().chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' { c } else { '_' }).collect();
    format!("{host}.{}.{n}.{nanos:09}", std::process::id())
}

/// The temporary file [`write_atomic`] writes `path` through.
fn temporary_beside(path: &Path) -> Result<(PathBuf, &Path), StudyError> {
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or_else(|| Path::new("."));
    let name = path
        .file_name()
        .and_then(|n| n.to_str())
        .ok_or_else(|| StudyError::OutputFolder { dir: path.to_path_buf(), reason: "is not a file name".into() })?;
    Ok((dir.join(format!(".{name}.{}.tmp", unique_token())), dir))
}

/// Write `bytes` to a new file `tmp` and flush it to disk.
fn write_flushed(tmp: &Path, bytes: &[u8]) -> Result<(), StudyError> {
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(tmp)
        .map_err(|e| StudyError::io("create", tmp, e))?;
    f.write_all(bytes).map_err(|e| StudyError::io("write", tmp, e))?;
    f.sync_all().map_err(|e| StudyError::io("flush to disk", tmp, e))
}

/// Flush a folder's entries (a rename or a new file in it) to disk. Where folders cannot be
/// opened for that (not POSIX), there is nothing to flush.
pub fn sync_dir(dir: &Path) -> Result<(), StudyError> {
    #[cfg(unix)]
    {
        let d = std::fs::File::open(dir).map_err(|e| StudyError::io("open", dir, e))?;
        d.sync_all().map_err(|e| StudyError::io("flush to disk", dir, e))?;
    }
    #[cfg(not(unix))]
    let _ = dir;
    Ok(())
}

/// Write `bytes` to `path` atomically and durably (see the module's documentation); the
/// folder is created if needed.
///
/// # Errors
/// The I/O error, with the file named; the temporary file is removed.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), StudyError> {
    let (tmp, dir) = temporary_beside(path)?;
    std::fs::create_dir_all(dir).map_err(|e| StudyError::io("create", dir, e))?;
    let written = write_flushed(&tmp, bytes)
        .and_then(|()| std::fs::rename(&tmp, path).map_err(|e| StudyError::io("replace", path, e)));
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written?;
    sync_dir(dir)
}

/// Create `path` with `bytes` only if no file of that name exists, atomically and durably:
/// the file appears complete (never empty or half-written) or not at all, and of two
/// writers exactly one succeeds. `Ok(false)` if the file existed.
///
/// It is written to a temporary file first and then hard-linked to `path` (a link fails if
/// the name exists, on local file systems and over NFS alike).
///
/// # Errors
/// Any other I/O error, with the file named.
pub fn create_new_atomic(path: &Path, bytes: &[u8]) -> Result<bool, StudyError> {
    let (tmp, dir) = temporary_beside(path)?;
    std::fs::create_dir_all(dir).map_err(|e| StudyError::io("create", dir, e))?;
    if let Err(e) = write_flushed(&tmp, bytes) {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    let linked = std::fs::hard_link(&tmp, path);
    let _ = std::fs::remove_file(&tmp);
    match linked {
        Ok(()) => sync_dir(dir).map(|()| true),
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => Ok(false),
        Err(e) => Err(StudyError::io("create", path, e)),
    }
}

/// A checksum of a file's bytes (64-bit FNV-1a, as 16 hexadecimal digits): enough to tell a
/// truncated, zeroed or replaced file from the one a record was written with.
pub fn checksum(bytes: &[u8]) -> String {
    const OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
    const PRIME: u64 = 0x0000_0100_0000_01b3;
    let h = bytes.iter().fold(OFFSET, |h, &b| (h ^ u64::from(b)).wrapping_mul(PRIME));
    format!("{h:016x}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atomic_writes_replace_whole_files_and_create_new_has_one_winner() {
        let dir = std::env::temp_dir().join(format!("durable_test_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let path = dir.join("a.json");
        write_atomic(&path, b"first").unwrap();
        write_atomic(&path, b"second").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"second");
        let b = dir.join("b.claim");
        let winners: usize = std::thread::scope(|s| {
            let b = &b;
            let handles: Vec<_> =
                (0..8).map(|k| s.spawn(move || create_new_atomic(b, format!("{k}").as_bytes()).unwrap())).collect();
            handles.into_iter().map(|h| usize::from(h.join().unwrap())).sum()
        });
        assert_eq!(winners, 1);
        assert_eq!(std::fs::read_to_string(dir.join("b.claim")).unwrap().len(), 1, "written whole");
        // no temporary file is left behind
        let names: Vec<String> =
            std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        assert!(names.iter().all(|n| !n.ends_with(".tmp")), "{names:?}");
        assert_ne!(unique_token(), unique_token());
        assert_eq!(checksum(b""), "cbf29ce484222325");
        assert_ne!(checksum(b"ab"), checksum(b"ba"));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
