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
    /// The launcher's `PREDATOR_PARAMS` is not the stage's parameters.
    #[error("the parameters of stage `{stage}` do not parse")]
    ParamsShape {
        /// The stage.
        stage: &'static str,
        /// serde's reason (the key, the type).
        #[source]
        source: serde_json::Error,
    },
    /// A parameter is refused.
    #[error(transparent)]
    Param(#[from] crate::ParamError),
    /// A stage's own work failed; the stage's typed error, with its cause chain.
    #[error(transparent)]
    Stage(Box<dyn std::error::Error + Send + Sync>),
}

impl RuntimeError {
    /// A stage's own error, kept typed (its `source` chain reaches the log and the report).
    pub fn stage(e: impl Into<Box<dyn std::error::Error + Send + Sync>>) -> Self {
        Self::Stage(e.into())
    }

    pub(crate) fn iox(action: &'static str, target: &str, detail: impl core::fmt::Debug) -> Self {
        Self::Iceoryx {
            action,
            target: target.to_string(),
            detail: format!("{detail:?}"),
        }
    }
}
