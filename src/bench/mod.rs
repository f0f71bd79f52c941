//! Performance tracking: the nightly benchmark history and the DP scaling study.

pub mod history;
pub mod scaling;
