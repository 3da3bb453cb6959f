//! One fully resolved parameter point: the model, its dimensionless parameters, and the
//! physical context (table, road class, speed, load resistance) they may come from.
//!
//! Resolution order: the model's defaults (the seed's base case), then values derived from a
//! physical table named with `table = "..."` (eq. 3.1, 3.5, 4.4), then explicit values.
//! Without an explicit table the model's default table is still used to express results in
//! watts and the road-handling index, but derives nothing.

use super::physical::{self, PhysicalTable, ROAD_CLASSES};
use super::{ModelKind, ParamError, ParamSet};

/// A value assigned to a key: a number, or a name (`table`, `road_class`).
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    Number(f64),
    Text(String),
}

impl std::fmt::Display for Value {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Value::Number(x) => write!(f, "{x}"),
            Value::Text(s) => write!(f, "{s:?}"),
        }
    }
}

/// Keys that are not model parameters but describe the physical setting.
pub const PHYSICAL_KEYS: [&str; 4] = ["table", "road_class", "V", "R_l"];

/// A resolved point.
#[derive(Debug, Clone, PartialEq)]
pub struct PointConfig {
    pub params: ParamSet,
    /// The physical table used for watts, the road-handling index and xi_e,max.
    pub table: Option<PhysicalTable>,
    /// Whether the table was named explicitly (and so derived parameters).
    pub table_explicit: bool,
    pub road_class: Option<char>,
    /// Driving speed V, m/s.
    pub speed: Option<f64>,
    /// Load resistance R_l, ohm.
    pub load_resistance: Option<f64>,
    /// Parameters whose value came from the table, in the order derived.
    pub derived: Vec<&'static str>,
    /// Every assignment the user made, in order, for the point key.
    assignments: Vec<(String, Value)>,
}

/// The table a model uses for physical units when none is named.
pub fn default_table(kind: ModelKind) -> Option<PhysicalTable> {
    match kind {
        ModelKind::Sdof | ModelKind::LangevinCircle => None,
        ModelKind::SdofHarvester => Some(physical::TABLE_4_3),
        ModelKind::QuarterCar => Some(physical::TABLE_3_2),
    }
}

fn invalid(key: &str, message: impl Into<String>) -> ParamError {
    ParamError::Invalid { key: key.to_string(), message: message.into() }
}

fn number(key: &str, value: &Value) -> Result<f64, ParamError> {
    match value {
        Value::Number(x) => Ok(*x),
        Value::Text(s) => Err(invalid(key, format!("expected a number, found the text {s:?}"))),
    }
}

fn text<'a>(key: &str, value: &'a Value) -> Result<&'a str, ParamError> {
    match value {
        Value::Text(s) => Ok(s),
        Value::Number(x) => Err(invalid(key, format!("expected a name, found the number {x}"))),
    }
}

impl PointConfig {
    /// Resolve a point from the model's defaults and the given assignments.
    pub fn resolve(kind: ModelKind, assignments: &[(String, Value)]) -> Result<PointConfig, ParamError> {
        let mut params = ParamSet::defaults(kind);
        let mut table: Option<PhysicalTable> = None;
        let (mut road_class, mut speed, mut load_resistance) = (None, None, None);
        let mut explicit = Vec::new();
        for (key, value) in assignments {
            match key.as_str() {
                "table" => {
                    let name = text(key, value)?;
                    table = Some(physical::table(name).ok_or_else(|| {
                        let names: Vec<_> = physical::TABLES.iter().map(|t| t.name).collect();
                        invalid(key, format!("unknown table {name:?}; allowed: {}", names.join(", ")))
                    })?);
                }
                "road_class" => {
                    let name = text(key, value)?;
                    let mut chars = name.chars();
                    match (chars.next(), chars.next()) {
                        (Some(c), None) if ROAD_CLASSES.contains(c.to_ascii_uppercase()) => {
                            road_class = Some(c.to_ascii_uppercase())
                        }
                        _ => {
                            return Err(invalid(
                                key,
                                format!("unknown road class {name:?}; allowed: one letter of {ROAD_CLASSES}"),
                            ));
                        }
                    }
                }
                "V" => {
                    let v = number(key, value)?;
                    if !(v.is_finite() && v > 0.0) {
                        return Err(invalid(key, format!("driving speed {v} m/s: allowed (0, inf)")));
                    }
                    speed = Some(v);
                }
                "R_l" => {
                    let r = number(key, value)?;
                    if !(r.is_finite() && r >= 0.0) {
                        return Err(invalid(key, format!("load resistance {r} ohm: allowed [0, inf)")));
                    }
                    load_resistance = Some(r);
                }
                _ => {
                    params.spec(key)?;
                    explicit.push((key.as_str(), number(key, value)?));
                }
            }
        }
        let table_explicit = table.is_some();
        let mut derived = Vec::new();
        if let Some(t) = table {
            let mut derive = |name: &'static str, value: Option<f64>| -> Result<(), ParamError> {
                if let Some(x) = value
                    && params.spec(name).is_ok()
                {
                    params.set(name, x)?;
                    derived.push(name);
                }
                Ok(())
            };
            derive("u", t.u())?;
            derive("v", t.v())?;
            derive("xi", t.xi())?;
            derive("mu_r", t.mu_r())?;
            derive("mu_g", t.mu_g())?;
            if let Some(r) = load_resistance {
                derive("xi_e", Some(t.xi_e_from_load(r)))?;
            }
        }
        match (speed, road_class, table) {
            (Some(v), Some(class), Some(t)) => {
                if params.spec("d").is_err() {
                    return Err(invalid("V", format!("model `{kind}` has no road input")));
                }
                params.set("d", t.road_intensity(physical::road_roughness(class).unwrap(), v))?;
                derived.push("d");
            }
            (Some(_), _, None) => {
                return Err(invalid(
                    "V",
                    "a driving speed needs the physical table: add table = \"table-3.3\" (or table-3.2, table-5.1)",
                ));
            }
            (Some(_), None, Some(_)) => {
                return Err(invalid("V", "a driving speed needs a road class: add road_class = \"C\" (A–H)"));
            }
            (None, Some(_), _) => {
                return Err(invalid("road_class", "a road class needs a driving speed V (m/s) and a table"));
            }
            (None, None, _) => {}
        }
        if load_resistance.is_some() && table.is_none() {
            return Err(invalid("R_l", "a load resistance needs the physical table (table = \"...\")"));
        }
        for (key, value) in explicit {
            params.set(key, value)?;
            derived.retain(|d| *d != key);
        }
        Ok(PointConfig {
            table: table.or_else(|| default_table(kind)),
            table_explicit,
            params,
            road_class,
            speed,
            load_resistance,
            derived,
            assignments: assignments.to_vec(),
        })
    }

    pub fn kind(&self) -> ModelKind {
        self.params.kind()
    }

    /// xi_e,max of the generator, where the table gives one (ch. 3.4.1).
    pub fn xi_e_max(&self) -> Option<f64> {
        self.table.map(|t| t.xi_e_max())
    }

    /// A stable 64-bit key: a hash of the model name and every resolved parameter value (and
    /// the physical assignments). The same point has the same key whatever grid it sits in,
    /// so its random streams do not change when an axis gains a value.
    pub fn key(&self) -> u64 {
        key_of(self.kind(), self.params.iter(), &self.physical_assignments())
    }

    /// The physical assignments (table, road class, speed, load), in the order made, as the
    /// key spells them.
    pub fn physical_assignments(&self) -> Vec<(&str, String)> {
        let physical = self.assignments.iter().filter(|(key, _)| PHYSICAL_KEYS.contains(&key.as_str()));
        physical.map(|(key, value)| (key.as_str(), value.to_string())).collect()
    }
}

/// The key [`PointConfig::key`] gives a point of `kind` with these resolved parameter values
/// (in the model's table order) and physical assignments; for keying a whole grid without
/// resolving each point.
pub fn key_of<'a>(
    kind: ModelKind,
    params: impl IntoIterator<Item = (&'a str, f64)>,
    physical: &[(&str, String)],
) -> u64 {
    let mut h = crate::hash::Fnv::new();
    h.write(kind.name().as_bytes());
    for (name, value) in params {
        h.write(name.as_bytes());
        h.write(&value.to_bits().to_le_bytes());
    }
    for (key, value) in physical {
        h.write(key.as_bytes());
        h.write(value.as_bytes());
    }
    crate::hash::splitmix64(h.finish())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn set(pairs: &[(&str, Value)]) -> Vec<(String, Value)> {
        pairs.iter().map(|(k, v)| (k.to_string(), v.clone())).collect()
    }

    #[test]
    fn table_and_speed_derive_d() {
        let a = set(&[
            ("table", Value::Text("table-5.1".into())),
            ("road_class", Value::Text("F".into())),
            ("V", Value::Number(5.0)),
        ]);
        let p = PointConfig::resolve(ModelKind::QuarterCar, &a).unwrap();
        assert!((p.params.get("d") - 1.94).abs() < 0.01);
        assert!(p.derived.contains(&"d") && p.derived.contains(&"u"));
    }

    #[test]
    fn speed_without_table_is_refused() {
        let a = set(&[("V", Value::Number(5.0))]);
        let err = PointConfig::resolve(ModelKind::QuarterCar, &a).unwrap_err().to_string();
        assert!(err.contains("`V`") && err.contains("physical table"), "{err}");
        let a = set(&[("table", Value::Text("table-3.3".into())), ("road_class", Value::Text("Q".into()))]);
        let err = PointConfig::resolve(ModelKind::QuarterCar, &a).unwrap_err().to_string();
        assert!(err.contains("road_class") && err.contains("ABCDEFGH"), "{err}");
    }

    #[test]
    fn key_depends_on_values_only() {
        let a = set(&[("eta", Value::Number(0.8)), ("xi_e", Value::Number(0.05))]);
        let b = set(&[("xi_e", Value::Number(0.05)), ("eta", Value::Number(0.8))]);
        let ka = PointConfig::resolve(ModelKind::QuarterCar, &a).unwrap().key();
        let kb = PointConfig::resolve(ModelKind::QuarterCar, &b).unwrap().key();
        assert_eq!(ka, kb);
        let c = set(&[("eta", Value::Number(0.8))]);
        assert_ne!(ka, PointConfig::resolve(ModelKind::QuarterCar, &c).unwrap().key());
    }
}
