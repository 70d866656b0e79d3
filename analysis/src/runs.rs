//! Finding run directories, reading their files, and grouping runs into
//! settings.
//!
//! A run directory is any folder below the root holding both `config.yaml`
//! and `eval.csv` (`results/<config>/<time>_<overrides>/` and
//! `results/<config>/multirun/<time>/<job>_<overrides>/` alike). Each CSV may
//! be stored gzipped instead (`eval.csv.gz`, `train.csv.gz`: how long
//! reference runs are committed); the plain file wins where both exist. Runs are
//! grouped by the flattened config keys whose values differ between them
//! (within each `job`), except keys named `seed`, so the seeds of one
//! setting fall together.

use anyhow::{bail, Context, Result};
use polars::prelude::{CsvReadOptions, DataFrame, DataType, SerReader};
use std::collections::{BTreeMap, BTreeSet};
use std::io::Read;
use std::path::{Path, PathBuf};

/// One finished or running run, with its eval curve for one metric (one
/// series of it, where its CSV has label columns: see [`LABELS`]).
#[derive(Debug, Clone)]
pub struct Run {
    pub path: PathBuf,
    /// The column summarised: `--metric`, or the job's default ([`default_metric`]).
    pub metric: String,
    /// `config.yaml` flattened to dotted keys, values as YAML text.
    pub config: BTreeMap<String, String>,
    /// `frame` and the metric column of `eval.csv`, as f64, in file order;
    /// rows at one frame (per-episode rows) are averaged into one point.
    pub frames: Vec<f64>,
    pub values: Vec<f64>,
    /// From `done` when the run finished, else the last `total_time` of
    /// `train.csv` or of `eval.csv`, whichever is larger.
    pub wall_time_s: Option<f64>,
    pub finished: bool,
}

/// The runs of one setting (its seeds).
#[derive(Debug, Clone)]
pub struct Setting {
    /// The differing keys and their values, `agent.num_critics=10,utd=5`;
    /// `all` when the runs differ in their seeds only.
    pub name: String,
    pub runs: Vec<Run>,
}

/// What [`load`] found: the runs, and the run directories it passed over with why.
#[derive(Debug, Default)]
pub struct Loaded {
    pub runs: Vec<Run>,
    pub skipped: Vec<(PathBuf, String)>,
}

/// Which CSV of a run is read and which of its columns is the x axis:
/// `eval.csv` against `frame` unless asked otherwise (e.g. `train.csv`
/// against `episode` for jobs whose curve is their training return).
#[derive(Debug, Clone, PartialEq)]
pub struct Source {
    pub file: String,
    pub x: String,
}

impl Default for Source {
    fn default() -> Self {
        Source { file: "eval.csv".into(), x: "frame".into() }
    }
}

/// Columns whose value names a series within one CSV (A2C's `policy`, the
/// CS224R gridworld's `scenario`): each value is a run of its own, with the
/// key `<csv name>.<column>` (`eval.scenario=2`) added to its config, so
/// grouping sets the series apart.
pub const LABELS: &[&str] = &["policy", "scenario"];

/// Keys that change how fast a run goes, not its results (same seed, same
/// CSVs: tested for each): left out of grouping unless `--group-by` names them.
pub const COMPUTE_ONLY: &[&str] = &[
    "eval_workers",
    "agent.learner_threads",
    "learner_threads",
    "env_threads",
    "planner.threads",
    "task.planner.threads",
];

/// The column summarised when `--metric` is not given: the success rate where
/// the job logs one (the hammer, Fetch, MPC and DQN jobs), else the episode
/// return (the CS224R gridworld).
pub fn default_metric(columns: &[String]) -> Option<&'static str> {
    ["episode_success", "episode_reward"].into_iter().find(|m| columns.iter().any(|c| c == m))
}

/// Every directory below `root` (itself included) with `config.yaml` and
/// `eval.csv` (or `eval.csv.gz`), sorted by path.
pub fn find_run_dirs(root: &Path) -> Result<Vec<PathBuf>> {
    find_run_dirs_with(root, "eval.csv")
}

/// Every directory below `root` (itself included) with `config.yaml` and
/// `file` (or `file.gz`: [`locate`]).
pub fn find_run_dirs_with(root: &Path, file: &str) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        if dir.join("config.yaml").is_file() && locate(&dir, file).is_some() {
            out.push(dir.clone());
        }
        let entries = std::fs::read_dir(&dir).with_context(|| format!("cannot read {}", dir.display()))?;
        for entry in entries {
            let entry = entry?;
            // Not following symlinks keeps a `latest -> ...` link from counting a run twice.
            if entry.file_type()?.is_dir() {
                stack.push(entry.path());
            }
        }
    }
    out.sort();
    Ok(out)
}

/// Read every run below `root` for `metric` (an `eval.csv` column). Runs
/// whose `eval.csv` lacks the column (gridworld runs) or has no rows yet are
/// skipped and listed in [`Loaded::skipped`].
pub fn load(root: &Path, metric: &str) -> Result<Loaded> {
    load_from(root, metric, &Source::default())
}

/// [`load`] from another CSV of each run and another x column.
pub fn load_from(root: &Path, metric: &str, source: &Source) -> Result<Loaded> {
    load_with(root, Some(metric), source)
}

/// [`load_from`] with the metric `None`: each run's job default ([`default_metric`]).
pub fn load_with(root: &Path, metric: Option<&str>, source: &Source) -> Result<Loaded> {
    let mut loaded = Loaded::default();
    for dir in find_run_dirs_with(root, &source.file)? {
        match load_run(&dir, metric, source)? {
            Ok(runs) => loaded.runs.extend(runs),
            Err(why) => loaded.skipped.push((dir, why)),
        }
    }
    Ok(loaded)
}

/// The column most like `want` (edit distance at most a third of its length,
/// or one containing it), for "did you mean".
pub fn closest<'a>(want: &str, names: &'a [String]) -> Option<&'a str> {
    fn dist(a: &str, b: &str) -> usize {
        let (a, b): (Vec<char>, Vec<char>) = (a.chars().collect(), b.chars().collect());
        let mut row: Vec<usize> = (0..=b.len()).collect();
        for i in 1..=a.len() {
            let mut prev = row[0];
            row[0] = i;
            for j in 1..=b.len() {
                let cur = row[j];
                row[j] = (row[j] + 1).min(row[j - 1] + 1).min(prev + usize::from(a[i - 1] != b[j - 1]));
                prev = cur;
            }
        }
        row[b.len()]
    }
    let best = names.iter().map(|n| (dist(want, n), n)).min_by_key(|(d, _)| *d)?;
    if best.0 <= (want.len() / 3).max(1) {
        return Some(best.1.as_str());
    }
    names.iter().find(|n| n.contains(want) || want.contains(n.as_str())).map(|n| n.as_str())
}

/// `dir/file` where it is a file, else `dir/file.gz` where that is one.
pub fn locate(dir: &Path, file: &str) -> Option<PathBuf> {
    let plain = dir.join(file);
    if plain.is_file() {
        return Some(plain);
    }
    let gz = dir.join(format!("{file}.gz"));
    gz.is_file().then_some(gz)
}

/// `Ok(Err(why))` for a run directory to pass over, `Err` for an unreadable file.
fn load_run(dir: &Path, metric: Option<&str>, source: &Source) -> Result<std::result::Result<Vec<Run>, String>> {
    let cfg_path = dir.join("config.yaml");
    let text = std::fs::read_to_string(&cfg_path).with_context(|| format!("cannot read {}", cfg_path.display()))?;
    let yaml: serde_yaml::Value =
        serde_yaml::from_str(&text).with_context(|| format!("{} is not valid YAML", cfg_path.display()))?;
    let config = flatten(&yaml);

    let (file, x) = (&source.file, &source.x);
    let path = locate(dir, file).with_context(|| format!("{} has no {file} (nor {file}.gz)", dir.display()))?;
    let eval = read_csv(&path)?;
    let names = column_names(&eval);
    let Some(metric) = metric.or_else(|| default_metric(&names)) else {
        return Ok(Err(format!(
            "{file} has neither 'episode_success' nor 'episode_reward': choose --metric among its columns ({})",
            names.join(", ")
        )));
    };
    let missing: Vec<&str> = [x.as_str(), metric].into_iter().filter(|c| !names.iter().any(|n| n == c)).collect();
    if let Some(&first) = missing.first() {
        let (flag, what) = if first == metric { ("--metric", "metric") } else { ("--x", "x column") };
        let hint = match closest(first, &names) {
            Some(near) => format!("; did you mean {flag} {near}?"),
            None => format!("; choose the {what} with {flag}"),
        };
        return Ok(Err(format!("{file} has no '{first}' column{hint} (its columns: {})", names.join(", "))));
    }
    if eval.height() == 0 {
        return Ok(Err(format!("{file} has no rows yet")));
    }
    let frames = f64_column(&eval, x)?;
    let values = f64_column(&eval, metric)?;
    let stem = file.strip_suffix(".gz").unwrap_or(file);
    let stem = stem.strip_suffix(".csv").unwrap_or(stem);
    let labels: Vec<(String, Vec<String>)> = LABELS
        .iter()
        .filter(|l| names.iter().any(|n| n == *l))
        .map(|l| Ok((format!("{stem}.{l}"), text_column(&eval, l)?)))
        .collect::<Result<_>>()?;

    let done = dir.join("done");
    let (wall_time_s, finished) = if done.is_file() {
        (read_done(&done)?, true)
    } else {
        // `eval_total_time`: the same column in runs written before 2026-12-16.
        let mut last = last_value(&eval, "total_time")?.or(last_value(&eval, "eval_total_time")?);
        if let Some(train) = locate(dir, "train.csv") {
            let t = last_value(&read_csv(&train)?, "total_time")?;
            last = match (last, t) {
                (Some(a), Some(b)) => Some(a.max(b)),
                (a, b) => a.or(b),
            };
        }
        (last, false)
    };
    // One run per combination of label values, in order of first appearance.
    let mut series: Vec<(Vec<String>, Vec<f64>, Vec<f64>)> = Vec::new();
    for i in 0..frames.len() {
        let key: Vec<String> = labels.iter().map(|(_, col)| col[i].clone()).collect();
        let pos = match series.iter().position(|(k, _, _)| *k == key) {
            Some(p) => p,
            None => {
                series.push((key, vec![], vec![]));
                series.len() - 1
            }
        };
        series[pos].1.push(frames[i]);
        series[pos].2.push(values[i]);
    }
    let runs = series
        .into_iter()
        .map(|(key, xs, ys)| {
            let mut config = config.clone();
            for ((name, _), v) in labels.iter().zip(key) {
                config.insert(name.clone(), v);
            }
            let (frames, values) = mean_per_x(&xs, &ys);
            Run { path: dir.to_path_buf(), metric: metric.to_string(), config, frames, values, wall_time_s, finished }
        })
        .collect();
    Ok(Ok(runs))
}

/// Consecutive points at one x become one point, their mean (an evaluation's per-episode rows).
fn mean_per_x(xs: &[f64], ys: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let (mut fx, mut fy, mut n) = (Vec::new(), Vec::new(), Vec::new());
    for (&x, &y) in xs.iter().zip(ys) {
        if fx.last() == Some(&x) {
            *fy.last_mut().expect("a point") += y;
            *n.last_mut().expect("a point") += 1.0;
        } else {
            fx.push(x);
            fy.push(y);
            n.push(1.0);
        }
    }
    let fy = fy.iter().zip(&n).map(|(s, k)| s / k).collect();
    (fx, fy)
}

/// A column as text (numbers printed as polars reads them; nulls empty).
fn text_column(df: &DataFrame, name: &str) -> Result<Vec<String>> {
    let col = df.column(name)?.cast(&DataType::String)?;
    Ok(col.str()?.iter().map(|v| v.unwrap_or("").to_string()).collect())
}

/// A CSV with a header row, read by polars; a `.gz` one is decompressed in
/// memory first (polars' own decompression would need its `decompress`
/// feature, and with it a rebuild of polars).
pub fn read_csv(path: &Path) -> Result<DataFrame> {
    let context = || format!("cannot read {}", path.display());
    let options = CsvReadOptions::default().with_has_header(true);
    if path.extension().is_some_and(|e| e == "gz") {
        let file = std::fs::File::open(path).with_context(context)?;
        let mut bytes = Vec::new();
        flate2::read::MultiGzDecoder::new(file)
            .read_to_end(&mut bytes)
            .with_context(|| format!("{} is not a valid gzip file", path.display()))?;
        return options.into_reader_with_file_handle(std::io::Cursor::new(bytes)).finish().with_context(context);
    }
    options.try_into_reader_with_file_path(Some(path.to_path_buf())).and_then(|r| r.finish()).with_context(context)
}

/// The column names of a frame.
pub fn column_names(df: &DataFrame) -> Vec<String> {
    df.get_column_names().into_iter().map(|n| n.to_string()).collect()
}

/// A numeric column as f64; nulls (empty cells) become NaN.
fn f64_column(df: &DataFrame, name: &str) -> Result<Vec<f64>> {
    let col = df.column(name)?.cast(&DataType::Float64)?;
    Ok(col.f64()?.iter().map(|v| v.unwrap_or(f64::NAN)).collect())
}

/// The last non-null value of a column, if the column exists.
fn last_value(df: &DataFrame, name: &str) -> Result<Option<f64>> {
    if !column_names(df).iter().any(|n| n == name) {
        return Ok(None);
    }
    Ok(f64_column(df, name)?.into_iter().rev().find(|v| v.is_finite()))
}

/// `done` holds `wall_time_s: 123.456`.
fn read_done(path: &Path) -> Result<Option<f64>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let yaml: serde_yaml::Value = serde_yaml::from_str(&text).unwrap_or(serde_yaml::Value::Null);
    Ok(yaml.get("wall_time_s").and_then(serde_yaml::Value::as_f64))
}

/// Flatten a YAML tree to dotted keys (`agent.num_critics`). Leaves are
/// written as YAML text; sequences stay one value in flow style (`[0, 0.4]`).
pub fn flatten(value: &serde_yaml::Value) -> BTreeMap<String, String> {
    let mut out = BTreeMap::new();
    flatten_into(value, String::new(), &mut out);
    out
}

fn flatten_into(value: &serde_yaml::Value, prefix: String, out: &mut BTreeMap<String, String>) {
    match value {
        serde_yaml::Value::Mapping(map) if !map.is_empty() => {
            for (k, v) in map {
                let k = scalar_text(k);
                let key = if prefix.is_empty() { k } else { format!("{prefix}.{k}") };
                flatten_into(v, key, out);
            }
        }
        _ if prefix.is_empty() => {}
        leaf => {
            out.insert(prefix, scalar_text(leaf));
        }
    }
}

fn scalar_text(v: &serde_yaml::Value) -> String {
    use serde_yaml::Value::*;
    match v {
        Null => "null".into(),
        Bool(b) => b.to_string(),
        Number(n) => n.to_string(),
        String(s) => s.clone(),
        Sequence(items) => format!("[{}]", items.iter().map(scalar_text).collect::<Vec<_>>().join(", ")),
        Mapping(m) => format!(
            "{{{}}}",
            m.iter().map(|(k, v)| format!("{}: {}", scalar_text(k), scalar_text(v))).collect::<Vec<_>>().join(", ")
        ),
        Tagged(t) => format!("!{} {}", t.tag, scalar_text(&t.value)),
    }
}

/// `KEY=VALUE` filters (`--only`): the key as in config.yaml, dotted; the value
/// as its YAML text there (`0.1`, `true`, `0.00001`).
pub fn parse_filters(only: &[String]) -> Result<Vec<(String, String)>> {
    only.iter()
        .map(|f| match f.split_once('=') {
            Some((k, v)) if !k.is_empty() => Ok((k.to_string(), v.to_string())),
            _ => bail!("--only {f}: expected KEY=VALUE"),
        })
        .collect()
}

/// Whether a config value matches a filter's value: as numbers when both are
/// numbers (`0.1` = `0.10`, `1e-5` = `0.00001`, `1` = `1.0`), else as text.
fn value_matches(config: Option<&String>, want: &str) -> bool {
    let Some(have) = config else { return false };
    match (have.trim().parse::<f64>(), want.trim().parse::<f64>()) {
        (Ok(a), Ok(b)) => a == b,
        _ => have == want,
    }
}

/// The runs whose config holds every filter; an error naming the filter when
/// none does, or naming all of them when each matches some run but no run
/// matches them together (a misspelt key or value must not pass as "no data").
pub fn filter(runs: Vec<Run>, filters: &[(String, String)]) -> Result<Vec<Run>> {
    for (k, v) in filters {
        if !runs.iter().any(|r| value_matches(r.config.get(k), v)) {
            let seen: BTreeSet<&str> = runs.iter().filter_map(|r| r.config.get(k)).map(String::as_str).collect();
            if seen.is_empty() {
                bail!("--only {k}={v}: no run has the key '{k}'");
            }
            bail!(
                "--only {k}={v}: no run has that value (values: {})",
                seen.into_iter().collect::<Vec<_>>().join(", ")
            );
        }
    }
    let kept: Vec<Run> =
        runs.into_iter().filter(|r| filters.iter().all(|(k, v)| value_matches(r.config.get(k), v))).collect();
    if kept.is_empty() && !filters.is_empty() {
        let all: Vec<String> = filters.iter().map(|(k, v)| format!("{k}={v}")).collect();
        bail!("--only {}: each matches some run, but no run matches them all", all.join(" --only "));
    }
    Ok(kept)
}

/// Whether a flattened key is left out of grouping: a seed (`seed`,
/// `*.seed`), one of `ignore`, or a [`COMPUTE_ONLY`] key (unless `ignore`
/// holds `!KEY`: what `--group-by KEY` passes).
fn is_ignored(key: &str, ignore: &[String]) -> bool {
    let split_on = ignore.iter().any(|k| k.strip_prefix('!') == Some(key));
    key.rsplit('.').next() == Some("seed") || ignore.iter().any(|k| k == key) || (COMPUTE_ONLY.contains(&key) && !split_on)
}

/// Settings that hold one seed more than once (runs repeated with the same
/// seed count as seeds otherwise): `(setting, seed, runs)`.
pub fn duplicate_seeds(settings: &[Setting]) -> Vec<(String, String, usize)> {
    let mut out = Vec::new();
    for s in settings {
        let mut count: BTreeMap<&str, usize> = BTreeMap::new();
        // Runs without a seed (policy iteration: deterministic) have none to repeat.
        for seed in s.runs.iter().filter_map(|r| r.config.get("seed")) {
            *count.entry(seed.as_str()).or_default() += 1;
        }
        out.extend(count.into_iter().filter(|(_, n)| *n > 1).map(|(seed, n)| (s.name.clone(), seed.to_string(), n)));
    }
    out
}

/// The keys whose values differ between runs (a key absent from some run
/// differs), seeds and `ignore` excluded, sorted.
pub fn differing_keys(runs: &[Run], ignore: &[String]) -> Vec<String> {
    let keys: BTreeSet<&String> = runs.iter().flat_map(|r| r.config.keys()).collect();
    keys.into_iter()
        .filter(|k| !is_ignored(k, ignore))
        .filter(|k| {
            let first = runs.first().and_then(|r| r.config.get(*k));
            runs.iter().any(|r| r.config.get(*k) != first)
        })
        .cloned()
        .collect()
}

/// Group runs into settings. Runs of different jobs (`job: off_policy`,
/// `on_policy`) are grouped apart, each job by its own [`differing_keys`],
/// and their names start with `job=...`; otherwise a name is the differing
/// keys with their values, or `all` when only seeds differ. Settings come in
/// natural order of their names (`n=2` before `n=10`), runs in path order.
/// Returns the keys grouped by (over all jobs) and the settings.
pub fn group(runs: Vec<Run>, ignore: &[String]) -> (Vec<String>, Vec<Setting>) {
    let mut by_job: BTreeMap<String, Vec<Run>> = BTreeMap::new();
    for run in runs {
        by_job.entry(run.config.get("job").cloned().unwrap_or_default()).or_default().push(run);
    }
    let several_jobs = by_job.len() > 1;
    let mut all_keys: BTreeSet<String> = BTreeSet::new();
    let mut by_name: BTreeMap<String, Vec<Run>> = BTreeMap::new();
    for (job, runs) in by_job {
        let keys = differing_keys(&runs, ignore);
        for run in runs {
            let mut parts: Vec<String> = Vec::new();
            if several_jobs {
                parts.push(format!("job={job}"));
            }
            for k in &keys {
                parts.push(format!("{k}={}", run.config.get(k).map(String::as_str).unwrap_or("<unset>")));
            }
            let name = if parts.is_empty() { "all".to_string() } else { parts.join(",") };
            by_name.entry(name).or_default().push(run);
        }
        all_keys.extend(keys);
    }
    if several_jobs {
        all_keys.insert("job".into());
    }
    let mut settings: Vec<Setting> = by_name.into_iter().map(|(name, runs)| Setting { name, runs }).collect();
    settings.sort_by(|a, b| natural_cmp(&a.name, &b.name));
    (all_keys.into_iter().collect(), settings)
}

/// Compare strings with digit runs compared as numbers.
pub fn natural_cmp(a: &str, b: &str) -> std::cmp::Ordering {
    fn chunks(s: &str) -> Vec<(bool, &str)> {
        let mut out = Vec::new();
        let mut start = 0;
        let bytes = s.as_bytes();
        for i in 1..=bytes.len() {
            if i == bytes.len() || bytes[i].is_ascii_digit() != bytes[start].is_ascii_digit() {
                out.push((bytes[start].is_ascii_digit(), &s[start..i]));
                start = i;
            }
        }
        out
    }
    let (ca, cb) = (chunks(a), chunks(b));
    for ((da, xa), (db, xb)) in ca.iter().zip(cb.iter()) {
        let ord = if *da && *db {
            let (ta, tb) = (xa.trim_start_matches('0'), xb.trim_start_matches('0'));
            ta.len().cmp(&tb.len()).then_with(|| ta.cmp(tb))
        } else {
            xa.cmp(xb)
        };
        if ord != std::cmp::Ordering::Equal {
            return ord;
        }
    }
    ca.len().cmp(&cb.len()).then_with(|| a.cmp(b))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flatten_nested() {
        let y: serde_yaml::Value =
            serde_yaml::from_str("seed: 1\nagent:\n  num_critics: 10\n  lr: 1.0e-4\nenv:\n  pos: [0, 0.4]\nutd: 5\n")
                .unwrap();
        let f = flatten(&y);
        assert_eq!(f["agent.num_critics"], "10");
        assert_eq!(f["agent.lr"], "0.0001");
        assert_eq!(f["env.pos"], "[0, 0.4]");
        assert_eq!(f["seed"], "1");
    }

    #[test]
    fn natural_order() {
        let mut v = vec!["n=10", "n=2", "m=1", "n=1"];
        v.sort_by(|a, b| natural_cmp(a, b));
        assert_eq!(v, ["m=1", "n=1", "n=2", "n=10"]);
    }
}
