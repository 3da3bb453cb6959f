//! # ipva
//!
//! An HPC batch-sweep engine for the stochastic dynamics of the inerter pendulum vibration
//! absorber (IPVA) and the IPVA energy-harvesting shock absorber, after the dissertation in
//! `shared/seed` (cited as "ch. N, eq. X").
//!
//! ## The pipeline
//!
//! ```text
//! spec (TOML) ─▶ grid of points ─▶ shards ─▶ for each point:
//!     model (equations) + integrate (one step) + ensemble (realizations, streams, reductions)
//!     ─▶ metrics (seed's statistics, normalized by the linear benchmark) ─▶ one Parquet row
//! ```
//!
//! - [`model`] knows the seed's equations, parameters and physical tables;
//! - [`integrate`] knows how to advance one state by one step (Euler–Maruyama, stochastic Heun);
//! - [`ensemble`] knows realizations, random streams, lanes and fixed-order reductions;
//! - [`linear`] solves the linear benchmarks exactly (Lyapunov) and holds the seed's closed forms;
//! - [`metrics`] runs one point end to end and names its statistics;
//! - [`detect`] holds the cheap P-bifurcation detectors (WPI, ch. 3.2).

pub mod cli;
pub mod commands;
pub mod detect;
pub mod ensemble;
pub mod integrate;
pub mod linear;
pub mod metrics;
pub mod model;
pub mod progress;
