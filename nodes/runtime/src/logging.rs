//! `tracing` set up the same way in every predator process.
//!
//! The filter comes from `PREDATOR_LOG`, else `RUST_LOG` (`RUST_LOG` syntax, default `info`; see
//! [`QUIET_CRATES`]); `PREDATOR_LOG_FORMAT=json` writes one JSON object per line, anything else human-readable
//! lines. Logs go to stderr, so stdout stays free for data (`probe --json`).

use predator_messages::env;
use tracing_subscriber::EnvFilter;

/// The filter without `PREDATOR_LOG` or `RUST_LOG`.
pub const DEFAULT_FILTER: &str = "info";

/// Crates under the controller's ROS 2 side and the level they are held to unless the filter
/// names them (`PREDATOR_LOG=info,rustdds=debug` shows RustDDS's discovery).
///
/// RustDDS's UDP listener reports, as an error, leaving a multicast group that a loopback-only
/// participant never joined, every time one stops: it is off.
pub const QUIET_CRATES: [(&str, &str); 3] = [
    ("rustdds", "error"),
    ("rustdds::network::udp_listener", "off"),
    ("ros2_client", "warn"),
];

/// `filter` with each of [`QUIET_CRATES`] held to its level unless `filter` names its crate.
pub fn with_quiet_crates(filter: &str) -> String {
    let mut out = filter.to_string();
    for (crate_name, level) in QUIET_CRATES {
        // Against the filter as given: `rustdds=error`, once added, must not hide its module.
        let root = crate_name.split("::").next().unwrap_or(crate_name);
        if !filter.contains(root) {
            out.push_str(&format!(",{crate_name}={level}"));
        }
    }
    out
}

/// Installs the global subscriber; `component` names the process in every line. Calling it twice
/// is harmless.
pub fn init(component: &str) {
    let (source, filter) = match std::env::var(env::LOG) {
        Ok(f) => (env::LOG, f),
        Err(_) => match std::env::var("RUST_LOG") {
            Ok(f) => ("RUST_LOG", f),
            Err(_) => ("", DEFAULT_FILTER.to_string()),
        },
    };
    // iceoryx2 filters by its own level before tracing sees anything; its Info and Debug lines
    // dump whole configs, so start it at Warn unless IOX2_LOG_LEVEL says otherwise.
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Warn);
    // RustDDS and ros2-client report every discovery step at info and repeat some warnings
    // every 100 ms: they stay quiet unless the filter names them.
    let filter = EnvFilter::try_new(with_quiet_crates(&filter)).unwrap_or_else(|e| {
        eprintln!(
            "{component}: {source}={filter:?} is not a log filter ({e}); using {DEFAULT_FILTER:?}"
        );
        EnvFilter::new(with_quiet_crates(DEFAULT_FILTER))
    });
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quiet_crates_are_added_unless_the_filter_names_them() {
        let default = with_quiet_crates(DEFAULT_FILTER);
        assert_eq!(
            default,
            "info,rustdds=error,rustdds::network::udp_listener=off,ros2_client=warn"
        );
        assert!(EnvFilter::try_new(&default).is_ok());
        // Naming a crate's root leaves that crate (and its modules) to the filter.
        assert_eq!(
            with_quiet_crates("debug,rustdds=trace"),
            "debug,rustdds=trace,ros2_client=warn"
        );
    }
}
