//! Service names: `predator/<instance>/<topic>`, so every launch instance has its own namespace.

/// The first part of every service name.
pub const SERVICE_PREFIX: &str = "predator";

/// The full service name of `topic` in `instance`.
pub fn service_name(instance: &str, topic: &str) -> String {
    format!("{SERVICE_PREFIX}/{instance}/{topic}")
}

/// The topic of a full service name of `instance`, or `None` when it belongs to another
/// instance.
pub fn topic_of<'a>(instance: &str, service: &'a str) -> Option<&'a str> {
    service
        .strip_prefix(SERVICE_PREFIX)?
        .strip_prefix('/')?
        .strip_prefix(instance)?
        .strip_prefix('/')
}

/// Prefix of every iceoryx2 file (shared memory, node and service records) of `instance`: each
/// instance is its own iceoryx2 domain, so two instances cannot see each other and stopping one
/// can account for every file it made.
pub fn iceoryx2_prefix(instance: &str) -> String {
    format!("pred_{instance}_")
}

/// Environment variables the launcher sets for every node it starts (a built-in stage or an
/// external command).
pub mod env {
    /// The instance name.
    pub const INSTANCE: &str = "PREDATOR_INSTANCE";
    /// The node's name in the launch config.
    pub const NODE: &str = "PREDATOR_NODE";
    /// The node's `params` table as JSON.
    pub const PARAMS: &str = "PREDATOR_PARAMS";
    /// The iceoryx2 file prefix of the instance (see [`super::iceoryx2_prefix`]).
    pub const IOX2_PREFIX: &str = "PREDATOR_IOX2_PREFIX";
    /// Path of an iceoryx2 config file to start from, when the launch config names one.
    pub const IOX2_CONFIG: &str = "PREDATOR_IOX2_CONFIG";
    /// Log filter, `RUST_LOG` syntax (falls back to `RUST_LOG`).
    pub const LOG: &str = "PREDATOR_LOG";
    /// `json` for JSON log lines, anything else for human-readable lines.
    pub const LOG_FORMAT: &str = "PREDATOR_LOG_FORMAT";
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn topic_of_accepts_only_its_own_instance() {
        let s = service_name("a", crate::topic::CNN_INPUT.name);
        assert_eq!(topic_of("a", &s), Some("cnn/input"));
        assert_eq!(topic_of("ab", &s), None);
        assert_eq!(topic_of("b", &s), None);
    }
}
