//! The vehicle file's checks, through edits of the built-in file: each error
//! names its file and field.

use super::*;

fn with(edit: impl Fn(&mut toml::Table)) -> Result<VehicleConfig, VehicleError> {
    let mut t: toml::Table = toml::from_str(DEFAULT_VEHICLE_TOML).unwrap();
    edit(&mut t);
    VehicleConfig::from_toml(&toml::to_string(&t).unwrap(), "test.toml")
}

fn section<'a>(t: &'a mut toml::Table, name: &str) -> &'a mut toml::Table {
    t.get_mut(name).unwrap().as_table_mut().unwrap()
}

/// An efficiency curve as a TOML table.
fn curve(powers: &[f64], effs: &[f64]) -> toml::Value {
    let mut c = toml::Table::new();
    c.insert(
        "output_power_kw".into(),
        toml::Value::try_from(powers).unwrap(),
    );
    c.insert("efficiency".into(), toml::Value::try_from(effs).unwrap());
    toml::Value::Table(c)
}

#[test]
fn efficiency_curves_replace_the_models_and_are_checked() {
    // An engine curve to the peak (158 kW) replaces the Willans model, whose
    // fields are then not needed; the map steps still are.
    let ok = with(|t| {
        let e = section(t, "engine");
        e.insert(
            "efficiency_curve".into(),
            curve(&[0.0, 50.0, 160.0], &[0.1, 0.38, 0.33]),
        );
        e.remove("willans_e0");
        e.remove("displacement_l");
    })
    .unwrap();
    let v = crate::vehicle::Vehicle::from_config(ok).unwrap();
    let w = 2000.0 * crate::vehicle::RPM;
    let p = 150.0 * w;
    let expected = p / (0.1 + (0.38 - 0.1) * p / 50e3) / v.engine.lhv_j_per_g;
    let got = v.engine.fuel_gps.eval(w, 150.0);
    assert!((got / expected - 1.0).abs() < 1e-9, "{got} {expected}");
    type Edit = Box<dyn Fn(&mut toml::Table)>;
    let cases: Vec<(Edit, &str)> = vec![
        (
            Box::new(|t| {
                section(t, "engine")
                    .insert("efficiency_curve".into(), curve(&[1.0, 160.0], &[0.3, 0.3]));
            }),
            "must start at 0 kW",
        ),
        (
            Box::new(|t| {
                section(t, "engine")
                    .insert("efficiency_curve".into(), curve(&[0.0, 100.0], &[0.3, 0.3]));
            }),
            "below the peak power",
        ),
        (
            Box::new(|t| {
                section(t, "engine")
                    .insert("efficiency_curve".into(), curve(&[0.0, 160.0], &[0.3, 1.3]));
            }),
            "not an efficiency",
        ),
        (
            Box::new(|t| {
                let mut c = curve(&[0.0, 70.0], &[0.9, 0.9]);
                c.as_table_mut()
                    .unwrap()
                    .insert("idle_fuel_kw".into(), 1.0.into());
                section(t, "motor").insert("efficiency_curve".into(), c);
            }),
            "belongs to an engine's curve",
        ),
        (
            Box::new(|t| {
                section(t, "motor").remove("loss_kc_w_per_nm2");
            }),
            "motor.loss_kc_w_per_nm2",
        ),
    ];
    for (edit, expected) in cases {
        let msg = with(edit).expect_err(expected).to_string();
        assert!(msg.contains(expected), "message {msg:?} lacks {expected:?}");
    }
}

#[test]
fn builtin_is_valid_and_round_trips() {
    let v = VehicleConfig::builtin();
    let again = VehicleConfig::from_toml(&v.to_toml(), "round-trip").unwrap();
    assert_eq!(v, again);
}

#[test]
fn bad_files_name_the_field() {
    type Edit = Box<dyn Fn(&mut toml::Table)>;
    let cases: Vec<(Edit, &str)> = vec![
        (
            Box::new(|t| {
                section(t, "chassis").insert("masss_kg".into(), 1.0.into());
            }),
            "unknown field `masss_kg`",
        ),
        (
            Box::new(|t| {
                section(t, "battery").insert("capacity_ah".into(), 0.0.into());
            }),
            "`battery.capacity_ah`: 0 must be > 0",
        ),
        (
            Box::new(|t| {
                section(t, "battery").insert("capacity_ah".into(), (-3.0).into());
            }),
            "battery.capacity_ah",
        ),
        (
            Box::new(|t| {
                let b = section(t, "battery");
                b.insert("soc_min".into(), 0.95.into());
                b.insert("soc_max".into(), 0.1.into());
            }),
            "reversed",
        ),
        (
            Box::new(|t| {
                section(t, "battery").insert(
                    "voc_v".into(),
                    toml::Value::try_from(vec![
                        300.0, 310.0, 305.0, 320.0, 330.0, 340.0, 350.0, 360.0, 370.0, 380.0, 390.0,
                    ])
                    .unwrap(),
                );
            }),
            "open-circuit voltage must not fall",
        ),
        (
            Box::new(|t| {
                section(t, "engine").insert(
                    "full_load_speed_rpm".into(),
                    toml::Value::try_from(vec![
                        800.0, 1000.0, 900.0, 1500.0, 3000.0, 3500.0, 4000.0, 4500.0,
                    ])
                    .unwrap(),
                );
            }),
            "engine.full_load_speed_rpm",
        ),
        (
            Box::new(|t| {
                section(t, "gearbox").insert(
                    "ratios".into(),
                    toml::Value::try_from(vec![2.0, 3.0]).unwrap(),
                );
            }),
            "gearbox.ratios",
        ),
        (
            Box::new(|t| {
                section(t, "motor").remove("max_torque_nm");
            }),
            "missing field `max_torque_nm`",
        ),
        (
            Box::new(|t| {
                section(t, "control").insert("isg_levels".into(), 4.into());
            }),
            "control.isg_levels",
        ),
        (
            Box::new(|t| {
                section(t, "chassis").insert("mass_kg".into(), "heavy".into());
            }),
            "mass_kg",
        ),
    ];
    for (edit, expected) in cases {
        let msg = with(edit).expect_err(expected).to_string();
        assert!(msg.contains(expected), "message {msg:?} lacks {expected:?}");
        assert!(msg.starts_with("test.toml"), "{msg}");
    }
}

#[test]
fn non_monotone_fuel_map_is_rejected() {
    let err = with(|t| {
        let map = toml::toml! {
            speed_rpm = [800.0, 4500.0]
            torque_nm = [0.0, 200.0, 450.0]
            values = [[0.1, 2.0, 1.5], [0.5, 5.0, 9.0]]
        };
        section(t, "engine").insert("fuel_map".into(), toml::Value::Table(map));
    })
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("engine.fuel_map.values") && err.contains("must not fall"),
        "{err}"
    );
}
