//! Reading a predator-dataset split into [`Images`].

use crate::data::Images;
use predator_dataset::{Dataset, DatasetError, Split};

/// Every input of `split` of `dataset`, streamed from its file (one input's values held at a
/// time besides the result).
pub fn load_split(dataset: &Dataset, split: Split) -> Result<Images, DatasetError> {
    let side = usize::from(dataset.meta().side);
    let mut images = Images::new(side);
    let reader = dataset.samples(split)?;
    let records = usize::try_from(reader.records()).unwrap_or(0);
    images.values.reserve(records * side * side);
    images.classes.reserve(records);
    images.origins.reserve(records);
    for sample in reader {
        let sample = sample?;
        images.push(&sample.values, sample.class, sample.origin);
    }
    Ok(images)
}
