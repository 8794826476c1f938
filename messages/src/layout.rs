//! The memory layout of every payload, computed from the Rust types themselves, for code
//! generators (the Python kit, `predator codegen`) and the docs.
//!
//! Each payload implements [`Described`] through one line of the `described!` macro that names
//! its fields; the macro takes each field's offset from `core::mem::offset_of!` and its type
//! from the compiler (through a closure `|s: &T| &s.field`), so a description cannot disagree
//! with the struct. A field left out of the list shows as a gap, which a test refuses (see
//! [`StructLayout::gaps_are_padding`]).
//!
//! ```
//! use predator_messages::layout::{Described, FieldType, Primitive};
//! use predator_messages::DvsEvent;
//! let layout = DvsEvent::layout();
//! assert_eq!((layout.size, layout.align), (16, 8));
//! assert_eq!(layout.fields[1].name, "x");
//! assert_eq!(layout.fields[1].offset, 8);
//! assert_eq!(layout.fields[1].ty, FieldType::Primitive(Primitive::U16));
//! ```

use iceoryx2::prelude::ZeroCopySend;
use iceoryx2::service::static_config::message_type_details::{TypeDetail, TypeVariant};

use crate::{
    ApsFrame, BodyState, ChaseSummary, CnnInput, CnnOutput, ControlReply, ControlRequest,
    ControllerState, DvsEvent, EventBatchHeader, EventCredit, GroundTruth, NodeStats, NodeStatus,
    Obstacle, PreyPosition, Stamp, WorldState,
};

/// A primitive field type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Primitive {
    /// `u8`.
    U8,
    /// `u16`.
    U16,
    /// `u32`.
    U32,
    /// `u64`.
    U64,
    /// `i32`.
    I32,
    /// `i64`.
    I64,
    /// `f32`.
    F32,
    /// `f64`.
    F64,
}

impl Primitive {
    /// The Rust name (`u8`, `f32`, ...).
    pub fn rust_name(self) -> &'static str {
        match self {
            Self::U8 => "u8",
            Self::U16 => "u16",
            Self::U32 => "u32",
            Self::U64 => "u64",
            Self::I32 => "i32",
            Self::I64 => "i64",
            Self::F32 => "f32",
            Self::F64 => "f64",
        }
    }

    /// Size in bytes (equal to the alignment for every primitive here).
    pub fn size(self) -> usize {
        match self {
            Self::U8 => 1,
            Self::U16 => 2,
            Self::U32 | Self::I32 | Self::F32 => 4,
            Self::U64 | Self::I64 | Self::F64 => 8,
        }
    }
}

/// The type of one field.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum FieldType {
    /// A number.
    Primitive(Primitive),
    /// `[element; len]`.
    Array {
        /// The element type.
        element: Box<FieldType>,
        /// Number of elements.
        len: usize,
    },
    /// Another described struct (its type name names it).
    Struct {
        /// The Rust struct's name.
        name: &'static str,
        /// Size in bytes.
        size: usize,
        /// Alignment in bytes.
        align: usize,
    },
}

impl FieldType {
    /// Size in bytes.
    pub fn size(&self) -> usize {
        match self {
            Self::Primitive(p) => p.size(),
            Self::Array { element, len } => element.size() * len,
            Self::Struct { size, .. } => *size,
        }
    }

    /// Alignment in bytes.
    pub fn align(&self) -> usize {
        match self {
            Self::Primitive(p) => p.size(),
            Self::Array { element, .. } => element.align(),
            Self::Struct { align, .. } => *align,
        }
    }

    /// The Rust spelling (`[f32; 10]`, `Stamp`).
    pub fn rust_name(&self) -> String {
        match self {
            Self::Primitive(p) => p.rust_name().to_string(),
            Self::Array { element, len } => format!("[{}; {len}]", element.rust_name()),
            Self::Struct { name, .. } => (*name).to_string(),
        }
    }
}

/// One field of a struct.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldLayout {
    /// The field's name.
    pub name: &'static str,
    /// Offset from the start of the struct, in bytes.
    pub offset: usize,
    /// The field's type.
    pub ty: FieldType,
}

/// The layout of one `#[repr(C)]` payload struct.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StructLayout {
    /// The Rust struct's name (`CnnOutput`).
    pub name: &'static str,
    /// The type name iceoryx2 records and checks (`predator::v1::CnnOutput`).
    pub type_name: String,
    /// Size in bytes.
    pub size: usize,
    /// Alignment in bytes.
    pub align: usize,
    /// The fields, in declaration order.
    pub fields: Vec<FieldLayout>,
}

/// A gap in a layout that padding cannot explain: a field is missing from its description.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{strukt}: {gap} bytes unaccounted for at offset {offset} (before `{before}`)")]
pub struct LayoutGap {
    /// The struct.
    pub strukt: &'static str,
    /// Where the unexplained bytes start.
    pub offset: usize,
    /// How many bytes.
    pub gap: usize,
    /// The field after the gap (`<end>` for the tail).
    pub before: &'static str,
}

impl StructLayout {
    /// Checks that the fields are in offset order and that every gap between them (and after
    /// the last) is exactly the padding `#[repr(C)]` puts there: each field starts at the end of
    /// the one before rounded up to its alignment, and the size is the end of the last rounded
    /// up to the struct's alignment. A field missing from the description leaves a gap that is
    /// not padding (except one that only filled the tail padding, without which the layout is the
    /// same).
    pub fn gaps_are_padding(&self) -> Result<(), LayoutGap> {
        let mut end = 0usize;
        for f in &self.fields {
            if f.offset != end.next_multiple_of(f.ty.align()) {
                return Err(LayoutGap {
                    strukt: self.name,
                    offset: end,
                    gap: f.offset.saturating_sub(end),
                    before: f.name,
                });
            }
            end = f.offset + f.ty.size();
        }
        if self.size != end.next_multiple_of(self.align) {
            return Err(LayoutGap {
                strukt: self.name,
                offset: end,
                gap: self.size.saturating_sub(end),
                before: "<end>",
            });
        }
        Ok(())
    }
}

/// A type that can be a field of a described struct.
pub trait Field {
    /// Its field type.
    fn field_type() -> FieldType;
}

macro_rules! primitive {
    ($($t:ty => $p:ident),*) => {$(
        impl Field for $t {
            fn field_type() -> FieldType {
                FieldType::Primitive(Primitive::$p)
            }
        }
    )*};
}
primitive!(u8 => U8, u16 => U16, u32 => U32, u64 => U64, i32 => I32, i64 => I64, f32 => F32, f64 => F64);

impl<T: Field, const N: usize> Field for [T; N] {
    fn field_type() -> FieldType {
        FieldType::Array {
            element: Box::new(T::field_type()),
            len: N,
        }
    }
}

/// A payload struct whose layout is known.
pub trait Described {
    /// Its layout.
    fn layout() -> StructLayout;
}

/// The field `name` at `offset`, its type taken from `_access`'s return type.
#[doc(hidden)]
pub fn field<S, F: Field>(name: &'static str, offset: usize, _access: fn(&S) -> &F) -> FieldLayout {
    FieldLayout {
        name,
        offset,
        ty: F::field_type(),
    }
}

/// The type name iceoryx2 records for `T`.
pub fn type_name_of<T: ZeroCopySend>() -> String {
    TypeDetail::new::<T>(TypeVariant::FixedSize)
        .type_name()
        .to_string()
}

macro_rules! described {
    ($($t:ident { $($f:ident),* $(,)? })*) => {$(
        impl Described for $t {
            fn layout() -> StructLayout {
                StructLayout {
                    name: stringify!($t),
                    type_name: type_name_of::<$t>(),
                    size: core::mem::size_of::<$t>(),
                    align: core::mem::align_of::<$t>(),
                    fields: vec![$(field(stringify!($f), core::mem::offset_of!($t, $f), |s: &$t| &s.$f)),*],
                }
            }
        }
        impl Field for $t {
            fn field_type() -> FieldType {
                FieldType::Struct {
                    name: stringify!($t),
                    size: core::mem::size_of::<$t>(),
                    align: core::mem::align_of::<$t>(),
                }
            }
        }
    )*};
}

described! {
    Stamp { seq, origin_t_us, origin_host_ns, published_host_ns }
    DvsEvent { t_us, x, y, polarity, reserved }
    EventBatchHeader { stamp, first_t_us, last_t_us, width, height, flags, skipped_events, reserved }
    EventCredit { stamp, consumed_seq, reader_pid, reserved }
    GroundTruth {
        stamp, label_frame, has_target, reserved, type_id, x_px, y_px, width_px, height_px,
        valid_for_us, bearing_deg, distance_m,
    }
    ApsFrame {
        stamp, frame_start_t_us, frame_end_t_us, exposure_start_t_us, exposure_end_t_us, width,
        height, reserved, pixels,
    }
    CnnInput {
        stamp, first_t_us, last_t_us, event_count, filtered_events, side, origin, reserved, values,
    }
    CnnOutput { stamp, input_seq, inference_us, input_origin, reserved, probabilities }
    PreyPosition {
        stamp, cnn_seq, angle_raw_deg, angle_deg, bearing_deg, distance_raw_m, distance_m, flags,
        side_raw, side, size_raw, size, reserved,
    }
    ControllerState {
        stamp, linear_mps, angular_radps, nearest_obstacle_m, prey_age_ms, scan_age_ms, fsm_state,
        stop_reason, reserved,
    }
    BodyState {
        kind, reserved, x_m, y_m, yaw_rad, vx_mps, vy_mps, wz_radps, length_m, width_m, height_m,
    }
    Obstacle { kind, reserved, x_m, y_m, yaw_rad, half_x_m, half_y_m, height_m, reserved2 }
    WorldState {
        stamp, sim_time_us, arena_width_m, arena_depth_m, wall_height_m, body_count,
        obstacle_count, reserved, bodies, obstacles,
    }
    ChaseSummary {
        stamp, sim_time_us, captures, collisions, predator_collisions, listed_captures,
        predator_distance_m, prey_behaviour, reserved, prey_speed_mps, time_to_capture_s,
    }
    NodeStats {
        stamp, node, pid, reserved, samples_in, samples_out, dropped, stale, rejected, in_rate_hz,
        out_rate_hz, last_latency_us, p50_latency_us, p90_latency_us, p99_latency_us,
        latency_samples, reserved2,
    }
    ControlRequest { command, reserved, node }
    NodeStatus {
        node, stage, pid, state, has_stats, reserved, uptime_ms, restarts, last_exit_code,
        last_signal, stats_age_ms, unresponsive_ms, stats,
    }
    ControlReply { ok, reserved, node_count, launcher_pid, reserved2, uptime_ms, message, nodes }
}

/// Every described payload, each after the structs it holds (an order in which a generated
/// language can define them).
pub fn all() -> Vec<StructLayout> {
    vec![
        Stamp::layout(),
        DvsEvent::layout(),
        EventBatchHeader::layout(),
        EventCredit::layout(),
        GroundTruth::layout(),
        ApsFrame::layout(),
        CnnInput::layout(),
        CnnOutput::layout(),
        PreyPosition::layout(),
        ControllerState::layout(),
        BodyState::layout(),
        Obstacle::layout(),
        WorldState::layout(),
        ChaseSummary::layout(),
        NodeStats::layout(),
        ControlRequest::layout(),
        NodeStatus::layout(),
        ControlReply::layout(),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_layout_accounts_for_each_byte_but_padding() {
        for layout in all() {
            layout.gaps_are_padding().unwrap_or_else(|e| panic!("{e}"));
        }
    }

    #[test]
    fn a_field_left_out_of_a_description_shows_as_a_gap() {
        let mut stamp = Stamp::layout();
        stamp.fields.remove(1);
        let gap = stamp.gaps_are_padding().unwrap_err();
        assert_eq!((gap.offset, gap.gap, gap.before), (8, 8, "origin_host_ns"));
        let mut output = CnnOutput::layout();
        output.fields.pop(); // the probabilities at the end
        assert_eq!(output.gaps_are_padding().unwrap_err().before, "<end>");
        // Bytes that only fill the tail padding change no layout: without them the struct has
        // the same size and offsets, in Rust as in any generated language.
        let mut event = DvsEvent::layout();
        event.fields.pop();
        assert!(event.gaps_are_padding().is_ok());
        let mut credit = EventCredit::layout();
        credit.fields.swap(1, 2);
        assert!(credit.gaps_are_padding().is_err(), "out of offset order");
    }

    #[test]
    fn every_topic_payload_and_header_is_described_once_after_what_it_holds() {
        let layouts = all();
        for topic in crate::topic::ALL {
            for ty in std::iter::once(topic.payload_type).chain(topic.header_type) {
                let n = layouts.iter().filter(|l| l.type_name == ty).count();
                assert_eq!(n, 1, "{}: {ty}", topic.name);
            }
        }
        for (i, layout) in layouts.iter().enumerate() {
            for f in &layout.fields {
                let mut ty = &f.ty;
                while let FieldType::Array { element, .. } = ty {
                    ty = element;
                }
                if let FieldType::Struct { name, .. } = ty {
                    let at = layouts.iter().position(|l| l.name == *name);
                    assert!(at.is_some_and(|at| at < i), "{}.{}", layout.name, f.name);
                }
            }
        }
    }
}
