//! Node parameters: each node kind declares its parameters (type, range, default, unit, doc) up
//! front; the graph loader checks user values against them before any node is built.

use crate::error::BuildError;
use std::collections::BTreeMap;
use std::fmt;

/// The type (and valid range) of a parameter.
#[derive(Clone, Debug, PartialEq)]
pub enum ParamKind {
    /// `true` or `false`.
    Bool,
    /// An integer in `min..=max`.
    Int {
        /// Smallest allowed value.
        min: i64,
        /// Largest allowed value.
        max: i64,
    },
    /// A real number in `min..=max` (integers are accepted).
    Float {
        /// Smallest allowed value.
        min: f64,
        /// Largest allowed value.
        max: f64,
    },
    /// Free text.
    Str,
    /// A file or folder path.
    Path,
    /// One of a fixed set of words.
    Choice(&'static [&'static str]),
    /// A list of real numbers, optionally of a fixed length.
    FloatList {
        /// Required length, if any.
        len: Option<usize>,
    },
}

impl fmt::Display for ParamKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ParamKind::Bool => write!(f, "bool"),
            ParamKind::Int { min, max } => {
                write!(f, "int")?;
                write_range(f, *min as f64, *max as f64, i64::MIN as f64, i64::MAX as f64)
            }
            ParamKind::Float { min, max } => {
                write!(f, "float")?;
                write_range(f, *min, *max, f64::NEG_INFINITY, f64::INFINITY)
            }
            ParamKind::Str => write!(f, "string"),
            ParamKind::Path => write!(f, "path"),
            ParamKind::Choice(c) => write!(f, "one of {}", c.join("|")),
            ParamKind::FloatList { len: Some(n) } => write!(f, "[float; {n}]"),
            ParamKind::FloatList { len: None } => write!(f, "[float]"),
        }
    }
}

fn write_range(f: &mut fmt::Formatter<'_>, min: f64, max: f64, lo: f64, hi: f64) -> fmt::Result {
    match (min > lo, max < hi) {
        (true, true) => write!(f, " in [{min}, {max}]"),
        (true, false) => write!(f, " ≥ {min}"),
        (false, true) => write!(f, " ≤ {max}"),
        (false, false) => Ok(()),
    }
}

/// A parameter value after checking.
#[derive(Clone, Debug, PartialEq)]
pub enum ParamValue {
    /// A boolean.
    Bool(bool),
    /// An integer.
    Int(i64),
    /// A real number.
    Float(f64),
    /// Text: strings, paths and choices.
    Str(String),
    /// A list of real numbers.
    FloatList(Vec<f64>),
}

impl fmt::Display for ParamValue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ParamValue::Bool(b) => write!(f, "{b}"),
            ParamValue::Int(i) => write!(f, "{i}"),
            ParamValue::Float(x) => write!(f, "{x}"),
            ParamValue::Str(s) => write!(f, "{s:?}"),
            ParamValue::FloatList(v) => {
                let items: Vec<String> = v.iter().map(|x| x.to_string()).collect();
                write!(f, "[{}]", items.join(", "))
            }
        }
    }
}

/// The declaration of one parameter of a node kind.
#[derive(Clone, Debug)]
pub struct ParamSpec {
    /// Name used in the graph file and with `--set`.
    pub name: &'static str,
    /// Type and range.
    pub kind: ParamKind,
    /// Default value; `None` makes the parameter required.
    pub default: Option<ParamValue>,
    /// Unit (empty when the value has none), for example `"m"` or `"rad"`.
    pub unit: &'static str,
    /// One line on what the parameter does.
    pub doc: &'static str,
}

impl ParamSpec {
    /// A boolean parameter.
    pub fn bool(name: &'static str, default: bool, doc: &'static str) -> Self {
        Self::new(name, ParamKind::Bool, Some(ParamValue::Bool(default)), "", doc)
    }
    /// An integer parameter in `min..=max`.
    pub fn int(
        name: &'static str,
        default: i64,
        min: i64,
        max: i64,
        unit: &'static str,
        doc: &'static str,
    ) -> Self {
        Self::new(
            name,
            ParamKind::Int { min, max },
            Some(ParamValue::Int(default)),
            unit,
            doc,
        )
    }
    /// A real parameter in `min..=max`.
    pub fn float(
        name: &'static str,
        default: f64,
        min: f64,
        max: f64,
        unit: &'static str,
        doc: &'static str,
    ) -> Self {
        Self::new(
            name,
            ParamKind::Float { min, max },
            Some(ParamValue::Float(default)),
            unit,
            doc,
        )
    }
    /// A text parameter.
    pub fn string(name: &'static str, default: &str, doc: &'static str) -> Self {
        Self::new(
            name,
            ParamKind::Str,
            Some(ParamValue::Str(default.to_string())),
            "",
            doc,
        )
    }
    /// A path parameter; `default: None` makes it required.
    pub fn path(name: &'static str, default: Option<&str>, doc: &'static str) -> Self {
        let default = default.map(|d| ParamValue::Str(d.to_string()));
        Self::new(name, ParamKind::Path, default, "", doc)
    }
    /// A choice among fixed words.
    pub fn choice(
        name: &'static str,
        default: &'static str,
        choices: &'static [&'static str],
        doc: &'static str,
    ) -> Self {
        Self::new(
            name,
            ParamKind::Choice(choices),
            Some(ParamValue::Str(default.to_string())),
            "",
            doc,
        )
    }
    /// A list of reals of length `len` (any length when `None`).
    pub fn floats(
        name: &'static str,
        default: &[f64],
        len: Option<usize>,
        unit: &'static str,
        doc: &'static str,
    ) -> Self {
        Self::new(
            name,
            ParamKind::FloatList { len },
            Some(ParamValue::FloatList(default.to_vec())),
            unit,
            doc,
        )
    }
    /// Any parameter.
    pub fn new(
        name: &'static str,
        kind: ParamKind,
        default: Option<ParamValue>,
        unit: &'static str,
        doc: &'static str,
    ) -> Self {
        ParamSpec {
            name,
            kind,
            default,
            unit,
            doc,
        }
    }

    /// Checks a value against this declaration, converting integers to reals where a real is
    /// expected. The error says what was expected.
    pub fn check(&self, value: ParamValue) -> Result<ParamValue, ParamError> {
        match (&self.kind, value) {
            (ParamKind::Bool, v @ ParamValue::Bool(_)) => Ok(v),
            (ParamKind::Int { min, max }, ParamValue::Int(i)) => {
                if i < *min || i > *max {
                    Err(ParamError::IntOutOfRange {
                        value: i,
                        expected: self.kind.clone(),
                    })
                } else {
                    Ok(ParamValue::Int(i))
                }
            }
            (ParamKind::Float { min, max }, v @ (ParamValue::Int(_) | ParamValue::Float(_))) => {
                let x = match v {
                    ParamValue::Int(i) => i as f64,
                    ParamValue::Float(x) => x,
                    _ => unreachable!("matched above"),
                };
                if !x.is_finite() {
                    Err(ParamError::NotFinite { value: x })
                } else if x < *min || x > *max {
                    Err(ParamError::FloatOutOfRange {
                        value: x,
                        expected: self.kind.clone(),
                    })
                } else {
                    Ok(ParamValue::Float(x))
                }
            }
            (ParamKind::Str | ParamKind::Path, v @ ParamValue::Str(_)) => Ok(v),
            (ParamKind::Choice(choices), ParamValue::Str(s)) => {
                if choices.contains(&s.as_str()) {
                    Ok(ParamValue::Str(s))
                } else {
                    Err(ParamError::NotAChoice { value: s, choices })
                }
            }
            (ParamKind::FloatList { len }, ParamValue::FloatList(v)) => {
                if let Some(n) = len
                    && v.len() != *n
                {
                    return Err(ParamError::ListLength {
                        expected: *n,
                        got: v.len(),
                    });
                }
                if v.iter().any(|x| !x.is_finite()) {
                    return Err(ParamError::ListNotFinite);
                }
                Ok(ParamValue::FloatList(v))
            }
            (kind, v) => Err(ParamError::WrongType {
                expected: kind.clone(),
                got: value_kind(&v),
            }),
        }
    }
}

/// Why a value does not fit a parameter's declaration ([`ParamSpec::check`]). Each variant keeps
/// the value and what was expected, so that the graph checker can name both.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    /// An integer outside the declared range.
    #[error("{value} is out of range: expected {expected}")]
    IntOutOfRange {
        /// The value given.
        value: i64,
        /// The declaration, with its range.
        expected: ParamKind,
    },
    /// A real number outside the declared range.
    #[error("{value} is out of range: expected {expected}")]
    FloatOutOfRange {
        /// The value given.
        value: f64,
        /// The declaration, with its range.
        expected: ParamKind,
    },
    /// A real number that is NaN or infinite.
    #[error("{value} is not a finite number")]
    NotFinite {
        /// The value given.
        value: f64,
    },
    /// A word that is not one of the choices.
    #[error("{value:?} is not one of {}", choices.join(", "))]
    NotAChoice {
        /// The word given.
        value: String,
        /// The words accepted.
        choices: &'static [&'static str],
    },
    /// A list of the wrong length.
    #[error("expected {expected} numbers, got {got}")]
    ListLength {
        /// The declared length.
        expected: usize,
        /// The length given.
        got: usize,
    },
    /// A list with a NaN or infinite number.
    #[error("every number must be finite")]
    ListNotFinite,
    /// A value of another type than declared.
    #[error("expected {expected}, got {got}")]
    WrongType {
        /// The declaration.
        expected: ParamKind,
        /// What was given, in words (`a string`, `an integer`, …).
        got: &'static str,
    },
}

fn value_kind(v: &ParamValue) -> &'static str {
    match v {
        ParamValue::Bool(_) => "a bool",
        ParamValue::Int(_) => "an integer",
        ParamValue::Float(_) => "a real number",
        ParamValue::Str(_) => "a string",
        ParamValue::FloatList(_) => "a list of numbers",
    }
}

/// Checked parameters of one node: every declared parameter is present (given or default).
/// Accessors return a [`BuildError`] when the node asks for a parameter it did not declare with
/// that type, so a node cannot panic on its own parameters.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Params {
    values: BTreeMap<String, ParamValue>,
}

impl Params {
    /// Checks `given` against `specs`: unknown names, mistyped or out-of-range values and missing
    /// required parameters are errors `(parameter name, message)`; missing optional ones take
    /// their defaults.
    pub fn resolve(
        specs: &[ParamSpec],
        given: BTreeMap<String, ParamValue>,
    ) -> Result<Params, (String, String)> {
        let mut values = BTreeMap::new();
        for (name, value) in given {
            let Some(spec) = specs.iter().find(|s| s.name == name) else {
                let known: Vec<&str> = specs.iter().map(|s| s.name).collect();
                let msg = if known.is_empty() {
                    "unknown parameter: this node kind takes no parameters".to_string()
                } else {
                    format!("unknown parameter (known: {})", known.join(", "))
                };
                return Err((name, msg));
            };
            let checked = spec.check(value).map_err(|e| (name.clone(), e.to_string()))?;
            values.insert(name, checked);
        }
        for spec in specs {
            if !values.contains_key(spec.name) {
                match &spec.default {
                    Some(d) => {
                        values.insert(spec.name.to_string(), d.clone());
                    }
                    None => return Err((spec.name.to_string(), "required parameter is missing".to_string())),
                }
            }
        }
        Ok(Params { values })
    }

    /// Parameters from already-checked values (for tests and programmatic graphs).
    pub fn from_values(values: impl IntoIterator<Item = (String, ParamValue)>) -> Self {
        Params {
            values: values.into_iter().collect(),
        }
    }

    /// All values, by name.
    pub fn values(&self) -> &BTreeMap<String, ParamValue> {
        &self.values
    }

    fn get(&self, name: &str) -> Result<&ParamValue, BuildError> {
        self.values
            .get(name)
            .ok_or_else(|| BuildError::param(name, "not declared by this node kind"))
    }

    /// A boolean parameter.
    pub fn bool(&self, name: &str) -> Result<bool, BuildError> {
        match self.get(name)? {
            ParamValue::Bool(b) => Ok(*b),
            v => Err(BuildError::param(name, format!("expected a bool, got {v}"))),
        }
    }
    /// An integer parameter.
    pub fn i64(&self, name: &str) -> Result<i64, BuildError> {
        match self.get(name)? {
            ParamValue::Int(i) => Ok(*i),
            v => Err(BuildError::param(name, format!("expected an integer, got {v}"))),
        }
    }
    /// A non-negative integer parameter.
    pub fn usize(&self, name: &str) -> Result<usize, BuildError> {
        let i = self.i64(name)?;
        usize::try_from(i)
            .map_err(|_| BuildError::param(name, format!("expected a non-negative integer, got {i}")))
    }
    /// A real parameter (integers are converted).
    pub fn f64(&self, name: &str) -> Result<f64, BuildError> {
        match self.get(name)? {
            ParamValue::Float(x) => Ok(*x),
            ParamValue::Int(i) => Ok(*i as f64),
            v => Err(BuildError::param(name, format!("expected a number, got {v}"))),
        }
    }
    /// A text, path or choice parameter.
    pub fn str(&self, name: &str) -> Result<&str, BuildError> {
        match self.get(name)? {
            ParamValue::Str(s) => Ok(s),
            v => Err(BuildError::param(name, format!("expected a string, got {v}"))),
        }
    }
    /// A list of reals.
    pub fn floats(&self, name: &str) -> Result<&[f64], BuildError> {
        match self.get(name)? {
            ParamValue::FloatList(v) => Ok(v),
            v => Err(BuildError::param(
                name,
                format!("expected a list of numbers, got {v}"),
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn specs() -> Vec<ParamSpec> {
        vec![
            ParamSpec::int("frames", 10, 1, 1000, "frames", "how many"),
            ParamSpec::float("t_d", 0.15, 0.0, 1.0, "m", "depth gate"),
            ParamSpec::choice("mode", "a", &["a", "b"], "mode"),
            ParamSpec::path("path", None, "input"),
        ]
    }

    #[test]
    fn defaults_and_conversions() {
        let mut given = BTreeMap::new();
        given.insert("t_d".to_string(), ParamValue::Int(1));
        given.insert("path".to_string(), ParamValue::Str("x".into()));
        let p = Params::resolve(&specs(), given).unwrap();
        assert_eq!(p.i64("frames").unwrap(), 10);
        assert_eq!(p.f64("t_d").unwrap(), 1.0);
        assert_eq!(p.str("mode").unwrap(), "a");
        assert!(p.bool("frames").is_err());
        assert!(p.f64("nope").is_err());
    }

    #[test]
    fn errors_name_the_parameter() {
        let run = |name: &str, v: ParamValue| {
            let mut given = BTreeMap::new();
            given.insert("path".to_string(), ParamValue::Str("x".into()));
            given.insert(name.to_string(), v);
            Params::resolve(&specs(), given).unwrap_err()
        };
        assert_eq!(run("frames", ParamValue::Int(0)).0, "frames");
        assert!(run("frames", ParamValue::Float(1.5)).1.contains("expected int"));
        assert!(run("t_d", ParamValue::Float(2.0)).1.contains("out of range"));
        assert!(run("mode", ParamValue::Str("c".into())).1.contains("not one of"));
        assert!(run("bogus", ParamValue::Int(1)).1.contains("unknown parameter"));
        let missing = Params::resolve(&specs(), BTreeMap::new()).unwrap_err();
        assert_eq!(missing.0, "path");
    }
}
