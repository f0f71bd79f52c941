//! Every bundled cycle's duration and distance match ../shared/cycles/PROVENANCE.md
//! (figures copied from its summary table), and the generated NEDC matches the
//! reference copy sample by sample where that copy is available.

use emsbench::cycle;

/// (name, samples, duration s, distance km) from PROVENANCE.md's summary table.
const PROVENANCE: [(&str, usize, f64, f64); 12] = [
    ("udds", 1370, 1369.0, 11.990),
    ("ftp75", 1875, 1874.0, 17.770),
    ("hwfet", 766, 765.0, 16.507),
    ("us06", 601, 600.0, 12.888),
    ("nedc", 1181, 1180.0, 11.013),
    ("wltc3b", 1801, 1800.0, 23.266),
    ("wltc3a", 1801, 1800.0, 23.194),
    ("wltc2", 1801, 1800.0, 22.649),
    ("artemis-urban", 994, 993.0, 4.870),
    ("artemis-rural", 1082, 1081.0, 17.272),
    ("artemis-motorway", 1068, 1067.0, 28.736),
    ("artemis-motorway150", 1068, 1067.0, 29.545),
];

/// PROVENANCE.md gives distances to the metre.
const DISTANCE_TOL_KM: f64 = 0.0005;

#[test]
fn bundled_cycles_match_provenance() {
    for (name, samples, duration, km) in PROVENANCE {
        let c = cycle::builtin(name).unwrap();
        assert_eq!(c.time_s().len(), samples, "{name}");
        assert!(
            (c.duration_s() - duration).abs() < 1e-9,
            "{name}: {} s",
            c.duration_s()
        );
        let d = c.distance_m() / 1e3;
        assert!(
            (d - km).abs() <= DISTANCE_TOL_KM,
            "{name}: {d} km vs {km} km"
        );
    }
}

#[test]
fn generated_nedc_matches_reference_copy() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/cycles/nedc.csv");
    if !path.exists() {
        eprintln!(
            "skipped: {} not present (it is beside the repository in development and CI)",
            path.display()
        );
        return;
    }
    let reference = cycle::load_csv(&path).unwrap();
    let ours = cycle::nedc();
    assert_eq!(reference.time_s(), ours.time_s());
    // The reference was stored through single precision: 4e-4 km/h at most.
    let worst = reference
        .speed_mps()
        .iter()
        .zip(ours.speed_mps())
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(
        worst * 3.6 < 5e-4,
        "largest difference {} km/h",
        worst * 3.6
    );
}

#[test]
fn trips_have_their_thesis_lengths() {
    // (trip, lower, upper bound of the true distance in km): each a few per cent
    // above the thesis's estimate.
    for (name, lo, hi) in [
        ("trip1", 87.0, 89.0),
        ("trip2", 67.0, 69.0),
        ("trip3", 67.0, 69.0),
        ("trip4", 156.0, 158.0),
        ("trip5", 92.0, 94.0),
        ("trip6", 92.0, 94.0),
        ("trip7", 60.0, 62.0),
        ("trip8", 120.0, 122.0),
    ] {
        let c = cycle::builtin(name).unwrap();
        let km = c.distance_m() / 1e3;
        assert!((lo..hi).contains(&km), "{name}: {km} km");
        assert!(
            c.estimated_distance_m() / 1e3 <= km,
            "{name}: estimate above the true distance"
        );
    }
    let t2 = cycle::builtin("trip2").unwrap();
    let t3 = cycle::builtin("trip3").unwrap();
    assert!(
        (t2.distance_m() - t3.distance_m()).abs() < 1e-6,
        "trip2 and trip3 share their segments"
    );
}
