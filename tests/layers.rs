//! The layering of `src/` (written out at the top of `src/lib.rs`): a module may import
//! only the layers below it. This test reads every source file, collects each
//! `crate::<module>` it names (in `use` lines, `use crate::{a, b}` groups and inline
//! paths; comments excluded) and fails on any import that runs up, naming file, line and
//! the two layers.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Top-level modules of `src/`, bottom first. Each may import only those before it.
const LAYERS: &[&str] = &[
    "error", "atomic", "math", "frame", "output", "scene", "model", "dem", "engines", "formats",
    "analysis", "slm", "verify", "studies", "cli",
];

fn rank(module: &str) -> Option<usize> {
    LAYERS.iter().position(|m| *m == module)
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The top-level module a file belongs to (`src/dem/sim.rs` → dem, `src/frame.rs` → frame).
fn owner(src: &Path, file: &Path) -> String {
    let rel = file.strip_prefix(src).unwrap();
    let first = rel
        .components()
        .next()
        .unwrap()
        .as_os_str()
        .to_string_lossy();
    first.trim_end_matches(".rs").to_string()
}

/// The modules a line names as `crate::X` (X alone, or each first name of a
/// `crate::{X::.., Y}` group).
fn referenced(line: &str) -> Vec<String> {
    let code = match line.find("//") {
        Some(i) => &line[..i],
        None => line,
    };
    let mut out = Vec::new();
    let mut rest = code;
    while let Some(i) = rest.find("crate::") {
        let after = &rest[i + "crate::".len()..];
        if let Some(group) = after.strip_prefix('{') {
            // the matching close brace
            let mut level = 1;
            let end = group
                .char_indices()
                .find(|&(_, ch)| {
                    match ch {
                        '{' => level += 1,
                        '}' => level -= 1,
                        _ => {}
                    }
                    level == 0
                })
                .map(|(k, _)| k)
                .unwrap_or(group.len());
            let mut depth = 0;
            let mut start = 0;
            let inner = &group[..end];
            for (k, ch) in inner.char_indices() {
                match ch {
                    '{' => depth += 1,
                    '}' => depth -= 1,
                    ',' if depth == 0 => {
                        out.push(first_ident(&inner[start..k]));
                        start = k + 1;
                    }
                    _ => {}
                }
            }
            out.push(first_ident(&inner[start..]));
        } else {
            out.push(first_ident(after));
        }
        rest = after;
    }
    out.retain(|m| !m.is_empty());
    out
}

fn first_ident(s: &str) -> String {
    s.trim()
        .chars()
        .take_while(|c| c.is_alphanumeric() || *c == '_')
        .collect()
}

#[test]
fn no_module_imports_a_layer_above_it() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    files.sort();
    let mut violations = Vec::new();
    let mut unknown = BTreeMap::new();
    for f in &files {
        let own = owner(&src, f);
        if own == "lib" || own == "main" {
            continue;
        }
        let Some(r_own) = rank(&own) else {
            unknown.insert(own.clone(), f.display().to_string());
            continue;
        };
        let text = std::fs::read_to_string(f).unwrap();
        // A multi-line `use crate::{ ... };` group: join it into one line.
        let mut joined: Vec<(usize, String)> = Vec::new();
        let mut pending: Option<(usize, String)> = None;
        for (n, line) in text.lines().enumerate() {
            let t = line.trim_start();
            if t.starts_with("//") {
                continue;
            }
            if let Some((start, mut acc)) = pending.take() {
                acc.push_str(t);
                if t.contains("};") {
                    joined.push((start, acc));
                } else {
                    pending = Some((start, acc));
                }
                continue;
            }
            if t.contains("crate::{") && !t.contains('}') {
                pending = Some((n + 1, t.to_string()));
            } else {
                joined.push((n + 1, line.to_string()));
            }
        }
        for (n, line) in joined {
            for m in referenced(&line) {
                if m == own {
                    continue;
                }
                match rank(&m) {
                    Some(r) if r > r_own => violations.push(format!(
                        "{}:{n}: `{own}` imports `{m}`, a layer above it",
                        f.strip_prefix(&src).unwrap().display()
                    )),
                    Some(_) => {}
                    None => {
                        unknown.insert(m.clone(), format!("{}:{n}", f.display()));
                    }
                }
            }
        }
    }
    assert!(
        unknown.is_empty(),
        "modules not in LAYERS (add them where they belong): {unknown:?}"
    );
    assert!(
        violations.is_empty(),
        "imports that run up the layers ({}):\n{}",
        LAYERS.join(" < "),
        violations.join("\n")
    );
}

#[test]
fn the_checker_sees_groups_and_inline_paths() {
    assert_eq!(referenced("use crate::engines::Engine;"), ["engines"]);
    assert_eq!(
        referenced("use crate::{engines::{Engine, RunOptions}, model::Model};"),
        ["engines", "model"]
    );
    assert_eq!(
        referenced("    let x = crate::cli::run::go(); // crate::verify"),
        ["cli"]
    );
    assert!(rank("cli") > rank("engines") && rank("engines") > rank("model"));
}
