//! The one model every strategy and solver shares: a vehicle, its powertrain's
//! per-step candidate tables ([`crate::powertrain`]) and the battery step.
//!
//! None of a candidate table depends on SoC: the battery step
//! ([`crate::vehicle::Battery::step`]) is the only SoC-dependent part, so the table
//! is built once per step and reused by every solver.

pub use crate::powertrain::{
    CandidateTable, Control, Demand, MachinePoint, Mode, OperatingPoint, StepData,
};

mod follow;

pub use follow::{ACH_SPEED_SCAN, ACH_SPEED_TOL_MPS};

use rayon::prelude::*;

use crate::cycle::DriveCycle;
use crate::error::CannotFollow;
use crate::powertrain::Powertrain;
use crate::vehicle::Vehicle;

/// The model: a vehicle with its powertrain and control discretisation.
#[derive(Debug, Clone)]
pub struct Model {
    /// The vehicle.
    pub vehicle: Vehicle,
    /// Its layout, built from its file: the components beyond engine, battery
    /// and chassis, and its control grid.
    pub powertrain: Powertrain,
}

impl Model {
    /// The model of a vehicle with its own control grid.
    pub fn new(vehicle: Vehicle) -> Self {
        let powertrain = Powertrain::from_config(&vehicle.config, &vehicle.engine);
        Model {
            vehicle,
            powertrain,
        }
    }

    /// The wheel demand of step `k` of a cycle.
    pub fn demand(&self, cycle: &DriveCycle, k: usize) -> Demand {
        Demand::new(&self.vehicle.chassis, &cycle.step(k))
    }

    /// Lists the candidates of a step with this demand into `table`, reusing its
    /// buffers; `k` and `time_s` name the step in an error.
    pub fn fill_demand(
        &self,
        demand: Demand,
        table: &mut CandidateTable,
        k: usize,
        time_s: f64,
    ) -> Result<(), CannotFollow> {
        self.powertrain
            .fill(&self.vehicle, demand, table, k, time_s)
    }

    /// Prepares step `k` of a cycle into `table` and lists its candidates, reusing
    /// the table's buffers: the allocation-free path of a forward simulation.
    pub fn fill_step_table(
        &self,
        cycle: &DriveCycle,
        k: usize,
        table: &mut CandidateTable,
    ) -> Result<(), CannotFollow> {
        self.fill_demand(self.demand(cycle, k), table, k, cycle.time_s()[k])
    }

    /// Candidate table of step `k` of a cycle.
    pub fn step_table(&self, cycle: &DriveCycle, k: usize) -> Result<CandidateTable, CannotFollow> {
        let mut table = CandidateTable::default();
        self.fill_step_table(cycle, k, &mut table)?;
        Ok(table)
    }

    /// Candidate tables of every step, built in parallel; the first step that
    /// cannot be followed is reported. Their memory is estimated first and held
    /// to [`crate::limits::DEFAULT_MAX_MEMORY_BYTES`] ([`Model::tables_within`]).
    pub fn tables(&self, cycle: &DriveCycle) -> Result<Vec<CandidateTable>, TablesError> {
        self.tables_within(cycle, crate::limits::DEFAULT_MAX_MEMORY_BYTES)
    }

    /// [`Model::tables`] with a memory limit \[bytes\]. The first
    /// [`TABLE_PROBE_STEPS`] steps are built and measured; the largest of them,
    /// times the cycle's steps, is the estimate, refused above the limit before
    /// the rest is built.
    pub fn tables_within(
        &self,
        cycle: &DriveCycle,
        limit_bytes: u64,
    ) -> Result<Vec<CandidateTable>, TablesError> {
        let n = cycle.steps();
        let build = |range: std::ops::Range<usize>| -> Result<Vec<CandidateTable>, CannotFollow> {
            let tables: Vec<Result<CandidateTable, CannotFollow>> = range
                .into_par_iter()
                .map(|k| self.step_table(cycle, k))
                .collect();
            // Sequentially, so that the reported step is the first one, whatever
            // the thread count (a parallel collect into `Result` returns any error).
            tables.into_iter().collect()
        };
        let probe = n.min(TABLE_PROBE_STEPS);
        let mut tables = build(0..probe)?;
        if probe < n {
            let largest = tables.iter().map(CandidateTable::bytes).max().unwrap_or(0);
            crate::limits::check_memory(
                format!("the candidate tables of `{}` ({n} steps)", cycle.name()),
                (largest as u64).saturating_mul(n as u64),
                limit_bytes,
                "use a shorter cycle, or a coarser control grid (control.u1_step, isg_levels)",
            )?;
            tables.extend(build(probe..n)?);
        }
        Ok(tables)
    }
}

/// Steps built and measured before the memory of a cycle's candidate tables is
/// estimated.
pub const TABLE_PROBE_STEPS: usize = 4096;

/// The candidate tables of a cycle could not be built.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TablesError {
    /// A step the vehicle cannot follow.
    #[error(transparent)]
    CannotFollow(#[from] CannotFollow),
    /// The tables would not fit.
    #[error(transparent)]
    Memory(#[from] crate::limits::MemoryError),
}
