//! Helpers of the zenoh bridge tests (`tests/zenoh_bridge.rs`, `tests/ros2_subscribe.rs`): a free
//! port on 127.0.0.1, a build context and parameters resolved against a node kind.

use sharpy_runtime::{BuildContext, NodeKind, ParamValue, Params};
use std::collections::BTreeMap;

/// A TCP port that was free a moment ago on 127.0.0.1.
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

/// A build context for a node called `node_id`, writing to the temporary folder.
pub fn ctx(node_id: &str) -> BuildContext {
    BuildContext {
        node_id: node_id.into(),
        out_dir: std::env::temp_dir(),
        base_dir: std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(".."),
    }
}

/// `given` resolved against `kind`'s parameters, or the parameter and the reason it was refused.
pub fn params(kind: &NodeKind, given: &[(&str, ParamValue)]) -> Result<Params, String> {
    let given: BTreeMap<String, ParamValue> = given.iter().map(|(k, v)| (k.to_string(), v.clone())).collect();
    Params::resolve(&kind.params, given).map_err(|(p, e)| format!("{p}: {e}"))
}

/// A text parameter value.
pub fn text(s: &str) -> ParamValue {
    ParamValue::Str(s.into())
}

/// A zenoh peer session that connects to `tcp/127.0.0.1:port` only (no listening, no scouting),
/// as a publishing process would open it.
pub fn peer_session(port: u16) -> zenoh::Session {
    use zenoh::Wait;
    let mut c = zenoh::Config::default();
    for (k, v) in [
        ("mode", "\"peer\"".to_string()),
        ("connect/endpoints", format!("[\"tcp/127.0.0.1:{port}\"]")),
        ("listen/endpoints", "[]".into()),
        ("scouting/multicast/enabled", "false".into()),
        ("scouting/gossip/enabled", "false".into()),
    ] {
        c.insert_json5(k, &v).expect("config");
    }
    zenoh::open(c).wait().expect("session")
}
