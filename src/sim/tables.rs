//! What the host computes in f64 for the deviation form (`shaders/closed_loop.wgsl` and its
//! CPU twin `crate::sim_f32`), before rounding to the kernel's precision: `Params`, one
//! `PlantParams` record per plant, the real arm's parameters and noise, and the tables of the
//! reference and of each plant's τ_nom over a window of steps (`step_reference`). The GPU
//! uploads them; the CPU's f32 path reads them as they are, rounded the same way.

use nalgebra::Vector3;
use rayon::prelude::*;

use crate::model::robot::{coriolis_times_qdot, gravity, inertia_matrix, Trig};
use crate::sim::batch::{Ensemble, Precision};
use crate::sim::records::{ArmParams, Params, PlantParams};
use crate::sim::ClosedLoop;

/// Steps whose reference table is uploaded at once; longer horizons are refilled per dispatch.
pub(crate) const TABLE_STEPS: u64 = 16_384;
/// vec4 per step in the reference table (`RECORD` in the shader).
pub const RECORD: usize = 10;
/// vec4 per plant and step in the τ_nom table (`TAU_NOM_RECORD` in the shader).
pub const TAU_NOM_RECORD: usize = 3;
/// Largest τ_nom table: with many plants the table covers fewer steps.
pub(crate) const TAU_NOM_BUDGET: u64 = 64 << 20;

/// Steps one window of tables covers: the horizon, at most [`TABLE_STEPS`], so few that every
/// plant's τ_nom records (in `p`) fit in `cap_bytes`, and at most `max` (0 when not even one step
/// fits).
pub(crate) fn window_steps(
    ensemble: &Ensemble,
    p: Precision,
    cap_bytes: u64,
    max: Option<u64>,
) -> u64 {
    let per_step = ensemble.plants() as u64 * TAU_NOM_RECORD as u64 * (4 * p.bytes());
    ensemble
        .first()
        .steps()
        .min(TABLE_STEPS)
        .min((cap_bytes / per_step).saturating_sub(1))
        .min(max.unwrap_or(u64::MAX))
}

/// τ_nom(t) = M(q_d) q̈_d + C(q_d, q̇_d) q̇_d + G(q_d) + τ_d: the plant's inverse dynamics on
/// the reference (what ν learns), in f64.
fn tau_nom(cl: &ClosedLoop, t: f64) -> [f64; 3] {
    let r = cl.scenario.reference(t);
    let qd_ddot = cl.scenario.desired.second_derivative(t);
    let trig = Trig::new(&r.qd);
    let m = inertia_matrix(&cl.plant, &r.qd) * Vector3::from(qd_ddot);
    let cq = coriolis_times_qdot(&cl.plant, &trig, &r.qd_dot);
    let g = gravity(&cl.plant, &trig);
    std::array::from_fn(|j| m[j] + cq[j] + g[j] + r.tau_d[j])
}

/// `Params` (see the shader): the step, the divergence bound, 1/N and dt/6 in two parts, the
/// nearest `real` and what that rounding leaves off.
pub(crate) fn params(ensemble: &Ensemble, p: Precision) -> Params {
    let cl = ensemble.first();
    let sixth = cl.scenario.dt / 6.0;
    let sixth_hi = match p {
        Precision::F32 => f64::from(sixth as f32),
        Precision::F64 => sixth,
    };
    Params {
        dt_bound_inv_n: [
            cl.scenario.dt,
            cl.scenario.divergence_bound,
            1.0 / cl.steps() as f64,
            0.0,
        ],
        sixth: [sixth_hi, sixth - sixth_hi, 0.0, 0.0],
    }
}

/// `PlantParams` (see the shader) of every plant: the arm's parameters, τ_nom(0) and the
/// initial errors.
pub(crate) fn plant_params(ensemble: &Ensemble) -> Vec<PlantParams> {
    ensemble
        .loops
        .iter()
        .map(|cl| {
            let pl = &cl.plant;
            let (q0, qdot0) = cl.scenario.initial_state();
            let r0 = cl.scenario.reference(0.0);
            let e1_0: [f64; 3] = std::array::from_fn(|j| r0.qd[j] - q0[j]);
            let e1_dot_0: [f64; 3] = std::array::from_fn(|j| r0.qd_dot[j] - qdot0[j]);
            let tau0 = tau_nom(cl, 0.0);
            PlantParams {
                d1234: [pl.d[0], pl.d[1], pl.d[2], pl.d[3]],
                d56_gc12: [pl.d[4], pl.d[5], pl.gc[0], pl.gc[1]],
                gc3_tau0: [pl.gc[2], tau0[0], tau0[1], tau0[2]],
                e1_0: [e1_0[0], e1_0[1], e1_0[2], 0.0],
                e1_dot_0: [e1_dot_0[0], e1_dot_0[1], e1_dot_0[2], 0.0],
            }
        })
        .collect()
}

/// The real arm's `ArmParams` (see `shaders/arm.wgsl`): the torque limits (0 where there are
/// none: unused), the sample period, the cost's weights and 1/T.
pub(crate) fn arm_params(ensemble: &Ensemble) -> ArmParams {
    let cl = ensemble.first();
    let l = cl.controller.torque_limit.unwrap_or([0.0; 3]);
    let c = &cl.cost;
    ArmParams {
        limit_ts: [l[0], l[1], l[2], cl.controller.sample_period.unwrap_or(0.0)],
        cost: [c.mrse, c.rms_tau, c.tv_tau, 1.0 / cl.scenario.horizon],
    }
}

/// Noise records per plant: one per controller sample, N/(Ts/dt) + 1 (none without noise).
pub(crate) fn noise_samples(ensemble: &Ensemble) -> u64 {
    ensemble
        .first()
        .noise
        .as_ref()
        .map_or(0, |n| n.len() as u64)
}

/// The noise table (see `shaders/arm.wgsl`): per plant and controller sample, (n_q, 0) and
/// (n_q̇, 0); two zero records when no plant has noise (the binding must hold something).
pub(crate) fn noise_table(ensemble: &Ensemble) -> Vec<f64> {
    let mut v = Vec::new();
    for cl in &ensemble.loops {
        for n in cl.noise.iter().flat_map(|n| n.iter()) {
            v.extend_from_slice(&[n[0], n[1], n[2], 0.0, n[3], n[4], n[5], 0.0]);
        }
    }
    if v.is_empty() {
        v.resize(8, 0.0);
    }
    v
}

/// The per-step records of `shaders/closed_loop.wgsl` (see `step_reference` there) for steps
/// step0..=step0 + table_steps, computed in f64: the reference's stage defects of q_d and q̇_d
/// (shared), and per plant the changes of its inverse dynamics τ_nom on the reference, taken
/// here before rounding to the shader's precision. Returns the reference table and the τ_nom
/// table (plant after plant).
pub(crate) fn records(ensemble: &Ensemble, step0: u64, table_steps: u64) -> (Vec<f64>, Vec<f64>) {
    let sc = &ensemble.first().scenario;
    let h = sc.dt;
    let records = table_steps as usize + 1;
    // The same time expressions as `sim::group`: t_n = n·dt and t_n + dt/2; each quantity is
    // evaluated once per node, the record of step n also reads node n + 1.
    let nodes: Vec<f64> = (step0..=step0 + table_steps + 1)
        .map(|n| n as f64 * h)
        .collect();
    let halves: Vec<f64> = nodes[..records].iter().map(|t| t + 0.5 * h).collect();
    // a − b − c·w, per component.
    let defect = |a: [f64; 3], b: [f64; 3], c: f64, w: [f64; 3]| {
        std::array::from_fn::<f64, 3, _>(|j| (a[j] - b[j]) - c * w[j])
    };
    let diff = |a: [f64; 3], b: [f64; 3]| std::array::from_fn::<f64, 3, _>(|j| a[j] - b[j]);
    let push = |v: &mut Vec<f64>, a: [f64; 3]| {
        v.extend_from_slice(&a);
        v.push(0.0);
    };
    // q_d, q̇_d, q̈_d, sin q_d, cos q_d at t.
    let at = |t: &f64| {
        let r = sc.reference(*t);
        let qd_ddot = sc.desired.second_derivative(*t);
        (
            r.qd,
            r.qd_dot,
            qd_ddot,
            r.qd.map(f64::sin),
            r.qd.map(f64::cos),
        )
    };
    let (node, half): (Vec<_>, Vec<_>) = (
        nodes.iter().map(at).collect(),
        halves.iter().map(at).collect(),
    );
    let simpson = |x0: [f64; 3], xh: [f64; 3], x1: [f64; 3]| {
        std::array::from_fn::<f64, 3, _>(|j| (x0[j] + 4.0 * xh[j] + x1[j]) / 6.0)
    };
    // Four 3-vectors as three vec4: a, b, c in xyz, d in the w's (`vec3x4` in the shader).
    let push4 = |v: &mut Vec<f64>, [a, b, c, d]: [[f64; 3]; 4]| {
        for (x, w) in [(a, d[0]), (b, d[1]), (c, d[2])] {
            v.extend_from_slice(&x);
            v.push(w);
        }
    };
    let mut v = Vec::with_capacity(records * RECORD * 4);
    for k in 0..records {
        let (qd0, v0, a0, s0, c0) = node[k];
        let (qdh, vh, ah, sh, ch) = half[k];
        let (qd1, v1, a1, _, _) = node[k + 1];
        push4(&mut v, [s0, c0, a0, v0]);
        push4(&mut v, [sh, ch, ah, vh]);
        // Stage 2 and the update; the shader derives stages 3 and 4 from them.
        push4(
            &mut v,
            [
                defect(qdh, qd0, 0.5 * h, v0),
                defect(qd1, qd0, h, simpson(v0, vh, v1)),
                defect(vh, v0, 0.5 * h, a0),
                defect(v1, v0, h, simpson(a0, ah, a1)),
            ],
        );
        push(&mut v, qd1);
    }
    debug_assert_eq!(v.len(), records * RECORD * 4);
    // Per plant: τ_nom(t_n + h/2) − τ_nom(t_n) and τ_nom(t_n+1) − τ_nom(t_n), with
    // τ_nom(t_n+1) in their w and the third vec4's x, and τ_nom(t_n) in its y, z, w (which
    // the real-arm kernel reads for the torque limits).
    let per_plant: Vec<Vec<f64>> = ensemble
        .loops
        .par_iter()
        .map(|cl| {
            let node: Vec<[f64; 3]> = nodes.iter().map(|&t| tau_nom(cl, t)).collect();
            let half: Vec<[f64; 3]> = halves.iter().map(|&t| tau_nom(cl, t)).collect();
            let mut w = Vec::with_capacity(records * TAU_NOM_RECORD * 4);
            for k in 0..records {
                let [dh, d1, next] = [
                    diff(half[k], node[k]),
                    diff(node[k + 1], node[k]),
                    node[k + 1],
                ];
                w.extend_from_slice(&[dh[0], dh[1], dh[2], next[0]]);
                w.extend_from_slice(&[d1[0], d1[1], d1[2], next[1]]);
                let now = node[k];
                w.extend_from_slice(&[next[2], now[0], now[1], now[2]]);
            }
            w
        })
        .collect();
    (v, per_plant.concat())
}
