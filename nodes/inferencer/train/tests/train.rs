//! The burn network against the reference forward pass, training on a synthetic set,
//! determinism, checkpoints and the dataset reader.

use burn::module::AutodiffModule;
use predator_inferencer::{reference, Arch, ConvSpec, FcSpec, Model, SplitMix64};
use predator_train::{
    evaluate, load_split, net::batch_tensor, net::rows, CheckpointPaths, Images, InferBackend, Net,
    Silent, TrainParams, Trainer,
};
use std::path::PathBuf;

/// A small member of the family (fast in debug builds): conv 4@5x5, conv 6@5x5, FC 16, FC 10.
fn small_arch() -> Arch {
    Arch {
        input_side: 36,
        conv: vec![
            ConvSpec {
                out_channels: 4,
                kernel: 5,
                padding: 2,
            },
            ConvSpec {
                out_channels: 6,
                kernel: 5,
                padding: 2,
            },
        ],
        fc: vec![FcSpec { out_features: 16 }, FcSpec { out_features: 10 }],
    }
}

/// `n` inputs of 36x36: a bright 6x6 blob in the left, centre or right third (classes 0, 1,
/// 2) at a random row, or none (class 9, half of the inputs), on faint noise.
fn blobs(n: usize, seed: u64) -> Images {
    let side = 36;
    let mut rng = SplitMix64::new(seed);
    let mut images = Images::new(side);
    for _ in 0..n {
        let pick = rng.next_u64() % 6;
        let class = if pick < 3 { pick as u8 } else { 9 };
        let mut values: Vec<f32> = (0..side * side).map(|_| 0.1 * rng.unit()).collect();
        if class < 3 {
            let x0 = usize::from(class) * 12 + 3 + (rng.next_u64() % 4) as usize;
            let y0 = (rng.next_u64() % 30) as usize;
            for y in y0..y0 + 6 {
                for x in x0..x0 + 6 {
                    values[y * side + x] = 0.8 + 0.2 * rng.unit();
                }
            }
        }
        images.push(&values, class, (rng.next_u64() % 2) as u8);
    }
    images
}

fn random_inputs(side: usize, n: usize, seed: u64) -> Vec<f32> {
    let mut rng = SplitMix64::new(seed);
    (0..n * side * side).map(|_| rng.unit()).collect()
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("predator-train-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

fn assert_agrees_with_reference(arch: &Arch, seed: u64) {
    let model = Model::random(arch, seed).expect("model");
    let side = arch.input_side;
    let inputs = random_inputs(side, 3, seed + 1);
    let net = Net::<InferBackend>::from_model(&model, &Default::default());
    let got = rows(net.probabilities(batch_tensor(inputs.clone(), side, &Default::default())));
    for (n, row) in got.iter().enumerate() {
        let input = &inputs[n * side * side..(n + 1) * side * side];
        let want = reference::forward(&model, input).expect("reference");
        assert_eq!(row.len(), want.len());
        for (g, w) in row.iter().zip(&want) {
            assert!((g - w).abs() < 1e-4, "input {n}: burn {g}, reference {w}");
        }
    }
}

#[test]
fn burns_forward_pass_agrees_with_the_reference_for_pred18_at_36() {
    assert_agrees_with_reference(&Arch::pred18(36), 11);
}

#[test]
fn burns_forward_pass_agrees_with_the_reference_at_54_where_a_pool_rounds_up() {
    // The second conv map is 27x27: Caffe's ceil rounding pools it to 14x14.
    assert_agrees_with_reference(&Arch::pred18(54), 12);
}

#[test]
fn burns_forward_pass_agrees_with_the_reference_for_other_depths_and_kernels() {
    let arch = Arch {
        input_side: 72,
        conv: vec![
            ConvSpec {
                out_channels: 3,
                kernel: 3,
                padding: 1,
            },
            ConvSpec {
                out_channels: 5,
                kernel: 5,
                padding: 0,
            },
            ConvSpec {
                out_channels: 4,
                kernel: 3,
                padding: 2,
            },
        ],
        fc: vec![
            FcSpec { out_features: 12 },
            FcSpec { out_features: 8 },
            FcSpec { out_features: 10 },
        ],
    };
    arch.validate().expect("valid");
    assert_agrees_with_reference(&arch, 13);
}

#[test]
fn weights_go_to_burn_and_back_unchanged() {
    let model = Model::random(&Arch::pred18(36), 5).expect("model");
    let net = Net::<InferBackend>::from_model(&model, &Default::default());
    assert_eq!(net.to_model(model.arch()).expect("back"), model);
}

#[test]
fn a_short_training_run_on_blobs_makes_the_loss_fall_and_the_accuracy_rise() {
    let train = blobs(384, 1);
    let test = blobs(96, 2);
    let params = TrainParams {
        epochs: 4,
        batch: 16,
        lr: 0.003,
        seed: 3,
        ..TrainParams::default()
    };
    let mut trainer = Trainer::new(&small_arch(), params).expect("trainer");
    let before = trainer.evaluate(&test);
    trainer
        .run(&train, Some(&test), None, &mut Silent)
        .expect("run");
    let history = trainer.history();
    assert_eq!(history.len(), 4);
    let first = history[0];
    let last = history[3];
    assert!(
        last.train_loss < 0.5 * first.train_loss,
        "loss {} -> {}",
        first.train_loss,
        last.train_loss
    );
    let after = last.test_accuracy.expect("test split");
    assert!(
        after > 0.9 && after > before.accuracy + 0.3,
        "test accuracy {} -> {after}",
        before.accuracy
    );
    assert!(last.train_accuracy > first.train_accuracy);
}

#[test]
fn the_same_seed_gives_the_same_weights_and_another_seed_others() {
    let data = blobs(64, 4);
    let train = |seed| {
        let params = TrainParams {
            epochs: 2,
            batch: 8,
            seed,
            ..TrainParams::default()
        };
        let mut trainer = Trainer::new(&small_arch(), params).expect("trainer");
        trainer.run(&data, None, None, &mut Silent).expect("run");
        trainer.model().expect("model")
    };
    let a = train(9);
    assert_eq!(a, train(9));
    assert_ne!(a, train(10));
}

#[test]
fn a_saved_net_loads_as_a_model_with_the_same_outputs() {
    let dir = temp_dir("save");
    let out = dir.join("w.safetensors");
    let data = blobs(48, 5);
    let params = TrainParams {
        epochs: 1,
        batch: 16,
        ..TrainParams::default()
    };
    let mut trainer = Trainer::new(&small_arch(), params).expect("trainer");
    trainer
        .run(&data, None, Some(&out), &mut Silent)
        .expect("run");
    let loaded = Model::load(&out).expect("Model::load accepts the trained weights");
    assert_eq!(loaded, trainer.model().expect("model"));
    let checkpoint = Model::load(CheckpointPaths::for_epoch(&out, 1).weights).expect("ckpt");
    assert_eq!(checkpoint, loaded);
    // The loaded model's reference forward pass makes the same probabilities as burn.
    let net = Net::<InferBackend>::from_model(&loaded, &Default::default());
    let got = rows(net.probabilities(batch_tensor(
        data.input(0).to_vec(),
        36,
        &Default::default(),
    )));
    let want = reference::forward(&loaded, data.input(0)).expect("reference");
    for (g, w) in got[0].iter().zip(&want) {
        assert!((g - w).abs() < 1e-4);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_resumed_run_ends_with_the_weights_of_an_uninterrupted_one() {
    let dir = temp_dir("resume");
    let data = blobs(64, 6);
    let params = TrainParams {
        epochs: 2,
        batch: 16,
        seed: 8,
        ..TrainParams::default()
    };
    let mut whole = Trainer::new(&small_arch(), params.clone()).expect("trainer");
    whole.run(&data, None, None, &mut Silent).expect("run");

    let out = dir.join("w.safetensors");
    let mut first = Trainer::new(&small_arch(), params).expect("trainer");
    first
        .run_epoch(&data, None, &mut Silent)
        .expect("one epoch");
    let ckpt = first.save_checkpoint(&out).expect("checkpoint");
    let mut resumed = Trainer::resume(&ckpt, None).expect("resume");
    assert_eq!(resumed.epochs_done(), 1);
    resumed.run(&data, None, None, &mut Silent).expect("run");
    assert_eq!(resumed.epochs_done(), 2);
    assert_eq!(resumed.history().len(), 2);
    assert_eq!(
        resumed.model().expect("model"),
        whole.model().expect("model")
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_dataset_split_reads_into_images_in_file_order() {
    use predator_dataset::{DatasetMeta, DatasetWriter, Sample, Split};
    let dir = temp_dir("dataset");
    let blobs = blobs(10, 7);
    let mut writer = DatasetWriter::create(&dir, 36).expect("writer");
    for i in 0..blobs.len() {
        let split = if i < 7 { Split::Train } else { Split::Test };
        let sample = Sample {
            class: blobs.classes[i],
            origin: blobs.origins[i],
            augmented: 0,
            recording: 0,
            t_us: i as i64,
            target_x_px: f32::NAN,
            target_width_px: f32::NAN,
            values: blobs.input(i).to_vec(),
        };
        writer.push(split, &sample).expect("push");
    }
    let mut meta = DatasetMeta::new(36, 240, 180);
    meta.recordings.push(predator_dataset::RecordingInfo {
        path: "synthetic".to_owned(),
        inputs: 10,
        train: 7,
        test: 3,
    });
    writer.finish(meta).expect("finish");
    let dataset = predator_dataset::Dataset::open(&dir).expect("open");
    let train = load_split(&dataset, Split::Train).expect("train");
    let test = load_split(&dataset, Split::Test).expect("test");
    assert_eq!((train.len(), test.len()), (7, 3));
    assert_eq!(train.input(6), blobs.input(6));
    assert_eq!(test.input(0), blobs.input(7));
    assert_eq!(test.classes, blobs.classes[7..].to_vec());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_evaluation_counts_a_confusion_matrix_over_every_input() {
    let data = blobs(20, 8);
    let model = Model::random(&small_arch(), 1).expect("model");
    let net = Net::<predator_train::TrainBackend>::from_model(&model, &Default::default());
    let e = evaluate(&net.valid(), 10, &data);
    assert_eq!(e.inputs, 20);
    assert_eq!(e.confusion.iter().flatten().sum::<u64>(), 20);
    assert!((0.0..=1.0).contains(&e.accuracy));
}
