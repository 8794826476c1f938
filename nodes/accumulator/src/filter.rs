//! The background-activity filter, as jAER's `BackgroundActivityFilter` of March 2017.
//!
//! The filter keeps a map of timestamps, one cell per pixel after a right shift of x and y by
//! `subsample_shift`. An event *passes* when its own cell was stamped and `t - stamp < dt`, or,
//! with `let_first_event_through`, when its own cell was never stamped since the last reset.
//! Then, whether it passed or not, the event writes its timestamp into the 8 neighbouring cells,
//! never into its own, and only when its cell is not on the border of the map.
//!
//! Two jAER details are kept on purpose:
//! - A timestamp *earlier* than the stamp gives a negative `t - stamp`, which passes.
//! - The map has the full sensor size even when `subsample_shift > 0`, and the border test uses
//!   the full size too (`0 < x < width - 1`, `0 < y < height - 1` on the shifted coordinates), so
//!   with a shift only the low border (shifted x or y = 0) suppresses stamping.
//!
//! Events outside the sensor (`x >= width` or `y >= height`) are rejected and counted as
//! filtered; they never touch the map.
//!
//! # Compared with dv-processing
//!
//! dv-processing's `BackgroundActivityNoiseFilter` (as found by experiment with its Python
//! package 2.0.4; `tests/dv_crosscheck.rs` checks all but the last point below against it) uses
//! the mirror rule: each event writes its timestamp into its *own* pixel of a map that starts
//! at 0, and passes when one of its neighbours inside the sensor (up to 8, never the pixel
//! itself) has `t - stamp < dt`, strictly, as here. Polarity plays no part in either. Both
//! rules look at the 8-neighbourhood without the own pixel, and an event stamps the map whether
//! it passes or not, so for interior events in time order jAER's "latest neighbour stamp in my
//! cell" and dv-processing's "any neighbour's latest stamp" are the same test. They differ in:
//!
//! - **Border events.** Here an event on the border stamps nothing; in dv-processing it stamps
//!   its pixel like any other. So an event supported only by border events (its neighbours on
//!   the border, or itself on the border next to another border event) passes there and not
//!   here. Support *from* the interior reaches border events the same way in both.
//! - **Start-up and first events.** dv-processing's map starts at 0, so until `t >= dt` every
//!   event passes (on a sensor of more than one pixel), and after that a pixel whose neighbours
//!   never fired gives no support. Here a never-stamped cell passes its event exactly when
//!   `let_first_event_through` is on (the stage's default), at any time.
//! - **Time going backwards.** Here `t - stamp < 0` passes (kept from jAER); dv-processing's
//!   event store refuses an event earlier than the previous one, and negative timestamps.
//! - **No subsampling** there (`subsample_shift` 0 only), and coordinates are not checked: an
//!   event outside the declared resolution is not rejected (in an experiment one passed).
//!
//! So with `let_first_event_through` off, on events in time order, the events that pass here
//! are a subset of those that pass there; from `t >= dt` on, the two differ exactly at the
//! events whose only neighbours that fired within `dt` before them are on the border.

use predator_messages::DvsEvent;

/// The map value of a cell that was never stamped (jAER `DEFAULT_TIMESTAMP`).
const UNSET: i64 = i64::MIN;

/// How many events a filter call let through and how many it removed.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FilterCounts {
    /// Events that passed.
    pub passed: usize,
    /// Events removed: uncorrelated ones and those outside the sensor.
    pub filtered: usize,
}

/// jAER's background-activity (nearest-neighbour correlation) filter.
#[derive(Debug, Clone)]
pub struct BackgroundActivityFilter {
    width: usize,
    height: usize,
    shift: u32,
    dt_us: i64,
    let_first_event_through: bool,
    /// `width * height` cells, index `y * width + x` of the *shifted* coordinates.
    map: Vec<i64>,
}

impl BackgroundActivityFilter {
    /// A filter for a `width` x `height` sensor with correlation time `dt_us`, all cells unset.
    ///
    /// A `subsample_shift` above 15 has the effect of 15 or more: every coordinate becomes 0.
    ///
    /// # Panics
    /// When `width` or `height` is 0.
    pub fn new(
        width: u16,
        height: u16,
        dt_us: i64,
        subsample_shift: u8,
        let_first_event_through: bool,
    ) -> Self {
        assert!(
            width > 0 && height > 0,
            "sensor size {width}x{height} has a zero side"
        );
        let (width, height) = (usize::from(width), usize::from(height));
        Self {
            width,
            height,
            shift: u32::from(subsample_shift.min(16)),
            dt_us,
            let_first_event_through,
            map: vec![UNSET; width * height],
        }
    }

    /// Sensor width in pixels.
    pub fn width(&self) -> u16 {
        self.width as u16
    }

    /// Sensor height in pixels.
    pub fn height(&self) -> u16 {
        self.height as u16
    }

    /// Correlation time in µs.
    pub fn dt_us(&self) -> i64 {
        self.dt_us
    }

    /// Right shift of the coordinates in bits.
    pub fn subsample_shift(&self) -> u8 {
        self.shift as u8
    }

    /// Whether an event in a never-stamped cell passes.
    pub fn let_first_event_through(&self) -> bool {
        self.let_first_event_through
    }

    /// Forgets every timestamp: all cells unset, as after construction.
    pub fn reset(&mut self) {
        self.map.fill(UNSET);
    }

    /// The timestamp stored in the map cell of pixel `(x, y)` (the cell after the shift), or
    /// `None` when the cell is unset or the pixel is outside the sensor.
    pub fn stamp_at(&self, x: u16, y: u16) -> Option<i64> {
        let (x, y) = (usize::from(x), usize::from(y));
        if x >= self.width || y >= self.height {
            return None;
        }
        let v = self.map[((y >> self.shift) * self.width) + (x >> self.shift)];
        (v != UNSET).then_some(v)
    }

    /// Decides one event and updates the map: true when it passes.
    #[inline(always)]
    pub fn accept(&mut self, e: &DvsEvent) -> bool {
        let (x, y) = (usize::from(e.x), usize::from(e.y));
        if x >= self.width || y >= self.height {
            return false;
        }
        let (x, y) = (x >> self.shift, y >> self.shift);
        let w = self.width;
        let i = y * w + x;
        let t = e.t_us;
        let last = self.map[i];
        let set = last != UNSET;
        // `wrapping_sub` only matters for the unset sentinel, which `set` masks out.
        let pass =
            (set & (t.wrapping_sub(last) < self.dt_us)) | (!set & self.let_first_event_through);
        if x > 0 && x + 1 < w && y > 0 && y + 1 < self.height {
            // One bounds check per row of the 3x3 block instead of one per cell.
            let below: &mut [i64; 3] = (&mut self.map[i - w - 1..i - w + 2])
                .try_into()
                .expect("3 cells");
            *below = [t; 3];
            let row: &mut [i64; 3] = (&mut self.map[i - 1..i + 2]).try_into().expect("3 cells");
            row[0] = t;
            row[2] = t;
            let above: &mut [i64; 3] = (&mut self.map[i + w - 1..i + w + 2])
                .try_into()
                .expect("3 cells");
            *above = [t; 3];
        }
        pass
    }

    /// Appends the events of `events` that pass to `out`.
    pub fn filter_into(&mut self, events: &[DvsEvent], out: &mut Vec<DvsEvent>) -> FilterCounts {
        out.reserve(events.len());
        let before = out.len();
        for e in events {
            if self.accept(e) {
                out.push(*e);
            }
        }
        let passed = out.len() - before;
        FilterCounts {
            passed,
            filtered: events.len() - passed,
        }
    }

    /// Moves the events that pass to the front of `events`, in order; they are
    /// `events[..counts.passed]`, the rest is unspecified.
    pub fn filter_in_place(&mut self, events: &mut [DvsEvent]) -> FilterCounts {
        let mut kept = 0;
        for i in 0..events.len() {
            let e = events[i];
            if self.accept(&e) {
                events[kept] = e;
                kept += 1;
            }
        }
        FilterCounts {
            passed: kept,
            filtered: events.len() - kept,
        }
    }

    /// Counts the events that would pass and updates the map, without copying any.
    pub fn count(&mut self, events: &[DvsEvent]) -> FilterCounts {
        let passed = events.iter().filter(|e| self.accept(e)).count();
        FilterCounts {
            passed,
            filtered: events.len() - passed,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const DT: i64 = 1000;

    fn ev(t: i64, x: u16, y: u16) -> DvsEvent {
        DvsEvent::new(t, x, y, true)
    }

    fn strict(width: u16, height: u16) -> BackgroundActivityFilter {
        BackgroundActivityFilter::new(width, height, DT, 0, false)
    }

    #[test]
    fn an_isolated_event_is_filtered() {
        let mut f = strict(10, 10);
        assert!(!f.accept(&ev(0, 5, 5)));
        // Primed cell, but far away in time: still filtered.
        let mut f = strict(10, 10);
        assert!(!f.accept(&ev(0, 4, 5)));
        assert!(!f.accept(&ev(5 * DT, 5, 5)));
    }

    #[test]
    fn an_event_next_to_a_recent_one_passes_in_all_eight_directions() {
        for (dx, dy) in [
            (-1, -1),
            (0, -1),
            (1, -1),
            (-1, 0),
            (1, 0),
            (-1, 1),
            (0, 1),
            (1, 1),
        ] {
            let mut f = strict(10, 10);
            assert!(!f.accept(&ev(100, 5, 5)));
            let (x, y) = ((5 + dx) as u16, (5 + dy) as u16);
            assert!(f.accept(&ev(100 + DT - 1, x, y)), "({dx},{dy})");
        }
        // Two apart is not a neighbour.
        let mut f = strict(10, 10);
        f.accept(&ev(100, 5, 5));
        assert!(!f.accept(&ev(101, 7, 5)));
        assert!(!f.accept(&ev(102, 5, 3)));
    }

    #[test]
    fn the_own_cell_is_not_stamped() {
        let mut f = strict(10, 10);
        assert!(!f.accept(&ev(100, 5, 5)));
        assert_eq!(f.stamp_at(5, 5), None);
        assert!(
            !f.accept(&ev(101, 5, 5)),
            "a repeat of the same pixel has no support"
        );
        assert_eq!(f.stamp_at(4, 4), Some(101));
        assert_eq!(f.stamp_at(6, 6), Some(101));
        assert_eq!(f.stamp_at(7, 5), None);
    }

    #[test]
    fn border_events_do_not_stamp() {
        for (x, y) in [(0, 5), (9, 5), (5, 0), (5, 9), (0, 0), (9, 9)] {
            let mut f = strict(10, 10);
            f.accept(&ev(100, x, y));
            for yy in 0..10 {
                for xx in 0..10 {
                    assert_eq!(
                        f.stamp_at(xx, yy),
                        None,
                        "event ({x},{y}) stamped ({xx},{yy})"
                    );
                }
            }
        }
        // Just inside the border stamps the border cells.
        let mut f = strict(10, 10);
        f.accept(&ev(100, 1, 1));
        assert_eq!(f.stamp_at(0, 0), Some(100));
        assert!(f.accept(&ev(101, 0, 0)));
    }

    #[test]
    fn support_expires_after_dt() {
        let mut f = strict(10, 10);
        f.accept(&ev(0, 5, 5));
        assert!(!f.accept(&ev(DT, 6, 5)), "t - stamp == dt fails (strict <)");
        let mut f = strict(10, 10);
        f.accept(&ev(0, 5, 5));
        assert!(f.accept(&ev(DT - 1, 6, 5)));
    }

    #[test]
    fn earlier_timestamps_pass_as_in_jaer() {
        let mut f = strict(10, 10);
        f.accept(&ev(10_000, 5, 5));
        assert!(f.accept(&ev(0, 6, 5)));
    }

    #[test]
    fn let_first_event_through_passes_each_unstamped_cell_once() {
        let mut f = BackgroundActivityFilter::new(10, 10, DT, 0, true);
        assert!(f.accept(&ev(0, 5, 5)), "first event");
        assert!(f.accept(&ev(1, 1, 8)), "first event of another virgin cell");
        // (6,5) was stamped by (5,5) at 0; far later it no longer passes.
        assert!(!f.accept(&ev(10 * DT, 6, 5)));
        f.reset();
        assert!(f.accept(&ev(10 * DT + 1, 6, 5)), "after reset");
        assert!(!strict(10, 10).accept(&ev(0, 5, 5)));
    }

    #[test]
    fn reset_forgets_all_stamps() {
        let mut f = strict(10, 10);
        f.accept(&ev(0, 5, 5));
        f.reset();
        assert_eq!(f.stamp_at(4, 4), None);
        assert!(!f.accept(&ev(1, 4, 4)));
    }

    #[test]
    fn out_of_range_coordinates_are_rejected_without_panic() {
        let mut f = BackgroundActivityFilter::new(10, 8, DT, 0, true);
        for (x, y) in [(10, 0), (0, 8), (u16::MAX, u16::MAX), (10, 8)] {
            assert!(!f.accept(&ev(0, x, y)), "({x},{y})");
        }
        assert_eq!(f.stamp_at(10, 0), None);
        let events = [ev(0, 10, 0), ev(0, 3, 3), ev(0, 0, 9)];
        let mut out = Vec::new();
        assert_eq!(
            f.filter_into(&events, &mut out),
            FilterCounts {
                passed: 1,
                filtered: 2
            }
        );
        assert_eq!(out, [ev(0, 3, 3)]);
    }

    #[test]
    fn subsampling_shares_cells_and_uses_the_full_size_border() {
        let mut f = BackgroundActivityFilter::new(16, 16, DT, 1, false);
        // (6,6) -> cell (3,3), stamps cells (2..=4, 2..=4) but not (3,3).
        f.accept(&ev(0, 6, 6));
        assert_eq!(f.stamp_at(7, 7), None, "same cell (3,3)");
        assert!(f.accept(&ev(1, 9, 9)), "(9,9) -> cell (4,4), a neighbour");
        assert!(f.accept(&ev(2, 4, 5)), "(4,5) -> cell (2,2)");
        // Shifted x = 7 is the largest, but 7 < 15 so it still stamps, as jAER.
        let mut f = BackgroundActivityFilter::new(16, 16, DT, 1, false);
        f.accept(&ev(0, 15, 8));
        assert_eq!(f.stamp_at(12, 8), Some(0), "cell (6,4)");
        // The low border in shifted coordinates does not stamp.
        let mut f = BackgroundActivityFilter::new(16, 16, DT, 1, false);
        f.accept(&ev(0, 1, 8));
        assert_eq!(f.stamp_at(2, 8), None);
    }

    #[test]
    fn in_place_keeps_the_passing_events_in_order() {
        let mut f = strict(10, 10);
        let mut events = [
            ev(0, 5, 5),
            ev(1, 6, 5),
            ev(2, 9, 0),
            ev(3, 5, 6),
            ev(4, 12, 1),
        ];
        let counts = f.filter_in_place(&mut events);
        assert_eq!(
            counts,
            FilterCounts {
                passed: 2,
                filtered: 3
            }
        );
        assert_eq!(events[..2], [ev(1, 6, 5), ev(3, 5, 6)]);
    }

    /// Straight from the jAER code (2-D map, explicit loops), to compare with.
    #[allow(clippy::needless_range_loop)]
    fn reference(
        w: usize,
        h: usize,
        dt: i64,
        shift: u32,
        first: bool,
        events: &[DvsEvent],
    ) -> Vec<bool> {
        let mut map = vec![vec![UNSET; h]; w];
        let (sx, sy) = (w - 1, h - 1);
        let mut out = Vec::new();
        for e in events {
            let (x, y) = (usize::from(e.x), usize::from(e.y));
            if x >= w || y >= h {
                out.push(false);
                continue;
            }
            let (x, y) = (x >> shift, y >> shift);
            let last = map[x][y];
            let pass = if last == UNSET {
                first
            } else {
                e.t_us - last < dt
            };
            out.push(pass);
            if x > 0 && x < sx && y > 0 && y < sy {
                for xx in x - 1..=x + 1 {
                    for yy in y - 1..=y + 1 {
                        if (xx, yy) != (x, y) {
                            map[xx][yy] = e.t_us;
                        }
                    }
                }
            }
        }
        out
    }

    proptest! {
        #[test]
        fn matches_the_jaer_reference_and_conserves_events(
            raw in proptest::collection::vec((0i64..50, 0u16..14, 0u16..11), 0..300),
            shift in 0u8..3,
            first in any::<bool>(),
        ) {
            let mut t = 0;
            let events: Vec<DvsEvent> = raw
                .iter()
                .map(|&(dt, x, y)| {
                    t += dt;
                    ev(t, x, y)
                })
                .collect();
            let expected = reference(12, 9, 60, u32::from(shift), first, &events);
            let mut f = BackgroundActivityFilter::new(12, 9, 60, shift, first);
            let got: Vec<bool> = events.iter().map(|e| f.accept(e)).collect();
            prop_assert_eq!(&got, &expected);
            let mut f = BackgroundActivityFilter::new(12, 9, 60, shift, first);
            let mut out = Vec::new();
            let counts = f.filter_into(&events, &mut out);
            prop_assert_eq!(counts.passed + counts.filtered, events.len());
            prop_assert_eq!(counts.passed, expected.iter().filter(|p| **p).count());
            prop_assert_eq!(out.len(), counts.passed);
        }
    }
}
