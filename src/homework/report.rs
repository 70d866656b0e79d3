//! A homework's report: `DIR/README.md` (Markdown that renders on any Git
//! host) and its plots in `DIR/plots/`. Per problem: what the handout asks,
//! the plots (`hammerlab plot`: mean over seeds, 95 % bootstrap band), a
//! table of final numbers per setting and seed, each bar met or not, and the
//! command and config of every run. Made from the runs on disk alone, so
//! `--report-only` rewrites it without running anything.

use super::{Bar, Homework, Part, Show};
use crate::sweep::{Job, Status, Sweep};
use anyhow::{bail, Context, Result};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The file that records each `homework` session's wall time.
const SESSIONS: &str = "sessions.csv";

/// `hammerlab-analysis` beside this binary (it draws the plots).
pub fn analysis_binary() -> Result<PathBuf> {
    let exe = std::env::current_exe().context("cannot locate the hammerlab binary")?.with_file_name("hammerlab-analysis");
    if !exe.is_file() {
        bail!("{} is not built (the report's plots need it): run `make analysis`", exe.display());
    }
    Ok(exe)
}

/// Append one session (its wall time and settings) to `DIR/sessions.csv`.
pub fn add_session(dir: &Path, secs: f64, threads: usize, sweep: &Sweep) -> Result<()> {
    use std::io::Write;
    let path = dir.join(SESSIONS);
    let new = !path.is_file();
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&path)
        .with_context(|| format!("cannot write {}", path.display()))?;
    if new {
        writeln!(f, "ended,wall_s,threads_per_job,parallel,cores,runs_done")?;
    }
    let done = Sweep::load(dir).map(|s| s.jobs.iter().filter(|j| j.status == Status::Done).count()).unwrap_or(0);
    writeln!(
        f,
        "{},{secs:.1},{threads},{},{},{done}",
        crate::logging::timestamp(),
        crate::sweep::local::parallelism(sweep),
        std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1)
    )?;
    f.sync_all().ok();
    Ok(())
}

/// A CSV file as its header and rows (quoted fields may hold commas); FILE.gz
/// is read where FILE is absent.
pub fn read_csv(path: &Path) -> Result<(Vec<String>, Vec<Vec<String>>)> {
    let text = if path.is_file() {
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?
    } else {
        let gz = PathBuf::from(format!("{}.gz", path.display()));
        let f = std::fs::File::open(&gz).with_context(|| format!("no {} (nor .gz)", path.display()))?;
        let mut s = String::new();
        std::io::Read::read_to_string(&mut flate2::read::GzDecoder::new(f), &mut s)
            .with_context(|| format!("cannot read {}", gz.display()))?;
        s
    };
    let mut lines = text.lines().filter(|l| !l.trim().is_empty());
    let header = lines.next().map(crate::logging::csv::fields).unwrap_or_default();
    // A last line cut short (a run stopped mid-write) has fewer fields: left out.
    let rows = lines.map(crate::logging::csv::fields).filter(|r| r.len() == header.len()).collect();
    Ok((header, rows))
}


/// One column of a CSV as numbers (NaN where a cell is not one).
fn column(header: &[String], rows: &[Vec<String>], name: &str) -> Option<Vec<f64>> {
    let i = header.iter().position(|h| h == name)?;
    Some(rows.iter().map(|r| r[i].parse::<f64>().unwrap_or(f64::NAN)).collect())
}

/// The curve of a run: mean of `metric` per value of `x`, in file order.
pub fn curve(path: &Path, x: &str, metric: &str) -> Result<Vec<(f64, f64)>> {
    let (header, rows) = read_csv(path)?;
    let xs = column(&header, &rows, x).with_context(|| format!("{} has no column '{x}'", path.display()))?;
    let ys = column(&header, &rows, metric).with_context(|| format!("{} has no column '{metric}'", path.display()))?;
    let mut out: Vec<(f64, f64, usize)> = Vec::new();
    for (x, y) in xs.into_iter().zip(ys) {
        match out.last_mut() {
            Some(last) if last.0 == x => {
                last.1 += y;
                last.2 += 1;
            }
            _ => out.push((x, y, 1)),
        }
    }
    Ok(out.into_iter().map(|(x, s, n)| (x, s / n as f64)).collect())
}

/// What one run's numbers say.
#[derive(Debug, Clone, Default)]
pub struct Outcome {
    pub final_x: f64,
    pub final_value: f64,
    /// The first x where the curve is at or above the bar's level.
    pub first_reach: Option<f64>,
    /// LastRows: how many of the last n rows are above the level.
    pub count: Option<usize>,
    /// Met, for the bars that one run decides (not `Sooner`).
    pub met: Option<bool>,
    /// The run has ended (its `done` marker): only then does its verdict count.
    pub finished: bool,
}

/// The level a bar names (None for `Bar::None`).
pub fn level(bar: Bar) -> Option<f64> {
    match bar {
        Bar::Final { level } | Bar::ReachBy { level, .. } | Bar::LastRows { level, .. } | Bar::Sooner { level, .. } => {
            Some(level)
        }
        Bar::None => None,
    }
}

/// The run's outcome under `bar`, from its curve; `first_reach` at the bar's
/// level, else at `part_level` (a setting without a bar that another one is
/// compared with).
pub fn outcome(curve: &[(f64, f64)], bar: Bar, part_level: Option<f64>) -> Outcome {
    let Some(&(final_x, final_value)) = curve.last() else { return Outcome::default() };
    let level = level(bar).or(part_level);
    let first_reach = level.and_then(|l| curve.iter().find(|p| p.1 >= l).map(|p| p.0));
    let mut o = Outcome { final_x, final_value, first_reach, count: None, met: None, finished: true };
    match bar {
        Bar::None | Bar::Sooner { .. } => {}
        Bar::Final { level } => o.met = Some(final_value >= level),
        Bar::ReachBy { by, .. } => o.met = Some(first_reach.is_some_and(|x| x <= by)),
        Bar::LastRows { n, k, level } => {
            let start = curve.len().saturating_sub(n);
            let c = curve[start..].iter().filter(|p| p.1 > level).count();
            o.count = Some(c);
            o.met = Some(curve.len() >= n && c >= k);
        }
    }
    o
}

/// The bar in words.
pub fn bar_text(bar: Bar, metric: &str, x: &str) -> String {
    let pct = |l: f64| if l <= 1.0 { format!("{:.0} %", l * 100.0) } else { format!("{l}") };
    match bar {
        Bar::None => "no number asked".into(),
        Bar::Final { level } => format!("final {metric} ≥ {}", pct(level)),
        Bar::ReachBy { level, by } => format!("{metric} ≥ {} by {x} {}", pct(level), thousands(by)),
        Bar::LastRows { n, k, level } => format!("≥ {k} of the last {n} {metric} values above {level}"),
        Bar::Sooner { level, than } => format!("reaches {metric} {} sooner than {than} (or ends higher)", pct(level)),
    }
}

fn thousands(x: f64) -> String {
    if x >= 1000.0 && (x / 1000.0).fract() == 0.0 {
        format!("{}k", x / 1000.0)
    } else {
        format!("{x}")
    }
}

fn num(x: f64) -> String {
    if x.is_nan() {
        "–".into()
    } else if x.fract() == 0.0 && x.abs() < 1e9 {
        format!("{x:.0}")
    } else if x.abs() >= 100.0 {
        format!("{x:.1}")
    } else {
        format!("{x:.3}")
    }
}

fn mean_sd(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let m = v.iter().sum::<f64>() / n;
    let sd = if v.len() > 1 { (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt() } else { 0.0 };
    (m, sd)
}

/// A Markdown link target: `<path>` where it has characters Markdown would misread.
fn target(path: &str) -> String {
    if path.contains([' ', '(', ')', '[', ']', '<', '>']) {
        format!("<{path}>")
    } else {
        path.to_string()
    }
}

/// The jobs of a part's setting, by their folder.
fn jobs_of<'a>(sweep: &'a Sweep, part: &Part, setting: &str) -> Vec<&'a Job> {
    let prefix = format!("{}/{}", part.id, setting);
    let mut v: Vec<&Job> =
        sweep.jobs.iter().filter(|j| j.run_dir == prefix || j.run_dir.starts_with(&format!("{prefix}/"))).collect();
    v.sort_by(|a, b| natural(&a.run_dir).cmp(&natural(&b.run_dir)));
    v
}

/// `seed=10` after `seed=9`.
fn natural(s: &str) -> (String, u64) {
    match s.rsplit_once("seed=") {
        Some((head, n)) => (head.to_string(), n.parse().unwrap_or(0)),
        None => (s.to_string(), 0),
    }
}

fn status_word(job: &Job, dir: &Path) -> &'static str {
    if job.dir(dir).join("done").is_file() {
        "done"
    } else if job.dir(dir).join("config.yaml").is_file() {
        "not finished"
    } else {
        "not run"
    }
}

/// Write `DIR/README.md` and `DIR/plots/`; returns the README's path.
pub fn write(hw: &Homework, dir: &Path, sweep: &Sweep) -> Result<PathBuf> {
    let plots = dir.join("plots");
    std::fs::create_dir_all(&plots).with_context(|| format!("cannot create {}", plots.display()))?;
    let mut md = String::new();
    let mut verdicts: Vec<(String, String, String)> = Vec::new();
    let mut body = String::new();
    for part in hw.parts {
        part_section(&mut body, &mut verdicts, dir, sweep, part)?;
    }

    let done = sweep.jobs.iter().filter(|j| j.dir(dir).join("done").is_file()).count();
    let _ = writeln!(md, "# {}: the answers\n", hw.title);
    let _ = writeln!(
        md,
        "Handout: <{}>. Made by `hammerlab homework {}`; {done} of {} runs done.",
        hw.handout,
        hw.name,
        sweep.jobs.len()
    );
    let _ = writeln!(md, "{}", wall_line(dir, sweep));
    let _ = writeln!(
        md,
        "Rewrite this page from the runs (nothing is rerun): `hammerlab homework {} --report-only run_dir=<this folder>`.\n",
        hw.name
    );
    let _ = writeln!(md, "| problem | setting | bar | met |\n|---|---|---|---|");
    for (p, s, v) in &verdicts {
        let _ = writeln!(md, "| {p} | {s} | {v} |");
    }
    md.push('\n');
    md.push_str(&body);
    let path = dir.join("README.md");
    let tmp = dir.join(".README.md.tmp");
    std::fs::write(&tmp, md).with_context(|| format!("cannot write {}", tmp.display()))?;
    crate::base::durable::replace_with(&tmp, &path).with_context(|| format!("cannot write {}", path.display()))?;
    Ok(path)
}

/// A finished run's own wall time, all its sessions (its `done` marker's `wall_time_s`).
fn run_wall(run: &Path) -> Option<f64> {
    let text = std::fs::read_to_string(run.join("done")).ok()?;
    text.lines().find_map(|l| l.strip_prefix("wall_time_s:")).and_then(|v| v.trim().parse().ok())
}

/// The whole homework's wall time (its sessions) and the longest runs.
fn wall_line(dir: &Path, sweep: &Sweep) -> String {
    let mut out = String::new();
    if let Ok((h, rows)) = read_csv(&dir.join(SESSIONS)) {
        let secs: f64 = column(&h, &rows, "wall_s").unwrap_or_default().iter().filter(|x| x.is_finite()).sum();
        let par = column(&h, &rows, "parallel").and_then(|v| v.last().copied()).unwrap_or(f64::NAN);
        let threads = column(&h, &rows, "threads_per_job").and_then(|v| v.last().copied()).unwrap_or(f64::NAN);
        let cores = column(&h, &rows, "cores").and_then(|v| v.last().copied()).unwrap_or(f64::NAN);
        let _ = write!(
            out,
            "Wall time: {} in {} ({} runs at a time, {} thread(s) each, on {} cores).",
            crate::sweep::local::clock(secs),
            crate::logging::count(rows.len(), "session"),
            num(par),
            num(threads),
            num(cores)
        );
    }
    let mut by_config: BTreeMap<String, (f64, usize)> = BTreeMap::new();
    for j in &sweep.jobs {
        if let Some(w) = run_wall(&j.dir(dir)).or(j.wall_s) {
            let e = by_config.entry(j.run_dir.rsplit_once('/').map_or(j.run_dir.clone(), |(h, _)| h.to_string())).or_default();
            e.0 += w;
            e.1 += 1;
        }
    }
    if !by_config.is_empty() {
        let parts: Vec<String> = by_config
            .iter()
            .map(|(k, (s, n))| format!("{k} {} ({n} runs)", crate::sweep::local::clock(*s)))
            .collect();
        let _ = write!(out, " Run time by setting (each run's own clock, all its seeds added): {}.", parts.join("; "));
    }
    out
}

fn part_section(
    md: &mut String,
    verdicts: &mut Vec<(String, String, String)>,
    dir: &Path,
    sweep: &Sweep,
    part: &Part,
) -> Result<()> {
    let _ = writeln!(md, "## {}\n", part.title);
    let _ = writeln!(md, "**The handout asks:** {}\n", part.asks);
    match part.show {
        Show::Rows { file, columns } => {
            for setting in part.settings {
                let _ = writeln!(md, "### {}\n", setting.label);
                for job in jobs_of(sweep, part, setting.dir) {
                    let (header, rows) = match read_csv(&job.dir(dir).join(file)) {
                        Ok(t) => t,
                        Err(_) => {
                            let _ = writeln!(md, "`{}`: {}.\n", job.run_dir, status_word(job, dir));
                            continue;
                        }
                    };
                    let idx: Vec<usize> =
                        columns.iter().filter_map(|c| header.iter().position(|h| h == c)).collect();
                    let names: Vec<&str> = idx.iter().map(|&i| header[i].as_str()).collect();
                    let _ = writeln!(md, "| {} |\n|{}", names.join(" | "), "---|".repeat(names.len()));
                    for r in &rows {
                        let cells: Vec<String> = idx.iter().map(|&i| r[i].replace('|', "\\|")).collect();
                        let _ = writeln!(md, "| {} |", cells.join(" | "));
                    }
                    md.push('\n');
                }
                verdicts.push((part.title.to_string(), setting.label.to_string(), "no number asked | –".into()));
            }
        }
        Show::Curves { file, x, metric, split } => {
            plots_of(md, dir, sweep, part, file, x, metric, split)?;
            let mut finals: BTreeMap<&str, Vec<Outcome>> = BTreeMap::new();
            // The level of the part's reach bars, for the column of every setting.
            let part_level = part.settings.iter().find_map(|s| match s.bar {
                Bar::ReachBy { level, .. } | Bar::Sooner { level, .. } => Some(level),
                _ => None,
            });
            let reach = part_level.map_or("first reach".to_string(), |l| format!("first {x} at ≥ {l}"));
            let _ = writeln!(md, "| setting | seed | final {x} | final {metric} | {reach} | bar | wall | run |\n|---|---|---|---|---|---|---|---|");
            for setting in part.settings {
                let mut got = Vec::new();
                for job in jobs_of(sweep, part, setting.dir) {
                    let seed = job.run_dir.rsplit_once("seed=").map_or("–".to_string(), |(_, s)| s.to_string());
                    let link = if job.dir(dir).join("config.yaml").is_file() {
                        format!("[config]({})", target(&format!("{}/config.yaml", job.run_dir)))
                    } else {
                        String::new()
                    };
                    let c = match curve(&job.dir(dir).join(file), x, metric) {
                        Ok(c) if !c.is_empty() => c,
                        _ => {
                            let _ = writeln!(md, "| {} | {seed} | {} | | | | | |", setting.label, status_word(job, dir));
                            continue;
                        }
                    };
                    let mut o = outcome(&c, setting.bar, part_level);
                    o.finished = job.dir(dir).join("done").is_file();
                    let first = match (part_level, o.first_reach) {
                        (Some(_), Some(f)) => num(f),
                        (Some(_), None) => "never".into(),
                        _ => "–".into(),
                    };
                    let bar = match (o.met.filter(|_| o.finished), o.count) {
                        (Some(m), Some(c)) => format!("{} ({c})", if m { "met" } else { "not met" }),
                        (Some(m), None) => (if m { "met" } else { "not met" }).to_string(),
                        _ => "–".into(),
                    };
                    let unfinished = if job.dir(dir).join("done").is_file() { "" } else { " (not finished)" };
                    let wall = run_wall(&job.dir(dir)).or(job.wall_s).map(crate::sweep::local::clock).unwrap_or_else(|| "–".into());
                    let _ = writeln!(
                        md,
                        "| {} | {seed} | {}{unfinished} | {} | {first} | {bar} | {wall} | {link} |",
                        setting.label,
                        num(o.final_x),
                        num(o.final_value)
                    );
                    got.push(o);
                }
                finals.insert(setting.dir, got);
            }
            md.push('\n');
            // Per setting: mean ± sd over seeds and the bar.
            let _ = writeln!(md, "| setting | seeds | final {metric}, mean ± sd | bar | met |\n|---|---|---|---|---|");
            for setting in part.settings {
                let got = &finals[setting.dir];
                let (m, sd) = mean_sd(&got.iter().map(|o| o.final_value).collect::<Vec<_>>());
                let met = match setting.bar {
                    Bar::None => "–".to_string(),
                    Bar::Sooner { than, .. } => sooner(got, finals.get(than).map(Vec::as_slice).unwrap_or(&[]), than),
                    _ => {
                        let ended: Vec<&Outcome> = got.iter().filter(|o| o.finished).collect();
                        let k = ended.iter().filter(|o| o.met == Some(true)).count();
                        let planned = jobs_of(sweep, part, setting.dir).len();
                        if ended.is_empty() {
                            "– (no finished run yet)".to_string()
                        } else {
                            let verdict = if k == ended.len() { "**met**" } else { "not met" };
                            let rest = if ended.len() < planned {
                                format!("; {} of {planned} runs not finished", planned - ended.len())
                            } else {
                                String::new()
                            };
                            format!("{verdict} ({k}/{} seeds{rest})", ended.len())
                        }
                    }
                };
                let bar = bar_text(setting.bar, metric, x);
                let _ = writeln!(md, "| {} | {} | {} ± {} | {bar} | {met} |", setting.label, got.len(), num(m), num(sd));
                verdicts.push((part.title.to_string(), setting.label.to_string(), format!("{bar} | {met}")));
            }
            md.push('\n');
        }
    }
    // Every run's command.
    let _ = writeln!(md, "<details><summary>The runs' commands</summary>\n");
    for setting in part.settings {
        for job in jobs_of(sweep, part, setting.dir) {
            let name = if job.dir(dir).join("config.yaml").is_file() {
                format!("[{}]({})", job.run_dir, target(&format!("{}/config.yaml", job.run_dir)))
            } else {
                format!("`{}`", job.run_dir)
            };
            let _ = writeln!(
                md,
                "- {name} ({}): `{}`",
                status_word(job, dir),
                format!("hammerlab --config {} {}", sweep.config_of(job), job.overrides.join(" ")).trim_end()
            );
        }
    }
    let _ = writeln!(md, "\n</details>\n");
    Ok(())
}

/// `Sooner`: this setting's seeds against `than`'s, by the mean first x at
/// the level (a seed that never gets there counts as its final x), then the
/// final value.
fn sooner(this: &[Outcome], other: &[Outcome], than: &str) -> String {
    let ended = |v: &[Outcome]| v.iter().filter(|o| o.finished).cloned().collect::<Vec<_>>();
    let (this, other) = (ended(this), ended(other));
    let (this, other) = (this.as_slice(), other.as_slice());
    if this.is_empty() || other.is_empty() {
        return "– (runs missing)".into();
    }
    let reach = |v: &[Outcome]| mean_sd(&v.iter().map(|o| o.first_reach.unwrap_or(o.final_x)).collect::<Vec<_>>()).0;
    let fin = |v: &[Outcome]| mean_sd(&v.iter().map(|o| o.final_value).collect::<Vec<_>>()).0;
    let (a, b) = (reach(this), reach(other));
    let (fa, fb) = (fin(this), fin(other));
    let met = a < b || (a == b && fa > fb);
    format!(
        "{} (mean first at the level {} vs {} for {than}; final {} vs {})",
        if met { "**met**" } else { "not met" },
        num(a),
        num(b),
        num(fa),
        num(fb)
    )
}

/// The part's plots (one per value of `split`), drawn by `hammerlab plot`.
#[allow(clippy::too_many_arguments)]
fn plots_of(
    md: &mut String,
    dir: &Path,
    sweep: &Sweep,
    part: &Part,
    file: &str,
    x: &str,
    metric: &str,
    split: Option<&str>,
) -> Result<()> {
    let part_dir = dir.join(part.id);
    let any_data = sweep
        .jobs
        .iter()
        .filter(|j| j.run_dir.starts_with(&format!("{}/", part.id)))
        .any(|j| j.dir(dir).join(file).is_file() || j.dir(dir).join(format!("{file}.gz")).is_file());
    if !any_data {
        let _ = writeln!(md, "No runs with {file} yet.\n");
        return Ok(());
    }
    let values: Vec<Option<String>> = match split {
        None => vec![None],
        Some(key) => {
            let mut v: Vec<String> = sweep
                .jobs
                .iter()
                .filter(|j| j.run_dir.starts_with(&format!("{}/", part.id)))
                .filter_map(|j| config_value(&j.dir(dir).join("config.yaml"), key))
                .collect();
            v.sort();
            v.dedup();
            v.into_iter().map(Some).collect()
        }
    };
    let exe = analysis_binary()?;
    for value in values {
        let name = match &value {
            Some(v) => format!("{}_{}.png", part.id, v),
            None => format!("{}.png", part.id),
        };
        let out = dir.join("plots").join(&name);
        let mut cmd = std::process::Command::new(&exe);
        cmd.arg("plot").arg(&part_dir).arg("--out").arg(&out).args(["--file", file, "--x", x, "--metric", metric]);
        if let (Some(key), Some(v)) = (split, &value) {
            cmd.arg("--only").arg(format!("{key}={v}"));
        }
        let res = cmd.stdout(std::process::Stdio::null()).output().with_context(|| format!("cannot run {}", exe.display()))?;
        if !res.status.success() {
            let err = String::from_utf8_lossy(&res.stderr);
            let _ = writeln!(md, "(plot {name} failed: {})\n", err.trim().lines().last().unwrap_or(""));
            continue;
        }
        let caption = value.as_deref().map(|v| format!("{metric}, {v}")).unwrap_or_else(|| metric.to_string());
        let _ = writeln!(md, "![{caption}](plots/{name})\n");
    }
    let _ = writeln!(md, "(Mean over seeds per setting, 95 % bootstrap band over seeds: `hammerlab plot {} --file {file} --x {x} --metric {metric}` in this folder.)\n", part.id);
    Ok(())
}

/// A key's value in a run's config.yaml, as text.
fn config_value(path: &Path, key: &str) -> Option<String> {
    let text = std::fs::read_to_string(path).ok()?;
    let tree: serde_yaml::Value = serde_yaml::from_str(&text).ok()?;
    crate::config::lookup(&tree, key).map(crate::config::scalar_text)
}
