//! Your own optimizer on the `Evaluator` seam: a seeded random search over the paper's box
//! [0, 30]^3 instead of the PSO.
//!
//! Each batch draws 100 gain sets (ks, beta1, alpha2) uniformly in a box around the best so
//! far, whose half-width halves from batch to batch (the first box is the paper's), and asks
//! the CPU backend for all their MRSE (eq. 10) in one call. The closed loop is the paper's
//! (Table 1, Section V) on a 2 s horizon, so the example runs in a second or two.
//!
//! Run it with `cargo run --release --example own_optimizer`.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rise_pso::config::Config;
use rise_pso::eval::cpu::CpuEvaluator;
use rise_pso::{Evaluator, Gains};

const BATCHES: usize = 4;
const PER_BATCH: usize = 100;
const LOWER: f64 = 0.0;
const UPPER: f64 = 30.0;

fn main() -> rise_pso::Result<()> {
    let mut cfg = Config::default();
    cfg.scenario.horizon = 2.0; // T [s]; dt stays 1 ms, so 2000 RK4 steps per gain set
    let mut ev = CpuEvaluator::new(cfg.closed_loop()?, None)?;
    println!(
        "{} on the paper's arm, horizon {} s",
        ev.describe(),
        cfg.scenario.horizon
    );

    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut best = (Gains::default(), f64::INFINITY);
    let mut centre = [0.5 * (LOWER + UPPER); 3];
    let mut half_width = 0.5 * (UPPER - LOWER);
    for batch in 1..=BATCHES {
        let gains: Vec<Gains> = (0..PER_BATCH)
            .map(|_| {
                let x: [f64; 3] = std::array::from_fn(|d| {
                    let lo = (centre[d] - half_width).max(LOWER);
                    let hi = (centre[d] + half_width).min(UPPER);
                    rng.random_range(lo..=hi)
                });
                Gains::new(x[0], x[1], x[2])
            })
            .collect();
        // One batched call: one MRSE per gain set, in order; +inf for a diverged run.
        let mrse = ev.evaluate(&gains)?;
        for (g, &m) in gains.iter().zip(&mrse) {
            if m < best.1 {
                best = (*g, m);
            }
        }
        let diverged = mrse.iter().filter(|m| m.is_infinite()).count();
        println!(
            "batch {batch}: {PER_BATCH} gain sets in a box of half-width {half_width:.2} ({diverged} diverged), best MRSE so far {:.4e}",
            best.1
        );
        if best.1.is_finite() {
            centre = [best.0.ks, best.0.beta1, best.0.alpha2];
        }
        half_width *= 0.5;
    }

    let (g, m) = best;
    println!(
        "best gains: ks = {:.3}, beta1 = {:.3}, alpha2 = {:.3}",
        g.ks, g.beta1, g.alpha2
    );
    println!("best MRSE: {m:.6e}");
    let paper = ev.evaluate(&[Gains::PAPER])?[0];
    println!("the paper's gains (Table 3) on the same closed loop: MRSE {paper:.6e}");
    Ok(())
}
