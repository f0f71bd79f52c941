//! Built-in cycles and the thesis-like trips.
//!
//! The CSV cycles are bundled from `cycles/` (see `cycles/README.md` for source and
//! licence of each). NEDC is generated here from the segment table of UN ECE
//! Regulation 83 (four elementary urban cycles ECE-15 and one extra-urban cycle
//! EUDC), so no third-party file is needed for it.

use super::{parse_csv, DriveCycle};

/// One segment of a regulation speed trace: `duration_s` seconds ending at
/// `end_kmh`, linear in time from the previous segment's end speed.
type Segment = (u32, f64);

/// UN ECE R83, elementary urban cycle (ECE-15), 195 s: idle, accelerations,
/// gear-change holds, cruises and decelerations as tabulated in the regulation.
const ECE15: [Segment; 25] = [
    (11, 0.0),  // idle
    (4, 15.0),  // accelerate 0 → 15 km/h
    (8, 15.0),  // cruise
    (2, 10.0),  // decelerate
    (3, 0.0),   // decelerate, clutch disengaged
    (21, 0.0),  // idle
    (5, 15.0),  // accelerate
    (2, 15.0),  // gear change
    (5, 32.0),  // accelerate
    (24, 32.0), // cruise
    (8, 10.0),  // decelerate
    (3, 0.0),   // decelerate, clutch disengaged
    (21, 0.0),  // idle
    (5, 15.0),  // accelerate
    (2, 15.0),  // gear change
    (9, 35.0),  // accelerate
    (2, 35.0),  // gear change
    (8, 50.0),  // accelerate
    (12, 50.0), // cruise
    (8, 35.0),  // decelerate
    (13, 35.0), // cruise
    (2, 32.0),  // gear change while decelerating
    (7, 10.0),  // decelerate
    (3, 0.0),   // decelerate, clutch disengaged
    (7, 0.0),   // idle
];

/// UN ECE R83, extra-urban driving cycle (EUDC), 400 s, for vehicles with a
/// 120 km/h top segment.
const EUDC: [Segment; 21] = [
    (20, 0.0),
    (5, 15.0),
    (2, 15.0),
    (9, 35.0),
    (2, 35.0),
    (8, 50.0),
    (2, 50.0),
    (13, 70.0),
    (50, 70.0),
    (8, 50.0),
    (69, 50.0),
    (13, 70.0),
    (50, 70.0),
    (35, 100.0),
    (30, 100.0),
    (20, 120.0),
    (10, 120.0),
    (16, 80.0),
    (8, 50.0),
    (10, 0.0),
    (20, 0.0),
];

/// NEDC at 1 Hz (1181 samples, 1180 s, 11.013 km), generated from the R83 tables.
pub fn nedc() -> DriveCycle {
    let mut speeds_kmh = vec![0.0];
    let segments = ECE15
        .iter()
        .cycle()
        .take(4 * ECE15.len())
        .chain(EUDC.iter());
    for &(duration, end_kmh) in segments {
        let start = *speeds_kmh.last().expect("starts with one sample");
        for s in 1..=duration {
            speeds_kmh.push(start + (end_kmh - start) * f64::from(s) / f64::from(duration));
        }
    }
    let time_s = (0..speeds_kmh.len()).map(|k| k as f64).collect();
    let speed_mps = speeds_kmh.iter().map(|v| v / 3.6).collect();
    DriveCycle::new("nedc", time_s, speed_mps, None).expect("the regulation table is a valid cycle")
}

/// Bundled CSV cycles: (name, file, contents).
const BUNDLED: [(&str, &str, &str); 11] = [
    (
        "wltc3b",
        "cycles/wltc_class3b.csv",
        include_str!("../../cycles/wltc_class3b.csv"),
    ),
    (
        "wltc3a",
        "cycles/wltc_class3a.csv",
        include_str!("../../cycles/wltc_class3a.csv"),
    ),
    (
        "wltc2",
        "cycles/wltc_class2.csv",
        include_str!("../../cycles/wltc_class2.csv"),
    ),
    (
        "udds",
        "cycles/udds.csv",
        include_str!("../../cycles/udds.csv"),
    ),
    (
        "ftp75",
        "cycles/ftp75.csv",
        include_str!("../../cycles/ftp75.csv"),
    ),
    (
        "hwfet",
        "cycles/hwfet.csv",
        include_str!("../../cycles/hwfet.csv"),
    ),
    (
        "us06",
        "cycles/us06.csv",
        include_str!("../../cycles/us06.csv"),
    ),
    (
        "artemis-urban",
        "cycles/artemis_urban.csv",
        include_str!("../../cycles/artemis_urban.csv"),
    ),
    (
        "artemis-rural",
        "cycles/artemis_rural.csv",
        include_str!("../../cycles/artemis_rural.csv"),
    ),
    (
        "artemis-motorway",
        "cycles/artemis_motorway130.csv",
        include_str!("../../cycles/artemis_motorway130.csv"),
    ),
    (
        "artemis-motorway150",
        "cycles/artemis_motorway150.csv",
        include_str!("../../cycles/artemis_motorway150.csv"),
    ),
];

const NAMES: [&str; 12] = [
    "nedc",
    "wltc3b",
    "wltc3a",
    "wltc2",
    "udds",
    "ftp75",
    "hwfet",
    "us06",
    "artemis-urban",
    "artemis-rural",
    "artemis-motorway",
    "artemis-motorway150",
];

/// Names of the standard cycles, in display order.
pub fn builtin_names() -> &'static [&'static str] {
    &NAMES
}

/// A thesis-like trip: standard cycles driven one after another, with the distance
/// estimate a causal strategy is given.
#[derive(Debug, Clone, Copy)]
pub struct TripSpec {
    /// Trip name (`trip1` … `trip8`).
    pub name: &'static str,
    /// Standard cycles in driving order.
    pub parts: &'static [&'static str],
    /// The trip-length estimate given to causal strategies \[km\]. As in the thesis,
    /// the estimate falls a little short of the true distance.
    pub estimate_km: f64,
    /// What the trip stands for.
    pub description: &'static str,
}

/// The eight thesis-like trips (thesis appendix A; SPEC §4). The thesis's logged
/// trips are not public, so each is composed of public cycles to the thesis's
/// length and character.
pub const TRIPS: [TripSpec; 8] = [
    TripSpec {
        name: "trip1",
        parts: &[
            "nedc", "nedc", "nedc", "nedc", "nedc", "nedc", "nedc", "nedc",
        ],
        estimate_km: 80.0,
        description: "8 × NEDC; the thesis estimated 80 km for 87.2 km",
    },
    TripSpec {
        name: "trip2",
        parts: &["ftp75", "artemis-urban", "hwfet", "artemis-motorway"],
        estimate_km: 67.0,
        description: "city first, then highway (thesis: 67.94 km, estimate 67 km)",
    },
    TripSpec {
        name: "trip3",
        parts: &["hwfet", "artemis-motorway", "ftp75", "artemis-urban"],
        estimate_km: 67.0,
        description: "trip2's segments, highway first",
    },
    TripSpec {
        name: "trip4",
        parts: &[
            "wltc3b",
            "artemis-rural",
            "artemis-motorway",
            "ftp75",
            "hwfet",
            "us06",
            "wltc3b",
            "udds",
            "artemis-urban",
        ],
        estimate_km: 156.0,
        description: "long mixed trip (thesis: 156.39 km, estimate 156 km)",
    },
    TripSpec {
        name: "trip5",
        parts: &[
            "artemis-urban",
            "artemis-motorway",
            "hwfet",
            "artemis-motorway150",
            "us06",
        ],
        estimate_km: 92.0,
        description: "highway trip (thesis: ≈ 92 km)",
    },
    TripSpec {
        name: "trip6",
        parts: &["wltc3b", "artemis-rural", "udds", "hwfet", "wltc3b"],
        estimate_km: 92.0,
        description: "mixed trip (thesis: estimate 92 km)",
    },
    TripSpec {
        name: "trip7",
        parts: &[
            "wltc3b",
            "artemis-rural",
            "nedc",
            "artemis-urban",
            "artemis-urban",
        ],
        estimate_km: 60.0,
        description: "mixed trip (thesis: ≈ 60 km)",
    },
    TripSpec {
        name: "trip8",
        parts: &[
            "wltc3b",
            "artemis-rural",
            "artemis-motorway",
            "hwfet",
            "udds",
            "wltc3b",
        ],
        estimate_km: 120.0,
        description: "mixed trip (thesis: ≈ 120 km)",
    },
];

/// Names of the thesis-like trips.
pub fn trip_names() -> impl Iterator<Item = &'static str> {
    TRIPS.iter().map(|t| t.name)
}

fn standard(name: &str) -> Option<DriveCycle> {
    if name == "nedc" {
        return Some(nedc());
    }
    let &(name, file, text) = BUNDLED.iter().find(|(n, _, _)| *n == name)?;
    let cycle = parse_csv(text.as_bytes(), file).expect("bundled cycles are valid (tested)");
    Some(cycle.with_name(name))
}

/// A built-in cycle or trip by name.
pub fn builtin(name: &str) -> Option<DriveCycle> {
    if let Some(c) = standard(name) {
        return Some(c);
    }
    let trip = TRIPS.iter().find(|t| t.name == name)?;
    let parts: Vec<DriveCycle> = trip
        .parts
        .iter()
        .map(|p| standard(p).expect("trip parts are standard cycles"))
        .collect();
    let refs: Vec<&DriveCycle> = parts.iter().collect();
    DriveCycle::concat(&refs, trip.name)
        .and_then(|c| c.with_estimate_m(trip.estimate_km * 1000.0))
        .ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nedc_breakpoints_follow_r83() {
        let c = nedc();
        assert_eq!(c.time_s.len(), 1181);
        let kmh = |t: usize| c.speed_mps[t] * 3.6;
        assert!(kmh(11).abs() < 1e-12 && (kmh(15) - 15.0).abs() < 1e-12);
        assert!((kmh(1120) - 120.0).abs() < 1e-9 && kmh(1160).abs() < 1e-12);
        assert!((c.distance_m() - 11013.0).abs() < 1.0, "{}", c.distance_m());
    }

    #[test]
    fn every_builtin_loads_and_trips_underestimate() {
        for name in builtin_names().iter().copied().chain(trip_names()) {
            let c = builtin(name).unwrap();
            assert!(c.steps() > 100, "{name}");
        }
        for t in TRIPS {
            let c = builtin(t.name).unwrap();
            let ratio = c.estimated_distance_m / c.distance_m();
            assert!(
                (0.9..1.0).contains(&ratio),
                "{}: estimate/true = {ratio}",
                t.name
            );
        }
    }
}
