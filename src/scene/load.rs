//! Reading scene files: TOML syntax errors with their line, `--set` overrides,
//! unknown keys refused with the nearest valid key suggested, then [`validate`].

use super::{Scene, validate};
use crate::error::{Error, Result};
use std::path::Path;

/// One `key.path=value` override (from `--set` or a tradeoff sweep).
#[derive(Debug, Clone, PartialEq)]
pub struct Override {
    pub path: String,
    pub value: toml::Value,
}

/// Parse `KEY=VALUE` strings. The value is read as a TOML value (number, boolean,
/// array, quoted string); anything that is not valid TOML is taken as a bare string.
pub fn parse_overrides(items: &[String]) -> Result<Vec<Override>> {
    items
        .iter()
        .map(|s| {
            let (k, v) = s.split_once('=').ok_or_else(|| {
                Error::Input(format!("--set {s}: expected KEY=VALUE, e.g. run.seed=7"))
            })?;
            let k = k.trim();
            if k.is_empty() {
                return Err(Error::Input(format!("--set {s}: empty key")));
            }
            let v = v.trim();
            let value = toml::from_str::<toml::Table>(&format!("v = {v}"))
                .ok()
                .and_then(|mut t| t.remove("v"))
                .unwrap_or_else(|| toml::Value::String(v.to_string()));
            Ok(Override {
                path: k.to_string(),
                value,
            })
        })
        .collect()
}

/// Load, override and validate a scene file.
pub fn load(path: impl AsRef<Path>, overrides: &[Override]) -> Result<Scene> {
    let path = path.as_ref();
    let text = crate::error::read_text(path)?;
    load_str(&text, &path.display().to_string(), overrides)
}

/// Load a scene from TOML text; `file` names it in error messages.
pub fn load_str(text: &str, file: &str, overrides: &[Override]) -> Result<Scene> {
    let table: toml::Table = toml::from_str(text).map_err(|e| {
        let line = e
            .span()
            .map(|s| text[..s.start.min(text.len())].lines().count().max(1))
            .unwrap_or(0);
        Error::Parse {
            file: file.to_string(),
            line,
            message: e.message().trim().to_string(),
        }
    })?;
    let mut value = toml::Value::Table(table);
    for o in overrides {
        apply_override(&mut value, o)
            .map_err(|msg| Error::Input(format!("--set {}: {msg}", o.path)))?;
    }
    let scene: Scene = serde_path_to_error::deserialize(value).map_err(|e| {
        let path = e.path().to_string();
        let msg = e.inner().message().trim().to_string();
        Error::Invalid {
            file: file.to_string(),
            problems: vec![describe_serde_error(text, &path, &msg)],
        }
    })?;
    let problems = validate(&scene);
    if problems.is_empty() {
        Ok(scene)
    } else {
        Err(Error::Invalid {
            file: file.to_string(),
            problems,
        })
    }
}

/// Turn serde's message into one that names the key and suggests a fix.
fn describe_serde_error(text: &str, path: &str, msg: &str) -> String {
    let ticks: Vec<&str> = msg.split('`').skip(1).step_by(2).collect();
    let here = if path == "." || path.is_empty() {
        String::new()
    } else {
        path.to_string()
    };
    if let Some(rest) = msg.strip_prefix("unknown field ") {
        let bad = ticks.first().copied().unwrap_or("?");
        let valid: Vec<&str> = ticks.iter().skip(1).copied().collect();
        // serde_path_to_error's path already ends with the unknown key itself
        let full = if here.is_empty() || here == bad || here.ends_with(&format!(".{bad}")) {
            if here.is_empty() {
                bad.to_string()
            } else {
                here.clone()
            }
        } else {
            format!("{here}.{bad}")
        };
        let line = find_key_line(text, bad)
            .map(|l| format!(" (line {l})"))
            .unwrap_or_default();
        let hint = match nearest(bad, &valid) {
            Some(s) => format!("; did you mean `{s}`?"),
            None => String::new(),
        };
        let list = if valid.is_empty() {
            " (this table takes no keys)".to_string()
        } else {
            format!(". Valid keys here: {}", valid.join(", "))
        };
        let _ = rest;
        return format!("{full}{line}: unknown key{hint}{list}");
    }
    if msg.starts_with("unknown variant ") {
        let bad = ticks.first().copied().unwrap_or("?");
        let valid: Vec<&str> = ticks.iter().skip(1).copied().collect();
        let hint = match nearest(bad, &valid) {
            Some(s) => format!("; did you mean \"{s}\"?"),
            None => String::new(),
        };
        return format!(
            "{here} = \"{bad}\": not a valid choice{hint} Valid: {}",
            valid.join(", ")
        );
    }
    if let Some(field) = msg.strip_prefix("missing field ") {
        let f = field.trim_matches('`');
        let full = if here.is_empty() {
            f.to_string()
        } else {
            format!("{here}.{f}")
        };
        return format!("{full}: required key is missing");
    }
    if here.is_empty() {
        msg.to_string()
    } else {
        format!("{here}: {msg}")
    }
}

/// The valid name closest to `bad`, if it is close enough to be a likely typo.
fn nearest<'a>(bad: &str, valid: &[&'a str]) -> Option<&'a str> {
    valid
        .iter()
        .map(|v| (strsim::normalized_damerau_levenshtein(bad, v), *v))
        .filter(|(s, _)| *s >= 0.5)
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, v)| v)
}

/// The first line (1-based) that assigns `key` or opens a table named `key`.
fn find_key_line(text: &str, key: &str) -> Option<usize> {
    text.lines()
        .position(|l| {
            let t = l.trim_start();
            let t = t.trim_start_matches('[').trim_start();
            t.strip_prefix(key)
                .map(|r| {
                    let r = r.trim_start();
                    r.starts_with('=') || r.starts_with(']') || r.starts_with('.')
                })
                .unwrap_or(false)
                || l.contains(&format!(" {key} ="))
                || l.contains(&format!("{{{key} ="))
                || l.contains(&format!(",{key} ="))
        })
        .map(|i| i + 1)
}

fn apply_override(root: &mut toml::Value, o: &Override) -> std::result::Result<(), String> {
    let parts: Vec<&str> = o.path.split('.').collect();
    let mut cur: &mut toml::Value = root;
    for (i, part) in parts.iter().enumerate() {
        let last = i + 1 == parts.len();
        cur = match cur {
            toml::Value::Table(t) => {
                if last {
                    t.insert(part.to_string(), o.value.clone());
                    return Ok(());
                }
                if !t.contains_key(*part) {
                    t.insert(part.to_string(), toml::Value::Table(toml::Table::new()));
                }
                t.get_mut(*part).expect("just inserted")
            }
            toml::Value::Array(a) => {
                let idx = match part.parse::<usize>() {
                    Ok(i) if i < a.len() => i,
                    Ok(i) => return Err(format!("index {i} out of range (array has {} items)", a.len())),
                    Err(_) => a
                        .iter()
                        .position(|el| element_named(el, part))
                        .ok_or_else(|| {
                            format!(
                                "no item named `{part}` (use an index 0..{} or an item's name; a pair is named like glass/steel)",
                                a.len()
                            )
                        })?,
                };
                if last {
                    a[idx] = o.value.clone();
                    return Ok(());
                }
                &mut a[idx]
            }
            _ => {
                return Err(format!(
                    "`{part}` is inside a value that is not a table or array"
                ));
            }
        };
    }
    Ok(())
}

fn element_named(el: &toml::Value, name: &str) -> bool {
    let Some(t) = el.as_table() else { return false };
    if t.get("name").and_then(|v| v.as_str()) == Some(name) {
        return true;
    }
    if let Some((a, b)) = name.split_once('/')
        && let Some(ms) = t.get("materials").and_then(|v| v.as_array())
    {
        let ms: Vec<&str> = ms.iter().filter_map(|v| v.as_str()).collect();
        return ms == [a, b] || ms == [b, a];
    }
    false
}
