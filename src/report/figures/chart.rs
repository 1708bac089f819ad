//! How a figure is drawn: a chart's set-up (its [`Style`] and [`Axes`], [`chart`], [`legend`]),
//! the axes' ranges, and writing the drawing as SVG and PNG, each through a temporary file
//! (`render!`).

use std::ops::Range;
use std::path::{Path, PathBuf};

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::error::{Error, Result};

pub(super) fn fail(what: &str, e: impl std::fmt::Debug) -> Error {
    Error::input(format!(
        "drawing {what}: {}",
        format!("{e:?}").replace('\n', " ")
    ))
}

pub(super) fn tmp_and_final(stem: &Path, ext: &str) -> (PathBuf, PathBuf) {
    let name = stem
        .file_name()
        .and_then(|n| n.to_str())
        .unwrap_or("figure");
    let dir = stem.parent().unwrap_or(Path::new("."));
    (
        dir.join(format!(".{name}.{}.tmp.{ext}", std::process::id())),
        dir.join(format!("{name}.{ext}")),
    )
}

pub(super) fn finish(tmp: &Path, path: &Path) -> Result<()> {
    std::fs::rename(tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(tmp);
        Error::io("cannot write", path, e)
    })
}

/// Runs the drawing body twice, into `stem.svg` and `stem.png`, each through a temporary name.
macro_rules! render {
    ($stem:expr, $size:expr, $what:expr, |$root:ident| $body:block) => {{
        let (tmp, path) = tmp_and_final($stem, "svg");
        {
            let $root = SVGBackend::new(&tmp, $size).into_drawing_area();
            $root.fill(&WHITE).map_err(|e| fail($what, e))?;
            $body;
            $root.present().map_err(|e| fail($what, e))?;
        }
        finish(&tmp, &path)?;
        let (tmp, path) = tmp_and_final($stem, "png");
        {
            let $root = BitMapBackend::new(&tmp, $size).into_drawing_area();
            $root.fill(&WHITE).map_err(|e| fail($what, e))?;
            $body;
            $root.present().map_err(|e| fail($what, e))?;
        }
        finish(&tmp, &path)?;
        Ok::<(), Error>(())
    }};
}
pub(super) use render;

/// The margins, label areas and font sizes of a chart: a whole figure's or a panel's.
pub(super) struct Style {
    pub(super) margin: u32,
    pub(super) margin_right: u32,
    pub(super) x_area: u32,
    /// The tick labels' (and the legend's) font size.
    pub(super) label: u32,
    /// The axis descriptions' font size.
    pub(super) desc: u32,
}

/// A chart that fills a figure, under its caption.
pub(super) const FIGURE: Style = Style {
    margin: 16,
    margin_right: 30,
    x_area: 50,
    label: 18,
    desc: 20,
};

/// A panel of a figure of several, against time.
pub(super) const PANEL: Style = Style {
    margin: 10,
    margin_right: 24,
    x_area: 40,
    label: 15,
    desc: 17,
};

/// A tick label's text from its value.
pub(super) type Format<'a> = Option<&'a dyn Fn(&f64) -> String>;

/// One chart's set-up: its style, caption, y label area, axis descriptions and tick labels.
pub(super) struct Axes<'a> {
    pub(super) style: &'static Style,
    /// The caption and its font size.
    pub(super) caption: Option<(&'a str, u32)>,
    pub(super) y_area: u32,
    pub(super) x_desc: &'a str,
    pub(super) y_desc: String,
    pub(super) x_labels: Option<usize>,
    pub(super) y_labels: Option<usize>,
    pub(super) x_format: Format<'a>,
    pub(super) y_format: Format<'a>,
}

impl<'a> Axes<'a> {
    /// A figure's chart, captioned `title` in font size `size`.
    pub(super) fn figure(
        title: &'a str,
        size: u32,
        y_area: u32,
        x_desc: &'a str,
        y_desc: &str,
    ) -> Self {
        Axes {
            style: &FIGURE,
            caption: Some((title, size)),
            y_area,
            x_desc,
            y_desc: y_desc.to_string(),
            x_labels: None,
            y_labels: None,
            x_format: None,
            y_format: None,
        }
    }

    /// A panel against t [s].
    pub(super) fn panel(y_area: u32, y_desc: String) -> Self {
        Axes {
            style: &PANEL,
            caption: None,
            y_area,
            x_desc: "t [s]",
            y_desc,
            x_labels: None,
            y_labels: None,
            x_format: None,
            y_format: None,
        }
    }
}

pub(super) type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// The chart of `axes` over x × y on `area`, its mesh drawn.
pub(super) fn chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    axes: &Axes,
    (x, y): (Range<f64>, Range<f64>),
    what: &str,
) -> Result<Chart<'a, DB>> {
    let s = axes.style;
    let mut builder = ChartBuilder::on(area);
    if let Some((title, size)) = axes.caption {
        builder.caption(title, ("sans-serif", size));
    }
    let mut chart = builder
        .margin(s.margin)
        .margin_right(s.margin_right)
        .x_label_area_size(s.x_area)
        .y_label_area_size(axes.y_area)
        .build_cartesian_2d(x, y)
        .map_err(|e| fail(what, e))?;
    let mut mesh = chart.configure_mesh();
    mesh.x_desc(axes.x_desc)
        .y_desc(axes.y_desc.as_str())
        .label_style(("sans-serif", s.label))
        .axis_desc_style(("sans-serif", s.desc));
    if let Some(n) = axes.x_labels {
        mesh.x_labels(n);
    }
    if let Some(n) = axes.y_labels {
        mesh.y_labels(n);
    }
    if let Some(f) = axes.x_format {
        mesh.x_label_formatter(f);
    }
    if let Some(f) = axes.y_format {
        mesh.y_label_formatter(f);
    }
    mesh.draw().map_err(|e| fail(what, e))?;
    Ok(chart)
}

/// The legend of `chart`'s labelled series, in the style's font, at `at` (plotters' default
/// corner when none).
pub(super) fn legend<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    style: &Style,
    at: Option<SeriesLabelPosition>,
    what: &str,
) -> Result<()> {
    let mut labels = chart.configure_series_labels();
    if let Some(at) = at {
        labels.position(at);
    }
    labels
        .label_font(("sans-serif", style.label))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(|e| fail(what, e))
}

/// log10 of the positive finite values' range, padded; the y axis of Fig. 3 is log10(cost) on
/// a linear axis, so that every span gets ticks, labelled with 10^y.
pub(super) fn log_range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite() && *v > 0.0) {
        lo = lo.min(v.log10());
        hi = hi.max(v.log10());
    }
    if !lo.is_finite() {
        return (-3.0, 0.0);
    }
    let pad = ((hi - lo) * 0.06).max(0.02);
    (lo - pad, hi + pad)
}

/// (iteration, log10 value) of the finite positive entries.
pub(super) fn log_points(values: &[f64]) -> impl DoubleEndedIterator<Item = (f64, f64)> + '_ {
    values
        .iter()
        .enumerate()
        .filter(|(_, v)| v.is_finite() && **v > 0.0)
        .map(|(k, v)| ((k + 1) as f64, v.log10()))
}

pub(super) fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.08).max(1e-9);
    (lo - pad, hi + pad)
}

/// A log10 axis's tick label: 10^v.
pub(super) fn pow10(v: &f64) -> String {
    format!("{:.1e}", 10f64.powf(*v))
}
