//! Left and right: the side a model, a detection or a state belongs to, and [`PerSide`], the one
//! container for "one of each" (models, matchers, spaces, tracks) indexed by side.

use serde::{Deserialize, Serialize};
use std::ops::{Index, IndexMut};

/// Which hand a model, a detection or a state belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    /// The left hand.
    Left,
    /// The right hand.
    Right,
}

impl Side {
    /// Both sides, left first (the order hands are listed in).
    pub const BOTH: [Side; 2] = [Side::Left, Side::Right];

    /// "left" or "right".
    pub fn name(self) -> &'static str {
        match self {
            Side::Left => "left",
            Side::Right => "right",
        }
    }

    /// The other hand.
    pub fn other(self) -> Side {
        match self {
            Side::Left => Side::Right,
            Side::Right => Side::Left,
        }
    }
}

/// One `T` per side, indexed by [`Side`] (fixed order, no hashing: iteration is deterministic,
/// left first).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct PerSide<T> {
    /// The left hand's.
    pub left: T,
    /// The right hand's.
    pub right: T,
}

impl<T> PerSide<T> {
    /// From the left and the right value.
    pub fn new(left: T, right: T) -> Self {
        PerSide { left, right }
    }

    /// `f(side)` for each side.
    pub fn from_fn(mut f: impl FnMut(Side) -> T) -> Self {
        PerSide {
            left: f(Side::Left),
            right: f(Side::Right),
        }
    }

    /// `f(side)` for each side, stopping at the first error (left first).
    pub fn try_from_fn<E>(mut f: impl FnMut(Side) -> Result<T, E>) -> Result<Self, E> {
        Ok(PerSide {
            left: f(Side::Left)?,
            right: f(Side::Right)?,
        })
    }

    /// Each value mapped by `f`.
    pub fn map<U>(self, mut f: impl FnMut(T) -> U) -> PerSide<U> {
        PerSide {
            left: f(self.left),
            right: f(self.right),
        }
    }

    /// `(side, &value)` pairs, left first.
    pub fn iter(&self) -> impl Iterator<Item = (Side, &T)> {
        [(Side::Left, &self.left), (Side::Right, &self.right)].into_iter()
    }
}

impl<T> Index<Side> for PerSide<T> {
    type Output = T;
    fn index(&self, side: Side) -> &T {
        match side {
            Side::Left => &self.left,
            Side::Right => &self.right,
        }
    }
}

impl<T> IndexMut<Side> for PerSide<T> {
    fn index_mut(&mut self, side: Side) -> &mut T {
        match side {
            Side::Left => &mut self.left,
            Side::Right => &mut self.right,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn per_side_indexes_by_side() {
        let mut p = PerSide::from_fn(|s| s.name().len());
        assert_eq!((p[Side::Left], p[Side::Right]), (4, 5));
        p[Side::Right] += 1;
        assert_eq!(
            p.iter().collect::<Vec<_>>(),
            vec![(Side::Left, &4), (Side::Right, &6)]
        );
        assert_eq!(Side::Left.other(), Side::Right);
        let r: Result<PerSide<u8>, &str> =
            PerSide::try_from_fn(|s| if s == Side::Left { Ok(1) } else { Err("right") });
        assert_eq!(r, Err("right"));
    }
}
