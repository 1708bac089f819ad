//! The CPU's f32 path: the shader's closed loop (`shaders/closed_loop.wgsl` and
//! `shaders/arm.wgsl`) written again in Rust, on 16 lanes of AVX-512 (8 of AVX2; chosen at run
//! time, as the f64 path is).
//!
//! It is the deviation form of the shader, not `crate::sim` in f32: e1, ė1 and μ are carried as
//! deviations from the reference, whose tables (`crate::sim::tables`) the host computes in
//! f64 and rounds to f32 exactly as the GPU backend uploads them; the same packed records,
//! the same Kahan sums, the same f32 `sin_cos`. Function names and order follow the shader,
//! so the two read side by side:
//! - `lanes.rs`: the lane types ([`lanes::Lane`]) and the prelude's `sin_cos`;
//! - `kernel.rs`: closed_loop.wgsl (the paper's closed loop);
//! - `arm.rs`: arm.wgsl (limits, anti-windup, sampling, noise, the other laws, the metrics).
//!
//! This module runs one chunk of gain sets on one plant over one window of steps;
//! `crate::eval::cpu` spreads chunks over threads and plants, as it does for f64.

mod arm;
mod kernel;
pub mod lanes;

use crate::isa::multiversion;
use crate::model::controller::{AntiWindup, Gains};
use crate::model::cost::Metrics;
use crate::sim::batch::{Ensemble, Precision};
use crate::sim::tables::{self, RECORD, TAU_NOM_BUDGET, TAU_NOM_RECORD};
use arm::{arm_advance, arm_results, arm_start, ArmLoop, Features};
use kernel::{
    advance, fitness, node_at, rise_law, start_loop, step_reference, tau_nom_at, GainLanes, Inputs,
    Params, PlantParams,
};
use lanes::{Lane, L1};
#[cfg(target_arch = "x86_64")]
use lanes::{L16, L8};

/// Reals of one closed loop's state between windows: the real-arm kernel's 9 vec4.
pub const STATE_REALS: usize = 36;

/// One closed loop's state between windows of steps (the shader's `state` record).
pub type LoopState = [f32; STATE_REALS];

/// Gain sets per lane vector on this machine: 16 with AVX-512, 8 with AVX2, else 1.
pub fn lanes() -> usize {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            return 16;
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            return 8;
        }
    }
    1
}

/// What every chunk of an ensemble shares: the parameters and plants as f32, the real arm's
/// features (None: the paper's kernel), the noise tables and how the horizon is windowed.
pub struct Setup {
    params: Params,
    plants: Vec<PlantParams>,
    features: Option<Features>,
    /// Per plant, per controller sample: (n_q, 0, n_q̇, 0).
    noise: Vec<Vec<[f32; 8]>>,
    /// α1 of gain sets that do not tune it.
    alpha1: f64,
    /// N, and the steps one window of tables covers.
    steps: u64,
    window: u64,
}

/// The reference and τ_nom tables over steps step0..=step0 + len, in f32.
pub struct Window {
    /// The first step the tables cover.
    pub step0: u64,
    /// Steps the tables cover (records len + 1 of them).
    pub len: u64,
    table: Vec<f32>,
    /// Every plant's records, plant after plant.
    tau_nom: Vec<f32>,
}

impl Setup {
    /// For `ensemble`: the paper's kernel where its closed loop is the paper's, else the real
    /// arm's (which also gives the metrics). `with_metrics` forces the real arm's.
    pub fn new(ensemble: &Ensemble, with_metrics: bool) -> Setup {
        let cl = ensemble.first();
        let p = tables::params(ensemble, Precision::F32);
        let params = Params {
            h: p.dt_bound_inv_n[0] as f32,
            bound: p.dt_bound_inv_n[1] as f32,
            inv_n: p.dt_bound_inv_n[2] as f32,
            sixth: [p.sixth[0] as f32, p.sixth[1] as f32],
        };
        let plants = tables::plant_params(ensemble)
            .iter()
            .map(PlantParams::from_record)
            .collect();
        let features = (with_metrics || !cl.is_paper_loop()).then(|| {
            let a = tables::arm_params(ensemble);
            let c = &cl.controller;
            Features {
                kind: c.kind.shader_index(),
                limited: c.torque_limit.is_some(),
                anti_windup: c.anti_windup == AntiWindup::Conditional,
                sampled: c.sample_period.is_some(),
                noisy: cl.noise.is_some(),
                limit_ts: a.limit_ts.map(|x| x as f32),
                cost: a.cost.map(|x| x as f32),
                sample_steps: cl.sample_steps().unwrap_or(1) as usize,
            }
        });
        let samples = tables::noise_samples(ensemble) as usize;
        let flat: Vec<f32> = tables::noise_table(ensemble)
            .iter()
            .map(|&x| x as f32)
            .collect();
        let noise = (0..ensemble.plants())
            .map(|m| {
                (0..samples)
                    .map(|k| {
                        let i = 8 * (m * samples + k);
                        std::array::from_fn(|j| flat[i + j])
                    })
                    .collect()
            })
            .collect();
        // The GPU's window: every plant's τ_nom records over the same steps, within a budget.
        let window = tables::window_steps(ensemble, Precision::F32, TAU_NOM_BUDGET, None).max(1);
        Setup {
            params,
            plants,
            features,
            noise,
            alpha1: cl.controller.alpha1,
            steps: cl.steps(),
            window,
        }
    }

    /// Windows of at most `steps` steps (at least 1).
    pub fn limit_window(&mut self, steps: u64) {
        self.window = self.window.min(steps.max(1));
    }

    /// Whether this runs the real arm's kernel (and so has the metrics).
    pub fn has_metrics(&self) -> bool {
        self.features.is_some()
    }

    /// The windows of the horizon: (first step, steps).
    pub fn windows(&self) -> impl Iterator<Item = (u64, u64)> + '_ {
        (0..self.steps)
            .step_by(self.window as usize)
            .map(|s| (s, self.window.min(self.steps - s)))
    }

    /// The tables of the window from step0, for every plant of `ensemble`.
    pub fn window(&self, ensemble: &Ensemble, step0: u64) -> Window {
        let (table, tau_nom) = tables::records(ensemble, step0, self.window);
        Window {
            step0,
            len: self.window,
            table: table.iter().map(|&x| x as f32).collect(),
            tau_nom: tau_nom.iter().map(|&x| x as f32).collect(),
        }
    }

    /// The gain sets as f32 lanes (ks, β1, α2, α1), the last repeated past the end.
    fn gain_lanes<L: Lane>(&self, gains: &[Gains], block: usize) -> GainLanes<L> {
        let g = |l: usize| &gains[(block * L::WIDTH + l).min(gains.len() - 1)];
        let lane = |f: &dyn Fn(&Gains) -> f64| L::from_fn(|l| f(g(l)) as f32);
        GainLanes {
            ks: lane(&|g| g.ks),
            beta1: lane(&|g| g.beta1),
            alpha2: lane(&|g| g.alpha2),
            alpha1: lane(&|g| g.alpha1_or(self.alpha1)),
        }
    }
}

/// Where a chunk's results go: per gain set the fitness and, from the real arm's kernel, the
/// metrics; the state when the horizon goes on in another window.
pub struct ChunkOut<'a> {
    /// One fitness per gain set (+∞: diverged).
    pub fitness: Option<&'a mut [f64]>,
    /// One set of metrics per gain set (the real arm's kernel only).
    pub metrics: Option<&'a mut [Metrics]>,
    /// One state per gain set; empty when the horizon is one window.
    pub state: &'a mut [LoopState],
}

/// Runs gain sets `gains` (any number) of plant `m` over window `w`: from t = 0 when the
/// window starts at step 0, else from `out.state`; results at the horizon's end, else the
/// state.
pub fn run_chunk(setup: &Setup, w: &Window, m: usize, gains: &[Gains], out: ChunkOut) {
    // lanes() is a width this CPU has, so this runs.
    run_chunk_lanes(lanes(), setup, w, m, gains, out);
}

// The same code compiled for wider registers, each with the one feature its lane type needs
// (Rust never contracts a·b + c into an FMA, and the shader has none).
multiversion! {
    /// [`run_chunk`] on lanes of `width` loops: 16 (AVX-512), 8 (AVX2) or 1; false where this CPU
    /// lacks the width's features. The widths give the same bits (a test checks).
    pub fn run_chunk_lanes[](
        width: usize,
        setup: &Setup,
        w: &Window,
        m: usize,
        gains: &[Gains],
        out: ChunkOut,
    ) -> bool;
    avx512: "avx512f" if (width == 16) && ["avx512f"] => {
        run_chunk_body::<L16>(setup, w, m, gains, out);
        true
    }
    avx2: "avx2" if (width == 8) && ["avx2"] => {
        run_chunk_body::<L8>(setup, w, m, gains, out);
        true
    }
    #[inline(always)]
    _ => {
        if width == 1 {
            run_chunk_body::<L1>(setup, w, m, gains, out);
            return true;
        }
        false
    }
}

#[inline(always)]
fn run_chunk_body<L: Lane>(
    setup: &Setup,
    w: &Window,
    m: usize,
    gains: &[Gains],
    mut out: ChunkOut,
) {
    let n = gains.len();
    if n == 0 {
        return;
    }
    // The window's records: w.len + 1 per plant, as `tables::records` makes them.
    let records = (w.len + 1) as usize * TAU_NOM_RECORD * 4;
    debug_assert_eq!(w.table.len(), (w.len + 1) as usize * RECORD * 4);
    let t = Inputs {
        params: setup.params,
        plant: setup.plants[m],
        table: &w.table,
        tau_nom: &w.tau_nom[m * records..(m + 1) * records],
    };
    let noise = setup.noise.get(m).map_or(&[][..], |v| &v[..]);
    let step0 = w.step0;
    let steps = w.len.min(setup.steps - step0);
    let last = step0 + steps == setup.steps;
    let width = L::WIDTH;
    for b in 0..n.div_ceil(width) {
        let g = setup.gain_lanes::<L>(gains, b);
        let lanes = (n - b * width).min(width);
        let here = b * width..b * width + lanes;
        let mut a = if step0 == 0 {
            match &setup.features {
                Some(f) => arm_start(f, &t.plant, &g, noise, node_at(&t, 0).qd_dot),
                None => ArmLoop::around(start_loop(&t.plant, &g)),
            }
        } else {
            ArmLoop::load(&out.state[here.clone()])
        };
        let law = rise_law(&g, &a.s);
        // The kernel is chosen once per lane vector, not per step.
        let run = Steps {
            t: &t,
            law: &law,
            gains: &g,
            noise,
            step0: step0 as usize,
            steps: steps as usize,
        };
        match &setup.features {
            None => run.run(&mut a, None),
            Some(f) => run.run(&mut a, Some(f)),
        }
        if !last {
            a.store(&mut out.state[here]);
            continue;
        }
        let (cost, values) = match &setup.features {
            Some(f) => {
                let (c, v) = arm_results(f, &setup.params, &a);
                (c, Some(v))
            }
            None => (fitness(&setup.params, &a.s), None),
        };
        for (l, i) in here.enumerate() {
            if let Some(fit) = out.fitness.as_deref_mut() {
                fit[i] = host_value(cost.get(l));
            }
            if let (Some(ms), Some(v)) = (out.metrics.as_deref_mut(), values) {
                let m = Metrics::from_values(v.map(|x| host_value(x.get(l))));
                ms[i] = if m.finite() { m } else { Metrics::DIVERGED };
            }
        }
    }
}

/// A lane vector's steps through one window, by the paper's kernel or the real arm's.
struct Steps<'a, L: Lane> {
    t: &'a Inputs<'a>,
    law: &'a kernel::RiseLaw<L>,
    gains: &'a GainLanes<L>,
    noise: &'a [[f32; 8]],
    /// The window's first global step, and its steps.
    step0: usize,
    steps: usize,
}

impl<L: Lane> Steps<'_, L> {
    /// The window's steps from record 0, `advance` or (with `arm`) `arm_advance`, until every
    /// lane has left the bound. (No closure: one would be compiled without the caller's
    /// target features.)
    #[inline(always)]
    fn run(&self, a: &mut ArmLoop<L>, arm: Option<&Features>) {
        let t = self.t;
        let mut node = node_at(t, 0);
        let mut tau_nom0 = tau_nom_at(t, 0);
        let half = L::splat(kernel::HALF);
        for k in 0..self.steps {
            if !L::any(a.s.alive.gt(half)) {
                break;
            }
            let r = step_reference(t, k, &node);
            node = r.node1;
            match arm {
                None => a.s = advance(t, self.law, &a.s, &r),
                Some(f) => {
                    let i = self.step0 + k;
                    *a = arm_advance(f, t, self.noise, self.law, self.gains, a, &r, tau_nom0, i);
                }
            }
            tau_nom0 = r.tau_nom1;
        }
    }
}

/// A kernel's result on the host: −1 (or anything not a finite number ≥ 0) marks a diverged
/// run, +∞; as the GPU's read-back does.
fn host_value(v: f32) -> f64 {
    let v = f64::from(v);
    if v >= 0.0 && v.is_finite() {
        v
    } else {
        f64::INFINITY
    }
}

impl<L: Lane> ArmLoop<L> {
    /// The 36 lane vectors, in the order of arm.wgsl's `state` record.
    fn fields(&self) -> [L; STATE_REALS] {
        let s = &self.s;
        let j = |v: &kernel::J3<L>| [v.x, v.y, v.z];
        let mut f = [L::splat(0.0); STATE_REALS];
        let groups: [([L; 3], L); 9] = [
            (j(&s.e1.x), s.sum),
            (j(&s.e1_dot.x), s.comp),
            (j(&s.mu.x), s.alive),
            (j(&s.e2_0), self.sq),
            (j(&s.e1.c), self.peak),
            (j(&s.e1_dot.c), self.sq_c),
            (j(&s.mu.c), self.tv_c),
            (j(&self.held), self.tv),
            (j(&self.tau_prev), self.max_e),
        ];
        for (k, (v, w)) in groups.into_iter().enumerate() {
            f[4 * k..4 * k + 3].copy_from_slice(&v);
            f[4 * k + 3] = w;
        }
        f
    }

    fn from_fields(f: &[L; STATE_REALS]) -> ArmLoop<L> {
        let j = |k: usize| kernel::J3 {
            x: f[4 * k],
            y: f[4 * k + 1],
            z: f[4 * k + 2],
        };
        let w = |k: usize| f[4 * k + 3];
        ArmLoop {
            s: kernel::Loop {
                e1: kernel::Acc { x: j(0), c: j(4) },
                e1_dot: kernel::Acc { x: j(1), c: j(5) },
                mu: kernel::Acc { x: j(2), c: j(6) },
                sum: w(0),
                comp: w(1),
                alive: w(2),
                e2_0: j(3),
            },
            held: j(7),
            tau_prev: j(8),
            sq: w(3),
            sq_c: w(5),
            peak: w(4),
            tv: w(7),
            tv_c: w(6),
            max_e: w(8),
        }
    }

    /// The first `states.len()` lanes, one state each.
    fn store(&self, states: &mut [LoopState]) {
        let f = self.fields();
        for (l, st) in states.iter_mut().enumerate() {
            for (v, x) in st.iter_mut().zip(&f) {
                *v = x.get(l);
            }
        }
    }

    /// Lanes from `states`, the last repeated past its end.
    fn load(states: &[LoopState]) -> ArmLoop<L> {
        let f: [L; STATE_REALS] =
            std::array::from_fn(|v| L::from_fn(|l| states[l.min(states.len() - 1)][v]));
        ArmLoop::from_fields(&f)
    }
}
