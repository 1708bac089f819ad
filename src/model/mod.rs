//! What is simulated: plain data and pure f64 functions.
//!
//! [`robot`] is the arm of Section II (Table 1, eqs. 1–3) behind the [`dynamics`] seam, [`rise`] the controller of
//! Section III (eqs. 5–8), [`controller`] the other laws (PD, sliding mode), [`scenario`] the task of Section V (q_d, τ_d, initial state, horizon,
//! step), [`chain_task`] a URDF robot's ([`chain`] its dynamics, [`urdf`] reads it), [`trajectory`] and [`spline`] the forms q_d may take, [`noise`] the sensor noise of a
//! sampled controller, [`cost`] the metrics of a run and the fitness made of them,
//! [`uncertainty`] the perturbed plants a robust tuning is evaluated on, and [`real`] the
//! number type (`f64` or SIMD lanes) the model is written in.

pub mod chain;
pub mod chain_task;
pub mod controller;
pub mod cost;
pub mod dynamics;
pub mod inertia;
pub(crate) mod links;
pub mod mjcf;
pub mod noise;
pub mod real;
pub mod rise;
pub mod robot;
pub mod scenario;
pub mod spatial;
pub mod spline;
pub mod static_law;
pub mod trajectory;
pub mod uncertainty;
pub mod urdf;
