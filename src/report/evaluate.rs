//! `evaluate`: the MRSE (or cost, or metrics) of gain sets as CSV.

use super::num;
use crate::model::controller::Gains;
use crate::model::controller::Kind;
use crate::model::cost::Metrics;
use crate::model::uncertainty::Aggregate;

/// The gain columns of the rows, each with a trailing comma: the kind's gains (RISE: ks,
/// beta1, alpha2, and alpha1 (a gain set's own, else the controller's) when some gain set has
/// its own).
struct Rows {
    kind: Kind,
    alpha1: Option<f64>,
}

impl Rows {
    fn new(gains: &[Gains], kind: Kind, alpha1: f64) -> Rows {
        Rows {
            kind,
            alpha1: (kind.is_rise() && gains.iter().any(|g| g.alpha1.is_some())).then_some(alpha1),
        }
    }

    fn header(&self) -> String {
        let mut out = String::new();
        for n in self.kind.gain_names() {
            out.push_str(n);
            out.push(',');
        }
        if self.alpha1.is_some() {
            out.push_str("alpha1,");
        }
        out
    }

    fn row(&self, g: &Gains) -> String {
        let a1 = match self.alpha1 {
            Some(a1) => format!("{},", num(g.alpha1_or(a1))),
            None => String::new(),
        };
        let v: Vec<f64> = match self.kind {
            Kind::Rise => vec![g.ks, g.beta1, g.alpha2],
            k => k.values(g),
        };
        let mut out: String = v.iter().map(|x| format!("{},", num(*x))).collect();
        out.push_str(&a1);
        out
    }
}

/// One row per gain set: its fitness, the MRSE (`what` = "mrse", or "cost" under `[cost]`
/// weights) on the nominal arm or, with an uncertainty set, the `aggregate` over its plants (a
/// column named by the rule). `alpha1` is the controller's, for gain sets without their own.
pub fn csv(
    gains: &[Gains],
    kind: Kind,
    alpha1: f64,
    aggregate: Option<Aggregate>,
    what: &str,
    fitness: &[f64],
) -> String {
    let rows = Rows::new(gains, kind, alpha1);
    let mut out = rows.header();
    match aggregate {
        Some(aggregate) => out.push_str(&format!("{aggregate}_{what}\n")),
        None => out.push_str(&format!("{what}\n")),
    }
    for (g, f) in gains.iter().zip(fitness) {
        out.push_str(&format!("{}{}\n", rows.row(g), num(*f)));
    }
    out
}

/// One row per gain set and plant (column `plant`, 0-based); `each` holds gain set i on plant
/// k at i·plants + k.
pub fn per_plant_csv(
    gains: &[Gains],
    kind: Kind,
    alpha1: f64,
    plants: usize,
    what: &str,
    each: &[f64],
) -> String {
    let rows = Rows::new(gains, kind, alpha1);
    let mut out = rows.header();
    out.push_str(&format!("plant,{what}\n"));
    for (g, costs) in gains.iter().zip(each.chunks_exact(plants)) {
        for (k, c) in costs.iter().enumerate() {
            out.push_str(&format!("{}{k},{}\n", rows.row(g), num(*c)));
        }
    }
    out
}

/// One row per gain set (and plant, with `plants` > 1: column `plant`, 0-based): its cost
/// when `costs` are given, then every metric (`model::cost`); `metrics` holds gain set i on
/// plant k at i·plants + k.
pub fn metrics_csv(
    gains: &[Gains],
    kind: Kind,
    alpha1: f64,
    plants: usize,
    metrics: &[Metrics],
    costs: Option<&[f64]>,
) -> String {
    let rows = Rows::new(gains, kind, alpha1);
    let mut out = rows.header();
    if plants > 1 {
        out.push_str("plant,");
    }
    if costs.is_some() {
        out.push_str("cost,");
    }
    out.push_str(&Metrics::NAMES.join(","));
    out.push('\n');
    for (i, g) in gains.iter().enumerate() {
        for k in 0..plants {
            out.push_str(&rows.row(g));
            if plants > 1 {
                out.push_str(&format!("{k},"));
            }
            if let Some(c) = costs {
                out.push_str(&format!("{},", num(c[i * plants + k])));
            }
            let v = metrics[i * plants + k].values().map(num);
            out.push_str(&v.join(","));
            out.push('\n');
        }
    }
    out
}

/// The metrics of one run on one line, with their units.
pub fn metrics_line(m: &Metrics) -> String {
    format!(
        "mrse = {} rad, rms_tau = {} N m, peak_tau = {} N m, tv_tau = {} N m/s, max_e = {} rad",
        num(m.mrse),
        num(m.rms_tau),
        num(m.peak_tau),
        num(m.tv_tau),
        num(m.max_e)
    )
}

/// Per-joint gain sets (rows of `names.len()` values, `names` their header, e.g. `ks_1`, ...)
/// with one column of fitness named `what`; with `plants` > 1 per plant (gain-major `fitness`,
/// a column `plant` before it).
pub fn rows_csv(
    names: &[String],
    rows: &[f64],
    plants: usize,
    what: &str,
    fitness: &[f64],
) -> String {
    let mut out = names.join(",");
    if plants > 1 {
        out.push_str(",plant");
    }
    out.push_str(&format!(",{what}\n"));
    for (r, f) in rows
        .chunks_exact(names.len())
        .zip(fitness.chunks_exact(plants))
    {
        let v: Vec<String> = r.iter().map(|x| num(*x)).collect();
        for (k, f) in f.iter().enumerate() {
            out.push_str(&v.join(","));
            if plants > 1 {
                out.push_str(&format!(",{k}"));
            }
            out.push_str(&format!(",{}\n", num(*f)));
        }
    }
    out
}

/// [`rows_csv`] with every metric (and the `[cost]`'s weighted sum when `costs` is given),
/// per plant when `plants` > 1.
pub fn rows_metrics_csv(
    names: &[String],
    rows: &[f64],
    plants: usize,
    metrics: &[Metrics],
    costs: Option<&[f64]>,
) -> String {
    let mut out = names.join(",");
    out.push(',');
    if plants > 1 {
        out.push_str("plant,");
    }
    if costs.is_some() {
        out.push_str("cost,");
    }
    out.push_str(&Metrics::NAMES.join(","));
    out.push('\n');
    for (i, r) in rows.chunks_exact(names.len()).enumerate() {
        let v: Vec<String> = r.iter().map(|x| num(*x)).collect();
        for k in 0..plants {
            out.push_str(&v.join(","));
            out.push(',');
            if plants > 1 {
                out.push_str(&format!("{k},"));
            }
            if let Some(c) = costs {
                out.push_str(&format!("{},", num(c[i * plants + k])));
            }
            let m: Vec<String> = metrics[i * plants + k].values().map(num).to_vec();
            out.push_str(&m.join(","));
            out.push('\n');
        }
    }
    out
}
