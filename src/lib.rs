//! # emsbench
//!
//! A benchmark suite for the energy management of plug-in hybrid electric vehicles.
//!
//! For a drive cycle known in advance the optimal control problem is
//!
//! ```text
//! min_u  Σ_k  ṁ_fuel(u_k, k)·Δt_k + m_start·[engine starts at k]
//! s.t.   SoC_{k+1} = SoC_k − i(SoC_k, P_batt(u_k, k))·Δt_k / (3600·Q)
//!        SoC_min ≤ SoC_k ≤ SoC_max,   SoC_0 = SoC_init,   SoC_N ≥ SoC_final
//!        u_k ∈ U_k  (the step's candidate table: every limit of the powertrain)
//! ```
//!
//! Every strategy and solver reads the same per-step candidate table
//! ([`model::CandidateTable`]) and the same battery step
//! ([`vehicle::Battery::step`]), so an optimality gap measures the strategy, not a
//! modelling difference.
//!
//! Modules, in layers (each uses only its own layer and those above it in this
//! list, and no two use each other; `scripts/check-layers.py` checks it):
//! - [`error`], [`limits`]: the error types; the accepted ranges (SoC step, start
//!   SoC, s range) and the memory guard;
//! - [`cycle`], [`vehicle`], [`io`]: drive cycles (step convention, composition,
//!   built-ins, trips); the vehicle file and its components (maps, battery);
//!   atomic file writes;
//! - [`plot`]: charts (plotters), from plain series;
//! - [`powertrain`], [`model`]: the layouts (through-the-road, …), built from a
//!   vehicle, that turn a step's wheel demand into its candidate table; the
//!   model (a vehicle and its powertrain) that builds a cycle's tables;
//! - [`sim`]: the [`sim::Strategy`] trait, the forward simulator, the metrics, the
//!   trajectory CSV;
//! - [`strategy`]: the causal strategies (rule-based CDCS, the ECMS variants) and
//!   their settings;
//! - [`solver`], [`analysis`]: the DP reference, PMP shooting, the exported
//!   problem; the equivalence-factor sweep and line fits, the test procedures
//!   of published figures;
//! - [`convex`]: the convex cross-check (a second-order cone programme);
//! - [`run`]: a benchmark run — every cycle × method scored against the DP, with
//!   the method [`run::Registry`] that user strategies join;
//! - [`report`]: the report's tables and charts;
//! - [`results`], [`bench`](mod@bench), [`suite`]: a run's results directory; the
//!   nightly benchmarks' history and the DP scaling study; a whole run over
//!   several vehicles (what `emsbench run` and Python's `emsbench.run()` call);
//! - [`score`]: a controller (a strategy, or a process of any language)
//!   scored on a held-out test set drawn from a seed, against the DP;
//! - [`study`]: design studies over vehicle × parameter × cycle × strategy
//!   grids, sharded and merged.
//!
//! `examples/dp_ecms_gap.rs` solves the DP and runs ECMS on a cycle and prints the
//! gap; `examples/user_strategy.rs` adds a strategy of one's own to a run and
//! writes it with its report; `examples/library_figures.rs` sets the library's
//! cars against their published figures ([`analysis::label`]).
//!
//! ```
//! use emsbench::{cycle, model::Model, sim, strategy::RuleCdcs, vehicle::Vehicle};
//! let model = Model::new(Vehicle::builtin());
//! let nedc = cycle::builtin("nedc").unwrap();
//! let run = sim::simulate(&model, &nedc, &mut RuleCdcs::default(), &sim::SimOptions::default()).unwrap();
//! assert!(run.metrics.soc_final < 0.9);
//! ```

pub mod analysis;
pub mod bench;
pub mod convex;
pub mod cycle;
pub mod error;
pub mod io;
pub mod limits;
pub mod model;
pub mod plot;
pub mod powertrain;
pub mod report;
pub mod results;
pub mod run;
pub mod score;
pub mod sim;
pub mod solver;
pub mod strategy;
pub mod study;
pub mod suite;
pub mod vehicle;
