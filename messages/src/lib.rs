//! Every type that crosses a predator process boundary, and the names of the services they
//! travel on.
//!
//! Each payload is `#[repr(C)]`, derives iceoryx2's `ZeroCopySend` and carries a stable
//! `#[type_name("predator::v1::...")]`, so a stage built from another checkout, or written in
//! another language with iceoryx2 bindings, opens the same service only when its layout is the
//! same. Every payload starts with a [`Stamp`]: a sequence number and the origin sensor timestamp
//! of the data it was computed from, so any reader can measure latency hop by hop.
//!
//! Each topic's name, payload type and QoS are one typed constant in [`topic`] (and one row of
//! [`topic::ALL`] for tools that handle any topic).
//! [`qos`] holds every setting of the topics' services (publish-subscribe and event), which the
//! launcher, the runtime and the generated Python kit all use; [`layout`] describes each
//! payload's memory layout, computed from the Rust types, for code generators and the docs.
//!
//! Enumerations are carried as plain integers with named constants (and `from_u8` decoders),
//! never as Rust enums: a malformed or foreign message must not be able to put an invalid
//! discriminant into memory that Rust reads.
//!
//! ```
//! use predator_messages::{service_name, topic};
//! assert_eq!(service_name("sim", topic::CNN_INPUT.name), "predator/sim/cnn/input");
//! ```
#![warn(missing_docs)]

pub mod control;
pub mod layout;
pub mod names;
pub mod payload;
pub mod qos;
pub mod topic;

pub use control::*;
pub use names::*;
pub use payload::*;
pub use qos::*;

/// Copies `text` into a fixed, NUL-padded byte array, cutting it at a character boundary when it
/// is too long.
pub fn fixed_text<const N: usize>(text: &str) -> [u8; N] {
    let mut out = [0u8; N];
    let mut end = text.len().min(N);
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    out[..end].copy_from_slice(&text.as_bytes()[..end]);
    out
}

/// Reads a NUL-padded byte array written by [`fixed_text`] (or by a foreign peer) as text;
/// invalid UTF-8 is replaced, never trusted.
pub fn text_of(bytes: &[u8]) -> String {
    let end = bytes.iter().position(|b| *b == 0).unwrap_or(bytes.len());
    String::from_utf8_lossy(&bytes[..end]).into_owned()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fixed_text_round_trips_and_cuts_at_char_boundaries() {
        let t: [u8; 8] = fixed_text("abc");
        assert_eq!(text_of(&t), "abc");
        let cut: [u8; 4] = fixed_text("aé€"); // 1 + 2 + 3 bytes
        assert_eq!(text_of(&cut), "aé");
    }

    #[test]
    fn layouts_are_the_documented_sizes() {
        // Peers in other languages rely on these sizes; a change here is a new type_name.
        assert_eq!(core::mem::size_of::<DvsEvent>(), 16);
        assert_eq!(core::mem::size_of::<Stamp>(), 32);
        assert_eq!(core::mem::align_of::<CnnInput>(), 8);
        assert_eq!(core::mem::size_of::<GroundTruth>(), 80);
        assert_eq!(core::mem::size_of::<BodyState>(), 56);
        assert_eq!(core::mem::size_of::<Obstacle>(), 48);
        assert_eq!(core::mem::size_of::<NodeStats>(), 144);
        assert_eq!(core::mem::size_of::<NodeStatus>(), 248);
    }
}
