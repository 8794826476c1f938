//! The runtime's error type.

/// What went wrong setting up or running a stage's ports.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RuntimeError {
    /// An instance or node name is not usable.
    #[error(transparent)]
    Name(#[from] crate::NameError),
    /// The iceoryx2 config file named by the launcher could not be read.
    #[error("cannot load iceoryx2 config {path}: {detail}")]
    Config {
        /// The file.
        path: String,
        /// iceoryx2's reason.
        detail: String,
    },
    /// A required environment variable is missing (the process was not started by the
    /// launcher).
    #[error("environment variable {name} is not set (is this node started by `predator launch`?)")]
    MissingEnv {
        /// The variable.
        name: &'static str,
    },
    /// An iceoryx2 operation failed.
    #[error("iceoryx2: cannot {action} `{target}`: {detail}")]
    Iceoryx {
        /// What was being done (create node, open service, create publisher, ...).
        action: &'static str,
        /// The node or service it was done to.
        target: String,
        /// iceoryx2's reason.
        detail: String,
    },
    /// A stage's own handler failed.
    #[error("{0}")]
    Stage(String),
}

impl RuntimeError {
    pub(crate) fn iox(action: &'static str, target: &str, detail: impl core::fmt::Debug) -> Self {
        Self::Iceoryx {
            action,
            target: target.to_string(),
            detail: format!("{detail:?}"),
        }
    }
}
