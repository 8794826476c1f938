//! Writes AEDAT 2.0 files that jAER opens and [`super::Aedat2Reader`] reads back exactly.

use std::io::{BufWriter, Write};

use predator_messages::{ApsFrame, DvsEvent};

use super::address::{self, ADC_MAX, READOUT_RESET, READOUT_SIGNAL, SPECIAL_BIT};
use super::error::Aedat2WriteError;
use super::header::Chip;
use crate::packet::{ImuSample, SpecialEvent};

/// Writes an AEDAT 2.0 file: a jAER header, then records.
///
/// The header is `#!AER-DAT2.0`, jAER's usual comment lines, `# AEChip:` with the chip's jAER
/// class name (`eu.seebetter.ini.chips.davis.DAVIS240C` by default), and `#End Of ASCII Header`,
/// every line ended by CRLF. That end line is what guards the first record: readers that know
/// it (this one, jAER since November 2016) never take a first record that starts with `#` for a
/// header line. (Older jAER versions would; this writer does not drop records to please them.)
///
/// Timestamps are written as their low 32 bits (wrapping), as jAER does; the reader unwraps
/// them again, so times round-trip exactly when they start in `0..2^31` and never step forward
/// by 2^31 µs or more. Output is buffered; call [`Self::finish`] to flush it.
pub struct Aedat2Writer<W: Write> {
    out: BufWriter<W>,
    chip: Chip,
    records: u64,
}

impl<W: Write> Aedat2Writer<W> {
    /// Writes the header of a DAVIS240C file to `writer`.
    pub fn new(writer: W) -> Result<Self, Aedat2WriteError> {
        Self::with_chip(writer, Chip::Davis240)
    }

    /// Writes the header of a file of `chip` to `writer`.
    pub fn with_chip(writer: W, chip: Chip) -> Result<Self, Aedat2WriteError> {
        let mut out = BufWriter::with_capacity(64 * 1024, writer);
        for line in [
            "!AER-DAT2.0",
            " This is a raw AE data file - do not edit",
            " Data format is int32 address, int32 timestamp (8 bytes total), repeated for each event",
            " Timestamps tick is 1 us",
            " Written by predator-sensor",
            &format!(" AEChip: {}", chip.class_name()),
            "End Of ASCII Header",
        ] {
            write!(out, "#{line}\r\n")?;
        }
        Ok(Self {
            out,
            chip,
            records: 0,
        })
    }

    /// The chip the file is written for.
    pub fn chip(&self) -> Chip {
        self.chip
    }

    /// Records written so far.
    pub fn records_written(&self) -> u64 {
        self.records
    }

    fn record(&mut self, addr: u32, t_us: i64) -> Result<(), Aedat2WriteError> {
        let mut bytes = [0u8; 8];
        bytes[..4].copy_from_slice(&addr.to_be_bytes());
        // The low 32 bits, as a wrapping i32 timestamp.
        bytes[4..].copy_from_slice(&(t_us as i32).to_be_bytes());
        self.out.write_all(&bytes)?;
        self.records += 1;
        Ok(())
    }

    /// Writes one DVS event (jAER coordinates).
    pub fn write_event(&mut self, event: &DvsEvent) -> Result<(), Aedat2WriteError> {
        let (width, height) = (self.chip.width(), self.chip.height());
        if event.x >= width || event.y >= height {
            return Err(Aedat2WriteError::CoordinateOutOfRange {
                x: event.x,
                y: event.y,
                width,
                height,
            });
        }
        self.record(
            address::dvs_word(width - 1 - event.x, event.y, event.is_on()),
            event.t_us,
        )
    }

    /// Writes DVS events in order; stops at the first one refused (those before it are written).
    pub fn write_events(&mut self, events: &[DvsEvent]) -> Result<(), Aedat2WriteError> {
        events.iter().try_for_each(|event| self.write_event(event))
    }

    /// Writes one APS frame as a reset and a signal read of every pixel, in DAVIS readout order:
    /// columns `x = 0..width`, each from `y = height - 1` down to 0, all reset reads first (a
    /// global shutter), then all signal reads.
    ///
    /// The reset read is 1023 and the signal read `1023 - value`, so `reset - signal` is the
    /// pixel value. The reset reads have the frame start time, except the last one (of the last
    /// pixel), which has the exposure start; the signal reads have the exposure end time, except
    /// the last one, which has the frame end. So the reader, with a global shutter, gives back
    /// all four times. The frame must have the chip's size and values of at most 1023; its
    /// `stamp` is not written.
    pub fn write_frame(&mut self, frame: &ApsFrame) -> Result<(), Aedat2WriteError> {
        let (width, height) = (self.chip.width(), self.chip.height());
        if (frame.width, frame.height) != (width, height) {
            return Err(Aedat2WriteError::FrameSize {
                width: frame.width,
                height: frame.height,
                expected_width: width,
                expected_height: height,
            });
        }
        let pixels = &frame.pixels[..usize::from(width) * usize::from(height)];
        if let Some(index) = pixels.iter().position(|&value| value > ADC_MAX) {
            return Err(Aedat2WriteError::PixelOutOfRange {
                x: (index % usize::from(width)) as u16,
                y: (index / usize::from(width)) as u16,
                value: pixels[index],
                max: ADC_MAX,
            });
        }
        let order = (0..width).flat_map(|x| (0..height).rev().map(move |y| (x, y)));
        let last = usize::from(width) * usize::from(height) - 1;
        for (i, (x, y)) in order.clone().enumerate() {
            let t = if i == last {
                frame.exposure_start_t_us
            } else {
                frame.frame_start_t_us
            };
            self.record(address::aps_word(x, y, READOUT_RESET, ADC_MAX), t)?;
        }
        for (i, (x, y)) in order.enumerate() {
            let value = pixels[usize::from(y) * usize::from(width) + usize::from(x)];
            let t = if i == last {
                frame.frame_end_t_us
            } else {
                frame.exposure_end_t_us
            };
            self.record(address::aps_word(x, y, READOUT_SIGNAL, ADC_MAX - value), t)?;
        }
        Ok(())
    }

    /// Writes one IMU sample as its 7 words, all with the sample's time.
    pub fn write_imu(&mut self, sample: &ImuSample) -> Result<(), Aedat2WriteError> {
        let raw = sample
            .to_raw()
            .map_err(|(quantity, value)| Aedat2WriteError::ImuOutOfRange { quantity, value })?;
        for (kind, value) in (0u8..).zip(raw) {
            self.record(address::imu_word(kind, value), sample.t_us)?;
        }
        Ok(())
    }

    /// Writes one special (external input) event; its address must have bit 31 clear and bit 10
    /// set.
    pub fn write_special(&mut self, event: &SpecialEvent) -> Result<(), Aedat2WriteError> {
        if event.address & address::APS_FLAG != 0 || event.address & SPECIAL_BIT == 0 {
            return Err(Aedat2WriteError::SpecialAddress {
                address: event.address,
            });
        }
        self.record(event.address, event.t_us)
    }

    /// Flushes the buffered output and returns the writer.
    pub fn finish(self) -> Result<W, Aedat2WriteError> {
        self.out
            .into_inner()
            .map_err(|e| Aedat2WriteError::Io(e.into_error()))
    }
}

impl<W: Write> std::fmt::Debug for Aedat2Writer<W> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Aedat2Writer")
            .field("chip", &self.chip)
            .field("records", &self.records)
            .finish_non_exhaustive()
    }
}
