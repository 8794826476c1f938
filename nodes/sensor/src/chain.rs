//! One rule for the sensor's errors: each error's message says its own level only (the file,
//! the byte, what was wrong there), and its cause is its [`source`](std::error::Error::source),
//! never repeated in the message. A chain is then printed once, each level once: by anyhow's
//! `{:#}` in the commands, or by [`ErrorChain`] in logs.

use std::error::Error;
use std::fmt;

/// Displays an error and each of its causes, joined by `": "`, as anyhow's `{:#}` does: for
/// log lines (`tracing::warn!(error = %ErrorChain(&e), ...)`).
#[derive(Debug, Clone, Copy)]
pub struct ErrorChain<'a>(pub &'a (dyn Error + 'static));

impl fmt::Display for ErrorChain<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.0)?;
        let mut cause = self.0.source();
        while let Some(e) = cause {
            write!(f, ": {e}")?;
            cause = e.source();
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::aedat2::Aedat2Error;
    use crate::dvnet::DvNetError;
    use crate::recording::RecordingError;

    /// No level of the chain says what another level says.
    fn assert_each_level_once(printed: &str) {
        let levels: Vec<&str> = printed.split(": ").collect();
        for (i, a) in levels.iter().enumerate() {
            for b in &levels[i + 1..] {
                assert!(
                    !a.contains(b) && !b.contains(a),
                    "{b:?} repeats {a:?} in {printed:?}"
                );
            }
        }
    }

    #[test]
    fn a_nested_recording_error_prints_each_message_once() {
        let io = std::io::Error::other("disk on fire");
        let nested = RecordingError::Aedat2 {
            path: "scene.aedat".into(),
            source: Aedat2Error::Io {
                offset: 4096,
                source: io,
            },
        };
        let printed = ErrorChain(&nested).to_string();
        assert_eq!(
            printed,
            "scene.aedat: I/O error at byte 4096 of the AEDAT file: disk on fire"
        );
        assert_each_level_once(&printed);
        // The same through anyhow with context on top, as `predator` prints a failed command.
        let through_anyhow = format!(
            "{:#}",
            anyhow::Error::new(nested).context("node `sensor` (stage sensor)")
        );
        assert_eq!(
            through_anyhow,
            format!("node `sensor` (stage sensor): {printed}")
        );
        assert_each_level_once(&through_anyhow);
        // A recording cut short, refused by the reader (the sensor's own error at the bottom).
        let cut = RecordingError::Aedat2 {
            path: "cut.aedat".into(),
            source: Aedat2Error::TruncatedBody { offset: 88, len: 3 },
        };
        assert_each_level_once(&ErrorChain(&cut).to_string());
        let lost = DvNetError::ConnectionLost {
            addr: ([127, 0, 0, 1], 7777).into(),
            bytes_received: 10,
            packets: 0,
            inside: Some("a packet"),
            source: Some(std::io::Error::other("reset by peer")),
        };
        let printed = ErrorChain(&lost).to_string();
        assert!(
            printed.ends_with("inside a packet: reset by peer"),
            "{printed}"
        );
        assert_each_level_once(&printed);
    }
}
