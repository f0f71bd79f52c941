//! CSV loader for user cycles.
//!
//! Accepted headers (order free, case-sensitive, a UTF-8 BOM is skipped):
//! - `time_s,speed_mps[,grade]`
//! - `time_s,speed_kmh[,grade]`
//! - FASTSim's `time_seconds,speed_meters_per_second,grade`
//!
//! `grade` is rise over run (0.05 = 5 %). Any other column is rejected, so that a
//! misspelt header never silently drops data.

use std::io::Read;
use std::path::Path;

use super::DriveCycle;
use crate::error::CycleError;

#[derive(Clone, Copy, PartialEq)]
enum Column {
    Time,
    SpeedMps,
    SpeedKmh,
    Grade,
}

fn column_of(header: &str) -> Option<Column> {
    match header {
        "time_s" | "time_seconds" => Some(Column::Time),
        "speed_mps" | "speed_meters_per_second" => Some(Column::SpeedMps),
        "speed_kmh" => Some(Column::SpeedKmh),
        "grade" => Some(Column::Grade),
        _ => None,
    }
}

/// Loads a cycle from a CSV file; the cycle is named after the file stem.
pub fn load_csv(path: &Path) -> Result<DriveCycle, CycleError> {
    let file = std::fs::File::open(path).map_err(|source| CycleError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let name = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "cycle".into());
    let cycle = parse_csv(file, &path.display().to_string())?;
    Ok(cycle.with_name(name))
}

/// Parses a cycle from CSV text. `file` names the source in error messages and is
/// the cycle's name.
pub fn parse_csv<R: Read>(reader: R, file: &str) -> Result<DriveCycle, CycleError> {
    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(true)
        .trim(csv::Trim::All)
        .from_reader(reader);
    let malformed = |line: u64, message: String| CycleError::Malformed {
        file: file.to_string(),
        line,
        message,
    };
    let headers = rdr
        .headers()
        .map_err(|e| malformed(1, e.to_string()))?
        .clone();
    if headers.is_empty()
        || (headers.len() == 1 && headers[0].trim_start_matches('\u{feff}').is_empty())
    {
        return Err(CycleError::Empty {
            file: file.to_string(),
        });
    }
    let mut columns = Vec::with_capacity(headers.len());
    for h in headers.iter() {
        let h = h.trim_start_matches('\u{feff}');
        let c = column_of(h).ok_or_else(|| CycleError::UnknownHeader {
            file: file.to_string(),
            header: h.to_string(),
        })?;
        if columns.contains(&c)
            || (c == Column::SpeedKmh && columns.contains(&Column::SpeedMps))
            || (c == Column::SpeedMps && columns.contains(&Column::SpeedKmh))
        {
            return Err(malformed(
                1,
                format!("column `{h}` given twice (or both speed_mps and speed_kmh)"),
            ));
        }
        columns.push(c);
    }
    let missing = |column: &str| CycleError::MissingColumn {
        file: file.to_string(),
        column: column.to_string(),
    };
    if !columns.contains(&Column::Time) {
        return Err(missing("time_s"));
    }
    if !columns.contains(&Column::SpeedMps) && !columns.contains(&Column::SpeedKmh) {
        return Err(missing("speed_mps"));
    }

    let mut time_s = Vec::new();
    let mut speed_mps = Vec::new();
    let mut grade = Vec::new();
    let has_grade = columns.contains(&Column::Grade);
    for record in rdr.records() {
        let record = record.map_err(|e| {
            let line = e.position().map(|p| p.line()).unwrap_or(0);
            malformed(line, format!("cannot read the row: {e}"))
        })?;
        // The csv crate tracks the line of each record; a record always has one.
        let line = record.position().map(|p| p.line()).unwrap_or(0);
        if record.len() != columns.len() {
            return Err(malformed(
                line,
                format!("expected {} cells, found {}", columns.len(), record.len()),
            ));
        }
        let (mut t, mut v, mut g) = (f64::NAN, f64::NAN, 0.0);
        let mut speed_cell = ("speed_mps", String::new());
        for (cell, (&c, header)) in record.iter().zip(columns.iter().zip(headers.iter())) {
            let header = header.trim_start_matches('\u{feff}');
            let value: f64 = cell.parse().map_err(|_| {
                malformed(line, format!("column `{header}`: `{cell}` is not a number"))
            })?;
            if !value.is_finite() {
                return Err(CycleError::NotFinite {
                    file: file.to_string(),
                    line,
                    column: header.to_string(),
                    value: cell.to_string(),
                });
            }
            match c {
                Column::Time => t = value,
                Column::SpeedMps | Column::SpeedKmh => {
                    v = if c == Column::SpeedKmh {
                        value / 3.6
                    } else {
                        value
                    };
                    speed_cell = (header, cell.to_string());
                }
                Column::Grade => g = value,
            }
        }
        if v < 0.0 {
            return Err(CycleError::NegativeSpeed {
                file: file.to_string(),
                line,
                column: speed_cell.0.to_string(),
                value: speed_cell.1,
            });
        }
        if g.abs() > super::MAX_GRADE {
            return Err(CycleError::GradeOutOfRange {
                file: file.to_string(),
                line,
                value: g,
            });
        }
        if let Some(&prev) = time_s.last() {
            if t <= prev {
                return Err(CycleError::TimeNotIncreasing {
                    file: file.to_string(),
                    line,
                    time_s: t,
                    previous_s: prev,
                });
            }
        }
        // Refused as soon as the file is longer than any cycle may be, before
        // the rest is read.
        if time_s.len() > super::MAX_STEPS {
            return Err(CycleError::TooLong {
                name: file.to_string(),
                steps: time_s.len(),
                max: super::MAX_STEPS,
                days: super::MAX_STEPS as f64 / 86_400.0,
            });
        }
        time_s.push(t);
        speed_mps.push(v);
        grade.push(g);
    }
    if time_s.is_empty() {
        return Err(CycleError::Empty {
            file: file.to_string(),
        });
    }
    let grade = if has_grade { Some(grade) } else { None };
    DriveCycle::new(file, time_s, speed_mps, grade)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<DriveCycle, CycleError> {
        parse_csv(text.as_bytes(), "test.csv")
    }

    #[test]
    fn accepts_the_three_header_styles() {
        let a = parse("time_s,speed_mps\n0,0\n1,10\n").unwrap();
        let b = parse("time_s,speed_kmh,grade\n0,0,0\n1,36,0.01\n").unwrap();
        let c =
            parse("\u{feff}time_seconds,speed_meters_per_second,grade\n0,0,0\n1,10,0\n").unwrap();
        assert!((a.speed_mps[1] - 10.0).abs() < 1e-12);
        assert!((b.speed_mps[1] - 10.0).abs() < 1e-12);
        assert!((b.grade[1] - 0.01).abs() < 1e-15);
        assert_eq!(a.speed_mps, c.speed_mps);
    }

    #[test]
    fn errors_name_file_and_line() {
        let cases = [
            ("", "empty"),
            ("time_s,speed_mps\n", "empty"),
            ("time_s,velocity\n0,0\n", "unknown column `velocity`"),
            ("time_s\n0\n1\n", "missing column `speed_mps`"),
            ("speed_mps\n0\n1\n", "missing column `time_s`"),
            (
                "time_s,speed_mps\n0,0\n1,NaN\n",
                "test.csv:3: column `speed_mps` is not a finite",
            ),
            (
                "time_s,speed_mps\n0,0\n1,-2\n",
                "test.csv:3: column `speed_mps`: negative speed -2",
            ),
            (
                "time_s,speed_mps\n0,0\n1,2\n1,3\n",
                "test.csv:4: time 1 s does not increase",
            ),
            (
                "time_s,speed_mps\n0,0\n1,abc\n",
                "test.csv:3: column `speed_mps`: `abc` is not a number",
            ),
            ("time_s,speed_mps\n0,0\n1\n", "test.csv:3: "),
            ("time_s,speed_mps\n0,0\n", "only 1 data row"),
            (
                "time_s,speed_mps,grade\n0,0,0\n1,1,0.9\n",
                "test.csv:3: grade 0.9",
            ),
        ];
        for (text, expected) in cases {
            let msg = parse(text).expect_err(text).to_string();
            assert!(
                msg.contains(expected),
                "input {text:?}: message {msg:?} lacks {expected:?}"
            );
        }
    }
}
