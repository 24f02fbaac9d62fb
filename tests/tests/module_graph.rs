//! No import circles between the modules of a crate: module A uses module B (a `use` or a
//! path `crate::…` / `super::…` in A's code, outside its unit tests) when the path ends in
//! B or in an item B defines and its parent re-exports; a module's own ancestors and
//! descendants do not count (a parent declares its children, a child may read what its
//! parent holds). A circle means two files that cannot be understood, or changed, one
//! without the other.

use std::collections::{BTreeMap, BTreeSet};
use std::fs;
use std::path::{Path, PathBuf};

/// The crates whose modules are checked.
const CRATES: [&str; 5] = ["ad", "models", "transcription", "solvers", "studies"];

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("the workspace").to_path_buf()
}

/// One file module: its path in the crate (`["sqp", "state"]`) and its code without unit tests.
struct Module {
    path: Vec<String>,
    code: String,
}

fn module_path(src: &Path, file: &Path) -> Vec<String> {
    let rel = file.strip_prefix(src).expect("under src");
    let mut parts: Vec<String> = rel.iter().map(|p| p.to_string_lossy().into_owned()).collect();
    let last = parts.pop().expect("a file name");
    match last.as_str() {
        "lib.rs" | "mod.rs" | "main.rs" => {}
        name => parts.push(name.trim_end_matches(".rs").to_string()),
    }
    parts
}

/// The code without its unit tests and without comments (a doc link is no dependency).
fn without_unit_tests(code: &str) -> String {
    let code = match code.find("#[cfg(test)]\nmod tests") {
        Some(i) => &code[..i],
        None => code,
    };
    code.lines().map(|l| l.find("//").map_or(l, |i| &l[..i])).collect::<Vec<_>>().join("\n")
}

fn modules_of(krate: &str) -> Vec<Module> {
    let src = root().join(krate).join("src");
    let mut files = Vec::new();
    let mut stack = vec![src.clone()];
    while let Some(dir) = stack.pop() {
        for entry in fs::read_dir(&dir).expect("readable") {
            let p = entry.expect("entry").path();
            if p.is_dir() {
                // binaries are crates of their own
                if p.file_name().is_some_and(|n| n != "bin") {
                    stack.push(p);
                }
            } else if p.extension().is_some_and(|e| e == "rs") && p.file_name().is_some_and(|n| n != "tests.rs") {
                files.push(p);
            }
        }
    }
    files.sort();
    files
        .iter()
        .map(|f| Module { path: module_path(&src, f), code: without_unit_tests(&fs::read_to_string(f).expect("text")) })
        .collect()
}

/// Every path that starts with `crate::` or `super::` in `code`, with the braces of `use`
/// groups expanded one level (`use super::{a::X, b}` gives `super::a::X`, `super::b`).
fn paths_in(code: &str) -> Vec<String> {
    let mut out = Vec::new();
    let bytes: Vec<char> = code.chars().collect();
    let word = |c: char| c.is_alphanumeric() || c == '_' || c == ':';
    let mut i = 0;
    while i < bytes.len() {
        let rest: String = bytes[i..bytes.len().min(i + 7)].iter().collect();
        let starts = (rest.starts_with("crate::") || rest.starts_with("super::")) && (i == 0 || !word(bytes[i - 1]));
        if !starts {
            i += 1;
            continue;
        }
        let mut j = i;
        while j < bytes.len() && word(bytes[j]) {
            j += 1;
        }
        let head: String = bytes[i..j].iter().collect();
        if j < bytes.len() && bytes[j] == '{' && head.ends_with("::") {
            // a group: up to the matching brace
            let (mut depth, mut k) = (0, j);
            while k < bytes.len() {
                match bytes[k] {
                    '{' => depth += 1,
                    '}' => {
                        depth -= 1;
                        if depth == 0 {
                            break;
                        }
                    }
                    _ => {}
                }
                k += 1;
            }
            let inner: String = bytes[j + 1..k.min(bytes.len())].iter().collect();
            let mut depth = 0;
            let mut item = String::new();
            for c in inner.chars().chain([',']) {
                match c {
                    '{' => {
                        depth += 1;
                        item.push(c);
                    }
                    '}' => {
                        depth -= 1;
                        item.push(c);
                    }
                    ',' if depth == 0 => {
                        let name: String = item.trim().chars().take_while(|c| word(*c)).collect();
                        if !name.is_empty() && name != "self" {
                            out.push(format!("{head}{name}"));
                        }
                        item.clear();
                    }
                    _ => item.push(c),
                }
            }
            i = k;
        } else {
            out.push(head.trim_end_matches("::").to_string());
            i = j;
        }
    }
    out
}

/// The module a path names: the longest module prefix, or the child module a parent
/// re-exports the last segment from.
fn resolve(path: &str, from: &[String], modules: &BTreeSet<Vec<String>>, exports: &Exports) -> Option<Vec<String>> {
    let mut segs: Vec<&str> = path.split("::").filter(|s| !s.is_empty()).collect();
    let mut base: Vec<String> = match segs.first() {
        Some(&"crate") => Vec::new(),
        Some(&"super") => from[..from.len().saturating_sub(1)].to_vec(),
        _ => return None,
    };
    segs.remove(0);
    while segs.first() == Some(&"super") {
        base.pop();
        segs.remove(0);
    }
    let mut m = base;
    for s in &segs {
        let mut next = m.clone();
        next.push(s.to_string());
        if modules.contains(&next) {
            m = next;
        } else {
            // an item of `m`: re-exported from one of its children?
            return Some(exports.get(&(m.clone(), s.to_string())).cloned().unwrap_or(m));
        }
    }
    Some(m)
}

/// (module, item name) → the child module the item is re-exported from.
type Exports = BTreeMap<(Vec<String>, String), Vec<String>>;

fn item_names(code: &str) -> Vec<String> {
    let mut names = Vec::new();
    for line in code.lines() {
        let l = line.trim_start();
        for kw in ["pub struct ", "pub enum ", "pub fn ", "pub trait ", "pub type ", "pub const ", "pub static "] {
            if let Some(rest) = l.strip_prefix(kw) {
                names.push(rest.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect());
            }
        }
    }
    names
}

fn exports_of(mods: &[Module]) -> Exports {
    let by_path: BTreeMap<&Vec<String>, &Module> = mods.iter().map(|m| (&m.path, m)).collect();
    let mut out = Exports::new();
    for m in mods {
        for line in m.code.lines() {
            let Some(rest) = line.trim_start().strip_prefix("pub use ") else { continue };
            let rest = rest.trim_end_matches(';');
            let (child, list) = match rest.split_once("::") {
                Some((c, l)) => (c.trim(), l.trim()),
                None => continue,
            };
            let mut child_path = m.path.clone();
            child_path.push(child.to_string());
            let Some(child_mod) = by_path.get(&child_path) else { continue };
            let names: Vec<String> = if list == "*" {
                item_names(&child_mod.code)
            } else {
                list.trim_matches(|c| c == '{' || c == '}')
                    .split(',')
                    .map(|s| s.trim().rsplit("::").next().unwrap_or("").to_string())
                    .filter(|s| !s.is_empty())
                    .collect()
            };
            for n in names {
                out.insert((m.path.clone(), n), child_path.clone());
            }
        }
    }
    out
}

/// The strongly connected components of more than one module (Tarjan).
fn circles(edges: &BTreeMap<Vec<String>, BTreeSet<Vec<String>>>) -> Vec<Vec<Vec<String>>> {
    struct Tarjan<'a> {
        edges: &'a BTreeMap<Vec<String>, BTreeSet<Vec<String>>>,
        index: BTreeMap<Vec<String>, usize>,
        low: BTreeMap<Vec<String>, usize>,
        stack: Vec<Vec<String>>,
        on: BTreeSet<Vec<String>>,
        out: Vec<Vec<Vec<String>>>,
    }
    impl Tarjan<'_> {
        fn visit(&mut self, v: &Vec<String>) {
            let k = self.index.len();
            self.index.insert(v.clone(), k);
            self.low.insert(v.clone(), k);
            self.stack.push(v.clone());
            self.on.insert(v.clone());
            for w in self.edges.get(v).into_iter().flatten() {
                if !self.index.contains_key(w) {
                    self.visit(w);
                    let lw = self.low[w];
                    let lv = self.low.get_mut(v).expect("visited");
                    *lv = (*lv).min(lw);
                } else if self.on.contains(w) {
                    let iw = self.index[w];
                    let lv = self.low.get_mut(v).expect("visited");
                    *lv = (*lv).min(iw);
                }
            }
            if self.low[v] == self.index[v] {
                let mut comp = Vec::new();
                while let Some(w) = self.stack.pop() {
                    self.on.remove(&w);
                    let done = &w == v;
                    comp.push(w);
                    if done {
                        break;
                    }
                }
                if comp.len() > 1 {
                    comp.sort();
                    self.out.push(comp);
                }
            }
        }
    }
    let mut t = Tarjan {
        edges,
        index: BTreeMap::new(),
        low: BTreeMap::new(),
        stack: Vec::new(),
        on: BTreeSet::new(),
        out: Vec::new(),
    };
    for v in edges.keys() {
        if !t.index.contains_key(v) {
            t.visit(v);
        }
    }
    t.out
}

fn related(a: &[String], b: &[String]) -> bool {
    a.starts_with(b) || b.starts_with(a)
}

/// Which modules each module uses.
fn edges_of(mods: &[Module]) -> BTreeMap<Vec<String>, BTreeSet<Vec<String>>> {
    let known: BTreeSet<Vec<String>> = mods.iter().map(|m| m.path.clone()).collect();
    let exports = exports_of(mods);
    let mut edges: BTreeMap<Vec<String>, BTreeSet<Vec<String>>> = BTreeMap::new();
    for m in mods {
        let targets = edges.entry(m.path.clone()).or_default();
        for p in paths_in(&m.code) {
            if let Some(t) = resolve(&p, &m.path, &known, &exports) {
                if !related(&t, &m.path) {
                    targets.insert(t);
                }
            }
        }
    }
    edges
}

/// The circles of one crate, each as its modules' paths.
fn crate_circles(krate: &str) -> Vec<String> {
    circles(&edges_of(&modules_of(krate)))
        .into_iter()
        .map(|c| format!("{krate}: {}", c.iter().map(|p| p.join("::")).collect::<Vec<_>>().join(" ↔ ")))
        .collect()
}

#[test]
fn no_crate_has_an_import_circle_between_its_modules() {
    let found: Vec<String> = CRATES.iter().flat_map(|k| crate_circles(k)).collect();
    assert!(found.is_empty(), "import circles:\n{}", found.join("\n"));
}

#[test]
fn the_check_sees_a_circle_through_a_re_export() {
    let a = Module { path: vec!["a".into()], code: "use super::B;\npub struct A;".into() };
    let b = Module { path: vec!["b".into()], code: "use crate::a::A;\npub struct B;".into() };
    let lib = Module { path: vec![], code: "pub use b::*;\npub use a::A;".into() };
    assert_eq!(circles(&edges_of(&[lib, a, b])), vec![vec![vec!["a".to_string()], vec!["b".to_string()]]]);
    assert_eq!(paths_in("use super::{x::Y, z};"), vec!["super::x::Y", "super::z"]);
}
