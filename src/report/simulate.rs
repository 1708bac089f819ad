//! `simulate` (and `paper --out`): a recorded closed loop as CSV.

use super::num;
use crate::sim::chain::ChainSample;
use crate::sim::Sample;

/// A URDF robot's recorded run as CSV: t, q1..qN, qd1..qdN, e1_1..e1_N, tau1..tauN.
pub fn chain_trajectory_csv(n: usize, samples: &[ChainSample]) -> String {
    let mut head = vec!["t".to_string()];
    for prefix in ["q", "qd", "e1_", "tau"] {
        head.extend((1..=n).map(|j| format!("{prefix}{j}")));
    }
    let mut csv = head.join(",");
    csv.push('\n');
    for s in samples {
        let cols: Vec<String> = std::iter::once(s.t)
            .chain(s.q.iter().copied())
            .chain(s.qd.iter().copied())
            .chain(s.e1.iter().copied())
            .chain(s.tau.iter().copied())
            .map(num)
            .collect();
        csv.push_str(&cols.join(","));
        csv.push('\n');
    }
    csv
}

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
