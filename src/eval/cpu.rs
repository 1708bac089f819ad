//! The CPU backend: the f64 reference simulator, batched over groups of particles and over
//! threads.

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::eval::{gain_major, Ensemble, Evaluator};
use crate::model::cost::Metrics;
use crate::model::real::LANES;
use crate::model::rise::Gains;
use crate::sim::{simulate_group_into, ClosedLoop, Outputs, GROUP};

/// The f64 reference backend: [`crate::sim::simulate_group`] on groups of up to [`GROUP`] gain sets,
/// spread over a thread pool of its own. Its results are the same bits whatever the thread
/// count.
pub struct CpuEvaluator {
    ensemble: Ensemble,
    pool: rayon::ThreadPool,
}

impl CpuEvaluator {
    /// The nominal plant; `threads = None` uses every hardware thread the OS reports.
    pub fn new(closed_loop: ClosedLoop, threads: Option<usize>) -> Result<Self> {
        CpuEvaluator::with_ensemble(Ensemble::nominal(closed_loop), threads)
    }

    /// Every gain set on every plant of `ensemble`.
    pub fn with_ensemble(ensemble: Ensemble, threads: Option<usize>) -> Result<Self> {
        let n = thread_count(threads)?;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .map_err(|e| Error::config(format!("cannot start {n} threads: {e}")))?;
        Ok(CpuEvaluator { ensemble, pool })
    }
}

impl Evaluator for CpuEvaluator {
    fn describe(&self) -> String {
        format!("cpu (f64, {} threads)", self.pool.current_num_threads())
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
        "f64"
    }
    fn ensemble(&self) -> &Ensemble {
        &self.ensemble
    }
    fn evaluate_each(&mut self, gains: &[Gains]) -> Result<Vec<f64>> {
        Ok(self.each(gains, 0.0, |f| Outputs {
            fitness: Some(f),
            metrics: None,
        }))
    }
    fn evaluate_metrics(&mut self, gains: &[Gains]) -> Result<Vec<Metrics>> {
        Ok(self.each(gains, Metrics::DIVERGED, |m| Outputs {
            fitness: None,
            metrics: Some(m),
        }))
    }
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
        let mut by_plant = vec![fill; p * m];
        let threads = self.pool.current_num_threads();
        let chunk = p
            .div_ceil(threads.div_ceil(m))
            .next_multiple_of(LANES)
            .clamp(LANES, GROUP);
        let loops = &self.ensemble.loops;
        self.pool.install(|| {
            by_plant
                .par_chunks_mut(p)
                .zip(loops.par_iter())
                .for_each(|(o, cl)| {
                    o.par_chunks_mut(chunk)
                        .zip(gains.par_chunks(chunk))
                        .for_each(|(o, g)| simulate_group_into(cl, g, outputs(o), None));
                });
        });
        if m == 1 {
            return by_plant;
        }
        gain_major(&by_plant, p, m)
    }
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
