//! Job records on disk: `DIR/<job id>.json`, each with the schema version it was written
//! in and the size and checksum of the files written with it (its trajectory), so that a
//! record and its files are one unit. Non-finite numbers are kept ([`crate::json_nonfinite`]).
//!
//! A record that cannot be read is never dropped silently: the reader names it with the
//! reason. Only a record that was read and is not a record (truncated, malformed, or a
//! file of it missing or changed) is *corrupt*: a run that holds the job's claim sets it
//! aside as `<job id>.json.corrupt` (the evidence stays) and solves the job again. A
//! record that could not be read at all (permissions, a stale NFS handle, too many open
//! files) or that a newer program wrote is *refused*: left in place, untouched, and its job
//! not solved again.

use crate::error::StudyError;
use serde::de::DeserializeOwned;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// The schema version of the records this program writes (the key `schema_version` of a
/// record object). Version 1 is a record without the key (written before versions were
/// kept): it is read as before. Version 3 keeps a solve's statistics under the solver's
/// own names (`solvers::SqpStats`); a study's record type reads the older layout (e.g.
/// `gait::StageOnDisk`). A record of a higher version than this comes from a newer
/// program and is refused by name, since its fields may mean something else.
pub const RECORD_SCHEMA_VERSION: u64 = 3;

/// The key that holds a record's schema version.
const SCHEMA_KEY: &str = "schema_version";

/// The key that holds the files written with a record, by name relative to its folder.
const FILES_KEY: &str = "attached_files";

/// A file written with a record (a trajectory), as the record names it: its size and
/// checksum when the record was written.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, serde::Deserialize)]
pub struct Attachment {
    /// The file's name relative to the record's folder.
    #[serde(skip)]
    pub name: String,
    /// Its size in bytes.
    pub bytes: u64,
    /// [`crate::durable::checksum`] of its bytes.
    pub checksum: String,
}

impl Attachment {
    /// The attachment of `file`, which must lie in the record folder `dir`.
    ///
    /// # Errors
    /// A file outside `dir`, or one that cannot be read.
    pub fn of(dir: &Path, file: &Path) -> Result<Self, StudyError> {
        let name = file
            .strip_prefix(dir)
            .ok()
            .and_then(|p| p.to_str())
            .filter(|n| !n.is_empty())
            .ok_or_else(|| {
                StudyError::run(format!("{} is not in the record folder {}", file.display(), dir.display()))
            })?
            .to_string();
        let bytes = std::fs::read(file).map_err(|e| StudyError::io("read", file, e))?;
        Ok(Self { name, bytes: bytes.len() as u64, checksum: crate::durable::checksum(&bytes) })
    }
}

/// The suffix a record that could not be read is renamed with before its job runs again.
pub const SET_ASIDE_SUFFIX: &str = ".corrupt";

/// A record file that could not be read, and why.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct Unreadable {
    /// The file.
    pub file: PathBuf,
    /// Why it could not be read: an I/O error, the JSON error with its line and column, a
    /// field of the wrong type or missing, or a schema version from a newer program.
    pub reason: String,
}

impl std::fmt::Display for Unreadable {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.file.display(), self.reason)
    }
}

/// What is on disk for one job.
#[derive(Debug)]
pub enum RecordState<R> {
    /// No record: the job has not finished.
    Missing,
    /// A record that was read and is not one (truncated, malformed, a file of it missing
    /// or changed): set aside and solved again under the job's claim.
    Corrupt(Unreadable),
    /// A record that could not be read (an I/O error other than a missing file) or that a
    /// newer program wrote: left in place, and its job not solved again.
    Refused(Unreadable),
    /// The record.
    Read(R),
}

/// `relative` (a path a record names, e.g. its trajectory) inside the folder `dir`.
///
/// # Errors
/// A path that is absolute or climbs out of the folder (`..`): a record names files of its
/// own folder only, and one that names another file is not read as if it were its own.
pub fn path_inside(dir: &Path, relative: &str) -> Result<PathBuf, String> {
    use std::path::Component;
    let p = Path::new(relative);
    if relative.is_empty() || !p.components().all(|c| matches!(c, Component::Normal(_) | Component::CurDir)) {
        return Err(format!("`{relative}` is not a file inside the output folder {}", dir.display()));
    }
    Ok(dir.join(p))
}

/// The path of job `id`'s record in `dir`.
pub fn record_path(dir: &Path, id: &str) -> PathBuf {
    dir.join(format!("{id}.json"))
}

/// A record as the JSON text written to disk, with [`RECORD_SCHEMA_VERSION`] and the files
/// written with it (for a record that is a JSON object); NaN and ±∞ are kept.
///
/// # Errors
/// A record that does not serialise (a map with non-string keys).
pub fn record_text<R: Serialize>(record: &R, path: &Path, files: &[Attachment]) -> Result<String, StudyError> {
    let mut value = crate::json_nonfinite::to_value(record)
        .map_err(|e| StudyError::run(format!("cannot serialise {}: {e}", path.display())))?;
    if let serde_json::Value::Object(map) = &mut value {
        map.insert(SCHEMA_KEY.into(), RECORD_SCHEMA_VERSION.into());
        if !files.is_empty() {
            let named: serde_json::Map<String, serde_json::Value> = files
                .iter()
                .map(|a| (a.name.clone(), serde_json::json!({ "bytes": a.bytes, "checksum": a.checksum })))
                .collect();
            map.insert(FILES_KEY.into(), named.into());
        }
    }
    Ok(crate::output::json_text(&value))
}

/// Why a record's text is not a record.
#[derive(Debug, thiserror::Error)]
enum RecordProblem {
    #[error("not valid JSON ({0})")]
    NotJson(serde_json::Error),
    #[error("schema version {0}, written by a newer program (this one reads versions up to {RECORD_SCHEMA_VERSION})")]
    NewerSchema(u64),
    #[error("`{SCHEMA_KEY}` is {0}, not a version number")]
    BadSchema(serde_json::Value),
    #[error("not a record of this study ({0})")]
    NotARecord(serde_json::Error),
    #[error("`{FILES_KEY}` is not a table of files with their sizes and checksums ({0})")]
    BadFiles(serde_json::Error),
    #[error("its file {name} is missing")]
    FileMissing { name: String },
    #[error("its file {name} does not match it ({now}; the record was written with {then})")]
    FileChanged { name: String, now: String, then: String },
}

impl RecordProblem {
    /// Whether the record is left in place untouched (not set aside).
    fn refused(&self) -> bool {
        matches!(self, Self::NewerSchema(_))
    }
}

/// Check the files a record was written with against the files beside it in `dir`.
fn check_files(files: serde_json::Value, dir: &Path) -> Result<(), RecordProblem> {
    let files: std::collections::BTreeMap<String, Attachment> =
        serde_json::from_value(files).map_err(RecordProblem::BadFiles)?;
    for (name, then) in files {
        let path = dir.join(&name);
        let bytes = match std::fs::read(&path) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Err(RecordProblem::FileMissing { name }),
            Err(e) => {
                return Err(RecordProblem::FileChanged { name, now: format!("cannot read: {e}"), then: String::new() })
            }
        };
        let checksum = crate::durable::checksum(&bytes);
        if bytes.len() as u64 != then.bytes || checksum != then.checksum {
            return Err(RecordProblem::FileChanged {
                name,
                now: format!("{} bytes, checksum {checksum}", bytes.len()),
                then: format!("{} bytes, checksum {}", then.bytes, then.checksum),
            });
        }
    }
    Ok(())
}

/// Parse a record's text (any schema version up to [`RECORD_SCHEMA_VERSION`]), checking the
/// files it was written with in its folder `dir`.
fn parse_record<R: DeserializeOwned>(text: &str, dir: &Path) -> Result<R, RecordProblem> {
    let mut value: serde_json::Value = serde_json::from_str(text).map_err(RecordProblem::NotJson)?;
    if let serde_json::Value::Object(map) = &mut value {
        match map.remove(SCHEMA_KEY) {
            None => {} // version 1, before versions were kept
            Some(v) => match v.as_u64() {
                Some(n) if n <= RECORD_SCHEMA_VERSION => {}
                Some(n) => return Err(RecordProblem::NewerSchema(n)),
                None => return Err(RecordProblem::BadSchema(v)),
            },
        }
        if let Some(files) = map.remove(FILES_KEY) {
            check_files(files, dir)?;
        }
    }
    crate::json_nonfinite::from_value(value).map_err(RecordProblem::NotARecord)
}

/// What is on disk for job `id` in `dir`.
pub fn record_state<R: DeserializeOwned>(dir: &Path, id: &str) -> RecordState<R> {
    let path = record_path(dir, id);
    match std::fs::read_to_string(&path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => RecordState::Missing,
        Err(e) => RecordState::Refused(Unreadable { file: path, reason: format!("cannot read: {e}") }),
        Ok(text) => match parse_record(&text, dir) {
            Ok(r) => RecordState::Read(r),
            Err(problem) if problem.refused() => {
                RecordState::Refused(Unreadable { file: path, reason: problem.to_string() })
            }
            Err(problem) => RecordState::Corrupt(Unreadable { file: path, reason: problem.to_string() }),
        },
    }
}

/// The record `DIR/<id>.json`, if it exists and can be read.
pub fn read_record<R: DeserializeOwned>(dir: &Path, id: &str) -> Option<R> {
    match record_state(dir, id) {
        RecordState::Read(r) => Some(r),
        RecordState::Missing | RecordState::Corrupt(_) | RecordState::Refused(_) => None,
    }
}

/// Every record `DIR/*.json` that can be read as `R`, sorted by file name, and every one
/// that cannot, with the reason (not silently dropped).
pub fn read_records<R: DeserializeOwned>(dir: &Path) -> (Vec<(String, R)>, Vec<Unreadable>) {
    let mut ok = Vec::new();
    let mut bad = Vec::new();
    for p in files_named(dir, |n| n.ends_with(".json")) {
        let id = p.file_stem().and_then(|s| s.to_str()).unwrap_or_default().to_string();
        match record_state(dir, &id) {
            RecordState::Read(r) => ok.push((id, r)),
            RecordState::Corrupt(u) | RecordState::Refused(u) => bad.push(u),
            RecordState::Missing => {} // removed since the folder was listed
        }
    }
    (ok, bad)
}

/// The records set aside (`*.json.corrupt`, `*.json.corrupt.2`, …) in `dir`, sorted.
pub fn set_aside_records(dir: &Path) -> Vec<PathBuf> {
    let marker = format!(".json{SET_ASIDE_SUFFIX}");
    files_named(dir, |n| n.contains(&marker))
}

/// The files in `dir` whose names `keep` accepts (hidden files never), sorted.
fn files_named(dir: &Path, keep: impl Fn(&str) -> bool) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut paths: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.file_name().and_then(|n| n.to_str()).is_some_and(|n| keep(n) && !n.starts_with('.')))
        .collect();
    paths.sort();
    paths
}

/// Rename an unreadable record to `<name>.corrupt` (`<name>.corrupt.2`, … if that exists),
/// so the job can run again without overwriting it; the new name.
///
/// # Errors
/// The rename fails (another worker may have set it aside first: then the record is gone
/// and the job runs all the same).
pub fn set_aside(path: &Path) -> Result<PathBuf, StudyError> {
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("record");
    let target = (1..)
        .map(|k| {
            let suffix = if k == 1 { SET_ASIDE_SUFFIX.to_string() } else { format!("{SET_ASIDE_SUFFIX}.{k}") };
            path.with_file_name(format!("{name}{suffix}"))
        })
        .find(|p| !p.exists())
        .unwrap_or_else(|| path.with_file_name(format!("{name}{SET_ASIDE_SUFFIX}")));
    std::fs::rename(path, &target).map_err(|e| StudyError::io("set aside", path, e))?;
    Ok(target)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, PartialEq, serde::Serialize, serde::Deserialize)]
    struct Rec {
        value: f64,
    }

    #[test]
    fn records_carry_their_schema_version_and_unreadable_ones_are_named_with_the_reason() {
        let dir = std::env::temp_dir().join(format!("records_test_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let write = |id: &str, text: &str| std::fs::write(record_path(&dir, id), text).unwrap();
        let text = record_text(&Rec { value: 1.5 }, Path::new("a.json"), &[]).unwrap();
        assert!(text.contains(&format!("\"schema_version\": {RECORD_SCHEMA_VERSION}")), "{text}");
        write("a", &text);
        write("b", r#"{"value": 2.5}"#); // version 1: no key
        write("c", r#"{"value": 3.5, "schema_ver"#); // truncated
        write("d", r#"{"value": "many"}"#); // a field of the wrong type
        write("e", r#"{"value": 4.5, "schema_version": 9}"#); // a newer program's
        let (ok, bad) = read_records::<Rec>(&dir);
        let ok: Vec<(&str, f64)> = ok.iter().map(|(id, r)| (id.as_str(), r.value)).collect();
        assert_eq!(ok, [("a", 1.5), ("b", 2.5)]);
        let reasons: Vec<String> = bad.iter().map(|u| u.to_string()).collect();
        assert_eq!(bad.len(), 3, "{reasons:?}");
        assert!(reasons[0].contains("c.json: not valid JSON (EOF while parsing") && reasons[0].contains("line 1"));
        assert!(reasons[1].contains("d.json: not a record of this study (invalid type: string \"many\""));
        assert!(reasons[2].contains("e.json: schema version 9, written by a newer program"), "{}", reasons[2]);
        assert!(matches!(record_state::<Rec>(&dir, "zz"), RecordState::Missing));
        // set aside twice: the second file gets a number, neither is overwritten
        let first = set_aside(&record_path(&dir, "c")).unwrap();
        assert!(first.ends_with("c.json.corrupt") && first.is_file());
        write("c", "{");
        let second = set_aside(&record_path(&dir, "c")).unwrap();
        assert!(second.ends_with("c.json.corrupt.2"));
        assert_eq!(set_aside_records(&dir), [first, second]);
        assert_eq!(read_records::<Rec>(&dir).1.len(), 2, "set-aside files are not records");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
