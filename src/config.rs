//! Hydra-like configuration: YAML files under `cfgs/`, a `defaults:` list that
//! composes other files, and `key=value` overrides from the command line.
//!
//! The raw tree is composed and overridden first (untyped `serde_yaml::Value`),
//! then turned into a typed struct once (`typed`), where unknown fields are
//! rejected. Every error is one line naming the key at fault.
//!
//! Override grammar (Hydra's):
//! - `a.b=v`   set an existing key (error with suggestions if it does not exist,
//!   error if `v` has the wrong type for the key);
//! - `+a.b=v`  add a key that is not there yet (error if it is);
//! - `++a.b=v` set a key whether or not it exists;
//! - `~a.b`    delete a key;
//! - `group=option` where `group` is a defaults-list group: pick
//!   `cfgs/group/option.yaml` instead of the file's choice.
//!
//! Values parse as YAML (`5`, `1e-4`, `true`, `[1, 2]`, `'quoted, string'`).

use serde::de::DeserializeOwned;
use serde_yaml::{Mapping, Value};
use std::path::{Path, PathBuf};

/// A configuration error; its `Display` is a single line.
pub use crate::error::ConfigError;

fn err<T>(msg: impl Into<String>) -> Result<T, ConfigError> {
    Err(ConfigError::new(msg))
}

/// Where the `cfgs/` folder is: `$HAMMERLAB_CFGS`, else `./cfgs` when it
/// exists, else the one in the source tree this binary was built from. Any
/// of them lies over the shipped one ([`locate`]): a name it lacks is read
/// from the shipped `cfgs/`.
pub fn cfgs_dir() -> PathBuf {
    if let Ok(dir) = std::env::var("HAMMERLAB_CFGS") {
        return PathBuf::from(dir);
    }
    let local = PathBuf::from("cfgs");
    if local.is_dir() {
        return local;
    }
    shipped_cfgs()
}

/// The `cfgs/` of the source tree this binary was built from.
pub fn shipped_cfgs() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("cfgs")
}

/// `rel` (a path below `cfgs/`) in `dir` when it is there, else in the shipped
/// `cfgs/` when it is there, else (for the error) in `dir`.
pub fn locate(dir: &Path, rel: impl AsRef<Path>) -> PathBuf {
    let own = dir.join(rel.as_ref());
    if own.exists() {
        return own;
    }
    let shipped = shipped_cfgs().join(rel.as_ref());
    if shipped.exists() {
        shipped
    } else {
        own
    }
}

/// Names of the top-level configs (`*.yaml` in `dir` and in the shipped `cfgs/`), sorted.
pub fn list_configs(dir: &Path) -> Vec<String> {
    list_in(dir, "")
}

/// Names of the `*.yaml` files in `sub` of `dir` and of the shipped `cfgs/`, sorted, once each.
fn list_in(dir: &Path, sub: &str) -> Vec<String> {
    let mut names: Vec<String> = [dir.join(sub), shipped_cfgs().join(sub)]
        .iter()
        .flat_map(|d| std::fs::read_dir(d).into_iter().flatten().flatten())
        .filter_map(|e| {
            let p = e.path();
            (p.extension()? == "yaml").then(|| p.file_stem()?.to_str().map(String::from))?
        })
        .collect();
    names.sort();
    names.dedup();
    names
}

/// The closest of `candidates` to `word` by edit distance, when it is close
/// enough to be a slip (at most a third of the word's length, at least 2).
pub fn did_you_mean<'a>(word: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    let limit = (word.chars().count() / 3).max(2);
    candidates
        .into_iter()
        .map(|c| (strsim::levenshtein(word, c), c))
        .filter(|(d, _)| (1..=limit).contains(d))
        .min()
        .map(|(_, c)| c)
}

/// A composed, overridden configuration tree.
#[derive(Debug, Clone)]
pub struct Composed {
    /// Config name (file stem), used for the results folder.
    pub name: String,
    /// The resolved tree (no `defaults:` key left).
    pub tree: Value,
    /// The overrides as given, for the run-directory name.
    pub overrides: Vec<String>,
    /// The file the config was read from.
    pub source: PathBuf,
}

impl Composed {
    /// The resolved tree as YAML text.
    pub fn to_yaml(&self) -> String {
        serde_yaml::to_string(&self.tree).unwrap_or_default()
    }

    /// [`Composed::to_yaml`] after a comment line naming the file it came
    /// from (`--print-config`).
    pub fn to_yaml_with_source(&self) -> String {
        let abs = std::path::absolute(&self.source).unwrap_or_else(|_| self.source.clone());
        format!("# from {}\n{}", abs.display(), self.to_yaml())
    }

    /// Deserialize into the job's typed struct.
    pub fn typed<T: DeserializeOwned>(&self) -> Result<T, ConfigError> {
        typed(&self.tree)
    }
}

/// Turn a tree into a typed struct; errors name the offending key path.
pub fn typed<T: DeserializeOwned>(tree: &Value) -> Result<T, ConfigError> {
    serde_path_to_error::deserialize(tree.clone()).map_err(|e| {
        let path = e.path().to_string();
        let inner = e.into_inner().to_string();
        // serde_yaml appends " at line L column C" for text input; trees have none.
        if path.is_empty() || path == "." {
            ConfigError::new(inner)
        } else {
            ConfigError { message: format!("key '{path}': {inner}"), key: Some(path) }
        }
    })
}

/// Load `name` (a config name in `dir`, or a path to a `.yaml` file), compose
/// its defaults and apply the overrides.
pub fn compose(dir: &Path, name: &str, overrides: &[String]) -> Result<Composed, ConfigError> {
    let (path, stem) = resolve_name(dir, name)?;
    let parsed: Vec<Override> = overrides.iter().map(|o| Override::parse(o)).collect::<Result<_, _>>()?;

    // Group selections (`env=metaworld`) change the defaults list, so they are
    // split off before composing.
    let raw = read_yaml(&path)?;
    let groups = default_groups(&raw);
    let mut choices: Vec<(String, String)> = Vec::new();
    let mut rest = Vec::new();
    for o in parsed {
        match &o {
            Override::Set { key, value, mode: Mode::Plain } if groups.contains(key) => {
                let option = match value {
                    Value::String(s) => s.clone(),
                    other => scalar_text(other),
                };
                if !locate(dir, Path::new(key).join(format!("{option}.yaml"))).is_file() {
                    let opts = list_in(dir, key);
                    let hint = did_you_mean(&option, opts.iter().map(String::as_str))
                        .map(|o| format!("; did you mean {key}={o}?"))
                        .unwrap_or_default();
                    return err(format!(
                        "no option '{option}' in config group '{key}' (have: {}){hint}",
                        opts.join(", ")
                    ));
                }
                choices.push((key.clone(), option));
            }
            _ => rest.push(o),
        }
    }

    let mut tree = compose_file(dir, &path, &choices, 0)?;
    for o in &rest {
        o.apply(&mut tree)?;
    }
    Ok(Composed { name: stem, tree, overrides: overrides.to_vec(), source: path })
}

fn resolve_name(dir: &Path, name: &str) -> Result<(PathBuf, String), ConfigError> {
    let as_path = PathBuf::from(name);
    let path =
        if name.ends_with(".yaml") || name.contains('/') { as_path } else { locate(dir, format!("{name}.yaml")) };
    if !path.is_file() {
        let have = list_configs(dir);
        // `--config gridworld.yaml` from the repository root: the name without `.yaml` is meant.
        let stem = name.strip_suffix(".yaml").unwrap_or(name);
        if !name.contains('/') && stem != name && have.iter().any(|c| c == stem) {
            return err(format!("no file {name} here; did you mean --config {stem} (the config cfgs/{stem}.yaml)?"));
        }
        if let Some(close) = did_you_mean(name, have.iter().map(String::as_str)) {
            return err(format!("no config '{name}': did you mean --config {close}?"));
        }
        return err(format!(
            "no config '{name}' ({} not found); configs in {}{}: {}",
            path.display(),
            dir.display(),
            shipped_note(dir),
            have.join(", ")
        ));
    }
    let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("run").to_string();
    Ok((path, stem))
}

/// ` and the shipped one` when `dir` lies over the shipped `cfgs/`.
pub fn shipped_note(dir: &Path) -> String {
    let same = |a: &Path, b: &Path| {
        std::fs::canonicalize(a).ok().zip(std::fs::canonicalize(b).ok()).is_some_and(|(a, b)| a == b)
    };
    if same(dir, &shipped_cfgs()) {
        String::new()
    } else {
        format!(" and {}", shipped_cfgs().display())
    }
}

fn read_yaml(path: &Path) -> Result<Value, ConfigError> {
    let text =
        std::fs::read_to_string(path).map_err(|e| ConfigError::new(format!("cannot read {}: {e}", path.display())))?;
    let v: Value =
        serde_yaml::from_str(&text).map_err(|e| ConfigError::new(format!("{}: invalid YAML: {e}", path.display())))?;
    match v {
        Value::Null => Ok(Value::Mapping(Mapping::new())),
        Value::Mapping(_) => Ok(v),
        _ => err(format!("{}: top level must be a mapping", path.display())),
    }
}

/// Groups named in a file's defaults list (`- env: hammer` → `env`).
fn default_groups(raw: &Value) -> Vec<String> {
    let mut out = Vec::new();
    if let Some(Value::Sequence(items)) = raw.get("defaults") {
        for item in items {
            if let Value::Mapping(m) = item {
                for (k, _) in m {
                    if let Value::String(k) = k {
                        out.push(k.clone());
                    }
                }
            }
        }
    }
    out
}

fn compose_file(dir: &Path, path: &Path, choices: &[(String, String)], depth: usize) -> Result<Value, ConfigError> {
    if depth > 16 {
        return err(format!("{}: defaults nest too deep (a cycle?)", path.display()));
    }
    let mut own = read_yaml(path)?;
    let defaults = match own.as_mapping_mut().and_then(|m| m.shift_remove("defaults")) {
        None => Vec::new(),
        Some(Value::Sequence(s)) => s,
        Some(_) => return err(format!("{}: 'defaults' must be a list", path.display())),
    };
    let mut out = Value::Mapping(Mapping::new());
    let mut self_merged = false;
    for item in defaults {
        match item {
            Value::String(s) if s == "_self_" => {
                merge(&mut out, own.clone());
                self_merged = true;
            }
            Value::String(s) => {
                let sub = compose_file(dir, &locate(dir, format!("{s}.yaml")), choices, depth + 1).map_err(|e| {
                    ConfigError { message: format!("{} (in defaults of {})", e.message, path.display()), ..e }
                })?;
                merge(&mut out, sub);
            }
            Value::Mapping(m) => {
                for (k, v) in m {
                    let group = match k {
                        Value::String(k) => k,
                        _ => return err(format!("{}: bad defaults entry", path.display())),
                    };
                    let option = match choices.iter().find(|(g, _)| *g == group) {
                        Some((_, o)) => Value::String(o.clone()),
                        None => v,
                    };
                    let option = match option {
                        Value::Null => continue,
                        Value::String(s) => s,
                        other => scalar_text(&other),
                    };
                    let file = locate(dir, Path::new(&group).join(format!("{option}.yaml")));
                    let sub = compose_file(dir, &file, choices, depth + 1)?;
                    let mut wrapped = Mapping::new();
                    wrapped.insert(Value::String(group), sub);
                    merge(&mut out, Value::Mapping(wrapped));
                }
            }
            _ => return err(format!("{}: bad defaults entry", path.display())),
        }
    }
    if !self_merged {
        merge(&mut out, own);
    }
    Ok(out)
}

/// Deep-merge `over` into `base`: mappings merge key by key, anything else replaces.
pub fn merge(base: &mut Value, over: Value) {
    match (base, over) {
        (Value::Mapping(b), Value::Mapping(o)) => {
            for (k, v) in o {
                match b.get_mut(&k) {
                    Some(slot) => merge(slot, v),
                    None => {
                        b.insert(k, v);
                    }
                }
            }
        }
        (b, o) => *b = o,
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Mode {
    Plain,
    Add,
    Force,
}

#[derive(Debug, Clone)]
enum Override {
    Set { key: String, value: Value, mode: Mode },
    Delete { key: String },
}

impl Override {
    fn parse(text: &str) -> Result<Self, ConfigError> {
        if let Some(rest) = text.strip_prefix('~') {
            let key = rest.split('=').next().unwrap_or("").to_string();
            check_key(&key, text)?;
            return Ok(Override::Delete { key });
        }
        let (mode, rest) = if let Some(r) = text.strip_prefix("++") {
            (Mode::Force, r)
        } else if let Some(r) = text.strip_prefix('+') {
            (Mode::Add, r)
        } else {
            (Mode::Plain, text)
        };
        let Some((key, raw)) = rest.split_once('=') else {
            return err(format!("override '{text}' is not key=value (or +key=value, ~key)"));
        };
        check_key(key, text)?;
        let value = parse_value(raw).map_err(|e| ConfigError::at(key, e.message))?;
        Ok(Override::Set { key: key.to_string(), value, mode })
    }

    fn apply(&self, tree: &mut Value) -> Result<(), ConfigError> {
        match self {
            Override::Delete { key } => {
                let (parent, leaf) = split_parent(key);
                let node = lookup_mut(tree, parent).and_then(Value::as_mapping_mut);
                match node.and_then(|m| remove_key(m, leaf)) {
                    Some(_) => Ok(()),
                    None => err(format!("cannot delete '{key}': no such key{}", suggest(tree, key))),
                }
            }
            Override::Set { key, value, mode } => {
                let exists = lookup(tree, key).is_some();
                match mode {
                    Mode::Plain if !exists => {
                        let hint = same_thing(tree, key).unwrap_or_else(|| suggest(tree, key));
                        return err(format!("unknown key '{key}'{hint}{}", add_hint(tree, key)))
                    }
                    Mode::Add if exists => {
                        return err(format!("key '{key}' already exists; override it with {key}=..."))
                    }
                    _ => {}
                }
                let mut value = value.clone();
                if *mode == Mode::Plain {
                    let old = lookup(tree, key).expect("checked above");
                    check_type(key, old, &value)?;
                    // `name=123` on a string key means the text "123".
                    if old.is_string() && !value.is_string() {
                        value = Value::String(scalar_text(&value));
                    }
                }
                set(tree, key, value)
            }
        }
    }
}

fn check_key(key: &str, text: &str) -> Result<(), ConfigError> {
    if key.is_empty() || key.split('.').any(|p| p.is_empty()) {
        return err(format!("override '{text}' has an empty key"));
    }
    Ok(())
}

fn parse_value(raw: &str) -> Result<Value, ConfigError> {
    if raw.trim().is_empty() {
        return Ok(Value::String(String::new()));
    }
    serde_yaml::from_str(raw).map_err(|e| ConfigError::new(format!("cannot parse value '{raw}': {e}")))
}

/// A value as one would type it in an override: scalars bare, lists `[a, b]`.
pub fn scalar_text(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        Value::Number(n) => n.to_string(),
        Value::Bool(b) => b.to_string(),
        Value::Null => "null".into(),
        Value::Sequence(items) => format!("[{}]", items.iter().map(scalar_text).collect::<Vec<_>>().join(", ")),
        other => serde_yaml::to_string(other).unwrap_or_default().trim().to_string(),
    }
}

fn type_name(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(n) if n.is_f64() => "a number",
        Value::Number(_) => "an integer",
        Value::String(_) => "a string",
        Value::Sequence(_) => "a list",
        Value::Mapping(_) => "a mapping",
        Value::Tagged(_) => "a tagged value",
    }
}

/// An override must keep the kind of value the file has at that key.
fn check_type(key: &str, old: &Value, new: &Value) -> Result<(), ConfigError> {
    let ok = match (old, new) {
        (Value::Null, _) | (_, Value::Null) => true,
        (Value::Bool(_), Value::Bool(_)) => true,
        (Value::Number(o), Value::Number(n)) => {
            o.is_f64() || !n.is_f64() || n.as_f64().is_some_and(|x| x.fract() == 0.0)
        }
        (Value::String(_), Value::String(_) | Value::Number(_) | Value::Bool(_)) => true,
        (Value::Sequence(_), Value::Sequence(_)) => true,
        (Value::Mapping(_), Value::Mapping(_)) => true,
        _ => false,
    };
    if ok {
        Ok(())
    } else {
        err(format!("key '{key}' expects {}, got {} ({})", type_name(old), type_name(new), scalar_text(new)))
    }
}

fn key_matches(k: &Value, part: &str) -> bool {
    match k {
        Value::String(s) => s == part,
        Value::Number(n) => n.to_string() == part,
        Value::Bool(b) => b.to_string() == part,
        _ => false,
    }
}

fn remove_key(m: &mut Mapping, part: &str) -> Option<Value> {
    let k = m.keys().find(|k| key_matches(k, part))?.clone();
    m.remove(&k)
}

/// Look up a dotted key; list elements by index (`layers.0`).
pub fn lookup<'a>(tree: &'a Value, key: &str) -> Option<&'a Value> {
    if key.is_empty() {
        return Some(tree);
    }
    let mut node = tree;
    for part in key.split('.') {
        node = match node {
            Value::Mapping(m) => m.iter().find(|(k, _)| key_matches(k, part)).map(|(_, v)| v)?,
            Value::Sequence(s) => s.get(part.parse::<usize>().ok()?)?,
            _ => return None,
        };
    }
    Some(node)
}

fn lookup_mut<'a>(tree: &'a mut Value, key: &str) -> Option<&'a mut Value> {
    if key.is_empty() {
        return Some(tree);
    }
    let mut node = tree;
    for part in key.split('.') {
        node = match node {
            Value::Mapping(m) => m.iter_mut().find(|(k, _)| key_matches(k, part)).map(|(_, v)| v)?,
            Value::Sequence(s) => s.get_mut(part.parse::<usize>().ok()?)?,
            _ => return None,
        };
    }
    Some(node)
}

fn split_parent(key: &str) -> (&str, &str) {
    match key.rsplit_once('.') {
        Some((p, l)) => (p, l),
        None => ("", key),
    }
}

/// Set a dotted key, creating intermediate mappings as needed.
pub fn set(tree: &mut Value, key: &str, value: Value) -> Result<(), ConfigError> {
    let (parent, leaf) = split_parent(key);
    let mut node = tree;
    if !parent.is_empty() {
        for part in parent.split('.') {
            let next = match node {
                Value::Mapping(m) => {
                    if !m.keys().any(|k| key_matches(k, part)) {
                        m.insert(Value::String(part.into()), Value::Mapping(Mapping::new()));
                    }
                    m.iter_mut().find(|(k, _)| key_matches(k, part)).map(|(_, v)| v).expect("inserted")
                }
                Value::Sequence(s) => match part.parse::<usize>().ok().and_then(|i| s.get_mut(i)) {
                    Some(v) => v,
                    None => return err(format!("key '{key}': no element '{part}' in the list")),
                },
                _ => return err(format!("key '{key}': '{part}' is below a value that is not a mapping")),
            };
            node = next;
        }
    }
    match node {
        Value::Mapping(m) => {
            match m.iter_mut().find(|(k, _)| key_matches(k, leaf)) {
                Some((_, v)) => *v = value,
                None => {
                    m.insert(Value::String(leaf.into()), value);
                }
            }
            Ok(())
        }
        Value::Sequence(s) => match leaf.parse::<usize>().ok().and_then(|i| s.get_mut(i)) {
            Some(v) => {
                *v = value;
                Ok(())
            }
            None => err(format!("key '{key}': no element '{leaf}' in the list")),
        },
        _ => err(format!("key '{key}': parent is not a mapping")),
    }
}

/// Every dotted key in a tree (inner nodes too).
pub fn all_keys(tree: &Value) -> Vec<String> {
    fn walk(v: &Value, prefix: &str, out: &mut Vec<String>) {
        if let Value::Mapping(m) = v {
            for (k, v) in m {
                let k = scalar_text(k);
                let full = if prefix.is_empty() { k } else { format!("{prefix}.{k}") };
                out.push(full.clone());
                walk(v, &full, out);
            }
        }
    }
    let mut out = Vec::new();
    walk(tree, "", &mut out);
    out
}

/// Keys that name one concept in different jobs (each job keeps its course's
/// name for it): an unknown key of a group is answered with this config's key
/// of the same group.
pub const SAME_THING: &[(&str, &[&str])] = &[
    ("the run's length", &["num_train_frames", "num_train_steps", "n_epochs", "episodes", "num_episodes", "duration"]),
    ("the discount", &["gamma", "discount", "agent.gamma"]),
];

/// "; the discount is 'discount' in this config" for a key of [`SAME_THING`]
/// that this config names otherwise.
fn same_thing(tree: &Value, key: &str) -> Option<String> {
    let (what, keys) = SAME_THING.iter().find(|(_, keys)| keys.contains(&key))?;
    let here = keys.iter().find(|k| **k != key && lookup(tree, k).is_some())?;
    Some(format!("; {what} is '{here}' in this config"))
}

/// The `+key` hint, only where adding a key can work: a new entry of a table
/// whose entries are all mappings (`+scenarios.4={...}`), named at the first
/// level that does not exist yet. Elsewhere the job's typed config refuses a
/// key it does not know, so `+` would only fail later.
fn add_hint(tree: &Value, key: &str) -> String {
    let parts: Vec<&str> = key.split('.').collect();
    for n in (1..parts.len()).rev() {
        let parent = parts[..n].join(".");
        if let Some(node) = lookup(tree, &parent) {
            let table = matches!(node, Value::Mapping(m) if !m.is_empty() && m.values().all(Value::is_mapping));
            if table {
                return format!(" (use +{parent}.{}={{...}} to add a new entry)", parts[n]);
            }
            break;
        }
    }
    String::new()
}

fn suggest(tree: &Value, key: &str) -> String {
    let keys = all_keys(tree);
    let leaf = key.rsplit('.').next().unwrap_or(key);
    let mut scored: Vec<(usize, &String)> = keys
        .iter()
        .map(|k| {
            let kl = k.rsplit('.').next().unwrap_or(k);
            (strsim::levenshtein(k, key).min(strsim::levenshtein(kl, leaf) + 1), k)
        })
        .collect();
    scored.sort();
    let limit = (key.len() / 3).max(2);
    let close: Vec<String> =
        scored.iter().filter(|(d, _)| *d <= limit).take(3).map(|(_, k)| format!("'{k}'")).collect();
    if close.is_empty() {
        String::new()
    } else {
        format!("; did you mean {}?", close.join(" or "))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn set_lookup_delete() {
        let mut t: Value = serde_yaml::from_str("a: {b: 1, c: [1, 2]}").unwrap();
        set(&mut t, "a.c.1", Value::from(5)).unwrap();
        assert_eq!(lookup(&t, "a.c.1"), Some(&Value::from(5)));
        set(&mut t, "x.y", Value::from(true)).unwrap();
        assert_eq!(lookup(&t, "x.y"), Some(&Value::from(true)));
        Override::parse("~a.b").unwrap().apply(&mut t).unwrap();
        assert!(lookup(&t, "a.b").is_none());
    }

    #[test]
    fn type_checks() {
        assert!(check_type("k", &Value::from(1.5), &Value::from(2)).is_ok());
        assert!(check_type("k", &Value::from(1), &Value::from(2.5)).is_err());
        assert!(check_type("k", &Value::from(1), &Value::from("x")).is_err());
        assert!(check_type("k", &Value::from("s"), &Value::from(3)).is_ok());
        assert!(check_type("k", &Value::from(true), &Value::from(1)).is_err());
    }
}
