//! Typed messages on ports: what a packet carries and how a port names its type.
//! Ports are type-checked by `TypeId` when the graph loads, and by name in error messages.

use std::any::{Any, TypeId};
use std::fmt;
use std::sync::Arc;

/// A value that can travel along an edge: any `Send + Sync` type, so message crates need not
/// depend on the runtime. Its name in graph errors is the type's own without module paths, as in
/// `"match.hands" expects Hands but "source.frame" carries Frame`.
pub trait Message: Any + Send + Sync {}

impl<T: Any + Send + Sync> Message for T {}

/// The user-facing name of `T`: its type name with every module path removed
/// (`sharpy_messages::hands::Hands` → `Hands`, `alloc::vec::Vec<u8>` → `Vec<u8>`).
pub fn message_name<T: ?Sized>() -> String {
    short_type_name(std::any::type_name::<T>())
}

fn short_type_name(full: &str) -> String {
    let mut out = String::with_capacity(full.len());
    let mut segment = String::new();
    for c in full.chars() {
        if c.is_alphanumeric() || c == '_' || c == ':' {
            segment.push(c);
        } else {
            out.push_str(segment.rsplit("::").next().unwrap_or(""));
            segment.clear();
            out.push(c);
        }
    }
    out.push_str(segment.rsplit("::").next().unwrap_or(""));
    out
}

/// The declared type of a port.
#[derive(Clone, Copy)]
pub struct PortType {
    /// The Rust type name (`std::any::type_name`); shown without module paths, see [`Self::name`].
    pub type_name: &'static str,
    /// Rust type identity, compared when edges are checked.
    pub id: TypeId,
}

impl PortType {
    /// The port type of message `T`.
    pub fn of<T: Message>() -> Self {
        PortType {
            type_name: std::any::type_name::<T>(),
            id: TypeId::of::<T>(),
        }
    }

    /// User-facing name of the type (for example `Frame`).
    pub fn name(&self) -> String {
        short_type_name(self.type_name)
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
        f.write_str(&self.name())
    }
}

impl fmt::Display for PortType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.name())
    }
}

/// What one input receives for one frame: a shared message, or an explicit "nothing" (the first
/// frame of a delayed edge, or a producer that set no value on that output for this frame).
pub type Packet = Option<Arc<dyn Any + Send + Sync>>;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_drop_module_paths() {
        assert_eq!(short_type_name("sharpy_messages::hands::Hands"), "Hands");
        assert_eq!(short_type_name("alloc::vec::Vec<u8>"), "Vec<u8>");
        assert_eq!(
            short_type_name("core::option::Option<alloc::string::String>"),
            "Option<String>"
        );
        assert_eq!(message_name::<u64>(), "u64");
    }
}
