//! Seeded initial weights, made here (not by burn's generator) so that the same seed gives the
//! same start on every machine and with every burn version.

use predator_inferencer::{Arch, Layer, Model, ModelError, SplitMix64};

/// He-uniform weights for `arch` from `seed`: every weight uniform in `±sqrt(6 / fan_in)` (the
/// variance `2 / fan_in` that keeps ReLU activations of order one, He et al. 2015), every bias
/// zero. The last layer, followed by the softmax and no ReLU, gets `±sqrt(3 / fan_in)`
/// (variance `1 / fan_in`), so the first logits are small and the first loss is near `ln 10`.
pub fn he_uniform(arch: &Arch, seed: u64) -> Result<Model, ModelError> {
    arch.validate()?;
    let mut rng = SplitMix64::new(seed);
    let mut layer = |fan_in: usize, weights: usize, biases: usize, gain: f32| {
        let limit = (gain * 3.0 / fan_in.max(1) as f32).sqrt();
        Layer {
            weight: (0..weights).map(|_| rng.symmetric() * limit).collect(),
            bias: vec![0.0; biases],
        }
    };
    let conv = arch
        .conv_shapes()
        .iter()
        .map(|s| {
            let fan_in = s.in_channels * s.kernel * s.kernel;
            layer(fan_in, s.out_channels * fan_in, s.out_channels, 2.0)
        })
        .collect();
    let shapes = arch.fc_shapes();
    let fc = shapes
        .iter()
        .enumerate()
        .map(|(n, s)| {
            let gain = if n + 1 == shapes.len() { 1.0 } else { 2.0 };
            layer(
                s.in_features,
                s.in_features * s.out_features,
                s.out_features,
                gain,
            )
        })
        .collect();
    Model::new(arch.clone(), conv, fc)
}
