//! The shader's tables on the device: how many steps they hold, their sizes, and their refill.
//! What is in them is computed, in f64, by `crate::sim::tables`.

use super::{GpuEvaluator, Precision};
use crate::error::{Error, Result};
use crate::eval::Ensemble;
use crate::sim::tables::{records, window_steps, RECORD, TAU_NOM_BUDGET, TAU_NOM_RECORD};

pub(super) use crate::sim::tables::{arm_params, noise_samples, noise_table, params, plant_params};

/// Bytes per step of the reference table.
pub(super) fn table_bytes_per_step(p: Precision) -> u64 {
    RECORD as u64 * (4 * p.bytes())
}

/// Bytes per step of the τ_nom table: a record for each of `m` plants.
pub(super) fn tau_nom_bytes_per_step(m: usize, p: Precision) -> u64 {
    m as u64 * TAU_NOM_RECORD as u64 * (4 * p.bytes())
}

/// Steps the tables hold. The τ_nom table holds every plant over the same steps as the
/// reference table: fewer steps (more refills) when there are many plants.
pub(super) fn table_steps(
    ensemble: &Ensemble,
    p: Precision,
    limits: &wgpu::Limits,
    max_table_steps: Option<u64>,
) -> Result<u64> {
    let m = ensemble.plants();
    let cap = TAU_NOM_BUDGET.min(limits.max_storage_buffer_binding_size);
    let table_steps = window_steps(ensemble, p, cap, max_table_steps);
    if table_steps == 0 {
        return Err(Error::config(format!(
            "{m} plants are too many for this adapter's storage buffers"
        )));
    }
    Ok(table_steps)
}

impl GpuEvaluator {
    /// Makes the tables on the device hold steps step0..=step0 + table_steps (see
    /// [`records`]), unless they do already.
    pub(super) fn fill_table(&mut self, step0: u64) -> Result<()> {
        if self.table_step0 == Some(step0) {
            return Ok(());
        }
        let (table, tau_nom) = records(&self.ensemble, step0, self.table_steps);
        let p = self.opts.precision;
        let queue = &self.ctx.queue;
        queue.write_buffer(&self.fixed.table, 0, &p.pack(&table));
        queue.write_buffer(&self.fixed.tau_nom, 0, &p.pack(&tau_nom));
        self.table_step0 = Some(step0);
        Ok(())
    }
}
