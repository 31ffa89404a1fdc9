//! Names for the choices a parameter takes: one macro gives a fieldless enum its list of names,
//! its `name()` and its `from_name()`, so that a choice's spelling is written once.

/// A fieldless enum whose values have names ([`choice_names!`] implements it), so that generic
/// code (a node's configuration) can list, write and read them.
pub trait Choice: Copy + Sized + 'static {
    /// The names, the default first.
    const NAMES: &'static [&'static str];
    /// This choice's name.
    fn name(self) -> &'static str;
    /// The choice named `name`; `None` for a name not in [`Choice::NAMES`].
    fn from_name(name: &str) -> Option<Self>;
}

/// Gives a fieldless enum `NAMES` (in the order given: the default first, as parameter docs and
/// errors list them), `name()` and `from_name()`:
///
/// ```
/// #[derive(Clone, Copy, Debug, PartialEq)]
/// enum Solver { Lm, Adam }
/// sharpy_core::choice_names!(Solver { Lm => "lm", Adam => "adam" });
/// assert_eq!(Solver::NAMES, &["lm", "adam"]);
/// assert_eq!(Solver::from_name("adam"), Some(Solver::Adam));
/// assert_eq!(Solver::Lm.name(), "lm");
/// assert_eq!(Solver::from_name("sgd"), None);
/// ```
#[macro_export]
macro_rules! choice_names {
    ($ty:ident { $($variant:ident => $name:literal),+ $(,)? }) => {
        impl $ty {
            /// The names [`Self::from_name`] reads, the default first.
            pub const NAMES: &'static [&'static str] = &[$($name),+];

            /// This choice's name (what [`Self::from_name`] reads).
            pub const fn name(self) -> &'static str {
                match self {
                    $($ty::$variant => $name),+
                }
            }

            /// The choice named `name`; `None` for a name not in [`Self::NAMES`].
            pub fn from_name(name: &str) -> Option<Self> {
                match name {
                    $($name => Some($ty::$variant),)+
                    _ => None,
                }
            }
        }

        impl $crate::choice::Choice for $ty {
            const NAMES: &'static [&'static str] = <$ty>::NAMES;
            fn name(self) -> &'static str {
                <$ty>::name(self)
            }
            fn from_name(name: &str) -> Option<Self> {
                <$ty>::from_name(name)
            }
        }
    };
}
