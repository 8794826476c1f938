//! `tracing` set up the same way in every predator process.
//!
//! The filter comes from `PREDATOR_LOG`, else `RUST_LOG` (`RUST_LOG` syntax, default [`DEFAULT_FILTER`]);
//! `PREDATOR_LOG_FORMAT=json` writes one JSON object per line, anything else human-readable
//! lines. Logs go to stderr, so stdout stays free for data (`probe --json`).

use predator_messages::env;
use tracing_subscriber::EnvFilter;

/// The filter without `PREDATOR_LOG` or `RUST_LOG`. RustDDS (under the controller's ROS 2 side)
/// reports every discovery step at info and its shutdown at warn: only its errors are shown.
pub const DEFAULT_FILTER: &str = "info,rustdds=error";

/// Installs the global subscriber; `component` names the process in every line. Calling it twice
/// is harmless.
pub fn init(component: &str) {
    let filter = std::env::var(env::LOG)
        .or_else(|_| std::env::var("RUST_LOG"))
        .unwrap_or_else(|_| DEFAULT_FILTER.to_string());
    // iceoryx2 filters by its own level before tracing sees anything; its Info and Debug lines
    // dump whole configs, so start it at Warn unless IOX2_LOG_LEVEL says otherwise.
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Warn);
    let filter = EnvFilter::try_new(&filter).unwrap_or_else(|_| EnvFilter::new("info"));
    let json = std::env::var(env::LOG_FORMAT).is_ok_and(|f| f.eq_ignore_ascii_case("json"));
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_target(false);
    let result = if json {
        builder.json().flatten_event(true).try_init()
    } else {
        builder.try_init()
    };
    if result.is_ok() {
        tracing::debug!(component, "logging started");
    }
}
