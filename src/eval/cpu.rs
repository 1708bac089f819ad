//! The CPU backend: the f64 reference simulator, batched over groups of particles and over
//! threads.

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::eval::Evaluator;
use crate::model::real::LANES;
use crate::model::rise::Gains;
use crate::sim::{simulate_group, ClosedLoop, GROUP};

pub struct CpuEvaluator {
    closed_loop: ClosedLoop,
    pool: rayon::ThreadPool,
}

impl CpuEvaluator {
    /// `threads = None` uses every hardware thread the OS reports.
    pub fn new(closed_loop: ClosedLoop, threads: Option<usize>) -> Result<Self> {
        let n = match threads {
            Some(0) => return Err(Error::config("--threads must be at least 1")),
            Some(n) => n,
            None => std::thread::available_parallelism().map_or(1, |n| n.get()),
        };
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .map_err(|e| Error::config(format!("cannot start {n} threads: {e}")))?;
        Ok(CpuEvaluator { closed_loop, pool })
    }

    pub fn closed_loop(&self) -> &ClosedLoop {
        &self.closed_loop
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
    fn evaluate(&mut self, gains: &[Gains]) -> Result<Vec<f64>> {
        let mut out = vec![0.0; gains.len()];
        let cl = &self.closed_loop;
        // Groups of up to GROUP gain sets, but small enough that every thread gets one.
        let threads = self.pool.current_num_threads();
        let chunk = gains
            .len()
            .div_ceil(threads)
            .next_multiple_of(LANES)
            .clamp(LANES, GROUP);
        self.pool.install(|| {
            out.par_chunks_mut(chunk)
                .zip(gains.par_chunks(chunk))
                .for_each(|(o, g)| simulate_group(cl, g, o, None));
        });
        Ok(out)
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
