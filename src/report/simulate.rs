//! `simulate` (and `paper --out`): a recorded closed loop as CSV, one format for every robot:
//! `t, q_1..q_N, q_des_1..q_des_N, e1_1..e1_N, tau_1..tau_N` (q, the desired position q_d,
//! e1 = q_d − q, the torque the arm receives).

use super::num;
use crate::sim::chain::ChainSample;
use crate::sim::Sample;

/// The header of a trajectory of `n` joints, with its newline.
pub fn trajectory_header(n: usize) -> String {
    let mut head = vec!["t".to_string()];
    for prefix in ["q", "q_des", "e1", "tau"] {
        head.extend((1..=n).map(|j| format!("{prefix}_{j}")));
    }
    head.join(",") + "\n"
}

/// One sample as a CSV row, with its newline.
fn row(t: f64, columns: [&[f64]; 4]) -> String {
    let cols: Vec<String> = std::iter::once(t)
        .chain(columns.into_iter().flatten().copied())
        .map(num)
        .collect();
    cols.join(",") + "\n"
}

/// A URDF robot's recorded run as CSV ([`trajectory_header`]).
pub fn chain_trajectory_csv(n: usize, samples: &[ChainSample]) -> String {
    let mut csv = trajectory_header(n);
    for s in samples {
        csv.push_str(&row(s.t, [&s.q, &s.qd, &s.e1, &s.tau]));
    }
    csv
}

/// The paper's arm's recorded run as CSV ([`trajectory_header`] of 3 joints).
pub fn trajectory_csv(samples: &[Sample]) -> String {
    let mut csv = trajectory_header(3);
    for s in samples {
        csv.push_str(&row(s.t, [&s.q, &s.qd, &s.e1, &s.tau]));
    }
    csv
}
