//! Which message types the ports carry, and how to reach their stamp.

use predator_messages::{
    ApsFrame, ChaseSummary, CnnInput, CnnOutput, ControllerState, EventCredit, GroundTruth,
    NodeStats, PreyPosition, Stamp, WorldState,
};

/// A fixed-size message the runtime can publish in place.
///
/// # Safety
/// Implementors must be `#[repr(C)]` structs made only of integers, floats and arrays of them
/// (no references, no `bool`, no enums, no niches), so that every bit pattern is a valid value.
/// [`crate::Output::publish`] relies on it to hand out a loaned shared-memory slot as `&mut Self`
/// without first writing the whole (up to 180 kB) struct.
pub unsafe trait Payload:
    iceoryx2::prelude::ZeroCopySend + core::fmt::Debug + Copy + 'static
{
    /// The message's stamp.
    fn stamp(&self) -> &Stamp;
    /// The message's stamp, to set.
    fn stamp_mut(&mut self) -> &mut Stamp;
}

macro_rules! payload {
    ($($t:ty),*) => {$(
        // SAFETY: every one of these is a #[repr(C)] struct of integers, floats and arrays of them
        // (see predator-messages), so every bit pattern is a valid value.
        unsafe impl Payload for $t {
            fn stamp(&self) -> &Stamp { &self.stamp }
            fn stamp_mut(&mut self) -> &mut Stamp { &mut self.stamp }
        }
    )*};
}
payload!(
    ApsFrame,
    CnnInput,
    CnnOutput,
    PreyPosition,
    ControllerState,
    NodeStats,
    GroundTruth,
    EventCredit,
    WorldState,
    ChaseSummary
);
