//! The launch instance a process belongs to.

use std::path::{Path, PathBuf};

use iceoryx2::config::Config;
use iceoryx2::prelude::{
    FileName, FilePath, Node, NodeBuilder, NodeName, SemanticString, ServiceName,
};
use iceoryx2::service::Service;
use predator_messages::{env, iceoryx2_prefix, service_name};

use crate::RuntimeError;

/// Longest instance or node name.
pub const MAX_NAME_LEN: usize = 24;

/// A name that cannot be an instance or node name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum NameError {
    /// Empty or longer than [`MAX_NAME_LEN`].
    #[error("{kind} name `{name}` must have 1 to {MAX_NAME_LEN} characters")]
    Length {
        /// "instance" or "node".
        kind: &'static str,
        /// The name.
        name: String,
    },
    /// Holds a character other than ASCII letters, digits, `_` and `-`.
    #[error("{kind} name `{name}` may only hold ASCII letters, digits, `_` and `-`")]
    Character {
        /// "instance" or "node".
        kind: &'static str,
        /// The name.
        name: String,
    },
}

fn validate_name(kind: &'static str, name: &str) -> Result<(), NameError> {
    if name.is_empty() || name.len() > MAX_NAME_LEN {
        return Err(NameError::Length {
            kind,
            name: name.to_string(),
        });
    }
    if !name
        .bytes()
        .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
    {
        return Err(NameError::Character {
            kind,
            name: name.to_string(),
        });
    }
    Ok(())
}

/// Checks that `name` can name an instance: it becomes part of file names and service names.
pub fn validate_instance_name(name: &str) -> Result<(), NameError> {
    validate_name("instance", name)
}

/// Checks that `name` can name a node.
pub fn validate_node_name(name: &str) -> Result<(), NameError> {
    validate_name("node", name)
}

/// One launch instance: its name and the iceoryx2 config of its domain.
#[derive(Debug, Clone)]
pub struct Instance {
    name: String,
    config: Config,
    base_config: Option<PathBuf>,
}

impl Instance {
    /// The instance `name`, starting from the iceoryx2 config file `base_config` (or iceoryx2's
    /// defaults) with the file prefix set to the instance's own.
    pub fn new(name: &str, base_config: Option<&Path>) -> Result<Self, RuntimeError> {
        validate_instance_name(name)?;
        let mut config = match base_config {
            Some(path) => {
                let text = path.to_string_lossy();
                let file = FilePath::new(text.as_bytes()).map_err(|e| RuntimeError::Config {
                    path: text.to_string(),
                    detail: format!("{e:?}"),
                })?;
                Config::from_file(&file).map_err(|e| RuntimeError::Config {
                    path: text.to_string(),
                    detail: format!("{e:?}"),
                })?
            }
            None => Config::default(),
        };
        let prefix = iceoryx2_prefix(name);
        config.global.prefix = FileName::new(prefix.as_bytes())
            .map_err(|e| RuntimeError::iox("use file prefix", &prefix, e))?;
        Ok(Self {
            name: name.to_string(),
            config,
            base_config: base_config.map(Path::to_path_buf),
        })
    }

    /// The instance the launcher started this process in (`PREDATOR_INSTANCE`,
    /// `PREDATOR_IOX2_CONFIG`).
    pub fn from_env() -> Result<Self, RuntimeError> {
        let name = std::env::var(env::INSTANCE).map_err(|_| RuntimeError::MissingEnv {
            name: env::INSTANCE,
        })?;
        let base = std::env::var_os(env::IOX2_CONFIG).map(PathBuf::from);
        Self::new(&name, base.as_deref())
    }

    /// The instance name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The iceoryx2 config of the instance's domain.
    pub fn iox_config(&self) -> &Config {
        &self.config
    }

    /// The iceoryx2 config file the instance started from, if any.
    pub fn base_config(&self) -> Option<&Path> {
        self.base_config.as_deref()
    }

    /// The iceoryx2 service name of `topic` in this instance.
    pub fn service_name(&self, topic: &str) -> Result<ServiceName, RuntimeError> {
        let full = service_name(&self.name, topic);
        ServiceName::new(&full).map_err(|e| RuntimeError::iox("use service name", &full, e))
    }

    /// The iceoryx2 service name for an already prefixed name (an event service shares the name
    /// of its publish-subscribe service).
    pub fn service_name_full(&self, full: &str) -> Result<ServiceName, RuntimeError> {
        ServiceName::new(full).map_err(|e| RuntimeError::iox("use service name", full, e))
    }

    /// Creates an iceoryx2 node called `<instance>/<node>` in the instance's domain. Creating it
    /// also removes the resources of dead nodes of the domain.
    pub fn create_node<S: Service>(&self, node: &str) -> Result<Node<S>, RuntimeError> {
        let full = format!("{}/{node}", self.name);
        let name =
            NodeName::new(&full).map_err(|e| RuntimeError::iox("use node name", &full, e))?;
        NodeBuilder::new()
            .name(&name)
            .config(&self.config)
            .create::<S>()
            .map_err(|e| RuntimeError::iox("create node", &full, e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_checked() {
        assert!(validate_instance_name("sim").is_ok());
        assert!(validate_instance_name("trial-2_b").is_ok());
        assert!(matches!(
            validate_instance_name(""),
            Err(NameError::Length { .. })
        ));
        assert!(matches!(
            validate_instance_name("a/b"),
            Err(NameError::Character { .. })
        ));
        assert!(matches!(
            validate_node_name(&"x".repeat(MAX_NAME_LEN + 1)),
            Err(NameError::Length { .. })
        ));
    }

    #[test]
    fn each_instance_is_its_own_domain() {
        let a = Instance::new("a", None).unwrap();
        let b = Instance::new("b", None).unwrap();
        assert_ne!(a.iox_config().global.prefix, b.iox_config().global.prefix);
        assert_eq!(
            a.service_name("cnn/input").unwrap().as_str(),
            "predator/a/cnn/input"
        );
    }

    #[test]
    fn a_missing_iceoryx2_config_is_named() {
        let err = Instance::new("a", Some(Path::new("/nonexistent/iox.toml"))).unwrap_err();
        assert!(err.to_string().contains("/nonexistent/iox.toml"), "{err}");
    }
}
