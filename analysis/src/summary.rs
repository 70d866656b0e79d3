//! The summary table: one row per setting, statistics over its seeds.

use crate::runs::Setting;
use crate::stats::{bootstrap_curve, iqm};
use anyhow::{Context, Result};
use polars::prelude::{ChunkAgg, ChunkVar, Column, CsvWriter, DataFrame, Float64Chunked, PolarsResult, SerWriter};
use std::path::Path;

/// One setting's row. "Final" is each run's last eval row.
#[derive(Debug, Clone, PartialEq)]
pub struct SummaryRow {
    pub setting: String,
    /// Runs (seeds) in the setting.
    pub seeds: usize,
    /// Mean over seeds of the frame of the last eval row.
    pub final_frame: f64,
    /// Mean over seeds of the final metric value.
    pub final_mean: f64,
    /// Sample standard deviation (ddof 1) over seeds; `None` for one seed.
    pub final_std: Option<f64>,
    /// Interquartile mean over seeds ([`iqm`]: scipy's `trim_mean(x, 0.25)`, as rliable).
    pub final_iqm: f64,
    /// 95 % percentile-bootstrap interval of the mean over seeds (10,000
    /// resamples of the seeds, fixed seed); `None` for one seed.
    pub final_ci: Option<(f64, f64)>,
    /// With a bar (`--bar LEVEL`): the level and how many seeds end at or above it.
    pub at_bar: Option<(f64, usize)>,
    /// Mean over the seeds that reached the threshold of the first eval frame
    /// with metric ≥ threshold; `None` when no seed reached it.
    pub frames_to_threshold: Option<f64>,
    /// How many seeds reached the threshold.
    pub reached: usize,
    /// Mean wall time over seeds with a known one (see [`crate::runs::Run::wall_time_s`]).
    pub wall_time_s: Option<f64>,
    /// How many seeds have a `done` file.
    pub finished: usize,
}

/// Summarise each setting; `threshold` is the "reached" level (0.9 for success).
pub fn summarize(settings: &[Setting], threshold: f64) -> Vec<SummaryRow> {
    summarize_with(settings, threshold, None)
}

/// Resamples of the final values' bootstrap interval, and its seed.
const CI_RESAMPLES: usize = 10_000;
const CI_SEED: u64 = 0;

/// [`summarize`], also counting the seeds whose final value is ≥ `bar`.
pub fn summarize_with(settings: &[Setting], threshold: f64, bar: Option<f64>) -> Vec<SummaryRow> {
    settings
        .iter()
        .map(|s| {
            let finals: Vec<f64> = s.runs.iter().map(|r| *r.values.last().unwrap_or(&f64::NAN)).collect();
            let final_frames: Vec<f64> = s.runs.iter().map(|r| *r.frames.last().unwrap_or(&f64::NAN)).collect();
            let first_hits: Vec<f64> = s
                .runs
                .iter()
                .filter_map(|r| r.frames.iter().zip(&r.values).find(|(_, v)| **v >= threshold).map(|(f, _)| *f))
                .collect();
            let walls: Vec<f64> = s.runs.iter().filter_map(|r| r.wall_time_s).collect();
            let final_values = Float64Chunked::from_vec("final".into(), finals.clone());
            // Each run one point: the curve bootstrap's band at it is the interval of the mean.
            let points: Vec<[f64; 1]> = finals.iter().map(|v| [*v]).collect();
            let runs: Vec<(&[f64], &[f64])> = points.iter().map(|v| (&[0.0][..], &v[..])).collect();
            let final_ci = (finals.len() > 1)
                .then(|| bootstrap_curve(&runs, CI_RESAMPLES, CI_SEED).first().map(|p| (p.lo, p.hi)))
                .flatten();
            SummaryRow {
                setting: s.name.clone(),
                seeds: s.runs.len(),
                final_frame: mean(&final_frames).unwrap_or(f64::NAN),
                final_mean: final_values.mean().unwrap_or(f64::NAN),
                final_std: final_values.std(1),
                final_iqm: iqm(&finals),
                final_ci,
                at_bar: bar.map(|b| (b, finals.iter().filter(|v| **v >= b).count())),
                frames_to_threshold: mean(&first_hits),
                reached: first_hits.len(),
                wall_time_s: mean(&walls),
                finished: s.runs.iter().filter(|r| r.finished).count(),
            }
        })
        .collect()
}

fn mean(v: &[f64]) -> Option<f64> {
    Float64Chunked::from_vec("x".into(), v.to_vec()).mean()
}

/// The rows as a polars DataFrame; column names as in `--csv` output.
pub fn to_frame(rows: &[SummaryRow], metric: &str) -> PolarsResult<DataFrame> {
    let col = |f: &dyn Fn(&SummaryRow) -> Option<f64>| rows.iter().map(f).collect::<Vec<Option<f64>>>();
    let int = |f: &dyn Fn(&SummaryRow) -> usize| rows.iter().map(|r| f(r) as u32).collect::<Vec<u32>>();
    DataFrame::new_infer_height(vec![
        Column::new("setting".into(), rows.iter().map(|r| r.setting.clone()).collect::<Vec<_>>()),
        Column::new("seeds".into(), int(&|r| r.seeds)),
        Column::new("final_frame".into(), col(&|r| Some(r.final_frame))),
        Column::new(format!("final_{metric}_mean").into(), col(&|r| Some(r.final_mean))),
        Column::new(format!("final_{metric}_std").into(), col(&|r| r.final_std)),
        Column::new(format!("final_{metric}_iqm").into(), col(&|r| Some(r.final_iqm))),
        Column::new(format!("final_{metric}_ci_lo").into(), col(&|r| r.final_ci.map(|c| c.0))),
        Column::new(format!("final_{metric}_ci_hi").into(), col(&|r| r.final_ci.map(|c| c.1))),
        Column::new("at_or_above_bar".into(), rows.iter().map(|r| r.at_bar.map(|b| b.1 as u32)).collect::<Vec<_>>()),
        Column::new("frames_to_threshold".into(), col(&|r| r.frames_to_threshold)),
        Column::new("reached_threshold".into(), int(&|r| r.reached)),
        Column::new("wall_time_s".into(), col(&|r| r.wall_time_s)),
        Column::new("finished".into(), int(&|r| r.finished)),
    ])
}

/// Write the table as CSV (empty cells for missing values).
pub fn write_csv(rows: &[SummaryRow], metric: &str, path: &Path) -> Result<()> {
    let mut df = to_frame(rows, metric)?;
    let file = std::fs::File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
    CsvWriter::new(file)
        .include_header(true)
        .finish(&mut df)
        .with_context(|| format!("cannot write {}", path.display()))
}

/// The table as aligned text for the terminal.
pub fn format_table(rows: &[SummaryRow], metric: &str, threshold: f64) -> String {
    format_table_by(rows, metric, threshold, "frame")
}

/// [`format_table`] with another x column than `frame` (e.g. `episode`) in the headers.
pub fn format_table_by(rows: &[SummaryRow], metric: &str, threshold: f64, x: &str) -> String {
    format_table_with(rows, metric, Some(threshold), x)
}

/// The widest line [`format_table_with`] prints (characters).
pub const MAX_WIDTH: usize = 160;

/// [`format_table_by`]; without a threshold (a metric that is not a rate) the
/// "frames to ≥" column is left out. No line is wider than [`MAX_WIDTH`]: when
/// the settings' full names would make it so, the table names them by the
/// parts that tell them apart (the shared ones are listed once below), and
/// when even those are too wide, by labels S1, S2, … with a key below.
pub fn format_table_with(rows: &[SummaryRow], metric: &str, threshold: Option<f64>, x: &str) -> String {
    let full = table_text(rows, metric, threshold, x);
    if widest(&full) <= MAX_WIDTH {
        return full;
    }
    let names: Vec<String> = rows.iter().map(|r| r.setting.clone()).collect();
    let (shared, short) = distinguishing(&names);
    let renamed = |names: &[String]| -> Vec<SummaryRow> {
        rows.iter().zip(names).map(|(r, n)| SummaryRow { setting: n.clone(), ..r.clone() }).collect()
    };
    let mut out = table_text(&renamed(&short), metric, threshold, x);
    if widest(&out) > MAX_WIDTH {
        let labels: Vec<String> = (1..=rows.len()).map(|k| format!("S{k}")).collect();
        out = table_text(&renamed(&labels), metric, threshold, x);
        let pad = labels.last().map_or(0, |l| l.len()) + 2;
        for (label, name) in labels.iter().zip(&short) {
            let lines = wrap_parts(&setting_parts(name), MAX_WIDTH - pad);
            for (i, line) in lines.iter().enumerate() {
                let head = if i == 0 { label.as_str() } else { "" };
                out.push_str(&format!("{head:<pad$}{line}\n"));
            }
        }
    }
    if !shared.is_empty() {
        let lines = wrap_parts(&shared, MAX_WIDTH - 16);
        for (i, line) in lines.iter().enumerate() {
            let head = if i == 0 { "every setting: " } else { "" };
            out.push_str(&format!("{head:<16}{line}\n"));
        }
    }
    out
}

fn widest(text: &str) -> usize {
    text.lines().map(|l| l.chars().count()).max().unwrap_or(0)
}

/// The `key=value` parts of a setting name (`job=mpc,cost.w=[20,3],task=hand`):
/// split at the commas outside brackets.
pub fn setting_parts(name: &str) -> Vec<String> {
    let (mut parts, mut depth, mut cur) = (Vec::new(), 0i32, String::new());
    for c in name.chars() {
        match c {
            '[' | '{' | '(' => depth += 1,
            ']' | '}' | ')' => depth -= 1,
            ',' if depth <= 0 => {
                parts.push(std::mem::take(&mut cur));
                continue;
            }
            _ => {}
        }
        cur.push(c);
    }
    parts.push(cur);
    parts
}

/// The parts every setting's name has (in the first name's order), and each
/// name without them; a name left with nothing keeps its parts. One setting:
/// nothing is shared.
pub fn distinguishing(names: &[String]) -> (Vec<String>, Vec<String>) {
    let parts: Vec<Vec<String>> = names.iter().map(|n| setting_parts(n)).collect();
    if names.len() < 2 {
        return (Vec::new(), names.to_vec());
    }
    let shared: Vec<String> = parts[0].iter().filter(|p| parts.iter().all(|q| q.contains(p))).cloned().collect();
    let short = parts
        .iter()
        .map(|ps| {
            let own: Vec<&str> = ps.iter().filter(|p| !shared.contains(p)).map(String::as_str).collect();
            if own.is_empty() {
                ps.join(",")
            } else {
                own.join(",")
            }
        })
        .collect();
    (shared, short)
}

/// `parts` joined by commas into lines of at most `width` characters, broken
/// after a comma (a part longer than a line is cut into pieces).
pub fn wrap_parts(parts: &[String], width: usize) -> Vec<String> {
    let width = width.max(8);
    let mut lines: Vec<String> = Vec::new();
    let mut cur = String::new();
    for (i, part) in parts.iter().enumerate() {
        let piece = if i + 1 < parts.len() { format!("{part},") } else { part.clone() };
        if !cur.is_empty() && cur.chars().count() + piece.chars().count() > width {
            lines.push(std::mem::take(&mut cur));
        }
        cur.push_str(&piece);
        while cur.chars().count() > width {
            let head: String = cur.chars().take(width).collect();
            cur = cur.chars().skip(width).collect();
            lines.push(head);
        }
    }
    if !cur.is_empty() || lines.is_empty() {
        lines.push(cur);
    }
    lines
}

/// The aligned table of `rows` as they are named.
fn table_text(rows: &[SummaryRow], metric: &str, threshold: Option<f64>, x: &str) -> String {
    let xs = if x == "frame" { "frames".to_string() } else { format!("{x}s") };
    let mut header = vec!["setting".to_string(), "seeds".into(), format!("final {x}"), format!("final {metric}"), "IQM".into()];
    header.push("95 % CI".into());
    let bar = rows.iter().find_map(|r| r.at_bar.map(|b| b.0));
    if let Some(b) = bar {
        header.push(format!("final ≥{b}"));
    }
    if let Some(t) = threshold {
        header.push(format!("{xs} to ≥{t}"));
    }
    header.push("wall time".into());
    let mut table = vec![header];
    for r in rows {
        let std = r.final_std.map(|s| format!(" ± {}", value_text(s))).unwrap_or_default();
        let hit = match r.frames_to_threshold {
            Some(f) => format!("{} ({}/{})", frames_text(f), r.reached, r.seeds),
            None => format!("- (0/{})", r.seeds),
        };
        let wall = match r.wall_time_s {
            Some(w) => format!("{w:.0} s ({}/{} done)", r.finished, r.seeds),
            None => format!("- ({}/{} done)", r.finished, r.seeds),
        };
        let mut row = vec![
            r.setting.clone(),
            r.seeds.to_string(),
            frames_text(r.final_frame),
            format!("{}{std}", value_text(r.final_mean)),
            value_text(r.final_iqm),
        ];
        row.push(match r.final_ci {
            Some((lo, hi)) => format!("[{}, {}]", value_text(lo), value_text(hi)),
            None => "-".into(),
        });
        if bar.is_some() {
            row.push(r.at_bar.map(|(_, n)| format!("{n}/{}", r.seeds)).unwrap_or_default());
        }
        if threshold.is_some() {
            row.push(hit);
        }
        row.push(wall);
        table.push(row);
    }
    let widths: Vec<usize> =
        (0..table[0].len()).map(|c| table.iter().map(|row| row[c].chars().count()).max().unwrap_or(0)).collect();
    let mut out = String::new();
    for row in &table {
        let cells: Vec<String> = row
            .iter()
            .zip(&widths)
            .map(|(cell, w)| format!("{cell}{}", " ".repeat(w - cell.chars().count())))
            .collect();
        out.push_str(cells.join("  ").trim_end());
        out.push('\n');
    }
    out
}

/// A metric value with three significant digits past the point for rates and
/// small numbers (0.380), fewer for large ones (152.4, 2150).
fn value_text(v: f64) -> String {
    let a = v.abs();
    if !v.is_finite() {
        "-".into()
    } else if a >= 1000.0 {
        format!("{v:.0}")
    } else if a >= 100.0 {
        format!("{v:.1}")
    } else if a >= 10.0 {
        format!("{v:.2}")
    } else {
        format!("{v:.3}")
    }
}

/// Frames as a whole number (they count environment steps).
fn frames_text(f: f64) -> String {
    if f.is_finite() {
        format!("{f:.0}")
    } else {
        "-".into()
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn setting_names_split_outside_brackets_and_shared_parts_drop_out() {
        use super::{distinguishing, setting_parts, wrap_parts};
        assert_eq!(setting_parts("job=mpc,cost.w=[20,3],task=hand"), ["job=mpc", "cost.w=[20,3]", "task=hand"]);
        let names: Vec<String> =
            ["job=dqn,env=apple,reward=sparse", "job=dqn,env=apple,reward=shaped"].iter().map(|s| s.to_string()).collect();
        let (shared, short) = distinguishing(&names);
        assert_eq!(shared, ["job=dqn", "env=apple"]);
        assert_eq!(short, ["reward=sparse", "reward=shaped"]);
        // One setting: its whole name.
        assert_eq!(distinguishing(&names[..1]).1, names[..1]);
        let parts: Vec<String> = ["aaaa=1", "bbbb=2", "cccc=3"].iter().map(|s| s.to_string()).collect();
        assert_eq!(wrap_parts(&parts, 14), ["aaaa=1,bbbb=2,", "cccc=3"]);
        assert!(wrap_parts(&["x".repeat(30)], 10).iter().all(|l| l.len() <= 10));
    }

    #[test]
    fn values_keep_three_significant_places_for_rates_and_fewer_for_large_numbers() {
        use super::value_text;
        assert_eq!(value_text(0.38), "0.380");
        assert_eq!(value_text(-3.0), "-3.000");
        assert_eq!(value_text(20.0), "20.00");
        assert_eq!(value_text(152.37), "152.4");
        assert_eq!(value_text(2150.4), "2150");
        assert_eq!(value_text(f64::NAN), "-");
    }
}
