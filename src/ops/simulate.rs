//! `simulate`: which closed loop one gain set is recorded on.

use super::options::needs_uncertainty;
use crate::config::Config;
use crate::error::{Error, Result};
use crate::sim::ClosedLoop;

/// The closed loop `simulate` records: the nominal arm of `cfg`, or plant `plant` (0-based) of
/// its uncertainty set (`--plant K`).
pub fn closed_loop(cfg: &Config, plant: Option<usize>) -> Result<ClosedLoop> {
    Ok(match plant {
        None => cfg.closed_loop()?,
        Some(k) => {
            if cfg.uncertainty.is_none() {
                return Err(needs_uncertainty("--plant"));
            }
            let mut e = cfg.ensemble()?;
            let m = e.plants();
            if k >= m {
                return Err(Error::config(format!(
                    "--plant {k}: the uncertainty set has plants 0..{}",
                    m - 1
                )));
            }
            e.loops.swap_remove(k)
        }
    })
}
