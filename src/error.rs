//! Error types of the library, one enum per concern.
//!
//! Every variant carries the context a user needs to fix the input: the file and
//! line of a cycle, the field of a vehicle file, the time step a cycle cannot be
//! followed at.

use std::path::PathBuf;

/// A drive cycle could not be read or is not physically meaningful.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CycleError {
    /// The file could not be opened or read.
    #[error("{path}: cannot read the cycle file")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The file has no header or no data rows.
    #[error("{file}: the cycle is empty (expected a header such as `time_s,speed_mps` and at least two rows)")]
    Empty {
        /// The file (or the cycle's name).
        file: String,
    },
    /// A header is not one emsbench understands.
    #[error("{file}:1: unknown column `{header}`; accepted headers are `time_s,speed_mps[,grade]`, `time_s,speed_kmh[,grade]` or FASTSim's `time_seconds,speed_meters_per_second,grade`")]
    UnknownHeader {
        /// The file.
        file: String,
        /// The offending header.
        header: String,
    },
    /// A required column is missing.
    #[error("{file}:1: missing column `{column}` (accepted headers: `time_s,speed_mps[,grade]`, `time_s,speed_kmh[,grade]`, `time_seconds,speed_meters_per_second,grade`)")]
    MissingColumn {
        /// The file.
        file: String,
        /// The column that is missing.
        column: String,
    },
    /// A cell is not a number, or a row has the wrong number of cells.
    #[error("{file}:{line}: {message}")]
    Malformed {
        /// The file.
        file: String,
        /// 1-based line number.
        line: u64,
        /// What is wrong.
        message: String,
    },
    /// A value is NaN or infinite.
    #[error("{file}:{line}: column `{column}` is not a finite number ({value})")]
    NotFinite {
        /// The file.
        file: String,
        /// 1-based line number.
        line: u64,
        /// Column name.
        column: String,
        /// The value as read.
        value: String,
    },
    /// A speed is negative.
    #[error("{file}:{line}: column `{column}`: negative speed {value} (speeds must be ≥ 0)")]
    NegativeSpeed {
        /// The file.
        file: String,
        /// 1-based line number.
        line: u64,
        /// The column, in the file's own unit (`speed_kmh`, `speed_mps`, …).
        column: String,
        /// The value as written.
        value: String,
    },
    /// A path that exists but is not a file.
    #[error("`{path}` is a directory, not a cycle file: give a CSV file inside it (`time_s,speed_mps[,grade]`) or a built-in name")]
    NotAFile {
        /// The path.
        path: String,
    },
    /// A name that is both a built-in cycle and a file in the working directory.
    #[error("`{name}` is both a built-in cycle and a file here: write `./{name}` for the file, or rename it, to say which")]
    Ambiguous {
        /// The name.
        name: String,
    },
    /// A composition's repeat count is not a whole number ≥ 1.
    #[error("`{spec}`: the repeat count `{count}` of `{part}` must be a whole number ≥ 1 (as in `nedc*8`)")]
    BadRepeat {
        /// The whole composition.
        spec: String,
        /// The part with the count.
        part: String,
        /// The count as written.
        count: String,
    },
    /// An estimated trip distance that is not a distance.
    #[error("`{name}`: the estimated trip distance {value} m must be a finite number ≥ 0")]
    InvalidEstimate {
        /// The cycle.
        name: String,
        /// The value given.
        value: f64,
    },
    /// A cycle longer than the library takes.
    #[error("`{name}` has {steps} steps, more than the {max} a cycle may have (about {days:.0} days at 1 Hz); use fewer repeats or a coarser time step")]
    TooLong {
        /// The cycle.
        name: String,
        /// Its steps.
        steps: usize,
        /// The limit.
        max: usize,
        /// The limit in days at 1 Hz.
        days: f64,
    },
    /// Time does not strictly increase.
    #[error("{file}:{line}: time {time_s} s does not increase (previous row: {previous_s} s); times must be strictly increasing")]
    TimeNotIncreasing {
        /// The file.
        file: String,
        /// 1-based line number.
        line: u64,
        /// Time on this row.
        time_s: f64,
        /// Time on the previous row.
        previous_s: f64,
    },
    /// The cycle generator cannot fit or generate (no source, a source that
    /// never moves, a duration out of range).
    #[error("cycle generator: {0}")]
    Generator(String),
    /// A time or speed beyond what any drive cycle has.
    #[error("{file}:{line}: {what} {value} is beyond {limit} (a cycle's times are within 1e9 s, its speeds below 150 m/s = 540 km/h)")]
    OutOfRange {
        /// The file.
        file: String,
        /// 1-based line number.
        line: u64,
        /// `time` or `speed`.
        what: &'static str,
        /// The value.
        value: f64,
        /// The limit.
        limit: f64,
    },
    /// Two samples closer in time than a cycle can resolve.
    #[error("{file}:{line}: time {time_s} s follows the previous row ({previous_s} s) by less than {min_dt_s} s; samples must be at least that far apart")]
    TimeStepTooShort {
        /// The file.
        file: String,
        /// 1-based line number.
        line: u64,
        /// Time on this row.
        time_s: f64,
        /// Time on the previous row.
        previous_s: f64,
        /// The shortest step.
        min_dt_s: f64,
    },
    /// A grade is outside what a road can have.
    #[error("{file}:{line}: grade {value} is outside [-0.5, 0.5] (grade is rise over run, e.g. 0.05 for 5 %)")]
    GradeOutOfRange {
        /// The file.
        file: String,
        /// 1-based line number.
        line: u64,
        /// The value as read.
        value: f64,
    },
    /// Only one sample: a cycle needs at least one step.
    #[error("{file}: only {rows} data row(s); a cycle needs at least two samples")]
    TooShort {
        /// The file.
        file: String,
        /// Rows read.
        rows: usize,
    },
    /// Neither a built-in cycle nor an existing file.
    #[error(
        "unknown cycle `{name}`: not a built-in cycle and no such file. Built-in cycles: {known}"
    )]
    Unknown {
        /// What the user asked for.
        name: String,
        /// Comma-separated list of built-in names.
        known: String,
    },
}

/// A vehicle file could not be read or holds an invalid value.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum VehicleError {
    /// The file could not be read.
    #[error("{path}: cannot read the vehicle file")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// TOML syntax error, unknown field or wrong type (serde names the field and line).
    #[error("{file}: {message}")]
    Parse {
        /// The file.
        file: String,
        /// The parser's message, which names the line and the field.
        message: String,
    },
    /// A value is out of range or a table is inconsistent.
    #[error("{file}: invalid `{field}`: {reason}")]
    Invalid {
        /// The file (or `built-in` for the default vehicle).
        file: String,
        /// Dotted path of the field, e.g. `battery.capacity_ah`.
        field: String,
        /// What is wrong and what is expected.
        reason: String,
    },
    /// A `--vehicle` argument that is neither a file nor a library name.
    #[error("`{spec}` is neither a file nor a library vehicle (library: {library}; `emsbench vehicles` lists them)")]
    Unknown {
        /// What was given.
        spec: String,
        /// The library's names, comma-separated.
        library: String,
    },
}

/// The vehicle cannot follow the cycle: no candidate control meets the demand.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("the vehicle cannot follow the cycle at step {step} (t = {time_s:.1} s, v = {speed_kmh:.1} km/h): the wheels need {demand_kw:.1} kW but the powertrain gives at most {available_kw:.1} kW (shortfall {shortfall_kw:.1} kW)")]
pub struct CannotFollow {
    /// Step index k (covering `[t_k, t_{k+1}]`).
    pub step: usize,
    /// Start time of the step.
    pub time_s: f64,
    /// Mean speed over the step.
    pub speed_kmh: f64,
    /// Wheel power demanded.
    pub demand_kw: f64,
    /// Largest wheel power any candidate gives.
    pub available_kw: f64,
    /// `demand_kw − available_kw`.
    pub shortfall_kw: f64,
}

/// A forward simulation stopped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
    /// No candidate can meet the demand.
    #[error(transparent)]
    CannotFollow(#[from] CannotFollow),
    /// Every candidate violates a battery limit at this SoC.
    #[error("step {step} (t = {time_s:.1} s): no control keeps the battery within its limits at SoC {soc:.6} ({reason})")]
    BatteryInfeasible {
        /// Step index.
        step: usize,
        /// Start time of the step.
        time_s: f64,
        /// SoC at the start of the step.
        soc: f64,
        /// Which limit binds.
        reason: String,
    },
    /// The strategy returned a candidate the battery cannot take.
    #[error("step {step} (t = {time_s:.1} s): strategy `{strategy}` chose candidate {candidate}, which the battery cannot take at SoC {soc:.6} ({reason})")]
    StrategyChoseInfeasible {
        /// Step index.
        step: usize,
        /// Start time of the step.
        time_s: f64,
        /// Strategy name.
        strategy: String,
        /// Candidate index.
        candidate: usize,
        /// SoC at the start of the step.
        soc: f64,
        /// Which limit binds.
        reason: String,
    },
    /// The strategy could not decide (an external controller that crashed,
    /// hung or answered what is not a candidate).
    #[error("step {step} (t = {time_s:.1} s): strategy `{strategy}` failed: {reason}")]
    StrategyFailed {
        /// Step index.
        step: usize,
        /// Start time of the step.
        time_s: f64,
        /// Strategy name.
        strategy: String,
        /// What went wrong.
        reason: String,
    },
    /// The vehicle has no equivalence factors to price the final SoC with.
    #[error("vehicle `{vehicle}` has no equivalence factors: add a [factors] section (`emsbench sweep --cycle nedc --vehicle FILE` gives them) or derive them with `analysis::vehicle_factors`")]
    NoFactors {
        /// The vehicle's name.
        vehicle: String,
    },
    /// The strategy does not run on this vehicle.
    #[error("strategy `{strategy}` does not run on this vehicle: {reason}")]
    Unsupported {
        /// Strategy name.
        strategy: String,
        /// Why, and what to do.
        reason: String,
    },
}

/// A strategy's settings are out of range, a settings file is unreadable, or a
/// strategy cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum StrategyError {
    /// A settings file is not valid TOML or has an unknown field.
    #[error("{file}: {message}")]
    Parse {
        /// The file.
        file: String,
        /// The parser's message.
        message: String,
    },
    /// A setting is out of its range.
    #[error("{file}invalid `{field}` = {value}: out of range (see `emsbench settings` for the defaults and their units)")]
    Invalid {
        /// The file and `": "`, or empty for settings made in code.
        file: String,
        /// The setting's dotted name (`ecms.s_max`).
        field: String,
        /// The value given.
        value: f64,
    },
    /// No strategy of that name.
    #[error("unknown strategy `{name}`; available: {available}")]
    Unknown {
        /// The name asked for.
        name: String,
        /// The names that exist.
        available: String,
    },
    /// A name a registry cannot take (empty, not `[a-z0-9_-]`, or taken).
    #[error("cannot register strategy `{name}`: {reason}")]
    BadName {
        /// The name.
        name: String,
        /// Why.
        reason: String,
    },
    /// `ecms-const` needs its factor.
    #[error("ecms-const needs its equivalence factor: add --s VALUE (for example the `s0` of `emsbench pmp`)")]
    MissingFactor,
    /// `ecms-const`'s factor is not a non-negative number.
    #[error("ecms-const: --s must be a non-negative number, got {0}")]
    BadFactor(f64),
}
