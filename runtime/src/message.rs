//! Typed messages on ports: what a packet carries and how a port names its type.
//! Ports are type-checked by `TypeId` when the graph loads, and by name in error messages.

use std::any::{Any, TypeId};
use std::fmt;
use std::sync::Arc;

/// A value that can travel along an edge. Implement it for every message type; the name appears in
/// graph errors such as `"match.hands" expects Hands but "source.frame" carries Frame`.
pub trait Message: Any + Send + Sync {
    /// Short type name shown to users (for example `"Frame"`).
    const NAME: &'static str;
}

/// The declared type of a port.
#[derive(Clone, Copy)]
pub struct PortType {
    /// User-facing name of the type.
    pub name: &'static str,
    /// Rust type identity, compared when edges are checked.
    pub id: TypeId,
}

impl PortType {
    /// The port type of message `T`.
    pub fn of<T: Message>() -> Self {
        PortType {
            name: T::NAME,
            id: TypeId::of::<T>(),
        }
    }
}

impl PartialEq for PortType {
    fn eq(&self, other: &Self) -> bool {
        self.id == other.id
    }
}

impl Eq for PortType {}

impl fmt::Debug for PortType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name)
    }
}

impl fmt::Display for PortType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name)
    }
}

/// What one input receives for one frame: a shared message, or an explicit "nothing" (the first
/// frame of a delayed edge, or a producer that set no value on that output for this frame).
pub type Packet = Option<Arc<dyn Any + Send + Sync>>;

impl Message for u64 {
    const NAME: &'static str = "u64";
}

impl Message for f64 {
    const NAME: &'static str = "f64";
}

impl Message for String {
    const NAME: &'static str = "String";
}
