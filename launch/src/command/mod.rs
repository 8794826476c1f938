//! One module per subcommand.

pub mod control;
pub mod launch;
pub mod probe;
