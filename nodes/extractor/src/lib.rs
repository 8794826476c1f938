//! The position extractor stage: from the CNN's ten outputs to where the prey is.
//!
//! PRED18 reads the ten softmax outputs (L/C/R x S/M/XL, and N for "no prey") two ways: a
//! digital decision (the argmax, smoothed by a leaky state and checked by logical constraints)
//! and an analog vector whose angle gives the bearing and whose length the distance.
//!
//! Per CNN output, [`Extractor::push`]:
//! 1. rejects an output that is not ten probabilities ([`InputError`]);
//! 2. computes the analog vector, angle `0..=180` degrees and distance in metres ([`analog`]);
//! 3. takes the raw decision (the argmax) through jAER's leaky states ([`decision`]) and the
//!    logical constraints ([`constraints`]) to the final side and size;
//! 4. low-pass filters angle and distance on sensor time, unless N is the largest output
//!    ([`lowpass`]); the bearing in the field of view (`-40.5..=40.5` degrees) follows from the
//!    filtered angle;
//! 5. optionally quantises angle and distance, and optionally publishes only on change, with a
//!    keep-alive on host time.
//!
//! It is pure computation: no IPC; the stage's glue publishes what it returns.
//!
//! ```
//! use predator_extractor::{Extractor, ExtractorParams};
//! use predator_messages::{CnnOutput, POSITION_HAS_DISTANCE, SIDE_CENTER, SIZE_SMALL};
//!
//! let mut extractor = Extractor::new(&ExtractorParams::default())?;
//! let mut output = CnnOutput::default();
//! output.stamp.seq = 7;
//! output.probabilities[3] = 1.0; // certain: C:S
//!
//! let position = extractor.push(&output, 0)?.expect("published");
//! assert_eq!((position.side, position.size), (SIDE_CENTER, SIZE_SMALL));
//! assert_eq!(position.cnn_seq, 7);
//! assert_eq!(position.angle_deg, 90.0); // straight ahead
//! assert_eq!(position.bearing_deg, 0.0);
//! assert_eq!(position.flags, POSITION_HAS_DISTANCE);
//! assert!((position.distance_m - 3.333).abs() < 1e-3); // (1/3) / kappa = 0.1
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![warn(missing_docs)]

pub mod analog;
pub mod constraints;
pub mod decision;
pub mod extractor;
pub mod lowpass;
pub mod params;

pub use analog::{bearing_deg, Analog, HALF_FOV_DEG};
pub use constraints::{Constraints, Rules};
pub use decision::{argmax, Decision, LeakyFilter, Side, Size};
pub use extractor::{quantize_angle, quantize_distance, Extractor, InputError};
pub use lowpass::LowPass;
pub use params::ExtractorParams;
pub mod node;
