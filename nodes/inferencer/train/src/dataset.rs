//! Reading a predator-dataset split into [`Images`].

use crate::data::Images;
use predator_dataset::eval::true_bearing_deg;
use predator_dataset::{Dataset, DatasetError, Split};

/// Every input of `split` of `dataset` with its target's true bearing (the pinhole bearing of
/// its labelled centre column, [`true_bearing_deg`]), streamed from its file (one input's values held at a
/// time besides the result).
pub fn load_split(dataset: &Dataset, split: Split) -> Result<Images, DatasetError> {
    let side = usize::from(dataset.meta().side);
    let mut images = Images::new(side);
    let reader = dataset.samples(split)?;
    let records = usize::try_from(reader.records()).unwrap_or(0);
    images.values.reserve(records * side * side);
    images.classes.reserve(records);
    images.origins.reserve(records);
    images.bearings_deg.reserve(records);
    let width = dataset.meta().sensor_width;
    for sample in reader {
        let sample = sample?;
        let bearing = if sample.has_target() {
            true_bearing_deg(f64::from(sample.target_x_px), width) as f32
        } else {
            f32::NAN
        };
        images.push_with_bearing(&sample.values, sample.class, sample.origin, bearing);
    }
    Ok(images)
}
