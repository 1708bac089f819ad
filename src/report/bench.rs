//! `bench`: the throughput as text or JSON.

use serde::Serialize;

use super::num;
use crate::drive::throughput::BenchCheck;
use crate::model::scenario::Start;

/// `bench --format json`.
#[derive(Serialize)]
pub struct BenchReport {
    /// The backend as the CLI spells it: `cpu` or `gpu`.
    pub backend: &'static str,
    /// The device that evaluated ([`Evaluator::device`](crate::eval::Evaluator::device)).
    pub adapter: String,
    /// The backend's precision: `f64` or `f32`.
    pub precision: &'static str,
    /// Closed loops per GPU invocation (GPU only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub loops_per_invocation: Option<u32>,
    /// Gain sets in the batch, uniform in the paper's box.
    pub particles: usize,
    /// Plants each gain set runs on (1 without an uncertainty set).
    pub plants: usize,
    /// RK4 steps per closed loop (the horizon is steps × dt).
    pub steps: u64,
    /// The initial state.
    pub start: Start,
    /// The scalar a of α1 = a·I.
    pub alpha1: f64,
    /// The fastest timed batch \[s\].
    pub seconds: f64,
    /// particles × plants × steps / seconds: one particle-step is one RK4 step of one closed
    /// loop.
    pub particle_steps_per_second: f64,
    /// (gain set, plant) runs that diverged.
    pub diverged: usize,
    #[serde(skip_serializing_if = "Option::is_none")]
    /// With `--check`: the comparison of a sample with the CPU reference.
    pub check: Option<BenchCheck>,
    /// With `--real-arm`: each real-arm variant's throughput, measured in the same run.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub real_arm: Option<Vec<RealArmTiming>>,
}

/// One variant of `bench --real-arm`.
#[derive(Serialize)]
pub struct RealArmTiming {
    /// What is on.
    pub variant: &'static str,
    /// The fastest batch \[s\].
    pub seconds: f64,
    /// Its particle-steps per second.
    pub particle_steps_per_second: f64,
    /// Its throughput over the paper's closed loop's (1 = as fast; 0.9 = 10 % dearer).
    pub relative: f64,
    /// Runs that diverged (they stop early, so they cost less).
    pub diverged: usize,
}

/// One line, and one more for the check when there is one.
pub fn text(rep: &BenchReport) -> String {
    let mut s = format!(
        "{} {} on {}: {} particles{} x {} steps in {:.4} s = {:.4e} particle-steps/s ({} diverged; start {}, alpha1 {})\n",
        rep.backend, rep.precision, rep.adapter, rep.particles,
        if rep.plants > 1 { format!(" x {} plants", rep.plants) } else { String::new() },
        rep.steps, rep.seconds,
        rep.particle_steps_per_second, rep.diverged, rep.start, num(rep.alpha1)
    );
    if let Some(c) = &rep.check {
        s.push_str(&format!(
            "check against the cpu reference: {} sampled, {} compared, largest relative difference {:.3e}, {} verdict mismatches\n",
            c.sampled, c.compared, c.max_rel_diff, c.verdict_mismatches
        ));
    }
    if let Some(v) = &rep.real_arm {
        s.push_str(&format!(
            "{:<26} {:>10} {:>18} {:>9} {:>9}\n",
            "real arm", "seconds", "particle-steps/s", "vs paper", "diverged"
        ));
        for t in v {
            s.push_str(&format!(
                "{:<26} {:>10.4} {:>18.4e} {:>9.3} {:>9}\n",
                t.variant, t.seconds, t.particle_steps_per_second, t.relative, t.diverged
            ));
        }
    }
    s
}
