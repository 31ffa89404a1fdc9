//! The registry of node kinds a graph may use, with "did you mean" suggestions for typos.

use sharpy_runtime::NodeKind;
use std::collections::BTreeMap;

/// A node kind registered under a name that is already taken.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("node kind \"{0}\" is registered twice: every kind needs a name of its own")]
pub struct DuplicateKind(pub &'static str);

/// Node kinds by name.
#[derive(Default, Clone, Debug)]
pub struct Registry {
    kinds: BTreeMap<&'static str, NodeKind>,
    /// Kinds this build leaves out, with why (e.g. a cargo feature that is off).
    absent: BTreeMap<&'static str, &'static str>,
}

impl Registry {
    /// An empty registry.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a kind; a second kind of a name already registered is refused (the first stays).
    pub fn register(&mut self, kind: NodeKind) -> Result<&mut Self, DuplicateKind> {
        if self.kinds.contains_key(kind.name) {
            return Err(DuplicateKind(kind.name));
        }
        self.kinds.insert(kind.name, kind);
        Ok(self)
    }

    /// Records that kind `name` exists but is not in this build, and why: a graph that uses it is
    /// refused with `reason` instead of "unknown kind".
    pub fn note_absent(&mut self, name: &'static str, reason: &'static str) -> &mut Self {
        self.absent.insert(name, reason);
        self
    }

    /// Why kind `name` is not in this build, when it was left out on purpose.
    pub fn absent_reason(&self, name: &str) -> Option<&'static str> {
        self.absent.get(name).copied()
    }

    /// The kind called `name`.
    pub fn get(&self, name: &str) -> Option<&NodeKind> {
        self.kinds.get(name)
    }

    /// All kinds, sorted by name.
    pub fn kinds(&self) -> impl Iterator<Item = &NodeKind> {
        self.kinds.values()
    }

    /// Up to three known kinds closest to `name` (edit distance), best first.
    pub fn closest(&self, name: &str) -> Vec<&'static str> {
        closest(name, self.kinds.keys().copied())
    }
}

/// Names longer than this are not typos of one another: no suggestion is looked for. The edit
/// distance costs the product of the two lengths, and a graph file may hold a name of 1 MiB
/// beside thousands of node ids.
const SUGGEST_MAX_CHARS: usize = 64;

/// Up to three candidates closest to `name`, best first; only plausible ones.
pub fn closest<'a>(name: &str, candidates: impl Iterator<Item = &'a str>) -> Vec<&'a str> {
    if name.len() > SUGGEST_MAX_CHARS * 4 || name.chars().count() > SUGGEST_MAX_CHARS {
        return Vec::new();
    }
    let mut scored: Vec<(f64, &str)> = candidates
        .filter(|c| c.len() <= SUGGEST_MAX_CHARS * 4 && c.chars().count() <= SUGGEST_MAX_CHARS)
        .map(|c| (strsim::normalized_damerau_levenshtein(name, c), c))
        .filter(|(s, c)| *s >= 0.4 || c.contains(name) || name.contains(c))
        .collect();
    scored.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(b.1)));
    scored.into_iter().take(3).map(|(_, c)| c).collect()
}
