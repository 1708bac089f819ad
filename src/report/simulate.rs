//! `simulate` (and `paper --out`): a recorded closed loop as CSV, one format for every robot:
//! `t, q_1..q_N, q_des_1..q_des_N, e1_1..e1_N, tau_1..tau_N` (q, the desired position q_d,
//! e1 = q_d − q, the torque the arm receives over the step that ends at t; row 0: the torque
//! at t = 0). `simulate` adds what a replay of the law needs: `qdot_1..qdot_N,
//! qdot_des_1..qdot_des_N`, and with sensor noise `q_meas_1..q_meas_N,
//! qdot_meas_1..qdot_meas_N`, what the controller measured at its last sample.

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

/// `simulate`'s CSV of any robot: [`trajectory_header`]'s columns, then q̇ and q̇_d, then
/// with sensor noise the measured q and q̇.
pub fn chain_trajectory_csv(n: usize, samples: &[ChainSample]) -> String {
    let noisy = samples.first().is_some_and(|s| !s.q_meas.is_empty());
    let mut head = trajectory_header(n).trim_end().to_string();
    let more: &[&str] = if noisy {
        &["qdot", "qdot_des", "q_meas", "qdot_meas"]
    } else {
        &["qdot", "qdot_des"]
    };
    for prefix in more {
        for j in 1..=n {
            head.push_str(&format!(",{prefix}_{j}"));
        }
    }
    let mut csv = head + "\n";
    for s in samples {
        let mut r = row(s.t, [&s.q, &s.qd, &s.e1, &s.tau]);
        r.pop();
        let mut cols: Vec<&[f64]> = vec![&s.qdot, &s.qd_dot];
        if noisy {
            cols.extend([&s.q_meas[..], &s.qdot_meas[..]]);
        }
        for x in cols.into_iter().flatten() {
            r.push(',');
            r.push_str(&num(*x));
        }
        csv.push_str(&r);
        csv.push('\n');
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
