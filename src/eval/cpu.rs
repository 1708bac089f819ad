//! The CPU backend: the f64 reference simulator, or the shader's f32 deviation form
//! ([`crate::sim_f32`]), batched over groups of particles and over threads.

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::eval::{Ensemble, Evaluator, Precision};
use crate::model::controller::Gains;
use crate::model::cost::Metrics;
use crate::model::real::LANES;
use crate::sim::batch::gain_major;
use crate::sim::{simulate_group_into, ClosedLoop, Outputs, GROUP};
use crate::sim_f32::{self, ChunkOut, LoopState, Setup, Window};

/// The CPU backend: in f64 (the reference) [`crate::sim::simulate_group`] on groups of up to
/// [`GROUP`] gain sets; in f32 the shader's arithmetic ([`crate::sim_f32`]) on groups of up to
/// [`F32_GROUP`]. Either is spread over a thread pool of its own, and its results are the same
/// bits whatever the thread count.
pub struct CpuEvaluator {
    ensemble: Ensemble,
    pool: rayon::ThreadPool,
    /// The f32 path's setup, and its tables when one window covers the horizon.
    f32: Option<F32Path>,
    /// A cap on the f32 path's window of tables (tests).
    max_table_steps: Option<u64>,
}

/// Gain sets per group of the f32 path: four vectors of 16 lanes.
pub const F32_GROUP: usize = 64;

struct F32Path {
    setup: Setup,
    cached: Option<Window>,
    /// The real-arm kernel on the same plants, for the metrics of a paper closed loop.
    metrics: Option<Box<F32Path>>,
}

impl F32Path {
    fn new(ensemble: &Ensemble, with_metrics: bool, max_table_steps: Option<u64>) -> F32Path {
        let mut setup = Setup::new(ensemble, with_metrics);
        if let Some(n) = max_table_steps {
            setup.limit_window(n);
        }
        let cached = (setup.windows().count() == 1).then(|| setup.window(ensemble, 0));
        F32Path {
            setup,
            cached,
            metrics: None,
        }
    }
}

impl CpuEvaluator {
    /// The nominal plant in f64; `threads = None` uses every hardware thread the OS reports.
    pub fn new(closed_loop: ClosedLoop, threads: Option<usize>) -> Result<Self> {
        CpuEvaluator::with_ensemble(Ensemble::nominal(closed_loop), threads)
    }

    /// Every gain set on every plant of `ensemble`, in f64.
    pub fn with_ensemble(ensemble: Ensemble, threads: Option<usize>) -> Result<Self> {
        CpuEvaluator::with_precision(ensemble, threads, Precision::F64)
    }

    /// The same in `precision`: f64, the reference, or f32, the shader's deviation form.
    pub fn with_precision(
        ensemble: Ensemble,
        threads: Option<usize>,
        precision: Precision,
    ) -> Result<Self> {
        let n = thread_count(threads)?;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .map_err(|e| Error::config(format!("cannot start {n} threads: {e}")))?;
        let f32 = (precision == Precision::F32).then(|| F32Path::new(&ensemble, false, None));
        Ok(CpuEvaluator {
            ensemble,
            pool,
            f32,
            max_table_steps: None,
        })
    }
}

impl CpuEvaluator {
    /// The f32 path with tables of at most `steps` steps, so that a horizon runs in several
    /// windows with the state kept in between (as long horizons do; tests use it). No effect
    /// in f64.
    pub fn with_max_table_steps(mut self, steps: u64) -> Self {
        self.max_table_steps = Some(steps);
        if self.f32.is_some() {
            self.f32 = Some(F32Path::new(&self.ensemble, false, self.max_table_steps));
        }
        self
    }
}

impl Evaluator for CpuEvaluator {
    fn describe(&self) -> String {
        let lanes = match self.f32 {
            Some(_) => format!(", {} lanes", sim_f32::lanes()),
            None => String::new(),
        };
        format!(
            "cpu ({}{lanes}, {} threads)",
            self.precision(),
            self.pool.current_num_threads()
        )
    }
    fn backend(&self) -> &'static str {
        "cpu"
    }
    fn device(&self) -> String {
        format!(
            "{} ({} threads)",
            cpu_name(),
            self.pool.current_num_threads()
        )
    }
    fn precision(&self) -> &'static str {
        match self.f32 {
            Some(_) => "f32",
            None => "f64",
        }
    }
    fn ensemble(&self) -> Option<&Ensemble> {
        Some(&self.ensemble)
    }
    fn f64_reference(&self, threads: Option<usize>) -> Result<Option<Box<dyn Evaluator>>> {
        match self.f32 {
            Some(_) => Ok(Some(Box::new(CpuEvaluator::with_ensemble(
                self.ensemble.clone(),
                threads,
            )?))),
            None => Ok(None),
        }
    }
    fn evaluate_each(&mut self, gains: &[Gains]) -> Result<Vec<f64>> {
        if let Some(path) = &self.f32 {
            let (fitness, _) = self.each_f32(path, gains, false);
            return Ok(fitness);
        }
        Ok(self.each(gains, 0.0, |f| Outputs {
            fitness: Some(f),
            metrics: None,
        }))
    }
    fn evaluate_metrics(&mut self, gains: &[Gains]) -> Result<Vec<Metrics>> {
        if let Some(path) = &mut self.f32 {
            if !path.setup.has_metrics() && path.metrics.is_none() {
                let twin = F32Path::new(&self.ensemble, true, self.max_table_steps);
                path.metrics = Some(Box::new(twin));
            }
        }
        if let Some(path) = &self.f32 {
            let path = path.metrics.as_deref().unwrap_or(path);
            let (_, metrics) = self.each_f32(path, gains, true);
            return Ok(metrics);
        }
        Ok(self.each(gains, Metrics::DIVERGED, |m| Outputs {
            fitness: None,
            metrics: Some(m),
        }))
    }
}

/// Gain sets per chunk: small enough that every thread gets one, a multiple of the lane
/// width, at most `group`.
fn chunk_size(p: usize, m: usize, threads: usize, lanes: usize, group: usize) -> usize {
    p.div_ceil(threads.div_ceil(m))
        .next_multiple_of(lanes)
        .clamp(lanes, group)
}

impl CpuEvaluator {
    /// One result per gain set and plant, gain-major: each plant's gain sets in groups of up
    /// to GROUP, small enough that every thread gets one, integrated plant-major.
    fn each<T: Copy + Send + Sync>(
        &self,
        gains: &[Gains],
        fill: T,
        outputs: impl Fn(&mut [T]) -> Outputs + Sync,
    ) -> Vec<T> {
        let (p, m) = (gains.len(), self.ensemble.plants());
        if p == 0 {
            return Vec::new();
        }
        let threads = self.pool.current_num_threads();
        let chunk = chunk_size(p, m, threads, LANES, GROUP);
        let loops = &self.ensemble.loops;
        let run = |plant: usize, at: usize, o: &mut [T]| {
            let g = &gains[at..at + o.len()];
            simulate_group_into(&loops[plant], g, outputs(o), None);
            Ok(())
        };
        plant_major(&self.pool, p, m, chunk, fill, run).unwrap_or_default()
    }

    /// The f32 path: the fitness (and with `metrics` the metrics) of every gain set on every
    /// plant, gain-major. The same chunks over the same threads as [`CpuEvaluator::each`];
    /// a horizon longer than one window of tables goes window by window, the state of every
    /// closed loop kept in between.
    fn each_f32(&self, path: &F32Path, gains: &[Gains], metrics: bool) -> (Vec<f64>, Vec<Metrics>) {
        let (p, m) = (gains.len(), self.ensemble.plants());
        if p == 0 {
            return (Vec::new(), Vec::new());
        }
        let mut fitness = vec![f64::INFINITY; p * m];
        let mut met = vec![Metrics::DIVERGED; if metrics { p * m } else { 0 }];
        let threads = self.pool.current_num_threads();
        let chunk = chunk_size(p, m, threads, sim_f32::lanes(), F32_GROUP);
        let setup = &path.setup;
        // The state between windows, when there is more than one.
        let mut state: Vec<LoopState> = match setup.windows().nth(1) {
            Some(_) => vec![[0.0; sim_f32::STATE_REALS]; p * m],
            None => Vec::new(),
        };
        for (step0, _) in setup.windows() {
            let fresh;
            let w = match &path.cached {
                Some(w) if w.step0 == step0 => w,
                _ => {
                    fresh = setup.window(&self.ensemble, step0);
                    &fresh
                }
            };
            // One work item per plant and chunk of its gain sets.
            let per_plant = p.div_ceil(chunk);
            let items: Vec<_> = pieces(&mut fitness, p, chunk, m)
                .into_iter()
                .zip(pieces(&mut met, p, chunk, m))
                .zip(pieces(&mut state, p, chunk, m))
                .enumerate()
                .collect();
            self.pool.install(|| {
                items.into_par_iter().for_each(|(i, ((f, ms), st))| {
                    let (k, c) = (i / per_plant, i % per_plant);
                    let g = &gains[c * chunk..(c * chunk + chunk).min(p)];
                    let out = ChunkOut {
                        fitness: Some(f),
                        metrics: metrics.then_some(ms),
                        state: st,
                    };
                    sim_f32::run_chunk(setup, w, k, g, out);
                });
            });
        }
        if m == 1 {
            return (fitness, met);
        }
        let met = if metrics { gain_major(&met, p, m) } else { met };
        (gain_major(&fitness, p, m), met)
    }
}

/// The CPU backends' thread driver: every plant's `p` gain sets in chunks of `chunk`, one
/// work item per (plant, chunk) over `pool`; `run(plant, first gain set, outputs)` integrates
/// one chunk (the kernel: the paper arm's loop, a chain's). The results gain-major (entry
/// g·M + m), `fill` where nothing was written.
pub(crate) fn plant_major<T: Copy + Send + Sync>(
    pool: &rayon::ThreadPool,
    p: usize,
    m: usize,
    chunk: usize,
    fill: T,
    run: impl Fn(usize, usize, &mut [T]) -> Result<()> + Sync,
) -> Result<Vec<T>> {
    let mut by_plant = vec![fill; p * m];
    if p == 0 {
        return Ok(by_plant);
    }
    let items: Vec<(usize, usize, &mut [T])> = by_plant
        .chunks_mut(p)
        .enumerate()
        .flat_map(|(plant, o)| {
            o.chunks_mut(chunk)
                .enumerate()
                .map(move |(k, o)| (plant, k * chunk, o))
        })
        .collect();
    pool.install(|| {
        items
            .into_par_iter()
            .try_for_each(|(plant, at, o)| run(plant, at, o))
    })?;
    if m == 1 {
        return Ok(by_plant);
    }
    Ok(gain_major(&by_plant, p, m))
}

/// Per plant (`m` blocks of `p` entries), chunks of `chunk` entries of `v`; as many empty
/// slices where `v` is empty (what is not asked for).
fn pieces<T>(v: &mut [T], p: usize, chunk: usize, m: usize) -> Vec<&mut [T]> {
    if v.is_empty() {
        return (0..m * p.div_ceil(chunk))
            .map(|_| Default::default())
            .collect();
    }
    v.chunks_mut(p).flat_map(|x| x.chunks_mut(chunk)).collect()
}
/// The most CPU threads accepted: four per hardware thread, and never more than this.
pub const MAX_THREADS: usize = 1024;

/// The thread count a CPU evaluator runs: every hardware thread the OS reports by default; a
/// request of 0, or above 4 × the hardware threads or [`MAX_THREADS`], is refused at once.
pub fn thread_count(threads: Option<usize>) -> Result<usize> {
    let hardware = std::thread::available_parallelism().map_or(1, |n| n.get());
    match threads {
        None => Ok(hardware.min(MAX_THREADS)),
        Some(0) => Err(Error::config("--threads must be at least 1")),
        Some(n) if n > MAX_THREADS || n > 4 * hardware => Err(Error::config(format!(
            "--threads {n} is more than this machine can use (at most {}: 4 per hardware thread, {hardware} here, and at most {MAX_THREADS})",
            (4 * hardware).min(MAX_THREADS)
        ))),
        Some(n) => Ok(n),
    }
}

/// The CPU's model name, from /proc/cpuinfo where there is one.
pub fn cpu_name() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_else(|| std::env::consts::ARCH.to_string())
}

/// With an f32 evaluator, its f64 CPU reference ([`Evaluator::f64_reference`]).
pub fn f64_reference(
    ev: &dyn Evaluator,
    threads: Option<usize>,
) -> Result<Option<Box<dyn Evaluator>>> {
    ev.f64_reference(threads)
}

/// The fitness of `gains` on [`f64_reference`], if `ev` has one.
pub fn f64_reference_costs(
    ev: &dyn Evaluator,
    gains: &[Gains],
    threads: Option<usize>,
) -> Result<Option<Vec<f64>>> {
    f64_reference(ev, threads)?
        .map(|mut cpu| cpu.evaluate(gains))
        .transpose()
}
