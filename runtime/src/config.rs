//! Typed node configurations: [`node_config!`](crate::node_config) declares a node's parameters once, as a struct whose
//! `Default` is the only source of their defaults, and derives the parameter specs (name, kind,
//! range, unit, doc) and the reading of resolved [`Params`] from it.

use crate::error::BuildError;
use crate::params::{ParamKind, ParamSpec, ParamValue, Params};

/// An `f32` default as the real number it was written as: the `f64` of its shortest decimal form
/// (`0.15f32` → `0.15`, not `0.15000000596046448`), so a parameter shows and round-trips the
/// value the library states; converting back with `as f32` gives the same `f32`.
pub fn decimal(x: f32) -> f64 {
    x.to_string().parse().unwrap_or(x as f64)
}

/// A value a config field can hold, and how its resolved parameter reads into it.
pub trait ConfigValue: Sized {
    /// Reads parameter `name` from resolved parameters.
    fn read(p: &Params, name: &str) -> Result<Self, BuildError>;
}

impl ConfigValue for f64 {
    fn read(p: &Params, name: &str) -> Result<Self, BuildError> {
        p.f64(name)
    }
}

impl ConfigValue for f32 {
    fn read(p: &Params, name: &str) -> Result<Self, BuildError> {
        // The spec wrote the f32's decimal value (`decimal`): `as f32` gives that f32 back.
        p.f64(name).map(|v| v as f32)
    }
}

impl ConfigValue for u32 {
    fn read(p: &Params, name: &str) -> Result<Self, BuildError> {
        let v = p.usize(name)?;
        u32::try_from(v).map_err(|_| BuildError::param(name, format!("{v} is beyond {}", u32::MAX)))
    }
}

impl ConfigValue for usize {
    fn read(p: &Params, name: &str) -> Result<Self, BuildError> {
        p.usize(name)
    }
}

impl ConfigValue for i64 {
    fn read(p: &Params, name: &str) -> Result<Self, BuildError> {
        p.i64(name)
    }
}

impl ConfigValue for bool {
    fn read(p: &Params, name: &str) -> Result<Self, BuildError> {
        p.bool(name)
    }
}

impl ConfigValue for String {
    fn read(p: &Params, name: &str) -> Result<Self, BuildError> {
        p.str(name).map(str::to_string)
    }
}

impl ConfigValue for Vec<f64> {
    fn read(p: &Params, name: &str) -> Result<Self, BuildError> {
        p.floats(name).map(<[f64]>::to_vec)
    }
}

/// A real field's type: `f64`, or `f32` as the library keeps it (its parameter shows the decimal
/// value the library states, [`decimal`]).
pub trait RealField {
    /// The parameter's value.
    fn as_param(&self) -> f64;
}

impl RealField for f64 {
    fn as_param(&self) -> f64 {
        *self
    }
}

impl RealField for f32 {
    fn as_param(&self) -> f64 {
        decimal(*self)
    }
}

/// A count field's type: `usize` or `u32`.
pub trait CountField {
    /// The parameter's value.
    fn as_param(&self) -> i64;
}

impl CountField for usize {
    fn as_param(&self) -> i64 {
        i64::try_from(*self).unwrap_or(i64::MAX)
    }
}

impl CountField for u32 {
    fn as_param(&self) -> i64 {
        i64::from(*self)
    }
}

/// The spec builders [`node_config!`](crate::node_config) calls, one per kind of parameter: each takes the field's
/// name, its default (from the config's `Default`) and doc, then the kind's own arguments.
pub mod spec {
    use super::*;

    /// A real in `min..=max` (an `f64` or `f32` field).
    pub fn float<T: RealField>(
        name: &'static str,
        default: &T,
        doc: &'static str,
        min: f64,
        max: f64,
        unit: &'static str,
    ) -> ParamSpec {
        ParamSpec::float(name, default.as_param(), min, max, unit, doc)
    }

    /// An integer in `min..=max` (a `usize` or `u32` field).
    pub fn count<T: CountField>(
        name: &'static str,
        default: &T,
        doc: &'static str,
        min: i64,
        max: i64,
        unit: &'static str,
    ) -> ParamSpec {
        ParamSpec::int(name, default.as_param(), min, max, unit, doc)
    }

    /// An integer in `min..=max` (an `i64` field).
    pub fn int(
        name: &'static str,
        default: &i64,
        doc: &'static str,
        min: i64,
        max: i64,
        unit: &'static str,
    ) -> ParamSpec {
        ParamSpec::int(name, *default, min, max, unit, doc)
    }

    /// `true` or `false`.
    pub fn flag(name: &'static str, default: &bool, doc: &'static str) -> ParamSpec {
        ParamSpec::bool(name, *default, doc)
    }

    /// One of `choices`.
    pub fn choice(
        name: &'static str,
        default: &str,
        doc: &'static str,
        choices: &'static [&'static str],
    ) -> ParamSpec {
        ParamSpec::new(
            name,
            ParamKind::Choice(choices),
            Some(ParamValue::Str(default.to_string())),
            "",
            doc,
        )
    }

    /// One of an enum's named values (`sharpy_core::choice_names!`); the field holds the enum.
    pub fn choice_of<T: sharpy_core::choice::Choice>(
        name: &'static str,
        default: &T,
        doc: &'static str,
    ) -> ParamSpec {
        ParamSpec::new(
            name,
            ParamKind::Choice(T::NAMES),
            Some(ParamValue::Str(default.name().to_string())),
            "",
            doc,
        )
    }

    /// Free text.
    pub fn text(name: &'static str, default: &str, doc: &'static str) -> ParamSpec {
        ParamSpec::string(name, default, doc)
    }

    /// A file path, resolved against the graph file's folder by the node.
    pub fn path(name: &'static str, default: &str, doc: &'static str) -> ParamSpec {
        ParamSpec::path(name, Some(default), doc)
    }

    /// A file path the graph must give (no default; the field's default is never read).
    pub fn required_path(name: &'static str, _unused: &str, doc: &'static str) -> ParamSpec {
        ParamSpec::path(name, None, doc)
    }

    /// A list of reals, of length `len` when given.
    pub fn floats(
        name: &'static str,
        default: &[f64],
        doc: &'static str,
        len: Option<usize>,
        unit: &'static str,
    ) -> ParamSpec {
        ParamSpec::floats(name, default, len, unit, doc)
    }
}

/// How [`node_config!`](crate::node_config) reads each kind of parameter back into its field, by the same names as
/// [`spec`]'s builders.
pub mod read {
    use super::*;

    /// One reader per [`spec`] builder whose field type reads itself ([`ConfigValue`]).
    macro_rules! by_value {
        ($($spec:ident),+) => {$(
            #[doc = concat!("A [`spec::", stringify!($spec), "`] field.")]
            pub fn $spec<T: ConfigValue>(p: &Params, name: &str) -> Result<T, BuildError> {
                T::read(p, name)
            }
        )+};
    }

    by_value!(float, count, int, flag, choice, text, path, required_path, floats);

    /// A [`spec::choice_of`] field: the enum value of the name (the graph check has refused any
    /// other name already; one that slips through is an error naming the choices).
    pub fn choice_of<T: sharpy_core::choice::Choice>(p: &Params, name: &str) -> Result<T, BuildError> {
        let given = p.str(name)?;
        T::from_name(given).ok_or_else(|| {
            BuildError::param(
                name,
                format!("unknown value {given:?}; one of {}", T::NAMES.join(", ")),
            )
        })
    }
}

/// Declares a node's configuration: a struct of typed fields, each with its doc (the parameter's
/// one-line doc), its default (the struct's `Default`, the only place it is written) and the kind
/// of parameter it is, one of the [`spec`] builders with that builder's arguments:
///
/// ```
/// sharpy_runtime::node_config! {
///     /// The `blur` node's parameters.
///     pub struct BlurConfig {
///         /// blur radius
///         radius: f64 = 2.0 => float(0.0, 50.0, "px"),
///         /// the kernel's shape
///         kernel: String = "box".to_string() => choice(&["box", "gauss"]),
///     }
/// }
/// let specs = BlurConfig::specs();
/// assert_eq!((specs[0].name, specs[0].doc, specs[0].unit), ("radius", "blur radius", "px"));
/// assert_eq!(BlurConfig::default().kernel, "box");
/// ```
///
/// It defines `specs()` (for `NodeKind::params`, in field order) and `from_params(&Params)`, which
/// reads every field of a resolved parameter set (the graph checked kinds and ranges already).
#[macro_export]
macro_rules! node_config {
    (
        $(#[$meta:meta])*
        $vis:vis struct $name:ident {
            $(
                $(#[doc = $doc:literal])+
                $field:ident : $ty:ty = $default:expr => $spec:ident ( $($arg:expr),* $(,)? )
            ),* $(,)?
        }
    ) => {
        $(#[$meta])*
        #[derive(Clone, Debug, PartialEq)]
        $vis struct $name {
            $( $(#[doc = $doc])+ pub $field: $ty, )*
        }

        impl Default for $name {
            fn default() -> Self {
                Self { $( $field: $default, )* }
            }
        }

        impl $name {
            /// The parameter specs (name, kind, range, unit, doc), defaults from `Default`.
            pub fn specs() -> Vec<$crate::ParamSpec> {
                let d = Self::default();
                vec![ $( $crate::config::spec::$spec(
                    stringify!($field), &d.$field, concat!($($doc),+).trim() $(, $arg)*
                ), )* ]
            }

            /// Reads a resolved parameter set (every field's parameter must be in it).
            pub fn from_params(p: &$crate::Params) -> Result<Self, $crate::BuildError> {
                Ok(Self { $( $field: $crate::config::read::$spec::<$ty>(p, stringify!($field))?, )* })
            }
        }
    };
}

#[cfg(test)]
mod tests {
    /// A choice with names.
    #[derive(Clone, Copy, Debug, PartialEq, Default)]
    enum Shape {
        #[default]
        Box,
        Gauss,
    }
    sharpy_core::choice_names!(Shape {
        Box => "box",
        Gauss => "gauss",
    });

    crate::node_config! {
        /// Test parameters.
        struct Demo {
            /// a real
            /// over two lines
            x: f64 = 0.5 => float(0.0, 1.0, "m"),
            /// a count
            n: usize = 3 => count(0, 10, ""),
            /// a switch
            on: bool = true => flag(),
            /// a mode
            mode: String = "a".to_string() => choice(&["a", "b"]),
            /// a library's f32
            t: f32 = 0.15 => float(0.0, 1.0, "m"),
            /// a library's u32
            k: u32 = 7 => count(0, 100, ""),
            /// an enum's choice
            shape: Shape = Shape::default() => choice_of(),
        }
    }

    #[test]
    fn f32_defaults_keep_their_decimal_value() {
        assert_eq!(super::decimal(0.15), 0.15);
        assert_eq!(super::decimal(0.005) as f32, 0.005f32);
        assert_eq!(super::decimal(0.5), 0.5);
    }

    #[test]
    fn specs_and_reading_follow_the_fields() {
        let specs = Demo::specs();
        let names: Vec<_> = specs.iter().map(|s| s.name).collect();
        assert_eq!(names, ["x", "n", "on", "mode", "t", "k", "shape"]);
        assert_eq!(specs[6].kind, crate::ParamKind::Choice(&["box", "gauss"]));
        // An f32 shows as the decimal it was written as, and reads back as the same f32.
        assert_eq!(specs[4].default, Some(crate::ParamValue::Float(0.15)));
        assert_eq!(specs[0].doc, "a real over two lines");
        let resolved = crate::Params::resolve(&specs, Default::default()).expect("defaults resolve");
        assert_eq!(Demo::from_params(&resolved).expect("reads"), Demo::default());
        let given = [("shape".to_string(), crate::ParamValue::Str("gauss".into()))]
            .into_iter()
            .collect();
        let resolved = crate::Params::resolve(&specs, given).expect("a named choice resolves");
        assert_eq!(Demo::from_params(&resolved).expect("reads").shape, Shape::Gauss);
    }
}
