//! One module per subcommand.

pub mod control;
pub mod frames;
pub mod launch;
pub mod probe;
pub mod recording;
