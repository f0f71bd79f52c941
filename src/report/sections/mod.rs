//! The sections of `report.md`, one file each: what a section shows, its
//! tables, its charts and its text, in the order the report writes them
//! ([`super::write`]).

pub mod baseline;
pub mod cases;
pub mod cold_start;
pub mod convex;
pub mod engine_use;
pub mod estimate;
pub mod factors;
pub mod gap;
pub mod layout;
pub mod losses;
pub mod pareto;
pub mod per_cycle;
