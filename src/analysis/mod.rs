//! Analyses on top of the solvers and strategies: least-squares fits, the
//! equivalence-factor sweep (and a vehicle's factors), the library's figures,
//! the test procedures behind published figures (label.rs), the
//! fuel-against-battery Pareto front.

pub mod fit;
pub mod label;
pub mod library;
pub mod losses;
pub mod pareto;
pub mod sweep;

pub use library::{electric_range, library_row, LibraryRow};
pub use pareto::{pareto, pareto_chart, Objective, Pareto, ParetoError};

pub use sweep::{
    complete_factors, sweep, sweep_chart, vehicle_factors, FactorSource, SweepError, SweepPoint,
    SweepResult, SweepSettings,
};
