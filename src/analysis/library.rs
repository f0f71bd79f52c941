//! Figures of a library vehicle for `emsbench vehicles`: layout, test mass,
//! battery energy, the problem it poses, and a plug-in's electric range.

use serde::Serialize;

use crate::model::Model;
use crate::sim::{simulate, SimOptions, StepContext, Strategy, TripInfo};
use crate::strategy::{Ecms, EcmsMode, EcmsSettings};
use crate::vehicle::{Factors, Vehicle};

/// Repetitions of WLTC 3b over which the electric range is sought (466 km).
pub const RANGE_REPEATS: usize = 20;

/// Least-fuel control until SoC reaches the target, then the most charging
/// control (the rest of the run is not read; it only has to go on).
struct UntilDepleted {
    ecms: Ecms,
    soc_final: f64,
}

impl Strategy for UntilDepleted {
    fn name(&self) -> &str {
        "electric-range"
    }
    fn reset(&mut self, trip: &TripInfo) {
        self.ecms.reset(trip);
    }
    fn decide(&mut self, ctx: &StepContext) -> Option<usize> {
        if ctx.soc > self.soc_final {
            return self.ecms.decide(ctx);
        }
        (0..ctx.table.len())
            .filter(|&i| ctx.battery(i).is_ok())
            .min_by(|&a, &b| ctx.table.power_w[a].total_cmp(&ctx.table.power_w[b]))
    }
}

/// One vehicle's row.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LibraryRow {
    /// Library name.
    pub name: String,
    /// The file's free-text name.
    pub title: String,
    /// Layout.
    pub kind: String,
    /// Test mass \[kg\].
    pub mass_kg: f64,
    /// Battery energy from 0 to 100 % SoC \[kWh\].
    pub battery_kwh: f64,
    /// Energy of its SoC window from the start SoC to the target \[kWh\] (0 for a
    /// charge-sustaining problem).
    pub usable_kwh: f64,
    /// Whether trips deplete the battery (a plug-in) or sustain its charge.
    pub plug_in: bool,
    /// The problem in words.
    pub problem: String,
    /// Distance on repeated WLTC 3b until SoC reaches the target under
    /// least-fuel control \[km\] (plug-ins; `None` beyond [`RANGE_REPEATS`]
    /// cycles).
    pub electric_range_km: Option<f64>,
    /// Fuel burnt over that distance \[g\] (where the motor alone could not
    /// drive).
    pub fuel_in_range_g: Option<f64>,
}

/// A plug-in's electric range on `base` repeated [`RANGE_REPEATS`] times: the
/// distance until SoC first reaches the target under least-fuel control (s = 0:
/// the engine only where the motor cannot drive) \[km\], and the fuel burnt on
/// the way \[g\]; `None` when the target is not reached.
pub fn electric_range(
    v: &Vehicle,
    base: &str,
) -> Result<(Option<f64>, Option<f64>), crate::error::SimError> {
    let b = &v.config.battery;
    let cycle = crate::cycle::resolve(&format!("{base}*{RANGE_REPEATS}"))
        .expect("a repeated built-in cycle resolves");
    let model = Model::new(v.clone());
    let mut ecms = UntilDepleted {
        // s = 0: charge costs nothing, so the battery drives wherever it can.
        ecms: Ecms::new(EcmsMode::Const(0.0), EcmsSettings::default()),
        soc_final: b.soc_final,
    };
    let opts = SimOptions {
        // Only the distance and the fuel are read: the run is not scored.
        factors: Some(Factors::UNPRICED),
        ..SimOptions::default()
    };
    let run = simulate(&model, &cycle, &mut ecms, &opts)?;
    let km = run.metrics.charge_depleting_km;
    let fuel = km.map(|km| {
        let t = &run.trajectory;
        let n = t
            .samples
            .iter()
            .position(|s| s.distance_m >= km * 1e3)
            .unwrap_or(t.points.len())
            .min(t.points.len());
        (0..n)
            .map(|k| {
                t.points[k].fuel_gps * (t.samples[k + 1].time_s - t.samples[k].time_s)
                    + if t.starts[k] {
                        v.engine.start_fuel_g
                    } else {
                        0.0
                    }
            })
            .sum()
    });
    Ok((km, fuel))
}

/// The row of vehicle `v`, listed as `name`.
pub fn library_row(name: &str, v: &Vehicle) -> Result<LibraryRow, crate::error::SimError> {
    let b = &v.config.battery;
    let plug_in = b.soc_final < b.soc_init;
    let battery_kwh = v.battery.energy_between_j(0.0, 1.0) / 3.6e6;
    let usable_kwh = if plug_in {
        v.battery.energy_between_j(b.soc_final, b.soc_init) / 3.6e6
    } else {
        0.0
    };
    let (electric_range_km, fuel_in_range_g) = if plug_in {
        electric_range(v, "wltc3b")?
    } else {
        (None, None)
    };
    let problem = if plug_in {
        format!(
            "plug-in: {:.0} % → ≥ {:.0} %",
            100.0 * b.soc_init,
            100.0 * b.soc_final
        )
    } else {
        format!("charge-sustaining at {:.0} %", 100.0 * b.soc_init)
    };
    Ok(LibraryRow {
        name: name.to_string(),
        title: v.config.name.clone(),
        kind: v.config.powertrain.kind.to_string(),
        mass_kg: v.chassis.mass_kg,
        battery_kwh,
        usable_kwh,
        plug_in,
        problem,
        electric_range_km,
        fuel_in_range_g,
    })
}
