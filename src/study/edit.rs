//! Dotted-path edits (`battery.capacity_ah = 45`) of a vehicle file or the
//! settings, as a study's axes and explicit cases make them.

/// Sets the dotted `path` of `table` to `value`, which must have the type of
/// the value it replaces (an integer may replace a float).
pub(super) fn set_path(
    table: &mut toml::Table,
    path: &str,
    value: &toml::Value,
) -> Result<(), String> {
    let parts: Vec<&str> = path.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(format!(
            "`{path}` is not a dotted path such as `battery.capacity_ah`"
        ));
    }
    let mut t = table;
    for (i, part) in parts.iter().enumerate() {
        let last = i + 1 == parts.len();
        let known: Vec<String> = t.keys().cloned().collect();
        let Some(slot) = t.get_mut(*part) else {
            let at = parts[..i].join(".");
            return Err(format!(
                "`{path}`: no `{part}` in {} (it has: {})",
                if at.is_empty() {
                    "the file".to_string()
                } else {
                    format!("[{at}]")
                },
                known.join(", ")
            ));
        };
        if last {
            let new = match (&*slot, value) {
                (toml::Value::Float(_), toml::Value::Integer(n)) => toml::Value::Float(*n as f64),
                (old, new) if old.type_str() == new.type_str() => new.clone(),
                (old, new) => {
                    return Err(format!(
                        "`{path}` is a {} (the file has {old}), got the {} {new}",
                        kind(old),
                        kind(new)
                    ))
                }
            };
            *slot = new;
            return Ok(());
        }
        match slot {
            toml::Value::Table(inner) => t = inner,
            other => {
                return Err(format!(
                    "`{path}`: `{}` is a {}, not a section",
                    parts[..=i].join("."),
                    kind(other)
                ))
            }
        }
    }
    unreachable!("the loop returns at the last part")
}

/// A parameter value as the summary and report write it: a string without
/// its TOML quotes, anything else as TOML writes it.
pub(super) fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

fn kind(v: &toml::Value) -> &'static str {
    match v {
        toml::Value::Float(_) => "number",
        toml::Value::Integer(_) => "integer",
        toml::Value::String(_) => "string",
        toml::Value::Boolean(_) => "boolean",
        toml::Value::Array(_) => "list",
        toml::Value::Table(_) => "section",
        toml::Value::Datetime(_) => "date",
    }
}

/// Whether a dotted path edits the settings (its first part is a settings
/// section) rather than the vehicle.
pub(super) fn is_settings_path(path: &str) -> bool {
    matches!(path.split('.').next(), Some("ecms" | "rule_cdcs"))
}
