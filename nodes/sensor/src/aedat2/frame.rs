//! Assembles APS reset and signal reads into frames, one frame in progress at a time.

use predator_messages::{ApsFrame, Stamp, APS_MAX_PIXELS};

use super::header::ShutterMode;

/// What one APS read did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum ApsOutcome {
    /// The read went into the frame in progress.
    Used,
    /// The read completed a frame: take it with [`FrameAssembler::take_completed`].
    Completed,
    /// The read started a new frame while one was in progress, which was dropped.
    DroppedIncomplete,
    /// No frame is in progress (the read was not used).
    OutsideFrame,
}

/// A frame in progress: its reset reads and its times.
struct InProgress {
    frame: Box<ApsFrame>,
    exposure_start: Option<i64>,
    exposure_end: Option<i64>,
}

/// Builds [`ApsFrame`]s from reset and signal reads of a `width` x `height` sensor whose readout
/// starts at pixel `(0, height - 1)` and ends at `(width - 1, 0)`.
pub(crate) struct FrameAssembler {
    width: u16,
    height: u16,
    shutter: ShutterMode,
    /// Reset read per pixel of the frame in progress (allocated at the first frame).
    reset: Vec<u16>,
    current: Option<InProgress>,
    completed: Option<Box<ApsFrame>>,
    spare: Option<Box<ApsFrame>>,
}

impl FrameAssembler {
    /// An assembler for a sensor of at most [`APS_MAX_PIXELS`] pixels.
    pub(crate) fn new(width: u16, height: u16, shutter: ShutterMode) -> Self {
        debug_assert!(usize::from(width) * usize::from(height) <= APS_MAX_PIXELS);
        Self {
            width,
            height,
            shutter,
            reset: Vec::new(),
            current: None,
            completed: None,
            spare: None,
        }
    }

    /// Keeps `frame` to fill again later (one spare at most).
    pub(crate) fn recycle(&mut self, frame: Box<ApsFrame>) {
        self.spare.get_or_insert(frame);
    }

    /// The frame the last [`ApsOutcome::Completed`] read finished.
    pub(crate) fn take_completed(&mut self) -> Option<Box<ApsFrame>> {
        self.completed.take()
    }

    /// Drops the frame in progress; true if there was one.
    pub(crate) fn abandon(&mut self) -> bool {
        match self.current.take() {
            Some(in_progress) => {
                self.spare.get_or_insert(in_progress.frame);
                true
            }
            None => false,
        }
    }

    /// Feeds one read of pixel `(x, y)` (in range) at time `t`: a reset read when `reset`, else a
    /// signal read.
    pub(crate) fn read(&mut self, x: u16, y: u16, reset: bool, adc: u16, t: i64) -> ApsOutcome {
        let first = x == 0 && y + 1 == self.height;
        let last = x + 1 == self.width && y == 0;
        let index = usize::from(y) * usize::from(self.width) + usize::from(x);
        let pixels = usize::from(self.width) * usize::from(self.height);
        let mut outcome = ApsOutcome::Used;
        if reset && first {
            if self.abandon() {
                outcome = ApsOutcome::DroppedIncomplete;
            }
            let mut frame = self.spare.take().unwrap_or_default();
            frame.stamp = Stamp::default();
            frame.frame_start_t_us = t;
            frame.width = self.width;
            frame.height = self.height;
            frame.pixels[..pixels].fill(0);
            self.reset.clear();
            self.reset.resize(pixels, 0);
            let exposure_start = (self.shutter == ShutterMode::Rolling).then_some(t);
            self.current = Some(InProgress {
                frame,
                exposure_start,
                exposure_end: None,
            });
        }
        let Some(current) = self.current.as_mut() else {
            return ApsOutcome::OutsideFrame;
        };
        if reset {
            if let Some(slot) = self.reset.get_mut(index) {
                *slot = adc;
            }
            if last && self.shutter == ShutterMode::Global {
                current.exposure_start = Some(t);
            }
            return outcome;
        }
        if let (Some(pixel), Some(reset)) =
            (current.frame.pixels.get_mut(index), self.reset.get(index))
        {
            *pixel = reset.saturating_sub(adc);
        }
        if first {
            current.exposure_end = Some(t);
        }
        if last {
            if let Some(InProgress {
                mut frame,
                exposure_start,
                exposure_end,
            }) = self.current.take()
            {
                frame.frame_end_t_us = t;
                frame.exposure_start_t_us = exposure_start.unwrap_or(frame.frame_start_t_us);
                frame.exposure_end_t_us = exposure_end.unwrap_or(t);
                frame.stamp.origin_t_us = t;
                self.completed = Some(frame);
                return ApsOutcome::Completed;
            }
        }
        outcome
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_sensor_frame_times_and_clamp() {
        // A 2x2 sensor: first pixel (0, 1), last (1, 0).
        let mut a = FrameAssembler::new(2, 2, ShutterMode::Global);
        assert_eq!(a.read(1, 1, true, 5, 0), ApsOutcome::OutsideFrame);
        assert_eq!(a.read(0, 1, true, 100, 10), ApsOutcome::Used);
        a.read(1, 1, true, 100, 11);
        a.read(0, 0, true, 10, 12);
        a.read(1, 0, true, 100, 13);
        a.read(0, 1, false, 40, 20);
        a.read(1, 1, false, 0, 21);
        a.read(0, 0, false, 50, 22); // signal above reset: clamped to 0
        assert_eq!(a.read(1, 0, false, 99, 23), ApsOutcome::Completed);
        let f = a.take_completed().unwrap();
        assert_eq!(
            (
                f.frame_start_t_us,
                f.exposure_start_t_us,
                f.exposure_end_t_us,
                f.frame_end_t_us
            ),
            (10, 13, 20, 23)
        );
        assert_eq!(&f.pixels[..4], &[0, 1, 60, 100]);
        assert_eq!((f.width, f.height, f.stamp.origin_t_us), (2, 2, 23));

        let mut r = FrameAssembler::new(2, 2, ShutterMode::Rolling);
        r.recycle(f);
        r.read(0, 1, true, 1, 30);
        assert_eq!(r.read(0, 1, true, 1, 31), ApsOutcome::DroppedIncomplete);
        assert_eq!(r.read(1, 0, false, 0, 40), ApsOutcome::Completed);
        let f = r.take_completed().unwrap();
        assert_eq!(
            (
                f.frame_start_t_us,
                f.exposure_start_t_us,
                f.exposure_end_t_us,
                f.frame_end_t_us
            ),
            (31, 31, 40, 40)
        );
        assert_eq!(
            &f.pixels[..4],
            &[0, 0, 0, 0],
            "the recycled frame was cleared"
        );
        assert!(!r.abandon());
    }
}
