//! The test procedures behind published figures, so that the library's cars
//! can be set against their makers' and the EPA's numbers
//! (`examples/library_figures.rs`): the charge-sustaining start, the EPA's
//! derived 5-cycle fuel economy and label range, the ECE R101 weighting of a
//! plug-in's NEDC consumption, and the units they are published in.

use crate::error::VehicleError;
use crate::vehicle::Vehicle;

/// Litres per US gallon.
pub const L_PER_US_GALLON: f64 = 3.785_411_784;

/// Kilometres per mile.
pub const KM_PER_MILE: f64 = 1.609_344;

/// The EPA's label range of a plug-in as a share of its unadjusted range on
/// repeated UDDS (the derived 5-cycle adjustment of electric range).
pub const EPA_RANGE_FACTOR: f64 = 0.7;

/// ECE R101's assumed distance between two battery charges \[km\] (`Dav`).
pub const R101_DAV_KM: f64 = 25.0;

/// Fuel consumption [L/100 km] as fuel economy \[mpg, US\].
pub fn mpg_of_l_per_100km(l_per_100km: f64) -> f64 {
    100.0 * L_PER_US_GALLON / (KM_PER_MILE * l_per_100km)
}

/// The EPA's label city fuel economy from the unadjusted city test (FTP/UDDS)
/// \[mpg\]: the derived 5-cycle equation with the 2008 rule's coefficients
/// (40 CFR 600.210-08; model years 2011 to 2016, revised from 2017).
pub fn epa_city_mpg(unadjusted_mpg: f64) -> f64 {
    1.0 / (0.003_259 + 1.180_5 / unadjusted_mpg)
}

/// The EPA's label highway fuel economy from the unadjusted highway test
/// (HWFET) \[mpg\], as [`epa_city_mpg`].
pub fn epa_highway_mpg(unadjusted_mpg: f64) -> f64 {
    1.0 / (0.001_376 + 1.346_6 / unadjusted_mpg)
}

/// The EPA's label combined fuel economy from the unadjusted city (UDDS) and
/// highway (HWFET) tests \[mpg\]: 55 % city, 45 % highway, harmonically (by fuel
/// per distance).
pub fn epa_combined_mpg(udds_mpg: f64, hwfet_mpg: f64) -> f64 {
    1.0 / (0.55 / epa_city_mpg(udds_mpg) + 0.45 / epa_highway_mpg(hwfet_mpg))
}

/// ECE R101's weighted consumption of an externally chargeable hybrid:
/// `(De·C1 + Dav·C2) / (De + Dav)` with `C1` the consumption of the test from
/// full charge, `C2` that of the charge-sustaining test, `De` the electric
/// range \[km\] and `Dav` = [`R101_DAV_KM`] (any unit of consumption: the result
/// has it).
pub fn r101_weighted(full_charge: f64, charge_sustaining: f64, electric_range_km: f64) -> f64 {
    (electric_range_km * full_charge + R101_DAV_KM * charge_sustaining)
        / (electric_range_km + R101_DAV_KM)
}

/// The vehicle as the charge-sustaining tests start it: the battery at its
/// target SoC (`soc_init = soc_final`), so that a trip must end where it began;
/// everything else, its factors included, as it is. A charge-sustaining
/// hybrid is returned as it is.
pub fn charge_sustaining(v: &Vehicle) -> Result<Vehicle, VehicleError> {
    let mut config = v.config.clone();
    config.battery.soc_init = config.battery.soc_final;
    let mut cs = Vehicle::from_config(config)?;
    cs.factors = v.factors;
    Ok(cs)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn units_and_the_derived_equations() {
        // 235.2 mpg·L/100 km.
        assert!((mpg_of_l_per_100km(1.0) - 235.214_583).abs() < 1e-5);
        // The 2008 rule: 30 mpg unadjusted city is about 23.7 mpg on the label.
        assert!((epa_city_mpg(30.0) - 1.0 / (0.003_259 + 1.180_5 / 30.0)).abs() < 1e-12);
        assert!(epa_city_mpg(30.0) < 30.0 && epa_highway_mpg(40.0) < 40.0);
        // Equal city and highway label figures combine to themselves.
        let (c, h) = (45.0, 50.0);
        let udds = 1.180_5 / (1.0 / c - 0.003_259);
        let hwfet = 1.346_6 / (1.0 / h - 0.001_376);
        let combined = epa_combined_mpg(udds, hwfet);
        assert!((combined - 1.0 / (0.55 / c + 0.45 / h)).abs() < 1e-9);
    }

    #[test]
    fn r101_weighting() {
        // An electric first test and 50 km of range: a third of C2.
        assert!((r101_weighted(0.0, 5.7, 50.0) - 1.9).abs() < 1e-12);
        assert!((r101_weighted(3.0, 3.0, 40.0) - 3.0).abs() < 1e-12);
    }

    #[test]
    fn a_plug_in_starts_at_its_target() {
        let v = Vehicle::builtin();
        let cs = charge_sustaining(&v).unwrap();
        let b = &cs.config.battery;
        assert_eq!(b.soc_init.to_bits(), b.soc_final.to_bits());
        assert_eq!(cs.factors, v.factors);
        assert!(v.config.battery.soc_init > b.soc_init);
    }
}
