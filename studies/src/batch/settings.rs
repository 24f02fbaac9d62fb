//! An output folder tied to the settings its records were solved with.

use crate::durable::create_new_atomic;
use crate::error::StudyError;
use std::path::Path;

/// Tie a batch's output folder to the settings its jobs are solved with: the first run
/// writes them to `dir/settings.json`; a later run (a resume, another shard) with other
/// settings is refused, because its records would be mixed with the folder's into one
/// summary as if they came from one study.
///
/// # Errors
/// Settings that differ from the folder's (the first differing key is named), an
/// unreadable settings file, or one that cannot be written.
pub fn claim_settings(dir: &Path, settings: &serde_json::Value) -> Result<(), StudyError> {
    let path = dir.join("settings.json");
    // the first worker's settings become the folder's in one step: of two workers with
    // different settings starting on a fresh folder, one creates the file and the other
    // finds it and is refused
    if create_new_atomic(&path, crate::output::json_text(settings).as_bytes())? {
        return Ok(());
    }
    match std::fs::read_to_string(&path) {
        Ok(text) => {
            let on_disk: serde_json::Value = serde_json::from_str(&text).map_err(|e| json_error(&path, &e))?;
            match first_difference(&on_disk, settings, "") {
                None => Ok(()),
                Some(key) => Err(StudyError::OutputFolder {
                    dir: dir.to_path_buf(),
                    reason: format!(
                        "holds jobs solved with other settings ({key} differs, see {}): use another output folder \
                         or remove this one",
                        path.display()
                    ),
                }),
            }
        }
        Err(e) => Err(StudyError::io("read", &path, e)),
    }
}

/// A JSON file that does not parse, with serde's line and column.
pub(crate) fn json_error(path: &Path, e: &serde_json::Error) -> StudyError {
    StudyError::data(path.display().to_string(), Some(e.line()), None, format!("not valid JSON ({e})"))
}

/// The path of the first key at which two JSON values differ (none if equal).
fn first_difference(a: &serde_json::Value, b: &serde_json::Value, at: &str) -> Option<String> {
    use serde_json::Value;
    let name = |k: &str| if at.is_empty() { k.to_string() } else { format!("{at}.{k}") };
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            let keys: std::collections::BTreeSet<&String> = x.keys().chain(y.keys()).collect();
            keys.into_iter().find_map(|k| match (x.get(k), y.get(k)) {
                (Some(u), Some(v)) => first_difference(u, v, &name(k)),
                _ => Some(name(k)),
            })
        }
        (Value::Array(x), Value::Array(y)) if x.len() == y.len() => {
            x.iter().zip(y).enumerate().find_map(|(i, (u, v))| first_difference(u, v, &format!("{at}[{i}]")))
        }
        _ => (a != b).then(|| if at.is_empty() { "the settings".to_string() } else { at.to_string() }),
    }
}
