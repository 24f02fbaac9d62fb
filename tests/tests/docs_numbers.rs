//! The numbers README.md and docs/ quote about results, checked against the archived runs
//! they come from (`docs/numbers.toml`), and the pages kept free of history: a number that
//! drifts from its record, a page that names an archive that is not there, a date other than
//! the reference runs', a commit hash or "not kept" fails here.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("the workspace").to_path_buf()
}

fn read(rel: &str) -> String {
    std::fs::read_to_string(root().join(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"))
}

/// The pages whose numbers and references are checked.
const PAGES: [&str; 5] = ["README.md", "docs/studies.md", "docs/reproduction.md", "docs/solver.md", "docs/models.md"];

/// The pages that describe the software as it is: no history in them.
const PRESENT_TENSE_PAGES: [&str; 4] = ["README.md", "docs/studies.md", "docs/solver.md", "docs/models.md"];

/// A value in a JSON document by a dotted path (`objectives.effort.lowest_minima.0.objective`).
fn at<'a>(doc: &'a serde_json::Value, path: &str) -> Option<&'a serde_json::Value> {
    path.split('.').try_fold(doc, |v, key| match key.parse::<usize>() {
        Ok(i) if v.is_array() => v.get(i),
        _ => v.get(key),
    })
}

/// `value` written with as many decimals as `quoted` has, and without the digit groups'
/// spaces (`1 166`).
fn written_like(value: f64, quoted: &str) -> String {
    let decimals = quoted.split_once('.').map_or(0, |(_, d)| d.len());
    format!("{value:.decimals$}")
}

fn plain(quoted: &str) -> String {
    quoted.replace([' ', '\u{202f}', '\u{2009}'], "")
}

/// The JSON files `source` names: one path, or a folder's files matching one `*`
/// (`archive/x/starts/effort_seed*.json`).
fn sources(source: &str) -> Vec<String> {
    let Some((dir_and_prefix, suffix)) = source.split_once('*') else { return vec![source.to_string()] };
    let (dir, prefix) = dir_and_prefix.rsplit_once('/').expect("a folder before the *");
    let mut names: Vec<String> = std::fs::read_dir(root().join(dir))
        .unwrap_or_else(|e| panic!("{dir}: {e}"))
        .map(|e| e.expect("a folder entry").file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with(prefix) && n.ends_with(suffix) && n.len() >= prefix.len() + suffix.len())
        .map(|n| format!("{dir}/{n}"))
        .collect();
    names.sort();
    assert!(!names.is_empty(), "no file matches {source}");
    names
}

/// The number at `path` in `doc` (an array: its length).
fn number(doc: &serde_json::Value, path: &str) -> Result<f64, String> {
    match at(doc, path) {
        Some(serde_json::Value::Number(n)) => n.as_f64().ok_or_else(|| format!("{n} is not a finite number")),
        Some(serde_json::Value::Array(a)) => Ok(a.len() as f64),
        other => Err(format!("{path}: {other:?} is not a number")),
    }
}

#[test]
fn every_quoted_number_is_its_archived_value() {
    let table: toml::Table = read("docs/numbers.toml").parse().expect("docs/numbers.toml is TOML");
    let quotes = table["quote"].as_array().expect("[[quote]] rows");
    let mut failures = Vec::new();
    let mut cache: std::collections::HashMap<String, serde_json::Value> = Default::default();
    for q in quotes {
        let field = |k: &str| q.get(k).and_then(|v| v.as_str()).unwrap_or_else(|| panic!("a quote lacks {k}: {q}"));
        let optional = |k: &str| q.get(k).and_then(|v| v.as_str());
        let (page, text, value, source, path) =
            (field("page"), field("text"), field("value"), field("source"), field("path"));
        let scale = q.get("scale").and_then(|v| v.as_float()).unwrap_or(1.0);
        assert!(text.contains(value), "the quote {text:?} does not hold its value {value:?}");
        if !read(page).contains(text) {
            failures.push(format!("{page}: the quote {text:?} is not on the page"));
        }
        let files = sources(source);
        let mut values = Vec::new();
        for file in &files {
            let doc = cache.entry(file.clone()).or_insert_with(|| {
                serde_json::from_str(&read(file)).unwrap_or_else(|e| panic!("{file} is not JSON: {e}"))
            });
            let v = number(doc, path).and_then(|v| match optional("over") {
                Some(over) => number(doc, over).map(|d| v / d),
                None => Ok(v),
            });
            match v {
                Ok(v) => values.push(v),
                Err(e) => failures.push(format!("{file}: {e} ({page}: {text:?})")),
            }
        }
        let archived = match optional("aggregate") {
            None if values.len() == 1 => values[0],
            Some("min") => values.iter().copied().fold(f64::INFINITY, f64::min),
            Some("max") => values.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            other => panic!("{source}: aggregate {other:?} over {} files", values.len()),
        };
        let scaled = archived * scale;
        let scaled = if q.get("floor").and_then(|v| v.as_bool()) == Some(true) { scaled.floor() } else { scaled };
        let want = plain(value);
        let got = written_like(scaled, &want);
        if got != want {
            failures.push(format!("{page}: {text:?} quotes {value}, {source} {path} holds {archived} ({got})"));
        }
    }
    assert!(
        failures.is_empty(),
        "{} quoted numbers disagree with the archive:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

/// Tables the pages copy from an archived report are the report's lines, verbatim.
#[test]
fn every_copied_table_is_its_report() {
    let table: toml::Table = read("docs/numbers.toml").parse().expect("docs/numbers.toml is TOML");
    let mut failures = Vec::new();
    for t in table["table"].as_array().expect("[[table]] rows") {
        let field = |k: &str| t.get(k).and_then(|v| v.as_str()).unwrap_or_else(|| panic!("a table lacks {k}: {t}"));
        let (page, source, first) = (field("page"), field("source"), field("first_line"));
        let lines = t.get("lines").and_then(|v| v.as_integer()).expect("lines") as usize;
        let report = read(source);
        let Some(start) = report.lines().position(|l| l.starts_with(first)) else {
            failures.push(format!("{source} has no line starting {first:?}"));
            continue;
        };
        let block: Vec<&str> = report.lines().skip(start).take(lines).collect();
        let page_text = read(page);
        let found = page_text
            .lines()
            .collect::<Vec<_>>()
            .windows(lines)
            .any(|w| w.iter().map(|l| l.trim_start()).eq(block.iter().map(|l| l.trim_start())));
        if !found {
            failures.push(format!("{page} lacks these lines of {source}:\n{}", block.join("\n")));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Every `archive/…` path the pages name exists.
#[test]
fn every_archive_the_pages_name_exists() {
    let mut missing = BTreeSet::new();
    for page in PAGES {
        let text = read(page);
        for (i, _) in text.match_indices("archive/") {
            if i > 0 && text[..i].ends_with(|c: char| c.is_alphanumeric() || c == '_') {
                continue;
            }
            let rel: String = text[i..]
                .chars()
                .take_while(|c| c.is_alphanumeric() || "_-./".contains(*c))
                .collect::<String>()
                .trim_end_matches(['.', '/'])
                .to_string();
            if !root().join(&rel).exists() {
                missing.insert(format!("{page}: {rel}"));
            }
        }
    }
    assert!(
        missing.is_empty(),
        "named but not in the repository:\n{}",
        missing.into_iter().collect::<Vec<_>>().join("\n")
    );
}

/// Whether `word` looks like an abbreviated commit hash: 7–40 hex digits with a letter and
/// a digit, and not a number's mantissa and exponent (`84237e0` of `2.84237e0`).
fn hash_like(word: &str) -> bool {
    let exponent_form = word
        .split_once('e')
        .is_some_and(|(m, e)| !m.is_empty() && !e.is_empty() && m.chars().chain(e.chars()).all(|c| c.is_ascii_digit()));
    !exponent_form
        && (7..=40).contains(&word.len())
        && word.chars().all(|c| c.is_ascii_hexdigit() && !c.is_ascii_uppercase())
        && word.chars().any(|c| c.is_ascii_digit())
        && word.chars().any(|c| c.is_ascii_alphabetic())
}

/// The dates in `text` (YYYY-MM-DD).
fn dates(text: &str) -> Vec<String> {
    let b = text.as_bytes();
    (0..b.len().saturating_sub(9))
        .filter(|&i| {
            let d = |j: usize| b[i + j].is_ascii_digit();
            (i == 0 || !b[i - 1].is_ascii_digit())
                && d(0)
                && d(1)
                && d(2)
                && d(3)
                && b[i + 4] == b'-'
                && d(5)
                && d(6)
                && b[i + 7] == b'-'
                && d(8)
                && d(9)
        })
        .map(|i| text[i..i + 10].to_string())
        .collect()
}

fn history_in(name: &str, text: &str, allowed_dates: &BTreeSet<String>) -> Vec<String> {
    let mut found = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let at = format!("{name}:{}", n + 1);
        if line.to_lowercase().contains("not kept") {
            found.push(format!("{at}: \"not kept\""));
        }
        for word in line.split(|c: char| !c.is_ascii_alphanumeric()) {
            if hash_like(word) {
                found.push(format!("{at}: {word} looks like a commit hash"));
            }
        }
        for d in dates(line) {
            if !allowed_dates.contains(&d) {
                found.push(format!("{at}: the date {d} is not a reference run's"));
            }
        }
    }
    found
}

fn reference_dates() -> BTreeSet<String> {
    let table: toml::Table = read("docs/numbers.toml").parse().expect("docs/numbers.toml is TOML");
    table["reference_runs"]
        .as_array()
        .expect("[[reference_runs]]")
        .iter()
        .map(|r| r["date"].as_str().expect("a date").to_string())
        .collect()
}

/// The pages that describe the software hold no history: no commit hash, no "not kept", no
/// date but the reference runs' (CHANGELOG.md and docs/experiments.md hold the history).
#[test]
fn the_present_tense_pages_hold_no_history() {
    let allowed = reference_dates();
    let found: Vec<String> = PRESENT_TENSE_PAGES.iter().flat_map(|p| history_in(p, &read(p), &allowed)).collect();
    assert!(found.is_empty(), "history in the docs:\n{}", found.join("\n"));
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display())).flatten() {
        let p = e.path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The library's doc comments hold no history either (no date, no commit hash, no "not
/// kept").
#[test]
fn the_doc_comments_hold_no_history() {
    let mut files = Vec::new();
    for krate in ["ad", "models", "transcription", "solvers", "studies"] {
        rust_files(&root().join(krate).join("src"), &mut files);
    }
    let none = BTreeSet::new();
    let mut found = Vec::new();
    for f in files {
        let text = std::fs::read_to_string(&f).expect("a source file");
        let docs: String = text
            .lines()
            .map(|l| {
                let t = l.trim_start();
                if t.starts_with("///") || t.starts_with("//!") {
                    t
                } else {
                    ""
                }
            })
            .collect::<Vec<_>>()
            .join("\n");
        let name = f.strip_prefix(root()).unwrap_or(&f).display().to_string();
        found.extend(history_in(&name, &docs, &none));
    }
    assert!(found.is_empty(), "history in doc comments:\n{}", found.join("\n"));
}

#[test]
fn the_checks_see_what_they_look_for() {
    assert!(hash_like("9443c38") && !hash_like("1000000") && !hash_like("deadbe") && !hash_like("84237e0"));
    assert_eq!(dates("on 2026-12-25, 12026-12-25 x"), ["2026-12-25"]);
    assert_eq!(written_like(0.1581187, "0.158119"), "0.158119");
    assert_eq!(written_like(1166.0, &plain("1 166")), "1166");
    let doc: serde_json::Value = serde_json::from_str(r#"{"a": [{"b": 2.5}, {"b": 4}], "n": 2}"#).unwrap();
    assert_eq!(number(&doc, "a.1.b"), Ok(4.0));
    assert_eq!(number(&doc, "a"), Ok(2.0));
    assert!(number(&doc, "a.2.b").is_err());
    let allowed = BTreeSet::from(["2026-12-25".to_string()]);
    assert_eq!(history_in("p", "measured 2026-12-25; a batch of 2026-12-21, not kept", &allowed).len(), 2);
}
