//! `simulate`: one gain set's closed loop recorded step by step, on any robot.

use super::setup::{Recorded, Setup};
use crate::error::Result;

/// One gain set (the controller's values, or with per-joint gains each of them per joint)
/// recorded on the nominal plant of `setup` or on plant `plant` of its uncertainty set.
pub fn run(setup: &Setup, gains: &[f64], plant: Option<usize>) -> Result<Recorded> {
    setup.record(gains, plant, "--plant")
}
