//! The accumulator stage of predator: DVS events into CNN inputs, as PRED18 made them in jAER.
//!
//! The pipeline of one DVS frame:
//! 1. [`BackgroundActivityFilter`] (jAER `BackgroundActivityFilter`, March 2017) removes events
//!    without a recent neighbour ([`filter`]).
//! 2. [`DvsHistogram`] (jAER `DvsSubsamplerToFrame`) bins the rest into a `side` x `side` signed
//!    histogram, +1 ON, -1 OFF, clipped to `±color_scale` ([`histogram`]).
//! 3. A frame is complete after `events_per_frame + 1` events ([`FrameMode::Events`], the paper:
//!    5001) or at the end of a time window ([`FrameMode::Time`]), and is normalised to `0..=1`
//!    with one of the two jAER normalisations ([`Normalization`]).
//!
//! APS frames are subsampled by nearest pixel and min-max normalised ([`aps`]), which also holds
//! the training augmentations (exposure shift, horizontal mirror with its label swap).
//!
//! [`Accumulator`] combines them; it is pure computation (no IPC). Every image is upright: row 0
//! is the top of the scene, while sensor coordinates have y = 0 at the bottom, as jAER.
//!
//! ```
//! use predator_accumulator::{Accumulator, AccumulatorParams};
//! use predator_messages::{CnnInput, DvsEvent, CNN_MAX_SIDE, INPUT_ORIGIN_DVS};
//!
//! let params = AccumulatorParams {
//!     events_per_frame: 3,
//!     filter_enabled: false,
//!     ..Default::default()
//! };
//! let mut acc = Accumulator::new(&params, 240, 180)?;
//! let events: Vec<DvsEvent> = (0..4).map(|i| DvsEvent::new(i, 120, 90, true)).collect();
//!
//! let mut input = Box::new(CnnInput {
//!     stamp: Default::default(),
//!     first_t_us: 0,
//!     last_t_us: 0,
//!     event_count: 0,
//!     filtered_events: 0,
//!     side: 0,
//!     origin: 0,
//!     reserved: [0; 5],
//!     values: [0.0; CNN_MAX_SIDE * CNN_MAX_SIDE],
//! });
//! let mut frames = 0;
//! acc.push_events(&events, |frame| {
//!     frames += 1;
//!     frame.write_to(&mut input);
//! });
//! assert_eq!(frames, 1); // the 4th event exceeds N = 3
//! assert_eq!((input.event_count, input.side, input.origin), (4, 36, INPUT_ORIGIN_DVS));
//! // (120, 90) is bin (18, 18), upright row 36 - 1 - 18 = 17; the one busy bin is white.
//! let image = input.image().unwrap();
//! assert_eq!(image[17 * 36 + 18], 1.0);
//! assert_eq!(image[0], 127.0 / 255.0); // no events: grey
//! # Ok::<(), predator_accumulator::SetupError>(())
//! ```
#![warn(missing_docs)]

pub mod accumulator;
pub mod aps;
pub mod filter;
pub mod histogram;
pub mod params;

pub use accumulator::{Accumulator, DvsFrame, SetupError};
pub use aps::{exposure_shift, mirror_horizontal, mirror_label, ApsError};
pub use filter::{BackgroundActivityFilter, FilterCounts};
pub use histogram::DvsHistogram;
pub use params::{AccumulatorParams, FrameMode, Normalization};
pub mod node;
