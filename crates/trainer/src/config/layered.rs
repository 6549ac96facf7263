//! Layered TOML configurations: built-in defaults ← a file ← `key = value` overrides, with
//! every error naming the file (or the override's origin), the dotted key, the line and what
//! was expected. Generic over the configuration type, so any application's configuration
//! (e.g. the drone runs') is read the same way.

use serde::de::DeserializeOwned;
use toml::Spanned;
use toml::de::{DeTable, DeValue};

use super::{ConfigError, Override};

/// A range check's failure: the dotted key and the message (`3 is out of range: expected …`).
pub type CheckError = (String, String);

/// Read `text` (named `origin` in errors) into `T`, whose missing fields take their defaults,
/// apply `overrides` in order, let `finish` complete the value (it is told which top-level
/// keys the file or an override set), then validate it with `check`. A failed check is
/// blamed on the last override that set the key (or a parent or child of it), else on the
/// file's line of the key, else on the built-in defaults.
pub fn load_layered<T: DeserializeOwned>(
    text: &str,
    origin: &str,
    overrides: &[Override],
    finish: impl FnOnce(&mut T, &dyn Fn(&str) -> bool),
    check: impl Fn(&T) -> Result<(), CheckError>,
) -> Result<T, ConfigError> {
    let doc = DeTable::parse(text).map_err(|e| ConfigError {
        origin: origin.into(),
        key: None,
        line: e.span().map(|s| line_of(text, s.start)),
        message: e.message().to_string(),
    })?;
    let file_err = |e: toml::de::Error| file_error(text, origin, doc.get_ref(), e);
    let mut value: T = toml::from_str(text).map_err(file_err)?;
    if !overrides.is_empty() {
        let base: toml::Table = toml::from_str(text).map_err(file_err)?;
        value = apply_overrides(&base, overrides)?;
    }
    let set_at_top = |key: &str| {
        doc.get_ref()
            .iter()
            .any(|(k, _)| k.get_ref().as_ref() == key)
            || overrides.iter().any(|o| o.key == key)
    };
    finish(&mut value, &set_at_top);
    if let Err((key, message)) = check(&value) {
        return Err(blame(text, origin, doc.get_ref(), overrides, key, message));
    }
    Ok(value)
}

/// A deserialisation error of the file, with the key and line its span points at.
fn file_error(text: &str, origin: &str, doc: &DeTable<'_>, e: toml::de::Error) -> ConfigError {
    let (key, line) = match e.span() {
        Some(s) => {
            let mut path = Vec::new();
            key_at(doc, s.start, &mut path);
            let key = (!path.is_empty()).then(|| path.join("."));
            (key, Some(line_of(text, s.start)))
        }
        None => (None, None),
    };
    ConfigError {
        origin: origin.into(),
        key,
        line,
        message: e.message().to_string(),
    }
}

/// `base` with every override set, deserialised; an error names the first override that does
/// not deserialise on its own (else the last one).
fn apply_overrides<T: DeserializeOwned>(
    base: &toml::Table,
    overrides: &[Override],
) -> Result<T, ConfigError> {
    let mut table = base.clone();
    for o in overrides {
        set_key(&mut table, &o.key, o.value.clone()).map_err(|m| ConfigError {
            origin: o.origin.clone(),
            key: Some(o.key.clone()),
            line: None,
            message: m,
        })?;
    }
    match toml::Value::Table(table).try_into::<T>() {
        Ok(v) => Ok(v),
        Err(e) => {
            let fails_alone = |o: &&Override| {
                let mut t = base.clone();
                set_key(&mut t, &o.key, o.value.clone()).is_ok()
                    && toml::Value::Table(t).try_into::<T>().is_err()
            };
            let o = overrides
                .iter()
                .find(fails_alone)
                .or(overrides.last())
                .ok_or_else(|| ConfigError {
                    origin: "overrides".into(),
                    key: None,
                    line: None,
                    message: e.message().trim().to_string(),
                })?;
            Err(ConfigError {
                origin: o.origin.clone(),
                key: Some(o.key.clone()),
                line: None,
                message: format!("{} (value {})", e.message().trim(), o.value),
            })
        }
    }
}

/// Where a failed range check of `key` comes from: the last override touching it, the file's
/// line, or the built-in defaults.
fn blame(
    text: &str,
    origin: &str,
    doc: &DeTable<'_>,
    overrides: &[Override],
    key: String,
    message: String,
) -> ConfigError {
    let touches = |o: &&Override| {
        key == o.key
            || key.starts_with(&format!("{}.", o.key))
            || key.starts_with(&format!("{}[", o.key))
            || o.key.starts_with(&format!("{key}."))
    };
    if let Some(o) = overrides.iter().rev().find(touches) {
        return ConfigError {
            origin: o.origin.clone(),
            key: Some(key),
            line: None,
            message,
        };
    }
    match line_of_key(text, doc, &key) {
        Some(line) => ConfigError {
            origin: origin.into(),
            key: Some(key),
            line: Some(line),
            message,
        },
        None => ConfigError {
            origin: "built-in defaults".into(),
            key: Some(key),
            line: None,
            message,
        },
    }
}

/// The 1-based line of byte `offset` in `text` (for errors that name a line).
pub fn line_of(text: &str, offset: usize) -> usize {
    text.as_bytes()[..offset.min(text.len())]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

/// The dotted key path whose key or value span contains `offset`. Section tables
/// (`[train]`) do not span their bodies, so every child table is searched.
fn key_at(table: &DeTable<'_>, offset: usize, path: &mut Vec<String>) -> bool {
    for (k, v) in table.iter() {
        path.push(k.get_ref().to_string());
        if k.span().contains(&offset) || descend(v, offset, path) {
            return true;
        }
        if v.span().contains(&offset)
            && !matches!(v.get_ref(), DeValue::Table(_) | DeValue::Array(_))
        {
            return true;
        }
        path.pop();
    }
    false
}

fn descend(v: &Spanned<DeValue<'_>>, offset: usize, path: &mut Vec<String>) -> bool {
    match v.get_ref() {
        DeValue::Table(t) => key_at(t, offset, path) || v.span().contains(&offset),
        DeValue::Array(a) => {
            for (i, item) in a.iter().enumerate() {
                let mark = path.last().cloned();
                if let Some(last) = path.last_mut() {
                    last.push_str(&format!("[{i}]"));
                }
                if descend(item, offset, path) || item.span().contains(&offset) {
                    return true;
                }
                if let (Some(last), Some(m)) = (path.last_mut(), mark) {
                    *last = m;
                }
            }
            v.span().contains(&offset)
        }
        _ => false,
    }
}

/// The line of dotted key `key` (`a.b[2].c`) in the document, falling back to its nearest
/// present ancestor.
fn line_of_key(text: &str, root: &DeTable<'_>, key: &str) -> Option<usize> {
    let mut table = root;
    let mut line = None;
    for seg in key.split('.') {
        let (name, idx) = match seg.split_once('[') {
            Some((n, rest)) => (n, rest.trim_end_matches(']').parse::<usize>().ok()),
            None => (seg, None),
        };
        let (k, v) = table.iter().find(|(k, _)| k.get_ref().as_ref() == name)?;
        line = Some(line_of(text, k.span().start));
        let mut v = v;
        if let Some(i) = idx
            && let DeValue::Array(a) = v.get_ref()
            && let Some(item) = a.get(i)
        {
            line = Some(line_of(text, item.span().start));
            v = item;
        }
        match v.get_ref() {
            DeValue::Table(t) => table = t,
            _ => break,
        }
    }
    line
}

/// Set dotted `key` in `table` (creating intermediate tables).
fn set_key(table: &mut toml::Table, key: &str, value: toml::Value) -> Result<(), String> {
    let parts: Vec<&str> = key.split('.').collect();
    let mut t = table;
    for (i, p) in parts.iter().enumerate() {
        if i + 1 == parts.len() {
            t.insert((*p).to_string(), value);
            return Ok(());
        }
        let entry = t
            .entry((*p).to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        t = entry.as_table_mut().ok_or_else(|| {
            format!(
                "`{}` is not a table, so `{key}` cannot be set",
                parts[..=i].join(".")
            )
        })?;
    }
    Ok(())
}
