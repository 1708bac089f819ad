//! `simulate` (and `paper --out`): a recorded closed loop as CSV.

use super::num;
use crate::sim::Sample;

/// A recorded run as CSV: t, q, q_d, e1, τ per sample.
pub fn trajectory_csv(samples: &[Sample]) -> String {
    let mut csv = String::from("t,q1,q2,q3,qd1,qd2,qd3,e1_1,e1_2,e1_3,tau1,tau2,tau3\n");
    for s in samples {
        let cols: Vec<String> = std::iter::once(s.t)
            .chain(s.q)
            .chain(s.qd)
            .chain(s.e1)
            .chain(s.tau)
            .map(num)
            .collect();
        csv.push_str(&cols.join(","));
        csv.push('\n');
    }
    csv
}
