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

    let root = BitMapBackend::new(&opts.out, opts.size).into_drawing_area();
    let err = |e: &dyn std::fmt::Display| anyhow!("cannot draw {}: {e}", opts.out.display());
    root.fill(&WHITE).map_err(|e| err(&e))?;
    // The largest title size (26 px down to 12) that fits the width.
    let mut title_size = 26.0;
    while title_size > 12.0 {
        let (w, _) = root
            .estimate_text_size(&opts.title, &("sans-serif", title_size).into_text_style(&root))
            .map_err(|e| err(&e))?;
        if w + 40 <= opts.size.0 {
            break;
        }
        title_size -= 1.0;
    }
    // The legend goes below the chart, never over a curve: entries in as many
    // columns as the widest label allows, one row of 24 px each.
    let labels: Vec<String> = curves.iter().map(|c| format!("{} (n={})", c.setting, c.seeds)).collect();
    let label_style = ("sans-serif", 16).into_text_style(&root);
    let widest = labels
        .iter()
        .map(|l| root.estimate_text_size(l, &label_style).map(|(w, _)| w))
        .collect::<Result<Vec<u32>, _>>()
        .map_err(|e| err(&e))?
        .into_iter()
        .max()
        .unwrap_or(0)
        + 44;
    let columns = ((opts.size.0.saturating_sub(40)) / widest.max(1)).clamp(1, labels.len().max(1) as u32) as usize;
    let rows = labels.len().div_ceil(columns);
    let legend_h = (rows as u32 * 24 + 16).min(opts.size.1 / 2);
    let (plot_area, legend_area) = root.split_vertically(opts.size.1 - legend_h);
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
        let color = COLORS[k % COLORS.len()];
        let mut band: Vec<(f64, f64)> = c.points.iter().map(|p| (p.frame, p.hi)).collect();
        band.extend(c.points.iter().rev().map(|p| (p.frame, p.lo)));
        chart.draw_series(std::iter::once(Polygon::new(band, color.mix(0.18).filled()))).map_err(|e| err(&e))?;
    }
    for (k, c) in curves.iter().enumerate() {
        let color = COLORS[k % COLORS.len()];
        let line = c.points.iter().map(|p| (p.frame, p.mean));
        chart.draw_series(LineSeries::new(line, color.stroke_width(2))).map_err(|e| err(&e))?;
        // Markers at the eval points while they are few enough to tell apart
        // (a curve of one eval is only its marker).
        if c.points.len() <= 40 {
            let marks = c.points.iter().map(|p| Circle::new((p.frame, p.mean), 3, color.filled()));
            chart.draw_series(marks).map_err(|e| err(&e))?;
        }
    }
    let col_w = (opts.size.0.saturating_sub(40) / columns as u32) as i32;
    for (k, label) in labels.iter().enumerate() {
        let color = COLORS[k % COLORS.len()];
        let (x, y) = (20 + (k % columns) as i32 * col_w, 8 + (k / columns) as i32 * 24 + 12);
        legend_area
            .draw(&PathElement::new(vec![(x, y), (x + 30, y)], color.stroke_width(3)))
            .map_err(|e| err(&e))?;
        legend_area
            .draw(&Text::new(label.clone(), (x + 38, y - 9), label_style.clone()))
            .map_err(|e| err(&e))?;
    }
    root.present().with_context(|| format!("cannot write {}", opts.out.display()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::frames_label;

    #[test]
    fn labels() {
        assert_eq!(frames_label(0.0), "0");
        assert_eq!(frames_label(20000.0), "20k");
        assert_eq!(frames_label(1_500_000.0), "1.5M");
        assert_eq!(frames_label(12_345.0), "12.35k");
    }
}
