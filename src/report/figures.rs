//! The paper's figures (plotters), each as SVG and PNG, written whole through a temporary
//! file: Fig. 3 (best cost per iteration, or a study's median with its 10–90 % band), Fig. 4
//! (q and q_d per joint, and τ per joint) and Fig. 5 (e1 per joint).

use std::path::{Path, PathBuf};

use plotters::prelude::*;

use crate::error::{Error, Result};
use crate::sim::Sample;

const SIZE: (u32, u32) = (1000, 640);
const TALL: (u32, u32) = (1000, 900);
const COLORS: [RGBColor; 4] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
];

/// One line of Fig. 3, with an optional band (lower, upper) around it.
pub struct HistorySeries<'a> {
    /// The legend's text.
    pub label: &'a str,
    /// The cost per iteration, iteration 1 first.
    pub values: &'a [f64],
    /// Lower and upper edges of a band per iteration (a study's 10 % and 90 % quantiles).
    pub band: Option<(&'a [f64], &'a [f64])>,
}

fn fail(what: &str, e: impl std::fmt::Debug) -> Error {
    Error::input(format!(
        "drawing {what}: {}",
        format!("{e:?}").replace('\n', " ")
    ))
}

fn tmp_and_final(stem: &Path, ext: &str) -> (PathBuf, PathBuf) {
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

fn finish(tmp: &Path, path: &Path) -> Result<()> {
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

/// log10 of the positive finite values' range, padded; the y axis of Fig. 3 is log10(cost) on
/// a linear axis, so that every span gets ticks, labelled with 10^y.
fn log_range(values: impl Iterator<Item = f64>) -> (f64, f64) {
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
fn log_points(values: &[f64]) -> impl DoubleEndedIterator<Item = (f64, f64)> + '_ {
    values
        .iter()
        .enumerate()
        .filter(|(_, v)| v.is_finite() && **v > 0.0)
        .map(|(k, v)| ((k + 1) as f64, v.log10()))
}

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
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

/// Fig. 3: best cost (MRSE) against iteration, log scale.
pub fn fig3_history(stem: &Path, title: &str, series: &[HistorySeries]) -> Result<()> {
    let iters = series
        .iter()
        .map(|s| s.values.len())
        .max()
        .unwrap_or(1)
        .max(2);
    let all = series.iter().flat_map(|s| {
        s.values
            .iter()
            .chain(s.band.map(|b| b.0).unwrap_or(&[]))
            .chain(s.band.map(|b| b.1).unwrap_or(&[]))
            .copied()
    });
    let (lo, hi) = log_range(all);
    render!(stem, SIZE, "Fig. 3", |root| {
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 26))
            .margin(16)
            .margin_right(30)
            .x_label_area_size(50)
            .y_label_area_size(90)
            .build_cartesian_2d(1f64..iters as f64, lo..hi)
            .map_err(|e| fail("Fig. 3", e))?;
        chart
            .configure_mesh()
            .x_desc("iteration k")
            .y_desc("best cost E(k), MRSE [rad] (log scale)")
            .label_style(("sans-serif", 18))
            .axis_desc_style(("sans-serif", 20))
            .y_labels(10)
            .y_label_formatter(&|y| format!("{:.2e}", 10f64.powf(*y)))
            .draw()
            .map_err(|e| fail("Fig. 3", e))?;
        for (i, s) in series.iter().enumerate() {
            let c = COLORS[i % COLORS.len()];
            if let Some((lower, upper)) = s.band {
                let mut poly: Vec<(f64, f64)> = log_points(upper).collect();
                poly.extend(log_points(lower).rev());
                chart
                    .draw_series(std::iter::once(Polygon::new(poly, c.mix(0.2).filled())))
                    .map_err(|e| fail("Fig. 3", e))?
                    .label(format!("{} 10–90 %", s.label))
                    .legend(move |(x, y)| {
                        Rectangle::new([(x, y - 6), (x + 24, y + 6)], c.mix(0.2).filled())
                    });
            }
            chart
                .draw_series(LineSeries::new(log_points(s.values), c.stroke_width(3)))
                .map_err(|e| fail("Fig. 3", e))?
                .label(s.label)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(3))
                });
        }
        chart
            .configure_series_labels()
            .label_font(("sans-serif", 18))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(|e| fail("Fig. 3", e))?;
    })
}

/// Fig. 4: q_j and q_d,j against time (left column), τ_j (right column), one row per joint.
pub fn fig4_tracking(stem: &Path, title: &str, samples: &[Sample]) -> Result<()> {
    let t_end = samples.last().map_or(1.0, |s| s.t).max(1e-9);
    render!(stem, TALL, "Fig. 4", |root| {
        let (top, body) = root.split_vertically(40);
        top.titled(title, ("sans-serif", 26))
            .map_err(|e| fail("Fig. 4", e))?;
        let cells = body.split_evenly((3, 2));
        for j in 0..3 {
            for col in 0..2 {
                let area = &cells[2 * j + col];
                let (lo, hi) = if col == 0 {
                    range(samples.iter().flat_map(|s| [s.q[j], s.qd[j]]))
                } else {
                    range(samples.iter().map(|s| s.tau[j]))
                };
                let mut chart = ChartBuilder::on(area)
                    .margin(10)
                    .margin_right(24)
                    .x_label_area_size(40)
                    .y_label_area_size(70)
                    .build_cartesian_2d(0f64..t_end, lo..hi)
                    .map_err(|e| fail("Fig. 4", e))?;
                let ydesc = if col == 0 {
                    format!("q{} [rad]", j + 1)
                } else {
                    format!("τ{} [N·m]", j + 1)
                };
                chart
                    .configure_mesh()
                    .x_desc("t [s]")
                    .y_desc(ydesc)
                    .label_style(("sans-serif", 15))
                    .axis_desc_style(("sans-serif", 17))
                    .draw()
                    .map_err(|e| fail("Fig. 4", e))?;
                if col == 0 {
                    chart
                        .draw_series(LineSeries::new(
                            samples.iter().map(|s| (s.t, s.qd[j])),
                            BLACK.stroke_width(2),
                        ))
                        .map_err(|e| fail("Fig. 4", e))?
                        .label("q_d (desired)")
                        .legend(|(x, y)| {
                            PathElement::new(vec![(x, y), (x + 24, y)], BLACK.stroke_width(2))
                        });
                    chart
                        .draw_series(LineSeries::new(
                            samples.iter().map(|s| (s.t, s.q[j])),
                            COLORS[1].stroke_width(2),
                        ))
                        .map_err(|e| fail("Fig. 4", e))?
                        .label("q (arm)")
                        .legend(|(x, y)| {
                            PathElement::new(vec![(x, y), (x + 24, y)], COLORS[1].stroke_width(2))
                        });
                    chart
                        .configure_series_labels()
                        .label_font(("sans-serif", 15))
                        .background_style(WHITE.mix(0.85))
                        .border_style(BLACK)
                        .draw()
                        .map_err(|e| fail("Fig. 4", e))?;
                } else {
                    chart
                        .draw_series(LineSeries::new(
                            samples.iter().map(|s| (s.t, s.tau[j])),
                            COLORS[0].stroke_width(2),
                        ))
                        .map_err(|e| fail("Fig. 4", e))?;
                }
            }
        }
    })
}

/// Fig. 5: the tracking error e1,j against time, one row per joint.
pub fn fig5_errors(stem: &Path, title: &str, samples: &[Sample]) -> Result<()> {
    let t_end = samples.last().map_or(1.0, |s| s.t).max(1e-9);
    render!(stem, TALL, "Fig. 5", |root| {
        let (top, body) = root.split_vertically(40);
        top.titled(title, ("sans-serif", 26))
            .map_err(|e| fail("Fig. 5", e))?;
        let cells = body.split_evenly((3, 1));
        for j in 0..3 {
            let (lo, hi) = range(samples.iter().map(|s| s.e1[j]));
            let mut chart = ChartBuilder::on(&cells[j])
                .margin(10)
                .margin_right(24)
                .x_label_area_size(40)
                .y_label_area_size(90)
                .build_cartesian_2d(0f64..t_end, lo..hi)
                .map_err(|e| fail("Fig. 5", e))?;
            chart
                .configure_mesh()
                .x_desc("t [s]")
                .y_desc(format!("e1,{} [rad]", j + 1))
                .label_style(("sans-serif", 15))
                .axis_desc_style(("sans-serif", 17))
                .y_label_formatter(&|v| {
                    if v.abs() < 1e-12 {
                        "0".into()
                    } else {
                        format!("{v:.2e}")
                    }
                })
                .draw()
                .map_err(|e| fail("Fig. 5", e))?;
            chart
                .draw_series(LineSeries::new(
                    samples.iter().map(|s| (s.t, s.e1[j])),
                    COLORS[j].stroke_width(2),
                ))
                .map_err(|e| fail("Fig. 5", e))?;
        }
    })
}

/// One curve of the held-out figure: a label and the per-plant costs (+∞ = diverged).
pub struct CdfSeries<'a> {
    /// The legend's text.
    pub label: String,
    /// MRSE per (run, plant) pair, +∞ for a diverged one.
    pub values: &'a [f64],
}

/// The empirical distribution of held-out per-plant MRSE, one curve per way of tuning: the
/// fraction of (run, plant) pairs with MRSE ≤ x, x on a log scale. Diverged pairs never count,
/// so a curve that stops below 1 has diverged pairs.
pub fn fig_heldout_cdf(stem: &Path, title: &str, series: &[CdfSeries]) -> Result<()> {
    let (lo, hi) = log_range(series.iter().flat_map(|s| s.values.iter().copied()));
    render!(stem, SIZE, "the held-out figure", |root| {
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 24))
            .margin(16)
            .margin_right(30)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(lo..hi, 0f64..1.02)
            .map_err(|e| fail("the held-out figure", e))?;
        chart
            .configure_mesh()
            .x_desc("MRSE on a held-out plant [rad] (log scale)")
            .y_desc("fraction of (run, plant) pairs <= MRSE")
            .label_style(("sans-serif", 18))
            .axis_desc_style(("sans-serif", 20))
            .x_labels(10)
            .x_label_formatter(&|x| format!("{:.1e}", 10f64.powf(*x)))
            .draw()
            .map_err(|e| fail("the held-out figure", e))?;
        for (i, s) in series.iter().enumerate() {
            let c = COLORS[i % COLORS.len()];
            let mut v: Vec<f64> = s
                .values
                .iter()
                .filter(|x| x.is_finite() && **x > 0.0)
                .map(|x| x.log10())
                .collect();
            v.sort_by(f64::total_cmp);
            let n = s.values.len().max(1) as f64;
            let mut pts = vec![(lo, 0.0)];
            for (k, x) in v.iter().enumerate() {
                pts.push((*x, k as f64 / n));
                pts.push((*x, (k + 1) as f64 / n));
            }
            if let Some(last) = pts.last().copied() {
                pts.push((hi, last.1));
            }
            chart
                .draw_series(LineSeries::new(pts, c.stroke_width(3)))
                .map_err(|e| fail("the held-out figure", e))?
                .label(s.label.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(3))
                });
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .label_font(("sans-serif", 18))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(|e| fail("the held-out figure", e))?;
    })
}

/// One point of the trade-off figure.
pub struct TradeoffPoint {
    /// Its label, drawn beside the marker.
    pub label: String,
    /// MRSE \[rad\].
    pub mrse: f64,
    /// tv_tau [N m/s].
    pub tv_tau: f64,
}

/// MRSE against tv_tau (the chattering index), both on log scales, one labelled marker per
/// point (a sweep's best gains per grid point).
pub fn fig_tradeoff(stem: &Path, title: &str, points: &[TradeoffPoint]) -> Result<()> {
    let what = "the trade-off figure";
    let ok: Vec<&TradeoffPoint> = points
        .iter()
        .filter(|p| p.mrse.is_finite() && p.mrse > 0.0 && p.tv_tau.is_finite() && p.tv_tau > 0.0)
        .collect();
    let (x0, x1) = log_range(ok.iter().map(|p| p.tv_tau));
    let (y0, y1) = log_range(ok.iter().map(|p| p.mrse));
    // Room on the right for the labels.
    let x1 = x1 + 0.25 * (x1 - x0).max(0.1);
    render!(stem, SIZE, what, |root| {
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 24))
            .margin(16)
            .margin_right(30)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| fail(what, e))?;
        chart
            .configure_mesh()
            .x_desc("tv_tau: total variation of the torque per second [N m/s] (log scale)")
            .y_desc("MRSE [rad] (log scale)")
            .label_style(("sans-serif", 18))
            .axis_desc_style(("sans-serif", 20))
            .x_label_formatter(&|x| format!("{:.1e}", 10f64.powf(*x)))
            .y_label_formatter(&|y| format!("{:.1e}", 10f64.powf(*y)))
            .draw()
            .map_err(|e| fail(what, e))?;
        let xy: Vec<(f64, f64)> = ok
            .iter()
            .map(|p| (p.tv_tau.log10(), p.mrse.log10()))
            .collect();
        chart
            .draw_series(LineSeries::new(
                xy.clone(),
                COLORS[0].mix(0.4).stroke_width(2),
            ))
            .map_err(|e| fail(what, e))?;
        chart
            .draw_series(xy.iter().map(|&c| Circle::new(c, 7, COLORS[0].filled())))
            .map_err(|e| fail(what, e))?;
        chart
            .draw_series(ok.iter().zip(&xy).map(|(p, &(x, y))| {
                Text::new(p.label.clone(), (x, y), ("sans-serif", 17).into_font())
            }))
            .map_err(|e| fail(what, e))?;
    })
}

/// A recorded run's torque: per sample t_i = i·dt from 0, τ of every joint.
#[derive(Clone, Debug, Default)]
pub struct TorqueRun {
    /// t_i \[s\].
    pub t: Vec<f64>,
    /// τ(t_i), one value per joint.
    pub tau: Vec<Vec<f64>>,
}

impl TorqueRun {
    /// The paper arm's recorded run.
    pub fn of(samples: &[Sample]) -> TorqueRun {
        TorqueRun {
            t: samples.iter().map(|s| s.t).collect(),
            tau: samples.iter().map(|s| s.tau.to_vec()).collect(),
        }
    }

    /// A URDF robot's recorded run.
    pub fn of_chain(samples: &[crate::sim::chain::ChainSample]) -> TorqueRun {
        TorqueRun {
            t: samples.iter().map(|s| s.t).collect(),
            tau: samples.iter().map(|s| s.tau.clone()).collect(),
        }
    }

    /// Joints.
    pub fn joints(&self) -> usize {
        self.tau.first().map_or(0, Vec::len)
    }

    /// (t_i, τ_j(t_i)) of joint j while t_i ≤ `window`.
    fn points(&self, j: usize, window: f64) -> impl Iterator<Item = (f64, f64)> + '_ {
        self.t
            .iter()
            .zip(&self.tau)
            .take_while(move |(t, _)| **t <= window)
            .map(move |(t, tau)| (*t, tau[j]))
    }
}

/// One controller's recorded run in the torque figure.
pub struct TorqueSeries<'a> {
    /// The legend's text.
    pub label: String,
    /// The run.
    pub run: &'a TorqueRun,
}

/// τ_j(t) against time over [0, `window`], one panel per joint, one line per series (each
/// controller's best tuned gains; the first drawn on top): a smooth law is a line, a
/// chattering one a band.
pub fn fig_torque(stem: &Path, title: &str, series: &[TorqueSeries], window: f64) -> Result<()> {
    let what = "the torque figure";
    let window = window.max(1e-9);
    render!(stem, TALL, what, |root| {
        let (top, body) = root.split_vertically(40);
        top.titled(title, ("sans-serif", 24))
            .map_err(|e| fail(what, e))?;
        let joints = series.first().map_or(0, |s| s.run.joints());
        let cells = body.split_evenly((joints, 1));
        for j in 0..joints {
            let (lo, hi) = range(
                series
                    .iter()
                    .flat_map(|s| s.run.points(j, window).map(|(_, y)| y)),
            );
            let mut chart = ChartBuilder::on(&cells[j])
                .margin(10)
                .margin_right(24)
                .x_label_area_size(40)
                .y_label_area_size(80)
                .build_cartesian_2d(0f64..window, lo..hi)
                .map_err(|e| fail(what, e))?;
            chart
                .configure_mesh()
                .x_desc("t [s]")
                .y_desc(format!("τ{} [N·m]", j + 1))
                .label_style(("sans-serif", 15))
                .axis_desc_style(("sans-serif", 17))
                .draw()
                .map_err(|e| fail(what, e))?;
            // The first series (RISE) last, on top. One pixel wide: plotters joins wide lines
            // with mitres, which spike far out of the panel where a chattering torque turns.
            for (i, s) in series.iter().enumerate().rev() {
                let c = COLORS[i % COLORS.len()];
                chart
                    .draw_series(LineSeries::new(s.run.points(j, window), c.stroke_width(1)))
                    .map_err(|e| fail(what, e))?
                    .label(s.label.clone())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(3))
                    });
            }
            if j == 0 {
                chart
                    .configure_series_labels()
                    .position(SeriesLabelPosition::UpperRight)
                    .label_font(("sans-serif", 15))
                    .background_style(WHITE.mix(0.85))
                    .border_style(BLACK)
                    .draw()
                    .map_err(|e| fail(what, e))?;
            }
        }
    })
}

/// One controller's runs in the MRSE–chattering figure.
pub struct MarkerSeries {
    /// The legend's text.
    pub label: String,
    /// (tv_tau [N m/s], MRSE \[rad\]) per run; non-finite ones (diverged) are left out.
    pub points: Vec<(f64, f64)>,
}

/// MRSE against tv_tau (the chattering index), both on log scales, one marker per run, one
/// marker shape and colour per series (controller).
pub fn fig_mrse_tv(stem: &Path, title: &str, series: &[MarkerSeries]) -> Result<()> {
    let what = "the MRSE-chattering figure";
    let ok = |&(x, y): &(f64, f64)| x.is_finite() && x > 0.0 && y.is_finite() && y > 0.0;
    let all = || {
        series
            .iter()
            .flat_map(|s| s.points.iter().copied().filter(ok))
    };
    let (x0, x1) = log_range(all().map(|p| p.0));
    let (y0, y1) = log_range(all().map(|p| p.1));
    // Room at the top for the legend, above every marker.
    let y1 = y1 + 0.3 * (y1 - y0).max(0.1);
    render!(stem, SIZE, what, |root| {
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 22))
            .margin(16)
            .margin_right(30)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| fail(what, e))?;
        chart
            .configure_mesh()
            .x_desc("tv_tau: total variation of the torque per second [N m/s] (log scale)")
            .y_desc("MRSE on the nominal arm [rad] (log scale)")
            .label_style(("sans-serif", 18))
            .axis_desc_style(("sans-serif", 20))
            .x_label_formatter(&|x| format!("{:.1e}", 10f64.powf(*x)))
            .y_label_formatter(&|y| format!("{:.1e}", 10f64.powf(*y)))
            .draw()
            .map_err(|e| fail(what, e))?;
        for (i, s) in series.iter().enumerate() {
            let c = COLORS[i % COLORS.len()];
            let xy: Vec<(f64, f64)> = s
                .points
                .iter()
                .copied()
                .filter(ok)
                .map(|(x, y)| (x.log10(), y.log10()))
                .collect();
            let style = c.stroke_width(2);
            match i % 4 {
                0 => chart
                    .draw_series(xy.iter().map(|&p| Circle::new(p, 7, c.filled())))
                    .map_err(|e| fail(what, e))?
                    .label(s.label.clone())
                    .legend(move |(x, y)| Circle::new((x + 12, y), 7, c.filled())),
                1 => chart
                    .draw_series(xy.iter().map(|&p| TriangleMarker::new(p, 9, style)))
                    .map_err(|e| fail(what, e))?
                    .label(s.label.clone())
                    .legend(move |(x, y)| TriangleMarker::new((x + 12, y), 9, style)),
                2 => chart
                    .draw_series(xy.iter().map(|&p| Cross::new(p, 7, style)))
                    .map_err(|e| fail(what, e))?
                    .label(s.label.clone())
                    .legend(move |(x, y)| Cross::new((x + 12, y), 7, style)),
                _ => chart
                    .draw_series(
                        xy.iter().map(|&p| {
                            EmptyElement::at(p) + Rectangle::new([(-6, -6), (6, 6)], style)
                        }),
                    )
                    .map_err(|e| fail(what, e))?
                    .label(s.label.clone())
                    .legend(move |(x, y)| Rectangle::new([(x + 6, y - 6), (x + 18, y + 6)], style)),
            };
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font(("sans-serif", 18))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(|e| fail(what, e))?;
    })
}
