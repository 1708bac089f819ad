//! The paper's figures (plotters), each as SVG and PNG, written whole through a temporary
//! file: Fig. 3 (best cost per iteration, or a study's median with its 10–90 % band), Fig. 4
//! (q and q_d per joint, and τ per joint) and Fig. 5 (e1 per joint).

use std::path::Path;

use plotters::prelude::*;

use crate::error::{Error, Result};
use crate::sim::Sample;

mod chart;

// `render!` calls `tmp_and_final`, `finish` and `fail` where it is used.
use chart::{chart, fail, finish, legend, log_points, log_range, pow10, range, render};
use chart::{tmp_and_final, Axes, FIGURE, PANEL};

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
    let what = "Fig. 3";
    let axes = Axes {
        y_labels: Some(10),
        y_format: Some(&|y| format!("{:.2e}", 10f64.powf(*y))),
        ..Axes::figure(
            title,
            26,
            90,
            "iteration k",
            "best cost E(k), MRSE [rad] (log scale)",
        )
    };
    render!(stem, SIZE, what, |root| {
        let mut chart = chart(&root, &axes, (1f64..iters as f64, lo..hi), what)?;
        for (i, s) in series.iter().enumerate() {
            let c = COLORS[i % COLORS.len()];
            if let Some((lower, upper)) = s.band {
                let mut poly: Vec<(f64, f64)> = log_points(upper).collect();
                poly.extend(log_points(lower).rev());
                chart
                    .draw_series(std::iter::once(Polygon::new(poly, c.mix(0.2).filled())))
                    .map_err(|e| fail(what, e))?
                    .label(format!("{} 10–90 %", s.label))
                    .legend(move |(x, y)| {
                        Rectangle::new([(x, y - 6), (x + 24, y + 6)], c.mix(0.2).filled())
                    });
            }
            chart
                .draw_series(LineSeries::new(log_points(s.values), c.stroke_width(3)))
                .map_err(|e| fail(what, e))?
                .label(s.label)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(3))
                });
        }
        legend(&mut chart, &FIGURE, None, what)?;
    })
}

/// Fig. 4: q_j and q_d,j against time (left column), τ_j (right column), one row per joint.
pub fn fig4_tracking(stem: &Path, title: &str, samples: &[Sample]) -> Result<()> {
    let t_end = samples.last().map_or(1.0, |s| s.t).max(1e-9);
    let what = "Fig. 4";
    render!(stem, TALL, what, |root| {
        let (top, body) = root.split_vertically(40);
        top.titled(title, ("sans-serif", 26))
            .map_err(|e| fail(what, e))?;
        let cells = body.split_evenly((3, 2));
        for j in 0..3 {
            for col in 0..2 {
                let area = &cells[2 * j + col];
                let (lo, hi) = if col == 0 {
                    range(samples.iter().flat_map(|s| [s.q[j], s.qd[j]]))
                } else {
                    range(samples.iter().map(|s| s.tau[j]))
                };
                let ydesc = if col == 0 {
                    format!("q{} [rad]", j + 1)
                } else {
                    format!("τ{} [N·m]", j + 1)
                };
                let axes = Axes::panel(70, ydesc);
                let mut chart = chart(area, &axes, (0f64..t_end, lo..hi), what)?;
                if col == 0 {
                    chart
                        .draw_series(LineSeries::new(
                            samples.iter().map(|s| (s.t, s.qd[j])),
                            BLACK.stroke_width(2),
                        ))
                        .map_err(|e| fail(what, e))?
                        .label("q_d (desired)")
                        .legend(|(x, y)| {
                            PathElement::new(vec![(x, y), (x + 24, y)], BLACK.stroke_width(2))
                        });
                    chart
                        .draw_series(LineSeries::new(
                            samples.iter().map(|s| (s.t, s.q[j])),
                            COLORS[1].stroke_width(2),
                        ))
                        .map_err(|e| fail(what, e))?
                        .label("q (arm)")
                        .legend(|(x, y)| {
                            PathElement::new(vec![(x, y), (x + 24, y)], COLORS[1].stroke_width(2))
                        });
                    legend(&mut chart, &PANEL, None, what)?;
                } else {
                    chart
                        .draw_series(LineSeries::new(
                            samples.iter().map(|s| (s.t, s.tau[j])),
                            COLORS[0].stroke_width(2),
                        ))
                        .map_err(|e| fail(what, e))?;
                }
            }
        }
    })
}

/// Fig. 5: the tracking error e1,j against time, one row per joint.
pub fn fig5_errors(stem: &Path, title: &str, samples: &[Sample]) -> Result<()> {
    let t_end = samples.last().map_or(1.0, |s| s.t).max(1e-9);
    let what = "Fig. 5";
    let format = |v: &f64| {
        if v.abs() < 1e-12 {
            "0".into()
        } else {
            format!("{v:.2e}")
        }
    };
    render!(stem, TALL, what, |root| {
        let (top, body) = root.split_vertically(40);
        top.titled(title, ("sans-serif", 26))
            .map_err(|e| fail(what, e))?;
        let cells = body.split_evenly((3, 1));
        for j in 0..3 {
            let (lo, hi) = range(samples.iter().map(|s| s.e1[j]));
            let axes = Axes {
                y_format: Some(&format),
                ..Axes::panel(90, format!("e1,{} [rad]", j + 1))
            };
            let mut chart = chart(&cells[j], &axes, (0f64..t_end, lo..hi), what)?;
            chart
                .draw_series(LineSeries::new(
                    samples.iter().map(|s| (s.t, s.e1[j])),
                    COLORS[j].stroke_width(2),
                ))
                .map_err(|e| fail(what, e))?;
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
    let what = "the held-out figure";
    let (lo, hi) = log_range(series.iter().flat_map(|s| s.values.iter().copied()));
    let axes = Axes {
        x_labels: Some(10),
        x_format: Some(&|x| format!("{:.1e}", 10f64.powf(*x))),
        ..Axes::figure(
            title,
            24,
            70,
            "MRSE on a held-out plant [rad] (log scale)",
            "fraction of (run, plant) pairs <= MRSE",
        )
    };
    render!(stem, SIZE, what, |root| {
        let mut chart = chart(&root, &axes, (lo..hi, 0f64..1.02), what)?;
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
                .map_err(|e| fail(what, e))?
                .label(s.label.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(3))
                });
        }
        legend(
            &mut chart,
            &FIGURE,
            Some(SeriesLabelPosition::LowerRight),
            what,
        )?;
    })
}

/// The x axis of the figures of MRSE against tv_tau.
const TV_TAU: &str = "tv_tau: total variation of the torque per second [N m/s] (log scale)";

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
    let axes = Axes {
        x_format: Some(&pow10),
        y_format: Some(&pow10),
        ..Axes::figure(title, 24, 80, TV_TAU, "MRSE [rad] (log scale)")
    };
    render!(stem, SIZE, what, |root| {
        let mut chart = chart(&root, &axes, (x0..x1, y0..y1), what)?;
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
    /// A recorded run.
    pub fn of(samples: &[crate::sim::chain::ChainSample]) -> TorqueRun {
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
            let axes = Axes::panel(80, format!("τ{} [N·m]", j + 1));
            let mut chart = chart(&cells[j], &axes, (0f64..window, lo..hi), what)?;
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
                legend(
                    &mut chart,
                    &PANEL,
                    Some(SeriesLabelPosition::UpperRight),
                    what,
                )?;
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
    let axes = Axes {
        x_format: Some(&pow10),
        y_format: Some(&pow10),
        ..Axes::figure(
            title,
            22,
            80,
            TV_TAU,
            "MRSE on the nominal arm [rad] (log scale)",
        )
    };
    render!(stem, SIZE, what, |root| {
        let mut chart = chart(&root, &axes, (x0..x1, y0..y1), what)?;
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
        legend(
            &mut chart,
            &FIGURE,
            Some(SeriesLabelPosition::UpperRight),
            what,
        )?;
    })
}
