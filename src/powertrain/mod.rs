//! Powertrains: the seam between a vehicle's layout and everything else.
//!
//! A powertrain turns one step's wheel demand ([`Demand`]) into its candidate
//! table ([`CandidateTable`]): every allowed control with its fuel over the step,
//! its battery terminal power and whether the engine runs. The DP, the PMP, every
//! causal strategy and the convex cross-check read only those three columns (and
//! the shared battery step), so a new layout enters here and nowhere else. The
//! powertrain also names its controls (the trajectory CSV's columns), gives each
//! candidate's full operating point (engine map, machine use, energy balance)
//! and holds its rule-based baseline's building blocks.
//!
//! Layouts ([`Kind`]):
//! - [`through_the_road`]: the thesis's V60-like car — engine, ISG and gearbox on
//!   the front axle, a motor on the rear axle;
//! - [`p2`]: engine – disconnect clutch – motor – automatic gearbox, the gear a
//!   control the optimiser chooses;
//! - [`series`]: an engine–generator set on its best-efficiency line, a traction
//!   motor, the battery taking the difference;
//! - [`power_split`]: Toyota's THS-II, engine, generator and the ring gear with
//!   the motor joined by one planetary gear set, engine speed and torque the
//!   controls;
//! - [`fastsim`]: FASTSim 3's own power-based HEV, engine and motor power
//!   through one transmission efficiency, the battery by its efficiency.

mod demand;
pub mod fastsim;
pub mod p2;
pub mod power_split;
pub mod series;
pub mod through_the_road;

pub use demand::{Demand, Mode};
pub use fastsim::Fastsim;
pub use p2::P2;
pub use power_split::PowerSplit;
pub use series::Series;
pub use through_the_road::ThroughTheRoad;

use crate::error::CannotFollow;
use crate::vehicle::{Engine, Machine, Vehicle, VehicleConfig};
// The layouts' names belong to the vehicle file (`powertrain.kind`), so that
// the vehicle never uses this module.
pub use crate::vehicle::Kind;

/// What a layout calls the parts of its operating points: trajectory CSV
/// columns and chart labels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Labels {
    /// The two continuous controls ([`OperatingPoint::u`]).
    pub controls: [&'static str; 2],
    /// The two machines ([`OperatingPoint::machines`]), as column prefixes
    /// (empty: the layout has no second one).
    pub machines: [&'static str; 2],
    /// The two wheel-power paths ([`OperatingPoint::wheel_w`]), as columns
    /// (empty: the layout has one path).
    pub wheels: [&'static str; 2],
}

/// A control: which candidate of a step. The level indices mean what the
/// powertrain says ([`Powertrain::labels`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Control {
    /// Engine running.
    pub engine_on: bool,
    /// Gear, 0-based (0 for a layout without a gearbox).
    pub gear: u8,
    /// Index of the first control's level.
    pub i1: u16,
    /// Index of the second control's level.
    pub i2: u16,
}

/// One electric machine's share of an operating point.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MachinePoint {
    /// Speed [rad/s] (0 when the machine is declutched or idle).
    pub radps: f64,
    /// Shaft torque \[Nm\] (> 0 motoring).
    pub torque_nm: f64,
    /// Electrical power \[W\] (> 0 drawn from the battery side).
    pub el_w: f64,
    /// Machine and inverter loss \[W\].
    pub loss_w: f64,
    /// Loss of its transmission (gear, belt) \[W\].
    pub transmission_loss_w: f64,
}

/// Every power flow of one candidate over one step, for trajectories, plots and
/// the energy balance. `machines` and `wheel_w` are named by the powertrain
/// ([`Powertrain::labels`]); a layout with fewer leaves the rest zero.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct OperatingPoint {
    /// Engine running.
    pub engine_on: bool,
    /// Gear, 1-based (0: no gearbox).
    pub gear: usize,
    /// The two continuous control values ([`Powertrain::labels`]).
    pub u: [f64; 2],
    /// Engine speed [rad/s] (0 when off).
    pub engine_radps: f64,
    /// Engine brake torque \[Nm\].
    pub engine_torque_nm: f64,
    /// Fuel rate [g/s].
    pub fuel_gps: f64,
    /// Fuel power `ṁ·Q_lhv` \[W\].
    pub fuel_w: f64,
    /// Clutch slip loss \[W\].
    pub clutch_loss_w: f64,
    /// Gearbox and final-drive loss \[W\].
    pub driveline_loss_w: f64,
    /// The electric machines.
    pub machines: [MachinePoint; 2],
    /// Power put on the wheels by each path \[W\] (before the friction brakes).
    pub wheel_w: [f64; 2],
    /// Power dissipated by the friction brakes \[W\] (≥ 0).
    pub friction_brake_w: f64,
    /// Auxiliary load \[W\].
    pub aux_w: f64,
    /// Battery terminal power \[W\] (> 0 discharges).
    pub battery_w: f64,
}

impl OperatingPoint {
    /// Engine loss: fuel power less shaft power \[W\].
    pub fn engine_loss_w(&self) -> f64 {
        self.fuel_w - self.engine_torque_nm * self.engine_radps
    }

    /// Every loss of the powertrain except the battery's \[W\]: engine, clutch,
    /// driveline, machines and their transmissions, friction brakes, auxiliaries.
    pub fn losses_w(&self) -> f64 {
        self.engine_loss_w()
            + self.clutch_loss_w
            + self.driveline_loss_w
            + self
                .machines
                .iter()
                .map(|m| m.loss_w + m.transmission_loss_w)
                .sum::<f64>()
            + self.friction_brake_w
            + self.aux_w
    }

    /// Power delivered at the wheels, friction brakes deducted \[W\].
    pub fn delivered_w(&self) -> f64 {
        self.wheel_w[0] + self.wheel_w[1] - self.friction_brake_w
    }

    /// Positive shaft power of the electric machines (driving the car) \[W\].
    pub fn electric_traction_w(&self) -> f64 {
        self.machines
            .iter()
            .map(|m| (m.torque_nm * m.radps).max(0.0))
            .sum()
    }
}

/// A machine at speed `w` and torque `t` whose transmission puts `shaft_w` on
/// the shaft it drives. Its loss map covers `ω ≥ 0`; turning backwards (a
/// power-split's MG1) is the mirror image: the same power with the torque's
/// sign flipped.
pub(crate) fn machine_point(m: &Machine, w: f64, t: f64, shaft_w: f64) -> MachinePoint {
    let el = if w < 0.0 {
        m.electrical_w(-w, -t)
    } else {
        m.electrical_w(w, t)
    };
    let mech = t * w;
    MachinePoint {
        radps: if t == 0.0 { 0.0 } else { w },
        torque_nm: t,
        el_w: el,
        loss_w: el - mech,
        transmission_loss_w: (mech - shaft_w).abs(),
    }
}

/// The layout-specific part of a step: what [`CandidateTable::operating_point_on`]
/// needs to expand a candidate.
#[derive(Debug, Clone)]
pub enum StepData {
    /// A through-the-road step.
    ThroughTheRoad(through_the_road::Step),
    /// A P2 step.
    P2(p2::Step),
    /// A series step.
    Series(series::Step),
    /// A power-split step.
    PowerSplit(power_split::Step),
    /// A FASTSim-layout step.
    Fastsim(fastsim::Step),
}

impl Default for StepData {
    fn default() -> Self {
        StepData::ThroughTheRoad(through_the_road::Step::default())
    }
}

impl StepData {
    fn heap_bytes(&self) -> usize {
        match self {
            StepData::ThroughTheRoad(s) => s.heap_bytes(),
            StepData::P2(s) => s.heap_bytes(),
            StepData::Series(s) => s.heap_bytes(),
            StepData::PowerSplit(s) => s.heap_bytes(),
            StepData::Fastsim(s) => s.heap_bytes(),
        }
    }
}

/// The candidates of one step: parallel arrays, one entry per allowed control.
#[derive(Debug, Clone, Default)]
pub struct CandidateTable {
    /// Wheel demand of the step.
    pub demand: Demand,
    /// Standstill, traction or braking.
    pub mode: Mode,
    /// Fuel over the step \[g\] (without start fuel, which depends on the state).
    pub fuel_g: Vec<f64>,
    /// Battery terminal power \[W\].
    pub power_w: Vec<f64>,
    /// Engine running.
    pub engine_on: Vec<bool>,
    /// The controls.
    pub controls: Vec<Control>,
    /// The layout's own data of the step.
    pub step: StepData,
}

impl CandidateTable {
    /// Bytes the table holds, its own and on the heap (capacities, not lengths).
    pub fn bytes(&self) -> usize {
        std::mem::size_of::<Self>()
            + self.fuel_g.capacity() * 8
            + self.power_w.capacity() * 8
            + self.engine_on.capacity()
            + self.controls.capacity() * std::mem::size_of::<Control>()
            + self.step.heap_bytes()
    }

    /// Number of candidates.
    pub fn len(&self) -> usize {
        self.controls.len()
    }

    /// Whether there are none (never for a table returned by the model).
    pub fn is_empty(&self) -> bool {
        self.controls.is_empty()
    }

    /// Step length \[s\].
    pub fn dt_s(&self) -> f64 {
        self.demand.dt_s
    }

    /// Full operating point of candidate `i` on powertrain `p` (the one that
    /// built the table).
    pub fn operating_point_on(&self, p: &Powertrain, i: usize) -> OperatingPoint {
        let c = self.controls[i];
        let (i1, i2) = (c.i1 as usize, c.i2 as usize);
        let op = match (&self.step, p) {
            (StepData::ThroughTheRoad(s), _) => s.combine(c.engine_on, i1, i2),
            (StepData::P2(s), Powertrain::P2(p)) => {
                p.evaluate(s, c.engine_on, usize::from(c.gear), i1, i2)
            }
            (StepData::Series(s), Powertrain::Series(p)) => p.evaluate(s, c.engine_on, i1, i2),
            (StepData::PowerSplit(s), Powertrain::PowerSplit(p)) => {
                p.evaluate(s, c.engine_on, i1, i2)
            }
            (StepData::Fastsim(s), Powertrain::Fastsim(p)) => p.evaluate(s, c.engine_on, i1, i2),
            _ => panic!("a candidate table expanded on another powertrain than its own"),
        };
        op.expect("candidates in the table are feasible")
    }

    /// Empties the candidate columns, keeping their buffers.
    fn clear(&mut self) {
        self.fuel_g.clear();
        self.power_w.clear();
        self.engine_on.clear();
        self.controls.clear();
    }

    /// Appends a candidate.
    fn push(&mut self, control: Control, fuel_g: f64, power_w: f64) {
        self.fuel_g.push(fuel_g);
        self.power_w.push(power_w);
        self.engine_on.push(control.engine_on);
        self.controls.push(control);
    }

    /// The error of a step with no candidate: its demand and what the powertrain
    /// could give.
    fn cannot_follow(&self, k: usize, time_s: f64, available_w: f64) -> CannotFollow {
        let d = &self.demand;
        CannotFollow {
            step: k,
            time_s,
            speed_kmh: d.speed_mps * 3.6,
            demand_kw: d.wheel_power_w / 1e3,
            available_kw: available_w / 1e3,
            shortfall_kw: (d.wheel_power_w - available_w) / 1e3,
        }
    }
}

/// A powertrain: its components beyond the engine, battery and chassis, and its
/// control discretisation.
#[derive(Debug, Clone, PartialEq)]
pub enum Powertrain {
    /// Parallel through the road.
    ThroughTheRoad(ThroughTheRoad),
    /// P2 parallel.
    P2(P2),
    /// Series.
    Series(Series),
    /// Power-split.
    PowerSplit(PowerSplit),
    /// FASTSim's power-based HEV.
    Fastsim(Fastsim),
}

impl Powertrain {
    /// The layout of a (validated) vehicle file.
    pub fn from_config(c: &VehicleConfig, engine: &Engine) -> Self {
        match c.powertrain.kind {
            Kind::ThroughTheRoad => Powertrain::ThroughTheRoad(ThroughTheRoad::from_config(c)),
            Kind::P2 => Powertrain::P2(P2::from_config(c)),
            Kind::Series => Powertrain::Series(Series::from_config(c, engine)),
            Kind::PowerSplit => Powertrain::PowerSplit(PowerSplit::from_config(c, engine)),
            Kind::Fastsim => Powertrain::Fastsim(Fastsim::from_config(c)),
        }
    }

    /// The layout.
    pub fn kind(&self) -> Kind {
        match self {
            Powertrain::ThroughTheRoad(_) => Kind::ThroughTheRoad,
            Powertrain::P2(_) => Kind::P2,
            Powertrain::Series(_) => Kind::Series,
            Powertrain::PowerSplit(_) => Kind::PowerSplit,
            Powertrain::Fastsim(_) => Kind::Fastsim,
        }
    }

    /// Lists the candidates of a step with this demand into `table`, reusing its
    /// buffers. Fails when no control meets the demand, with the shortfall.
    pub fn fill(
        &self,
        v: &Vehicle,
        demand: Demand,
        table: &mut CandidateTable,
        k: usize,
        time_s: f64,
    ) -> Result<(), CannotFollow> {
        table.demand = demand;
        table.mode = demand.mode();
        table.clear();
        let available = match self {
            Powertrain::ThroughTheRoad(p) => p.fill(v, table),
            Powertrain::P2(p) => p.fill(v, table),
            Powertrain::Series(p) => p.fill(v, table),
            Powertrain::PowerSplit(p) => p.fill(v, table),
            Powertrain::Fastsim(p) => p.fill(v, table),
        };
        match available {
            None => Ok(()),
            Some(w) => Err(table.cannot_follow(k, time_s, w)),
        }
    }

    /// The names of its controls, machines and wheel-power paths.
    pub fn labels(&self) -> Labels {
        match self {
            Powertrain::ThroughTheRoad(_) => Labels {
                controls: ["u1", "u2"],
                machines: ["em", "isg"],
                wheels: ["front_wheel_w", "rear_wheel_w"],
            },
            Powertrain::P2(_) => Labels {
                controls: ["u_motor", "regen"],
                machines: ["motor", ""],
                wheels: ["wheel_w", ""],
            },
            Powertrain::Series(_) => Labels {
                controls: ["genset_w", "regen"],
                machines: ["motor", "generator"],
                wheels: ["wheel_w", ""],
            },
            Powertrain::PowerSplit(_) => Labels {
                controls: ["engine_load", "regen"],
                machines: ["mg2", "mg1"],
                wheels: ["wheel_w", ""],
            },
            Powertrain::Fastsim(_) => Labels {
                controls: ["engine_or_motor_w", "regen"],
                machines: ["motor", "battery_eff"],
                wheels: ["wheel_w", ""],
            },
        }
    }

    /// The through-the-road layout, if this is one.
    pub fn through_the_road(&self) -> Option<&ThroughTheRoad> {
        match self {
            Powertrain::ThroughTheRoad(p) => Some(p),
            _ => None,
        }
    }
}
