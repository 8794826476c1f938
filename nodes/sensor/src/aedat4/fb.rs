//! Read-only views of DV's FlatBuffer tables, written by hand in the shape `flatc` generates.
//!
//! Every view is reached only through [`root`], which runs the `flatbuffers` verifier over the
//! whole table (every field, vector and nested table this module reads) before handing it out.
//! That is what makes the `unsafe` accessor calls below sound: `Table::get` and the `Vector`
//! readers trust that the verifier has checked the offsets and lengths they follow. The slot
//! numbers and types are the layouts documented in the [module documentation](super).

use flatbuffers::{
    Follow, ForwardsUOffset, InvalidFlatbuffer, SimpleToVerifyInSlice, Table, VOffsetT, Vector,
    Verifiable, Verifier, VerifierOptions,
};

/// The byte offset in a vtable of the field in slot `index` (FlatBuffers' `4 + 2 * index`).
const fn slot(index: u16) -> VOffsetT {
    4 + 2 * index
}

/// Size of DV's `struct Event`: i64 timestamp, i16 x, i16 y, bool polarity, 3 bytes padding.
pub(crate) const EVENT_SIZE: usize = 16;

/// One `struct Event` as raw bytes; only its size matters to the `flatbuffers` vector code.
#[derive(Debug, Clone, Copy)]
#[repr(transparent)]
pub(crate) struct RawEvent(#[allow(dead_code)] [u8; EVENT_SIZE]);

impl SimpleToVerifyInSlice for RawEvent {}

impl<'a> Follow<'a> for RawEvent {
    type Inner = &'a [u8];
    unsafe fn follow(buf: &'a [u8], loc: usize) -> &'a [u8] {
        buf.get(loc..loc + EVENT_SIZE).unwrap_or_default()
    }
}

/// Declares a table view: a `Table` wrapper that `flatbuffers` can follow to.
macro_rules! table_view {
    ($(#[$doc:meta])* $name:ident) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy)]
        pub(crate) struct $name<'a> {
            table: Table<'a>,
        }

        impl<'a> Follow<'a> for $name<'a> {
            type Inner = Self;
            unsafe fn follow(buf: &'a [u8], loc: usize) -> Self {
                // SAFETY: the caller upholds `Follow`'s contract (a table at `loc`), which is
                // what `Table::new` asks.
                Self { table: unsafe { Table::new(buf, loc) } }
            }
        }
    };
}

/// Declares scalar accessors `name() -> T` for slot `index` with its schema default.
macro_rules! scalars {
    ($($name:ident: $ty:ty = $index:expr, $default:expr;)*) => {
        $(
            pub(crate) fn $name(&self) -> $ty {
                // SAFETY: `root` verified this slot as a `$ty` (see `Verifiable` below).
                unsafe { self.table.get::<$ty>(slot($index), Some($default)) }.unwrap_or($default)
            }
        )*
    };
}

table_view!(
    /// DV's `IOHeader`: slot 0 `compression: int32`, 1 `dataTablePosition: int64 = -1`,
    /// 2 `infoNode: string`.
    IoHeader
);

impl<'a> IoHeader<'a> {
    scalars! {
        compression: i32 = 0, 0;
        data_table_position: i64 = 1, -1;
    }

    /// The stream description XML (empty when absent).
    pub(crate) fn info_node(&self) -> &'a str {
        // SAFETY: `root` verified slot 2 as a UTF-8 string.
        unsafe { self.table.get::<ForwardsUOffset<&str>>(slot(2), None) }.unwrap_or_default()
    }
}

impl Verifiable for IoHeader<'_> {
    fn run_verifier(v: &mut Verifier, pos: usize) -> Result<(), InvalidFlatbuffer> {
        v.visit_table(pos)?
            .visit_field::<i32>("compression", slot(0), false)?
            .visit_field::<i64>("dataTablePosition", slot(1), false)?
            .visit_field::<ForwardsUOffset<&str>>("infoNode", slot(2), false)?
            .finish();
        Ok(())
    }
}

table_view!(
    /// DV's `EventPacket`: slot 0 `elements: [Event]` (a vector of 16-byte structs).
    EventPacket
);

impl<'a> EventPacket<'a> {
    /// The events as `16 * n` bytes.
    pub(crate) fn event_bytes(&self) -> &'a [u8] {
        // SAFETY: `root` verified slot 0 as a vector of 16-byte elements within the buffer.
        unsafe {
            self.table
                .get::<ForwardsUOffset<Vector<'a, RawEvent>>>(slot(0), None)
        }
        .map_or(&[][..], |events| events.bytes())
    }
}

impl Verifiable for EventPacket<'_> {
    fn run_verifier(v: &mut Verifier, pos: usize) -> Result<(), InvalidFlatbuffer> {
        v.visit_table(pos)?
            .visit_field::<ForwardsUOffset<Vector<'_, RawEvent>>>("elements", slot(0), false)?
            .finish();
        Ok(())
    }
}

table_view!(
    /// DV's `Frame` (one per FRME packet): slots 0..=4 the timestamps (int64: timestamp, start
    /// and end of frame, start and end of exposure), 5 `format: int8`, 6..=9 `sizeX, sizeY,
    /// positionX, positionY: int16`, 10 `pixels: [uint8]`, 11 `exposure: int64`,
    /// 12 `source: int8`.
    Frame
);

impl<'a> Frame<'a> {
    scalars! {
        timestamp: i64 = 0, 0;
        start_of_frame: i64 = 1, 0;
        end_of_frame: i64 = 2, 0;
        start_of_exposure: i64 = 3, 0;
        end_of_exposure: i64 = 4, 0;
        format: i8 = 5, 0;
        size_x: i16 = 6, 0;
        size_y: i16 = 7, 0;
    }

    /// The pixel bytes, rows from the top (empty when absent).
    pub(crate) fn pixels(&self) -> &'a [u8] {
        // SAFETY: `root` verified slot 10 as a byte vector within the buffer.
        unsafe {
            self.table
                .get::<ForwardsUOffset<Vector<'a, u8>>>(slot(10), None)
        }
        .map_or(&[][..], |pixels| pixels.bytes())
    }
}

impl Verifiable for Frame<'_> {
    fn run_verifier(v: &mut Verifier, pos: usize) -> Result<(), InvalidFlatbuffer> {
        v.visit_table(pos)?
            .visit_field::<i64>("timestamp", slot(0), false)?
            .visit_field::<i64>("timestampStartOfFrame", slot(1), false)?
            .visit_field::<i64>("timestampEndOfFrame", slot(2), false)?
            .visit_field::<i64>("timestampStartOfExposure", slot(3), false)?
            .visit_field::<i64>("timestampEndOfExposure", slot(4), false)?
            .visit_field::<i8>("format", slot(5), false)?
            .visit_field::<i16>("sizeX", slot(6), false)?
            .visit_field::<i16>("sizeY", slot(7), false)?
            .visit_field::<ForwardsUOffset<Vector<'_, u8>>>("pixels", slot(10), false)?
            .finish();
        Ok(())
    }
}

table_view!(
    /// DV's `IMU`: slot 0 `timestamp: int64`, 1 `temperature: float` (°C), 2..=4
    /// `accelerometerX/Y/Z: float` (g), 5..=7 `gyroscopeX/Y/Z: float` (deg/s), 8..=10
    /// `magnetometerX/Y/Z: float` (µT, not read).
    Imu
);

impl Imu<'_> {
    scalars! {
        timestamp: i64 = 0, 0;
        temperature: f32 = 1, 0.0;
        accel_x: f32 = 2, 0.0;
        accel_y: f32 = 3, 0.0;
        accel_z: f32 = 4, 0.0;
        gyro_x: f32 = 5, 0.0;
        gyro_y: f32 = 6, 0.0;
        gyro_z: f32 = 7, 0.0;
    }
}

impl Verifiable for Imu<'_> {
    fn run_verifier(v: &mut Verifier, pos: usize) -> Result<(), InvalidFlatbuffer> {
        let mut table = v
            .visit_table(pos)?
            .visit_field::<i64>("timestamp", slot(0), false)?;
        for index in 1..=7 {
            table = table.visit_field::<f32>("imu value", slot(index), false)?;
        }
        table.finish();
        Ok(())
    }
}

table_view!(
    /// DV's `Trigger`: slot 0 `timestamp: int64`, 1 `type: int8` (DV's `TriggerType`).
    Trigger
);

impl Trigger<'_> {
    scalars! {
        timestamp: i64 = 0, 0;
        kind: i8 = 1, 0;
    }
}

impl Verifiable for Trigger<'_> {
    fn run_verifier(v: &mut Verifier, pos: usize) -> Result<(), InvalidFlatbuffer> {
        v.visit_table(pos)?
            .visit_field::<i64>("timestamp", slot(0), false)?
            .visit_field::<i8>("type", slot(1), false)?
            .finish();
        Ok(())
    }
}

/// Declares a packet view whose slot 0 is `elements: [Element]`, a vector of tables.
macro_rules! table_packet {
    ($(#[$doc:meta])* $name:ident of $element:ident) => {
        table_view!($(#[$doc])* $name);

        impl<'a> $name<'a> {
            /// The elements, in file order.
            pub(crate) fn elements(&self) -> impl Iterator<Item = $element<'a>> {
                // SAFETY: `root` verified slot 0 as a vector of offsets to verified tables.
                unsafe {
                    self.table
                        .get::<ForwardsUOffset<Vector<'a, ForwardsUOffset<$element<'a>>>>>(
                            slot(0),
                            None,
                        )
                }
                .into_iter()
                .flat_map(|elements| elements.iter())
            }
        }

        impl Verifiable for $name<'_> {
            fn run_verifier(v: &mut Verifier, pos: usize) -> Result<(), InvalidFlatbuffer> {
                v.visit_table(pos)?
                    .visit_field::<ForwardsUOffset<Vector<'_, ForwardsUOffset<$element<'_>>>>>(
                        "elements",
                        slot(0),
                        false,
                    )?
                    .finish();
                Ok(())
            }
        }
    };
}

table_packet!(
    /// DV's `IMUPacket`: slot 0 `elements: [IMU]`.
    ImuPacket of Imu
);

table_packet!(
    /// DV's `TriggerPacket`: slot 0 `elements: [Trigger]`.
    TriggerPacket of Trigger
);

/// Why [`root`] refused a buffer.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) enum RootError {
    /// The buffer is shorter than its size prefix and root offset.
    TooShort,
    /// The size prefix claims more bytes than there are.
    SizePrefix {
        /// The prefix.
        claimed: u32,
        /// Bytes after the prefix.
        available: usize,
    },
    /// The four bytes after the root offset are not the expected file identifier.
    Identifier([u8; 4]),
    /// The verifier refused the buffer.
    Invalid(InvalidFlatbuffer),
}

impl std::fmt::Display for RootError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::TooShort => write!(f, "shorter than a size prefix, root offset and identifier"),
            Self::SizePrefix { claimed, available } => write!(
                f,
                "size prefix {claimed} is larger than the {available} bytes that follow it"
            ),
            Self::Identifier(found) => {
                write!(f, "file identifier \"{}\"", found.escape_ascii())
            }
            Self::Invalid(error) => write!(f, "{error}"),
        }
    }
}

/// Verifies the size-prefixed FlatBuffer `buf` (`u32 size, u32 root offset`, 4-byte file
/// identifier `ident`, ...) as a `T` and returns its root table. Bytes after `4 + size` are
/// ignored.
pub(crate) fn root<'a, T>(buf: &'a [u8], ident: &[u8; 4]) -> Result<T::Inner, RootError>
where
    T: Follow<'a> + Verifiable + 'a,
{
    let [s0, s1, s2, s3, _, _, _, _, i0, i1, i2, i3, ..] = *buf else {
        return Err(RootError::TooShort);
    };
    let claimed = u32::from_le_bytes([s0, s1, s2, s3]);
    let available = buf.len() - 4;
    let buf = match usize::try_from(claimed) {
        Ok(len) if len <= available => &buf[..4 + len],
        _ => return Err(RootError::SizePrefix { claimed, available }),
    };
    let found = [i0, i1, i2, i3];
    if &found != ident {
        return Err(RootError::Identifier(found));
    }
    let opts = VerifierOptions {
        // Every table takes at least 4 bytes, so this bounds nothing a valid buffer needs.
        max_tables: buf.len() / 4 + 1,
        ..VerifierOptions::default()
    };
    flatbuffers::size_prefixed_root_with_opts::<T>(&opts, buf).map_err(RootError::Invalid)
}
