//! Learning curves as a PNG: per setting, the mean over seeds at each eval
//! frame and a 95 % bootstrap band ([`crate::stats::bootstrap_curve`]).
//!
//! Text needs a font file: plotters' `ab_glyph` backend draws with a font we
//! load at run time, DejaVu Sans from Debian's `fonts-dejavu-core`, or the
//! file named by `HAMMERLAB_FONT`.

use crate::runs::Setting;
use crate::stats::{bootstrap_curve, CurvePoint};
use anyhow::{anyhow, bail, Context, Result};
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};
use std::path::{Path, PathBuf};

/// Where a font is looked for, after `$HAMMERLAB_FONT`.
pub const FONT_PATHS: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/usr/share/fonts/truetype/freefont/FreeSans.ttf",
];

/// What to draw and where.
#[derive(Debug, Clone)]
pub struct PlotOptions {
    /// The `eval.csv` column on the y axis.
    pub metric: String,
    /// The column on the x axis (`frame` labels as frames).
    pub x: String,
    pub out: PathBuf,
    pub title: String,
    /// Image size in pixels.
    pub size: (u32, u32),
    /// Bootstrap resamples and the seed of their generator.
    pub resamples: usize,
    pub seed: u64,
}

/// One setting's curve.
#[derive(Debug, Clone)]
pub struct Curve {
    pub setting: String,
    pub seeds: usize,
    pub points: Vec<CurvePoint>,
}

/// The mean curve and band of every setting.
pub fn curves(settings: &[Setting], resamples: usize, seed: u64) -> Vec<Curve> {
    settings
        .iter()
        .map(|s| {
            let runs: Vec<(&[f64], &[f64])> = s.runs.iter().map(|r| (&r.frames[..], &r.values[..])).collect();
            Curve { setting: s.name.clone(), seeds: s.runs.len(), points: bootstrap_curve(&runs, resamples, seed) }
        })
        .collect()
}

/// Register a font for plotters' "sans-serif" family (once per process).
fn load_font() -> Result<()> {
    static LOADED: std::sync::OnceLock<std::result::Result<(), String>> = std::sync::OnceLock::new();
    LOADED
        .get_or_init(|| {
            let env = std::env::var("HAMMERLAB_FONT").ok();
            let candidates: Vec<&str> = env.iter().map(String::as_str).chain(FONT_PATHS.iter().copied()).collect();
            let path = candidates.iter().find(|p| Path::new(p).is_file()).ok_or_else(|| {
                format!(
                    "no font for plot text: install Debian's fonts-dejavu-core (apt-get install fonts-dejavu-core) \
                     or set HAMMERLAB_FONT=/path/to/font.ttf (looked in {})",
                    candidates.join(", ")
                )
            })?;
            let bytes = std::fs::read(path).map_err(|e| format!("cannot read font {path}: {e}"))?;
            // plotters keeps fonts for the whole process: leak the one buffer.
            let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
            register_font("sans-serif", FontStyle::Normal, bytes).map_err(|_| format!("{path} is not a usable font"))
        })
        .clone()
        .map_err(|e| anyhow!(e))
}

/// Tableau 10, the matplotlib default cycle.
const COLORS: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// Dash patterns (dash, gap in px) taken in turn once the colours are used up:
/// solid, dashed, dotted, long dashes.
const DASHES: [Option<(u32, u32)>; 4] = [None, Some((10, 6)), Some((3, 4)), Some((20, 6))];

/// The colour and dash pattern of series `k`: the first ten solid in the
/// palette's colours, the next ten dashed, and so on; 40 series are all
/// told apart.
pub fn series_style(k: usize) -> (RGBColor, Option<(u32, u32)>) {
    (COLORS[k % COLORS.len()], DASHES[(k / COLORS.len()) % DASHES.len()])
}

/// The legend's labels: each setting by the parts of its name that tell it
/// apart from the others ([`crate::summary::distinguishing`]), and its seeds.
/// Where those parts run long (a folder of runs of different tasks differs in
/// every task key), each setting by the fewest keys that still tell them all
/// apart ([`fewest_keys`]); `hammerlab summary` lists every key.
pub fn legend_labels(curves: &[Curve]) -> Vec<String> {
    let names: Vec<String> = curves.iter().map(|c| c.setting.clone()).collect();
    let (_, mut short) = crate::summary::distinguishing(&names);
    if short.iter().any(|n| n.chars().count() > LONG_LABEL) {
        short = fewest_keys(&short);
    }
    short.iter().zip(curves).map(|(n, c)| format!("{n} (n={})", c.seeds)).collect()
}

/// A legend label longer than this many characters is shortened.
pub const LONG_LABEL: usize = 160;

/// Each name (`k1=v1,k2=v2,...`) cut to the parts of the fewest keys that
/// keep all names distinct, chosen greedily (each time the key that splits
/// the most names apart, the earlier one on a tie), in the names' own order.
pub fn fewest_keys(names: &[String]) -> Vec<String> {
    let parts: Vec<Vec<String>> = names.iter().map(|n| crate::summary::setting_parts(n)).collect();
    let key = |p: &str| p.split_once('=').map_or(p.to_string(), |(k, _)| k.to_string());
    let mut keys: Vec<String> = Vec::new();
    for ps in &parts {
        for p in ps {
            if !keys.contains(&key(p)) {
                keys.push(key(p));
            }
        }
    }
    let value = |i: usize, k: &str| parts[i].iter().find(|p| key(p) == k).cloned().unwrap_or_default();
    let groups = |chosen: &[String]| {
        let mut seen: Vec<Vec<String>> = (0..names.len()).map(|i| chosen.iter().map(|k| value(i, k)).collect()).collect();
        seen.sort();
        seen.dedup();
        seen.len()
    };
    let distinct = {
        let mut all = names.to_vec();
        all.sort();
        all.dedup();
        all.len()
    };
    let mut chosen: Vec<String> = Vec::new();
    while groups(&chosen) < distinct {
        let best = keys
            .iter()
            .filter(|k| !chosen.contains(k))
            .max_by_key(|k| {
                let mut c = chosen.clone();
                c.push((*k).clone());
                // max_by_key keeps the last maximum: prefer the earlier key on a tie.
                (groups(&c), std::cmp::Reverse(keys.iter().position(|x| x == *k)))
            })
            .cloned();
        match best {
            Some(k) => chosen.push(k),
            None => break,
        }
    }
    (0..names.len())
        .map(|i| parts[i].iter().filter(|p| chosen.contains(&key(p))).cloned().collect::<Vec<_>>().join(","))
        .collect()
}

/// `label` in lines no wider than `max` (as `width` measures them), broken
/// after the commas between a setting's parts, a part too wide cut where it
/// must be: a legend entry wraps instead of running off the image.
pub fn wrap_label(label: &str, max: u32, width: &dyn Fn(&str) -> u32) -> Vec<String> {
    let parts = crate::summary::setting_parts(label);
    let mut lines: Vec<String> = Vec::new();
    let mut cur = String::new();
    for (i, part) in parts.iter().enumerate() {
        let piece = if i + 1 < parts.len() { format!("{part},") } else { part.clone() };
        let joined = format!("{cur}{piece}");
        if cur.is_empty() || width(&joined) <= max {
            cur = joined;
        } else {
            lines.push(std::mem::replace(&mut cur, piece));
        }
        // A line still too wide: cut it at the last character that fits.
        while width(&cur) > max && cur.chars().count() > 1 {
            let chars: Vec<char> = cur.chars().collect();
            let mut n = chars.len() - 1;
            while n > 1 && width(&chars[..n].iter().collect::<String>()) > max {
                n -= 1;
            }
            lines.push(chars[..n].iter().collect());
            cur = chars[n..].iter().collect();
        }
    }
    lines.push(cur);
    lines
}

/// `1500000` → `1.5M`, `20000` → `20k`.
pub fn frames_label(x: f64) -> String {
    let a = x.abs();
    let (v, unit) = if a >= 1e6 {
        (x / 1e6, "M")
    } else if a >= 1e3 {
        (x / 1e3, "k")
    } else {
        (x, "")
    };
    let s = format!("{v:.2}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    format!("{s}{unit}")
}

/// Draw `curves` into `opts.out`.
pub fn draw(curves: &[Curve], opts: &PlotOptions) -> Result<()> {
    load_font()?;
    let points = curves.iter().flat_map(|c| c.points.iter());
    let (mut x_max, mut y_min, mut y_max) = (0f64, f64::INFINITY, f64::NEG_INFINITY);
    for p in points {
        x_max = x_max.max(p.frame);
        y_min = y_min.min(p.lo.min(p.mean));
        y_max = y_max.max(p.hi.max(p.mean));
    }
    if !y_min.is_finite() {
        bail!("nothing to plot: no eval rows");
    }
    // Rates in [0, 1] get the full unit range; anything else its data range.
    let (y_lo, y_hi) = if y_min >= 0.0 && y_max <= 1.0 {
        (0.0, 1.0)
    } else {
        let pad = ((y_max - y_min) * 0.05).max(1e-9);
        (y_min - pad, y_max + pad)
    };
    let x_hi = if x_max > 0.0 { x_max * 1.02 } else { 1.0 };

    // The legend goes below the chart, never over a curve: entries in as many
    // columns as the widest line allows, a row of 24 px plus 20 px for each
    // line a long label wraps onto. The image grows when the legend needs more
    // than half of it.
    let (w, h) = opts.size;
    let measure = BitMapBackend::new(&opts.out, (w, h)).into_drawing_area();
    let label_style = ("sans-serif", 16).into_text_style(&measure);
    let width = |t: &str| measure.estimate_text_size(t, &label_style).map(|(w, _)| w).unwrap_or(0);
    let room = w.saturating_sub(40 + 44).max(40);
    let labels: Vec<Vec<String>> = legend_labels(curves).iter().map(|l| wrap_label(l, room, &width)).collect();
    let widest = labels.iter().flatten().map(|l| width(l)).max().unwrap_or(0) + 44;
    let columns = ((w.saturating_sub(40)) / widest.max(1)).clamp(1, labels.len().max(1) as u32) as usize;
    let row_h: Vec<u32> =
        labels.chunks(columns).map(|r| 24 + 20 * (r.iter().map(Vec::len).max().unwrap_or(1) as u32 - 1)).collect();
    let legend_h = row_h.iter().sum::<u32>() + 16;
    let h = h.max(h / 2 + legend_h);
    drop(measure);

    let root = BitMapBackend::new(&opts.out, (w, h)).into_drawing_area();
    let err = |e: &dyn std::fmt::Display| anyhow!("cannot draw {}: {e}", opts.out.display());
    root.fill(&WHITE).map_err(|e| err(&e))?;
    // The largest title size (26 px down to 12) that fits the width.
    let mut title_size = 26.0;
    while title_size > 12.0 {
        let (tw, _) = root
            .estimate_text_size(&opts.title, &("sans-serif", title_size).into_text_style(&root))
            .map_err(|e| err(&e))?;
        if tw + 40 <= w {
            break;
        }
        title_size -= 1.0;
    }
    let label_style = ("sans-serif", 16).into_text_style(&root);
    let (plot_area, legend_area) = root.split_vertically(h - legend_h);
    let mut chart = ChartBuilder::on(&plot_area)
        .caption(&opts.title, ("sans-serif", title_size))
        .margin(20)
        .x_label_area_size(55)
        .y_label_area_size(70)
        .build_cartesian_2d(0f64..x_hi, y_lo..y_hi)
        .map_err(|e| err(&e))?;
    let unit_range = (y_lo, y_hi) == (0.0, 1.0);
    chart
        .configure_mesh()
        .x_desc(if opts.x == "frame" { "frames" } else { opts.x.as_str() })
        .y_desc(&opts.metric)
        .x_label_formatter(&|x| frames_label(*x))
        .y_label_formatter(&|y| if unit_range { format!("{y:.1}") } else { format!("{y}") })
        .label_style(("sans-serif", 16))
        .axis_desc_style(("sans-serif", 20))
        .light_line_style(WHITE)
        .bold_line_style(RGBColor(225, 225, 225))
        .draw()
        .map_err(|e| err(&e))?;

    // Bands first, so that no band covers another setting's line.
    for (k, c) in curves.iter().enumerate() {
        let (color, _) = series_style(k);
        let mut band: Vec<(f64, f64)> = c.points.iter().map(|p| (p.frame, p.hi)).collect();
        band.extend(c.points.iter().rev().map(|p| (p.frame, p.lo)));
        chart.draw_series(std::iter::once(Polygon::new(band, color.mix(0.18).filled()))).map_err(|e| err(&e))?;
    }
    for (k, c) in curves.iter().enumerate() {
        let (color, dash) = series_style(k);
        let line = c.points.iter().map(|p| (p.frame, p.mean));
        match dash {
            None => chart.draw_series(LineSeries::new(line, color.stroke_width(2))),
            Some((d, g)) => chart.draw_series(DashedLineSeries::new(line, d, g, color.stroke_width(2))),
        }
        .map_err(|e| err(&e))?;
        // Markers at the eval points while they are few enough to tell apart
        // (a curve of one eval is only its marker).
        if c.points.len() <= 40 {
            let marks = c.points.iter().map(|p| Circle::new((p.frame, p.mean), 3, color.filled()));
            chart.draw_series(marks).map_err(|e| err(&e))?;
        }
    }
    let col_w = (w.saturating_sub(40) / columns as u32) as i32;
    let mut top = 8i32;
    for (r, entries) in labels.chunks(columns).enumerate() {
        for (c, lines) in entries.iter().enumerate() {
            let k = r * columns + c;
            let (color, dash) = series_style(k);
            let (x, y) = (20 + c as i32 * col_w, top + 12);
            let swatch = vec![(x, y), (x + 30, y)];
            match dash {
                None => legend_area.draw(&PathElement::new(swatch, color.stroke_width(3))),
                Some((d, g)) => legend_area.draw(&plotters::element::DashedPathElement::new(swatch, d, g, color.stroke_width(3))),
            }
            .map_err(|e| err(&e))?;
            for (i, line) in lines.iter().enumerate() {
                let at = (x + 38, y - 9 + 20 * i as i32);
                legend_area.draw(&Text::new(line.clone(), at, label_style.clone())).map_err(|e| err(&e))?;
            }
        }
        top += row_h[r] as i32;
    }
    root.present().with_context(|| format!("cannot write {}", opts.out.display()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::{frames_label, legend_labels, series_style, wrap_label, Curve};

    #[test]
    fn every_series_of_forty_has_its_own_colour_and_dash() {
        let styles: Vec<_> = (0..40).map(series_style).collect();
        for (i, a) in styles.iter().enumerate() {
            assert!(styles[i + 1..].iter().all(|b| b != a), "series {i} shares its style");
        }
    }

    #[test]
    fn legend_labels_are_the_distinguishing_keys_and_wrap_without_cutting() {
        let curve = |s: &str| Curve { setting: s.into(), seeds: 5, points: Vec::new() };
        let curves = [curve("job=dqn,env=apple,reward=sparse"), curve("job=dqn,env=apple,reward=shaped")];
        assert_eq!(legend_labels(&curves), ["reward=sparse (n=5)", "reward=shaped (n=5)"]);
        // 10 px a character, 150 px a line.
        let width = |t: &str| 10 * t.chars().count() as u32;
        let lines = wrap_label("job=mpc,cost.w=[20,3,10,1],planner.horizon=2.5 (n=1)", 150, &width);
        assert_eq!(lines, ["job=mpc,", "cost.w=[20,3,10", ",1],", "planner.horizon", "=2.5 (n=1)"]);
        assert!(lines.iter().all(|l| width(l) <= 150), "{lines:?}");
        assert_eq!(lines.concat(), "job=mpc,cost.w=[20,3,10,1],planner.horizon=2.5 (n=1)");
    }

    #[test]
    fn labels() {
        assert_eq!(frames_label(0.0), "0");
        assert_eq!(frames_label(20000.0), "20k");
        assert_eq!(frames_label(1_500_000.0), "1.5M");
        assert_eq!(frames_label(12_345.0), "12.35k");
    }
}
