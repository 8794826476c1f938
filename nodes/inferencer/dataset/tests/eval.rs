//! The metrics on hand-built cases, the model run, and the plots.

use predator_dataset::eval::{
    estimated_bearing_deg, focal_px, pearson, predicted_class, true_bearing_deg,
};
use predator_dataset::{
    evaluate, evaluate_dataset, DatasetMeta, DatasetWriter, EvalError, Evaluator, Sample, Split,
    ORIGIN_APS, ORIGIN_DVS,
};
use predator_inferencer::{Arch, Model};

use crate::common::{sample, TempDir};

fn one_hot(i: usize) -> [f32; 10] {
    let mut o = [0.0; 10];
    o[i] = 1.0;
    o
}

fn labelled(class: u8, origin: u8, x: f32) -> Sample {
    let mut s = sample(class, origin, 36, 1);
    s.target_x_px = x;
    s.target_width_px = if x.is_nan() { f32::NAN } else { 30.0 };
    s
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-9
}

#[test]
fn the_confusion_matrix_rows_are_true_classes_normalised_to_one() {
    let mut e = Evaluator::new(240);
    // C:M x4 (DVS): 3 right, 1 taken for C:XL.
    for p in [4, 4, 4, 5] {
        e.push(&labelled(4, ORIGIN_DVS, 120.0), &one_hot(p));
    }
    // N x2 (DVS): both right.
    for _ in 0..2 {
        e.push(&labelled(9, ORIGIN_DVS, f32::NAN), &one_hot(9));
    }
    // L:S x2 (APS): one taken for R:S, one right.
    e.push(&labelled(0, ORIGIN_APS, 10.0), &one_hot(6));
    e.push(&labelled(0, ORIGIN_APS, 10.0), &one_hot(0));
    let r = e.finish();
    assert_eq!((r.inputs, r.inputs_dvs, r.inputs_aps), (8, 6, 2));
    assert!(close(r.accuracy.unwrap(), 6.0 / 8.0));
    assert!(close(r.accuracy_dvs.unwrap(), 5.0 / 6.0));
    assert!(close(r.accuracy_aps.unwrap(), 0.5));
    let mut expected = [[0.0; 10]; 10];
    expected[4][4] = 0.75;
    expected[4][5] = 0.25;
    expected[9][9] = 1.0;
    expected[0][0] = 0.5;
    expected[0][6] = 0.5;
    assert_eq!(r.confusion, expected);
    assert_eq!(r.confusion_counts[4][4], 3);
    for (class, row) in r.confusion.iter().enumerate() {
        let sum: f64 = row.iter().sum();
        let present = [0, 4, 9].contains(&class);
        assert!(close(sum, if present { 1.0 } else { 0.0 }), "row {class}");
    }
}

#[test]
fn the_predicted_class_is_the_first_largest_output() {
    let mut o = [0.1f32; 10];
    assert_eq!(predicted_class(&o), 0);
    o[3] = 0.5;
    o[7] = 0.5;
    assert_eq!(predicted_class(&o), 3);
    o[0] = f32::NAN;
    assert_eq!(predicted_class(&o), 3);
}

#[test]
fn nothing_to_measure_gives_null_metrics_under_the_documented_keys() {
    let r = Evaluator::new(240).finish();
    let json = serde_json::to_value(&r).unwrap();
    for key in [
        "accuracy",
        "accuracy_dvs",
        "accuracy_aps",
        "bearing_mae_deg",
        "bearing_mae_pct_fov",
        "bearing_correlation",
    ] {
        assert!(json[key].is_null(), "{key}: {}", json[key]);
    }
    assert_eq!(json["inputs"], 0);
    let rows = json["confusion"].as_array().unwrap();
    assert_eq!(rows.len(), 10);
    assert!(rows.iter().all(|r| r.as_array().unwrap().len() == 10));
    assert!(json.get("bearings").is_none());
}

#[test]
fn the_true_bearing_follows_the_pinhole_of_the_81_degree_lens() {
    assert!((focal_px(240) - 120.0 / 40.5f64.to_radians().tan()).abs() < 1e-12);
    assert!((focal_px(240) - 140.5).abs() < 0.1);
    assert!(close(true_bearing_deg(120.0, 240), 0.0));
    assert!(close(true_bearing_deg(240.0, 240), 40.5));
    assert!(close(true_bearing_deg(0.0, 240), -40.5));
    // Half way to the right edge: atan(60 / 140.5) = 23.1 deg, less than half of 40.5 (the
    // pinhole is not linear in the angle).
    let half = true_bearing_deg(180.0, 240);
    assert!((half - (60.0 / focal_px(240)).atan().to_degrees()).abs() < 1e-12);
    assert!(half > 20.25 && half < 23.2, "{half}");
}

#[test]
fn the_estimated_bearing_is_the_extractors_reading_of_the_outputs() {
    assert!(close(estimated_bearing_deg(&one_hot(4), 3.0, 0.1), 0.0));
    assert!(close(estimated_bearing_deg(&one_hot(6), 3.0, 0.1), 40.5));
    assert!(close(estimated_bearing_deg(&one_hot(2), 3.0, 0.1), -40.5));
    assert!(close(estimated_bearing_deg(&one_hot(9), 3.0, 0.1), 0.0));
    // The extractor's hand-computed mixed case: 32.2043 deg to the right.
    let mut o = [0.0; 10];
    o[0] = 0.1;
    o[4] = 0.3;
    o[6] = 0.4;
    o[9] = 0.2;
    assert!((estimated_bearing_deg(&o, 3.0, 0.1) - 32.204_324).abs() < 1e-4);
}

#[test]
fn the_bearing_error_and_correlation_are_the_hand_computed_ones() {
    // True bearings -40.5, 0, 40.5; estimated -40.5, 40.5, 40.5.
    let mut e = Evaluator::new(240);
    e.push(&labelled(1, ORIGIN_DVS, 0.0), &one_hot(1));
    e.push(&labelled(4, ORIGIN_DVS, 120.0), &one_hot(7));
    e.push(&labelled(7, ORIGIN_APS, 240.0), &one_hot(7));
    // No target: not a bearing sample.
    e.push(&labelled(9, ORIGIN_DVS, f32::NAN), &one_hot(6));
    let r = e.finish();
    assert_eq!(r.bearing_inputs, 3);
    // MAE = (0 + 40.5 + 0) / 3 = 13.5 deg = 16.67 % of 81 deg.
    assert!(close(r.bearing_mae_deg.unwrap(), 13.5));
    assert!(close(r.bearing_mae_pct_fov.unwrap(), 100.0 / 6.0));
    // x = (-a, 0, a), y = (-a, a, a): r = 2a² / sqrt(2a² * 8a²/3) = sqrt(3)/2.
    assert!(close(r.bearing_correlation.unwrap(), 3f64.sqrt() / 2.0));
    let p = r.bearings[2];
    assert_eq!(p.origin, ORIGIN_APS);
    assert!(close(p.true_deg, 40.5) && close(p.estimated_deg, 40.5));
}

#[test]
fn a_perfect_reading_has_zero_error_and_correlation_one_and_a_flat_one_none() {
    let mut e = Evaluator::new(240);
    for (x, class) in [(0.0, 0), (120.0, 4), (240.0, 8)] {
        e.push(
            &labelled(class, ORIGIN_DVS, x),
            &one_hot(usize::from(class)),
        );
    }
    let r = e.finish();
    assert!(close(r.bearing_mae_deg.unwrap(), 0.0));
    assert!(close(r.bearing_correlation.unwrap(), 1.0));
    assert_eq!(r.accuracy, Some(1.0));

    let mut e = Evaluator::new(240);
    for x in [0.0, 120.0, 240.0] {
        e.push(&labelled(4, ORIGIN_DVS, x), &one_hot(4));
    }
    let r = e.finish();
    assert!(close(r.bearing_mae_deg.unwrap(), 27.0));
    assert_eq!(r.bearing_correlation, None, "estimates without spread");
    assert_eq!(pearson([(1.0, 2.0)].into_iter()), None);
    assert!(close(
        pearson([(1.0, 3.0), (2.0, 2.0), (3.0, 1.0)].into_iter()).unwrap(),
        -1.0
    ));
}

#[test]
fn evaluate_runs_the_model_on_every_sample() {
    let model = Model::random(&Arch::pred18(36), 11).unwrap();
    let samples: Vec<Sample> = (0..20u64)
        .map(|i| {
            let class = (i % 10) as u8;
            let mut s = sample(class, (i % 2) as u8, 36, i + 1);
            if class != 9 {
                s.target_x_px = (i * 12) as f32;
            }
            s
        })
        .collect();
    let r = evaluate(&model, samples.clone().into_iter(), 240).unwrap();
    let mut e = Evaluator::new(240);
    for s in &samples {
        let p = predator_inferencer::reference::forward(&model, &s.values).unwrap();
        let p: [f32; 10] = p.try_into().unwrap();
        e.push(s, &p);
    }
    let expected = e.finish();
    assert_eq!(r.confusion_counts, expected.confusion_counts);
    assert_eq!(r.inputs, 20);
    assert_eq!(r.bearing_inputs, 18);
    let (a, b) = (
        r.bearing_mae_deg.unwrap(),
        expected.bearing_mae_deg.unwrap(),
    );
    assert!((a - b).abs() < 1e-3, "{a} {b}");
}

#[test]
fn a_dataset_split_is_evaluated_and_a_side_the_model_does_not_take_is_an_error() {
    let dir = TempDir::new("eval-dataset");
    let model = Model::random(&Arch::pred18(36), 5).unwrap();
    for side in [36u16, 54] {
        let mut w = DatasetWriter::create(dir.path(), side).unwrap();
        for i in 0..6 {
            w.push(Split::Test, &sample(i as u8, 0, side, i + 1))
                .unwrap();
        }
        let mut meta = DatasetMeta::new(side, 240, 180);
        meta.recordings.push(Default::default());
        w.finish(meta).unwrap();
        let d = predator_dataset::Dataset::open(dir.path()).unwrap();
        let r = evaluate_dataset(&model, &d, Split::Test);
        if side == 36 {
            let r = r.unwrap();
            assert_eq!(r.inputs, 6);
            assert_eq!(r.bearing_inputs, 6);
        } else {
            match r.unwrap_err() {
                EvalError::Infer { index: 0, .. } => {}
                e => panic!("{e}"),
            }
        }
    }
}

fn read_png(path: &std::path::Path) -> (u32, u32, Vec<u8>) {
    let decoder = png::Decoder::new(std::fs::File::open(path).unwrap());
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf)
}

#[test]
fn the_plots_are_pngs_with_the_cells_and_points_where_they_belong() {
    let dir = TempDir::new("eval-plots");
    let mut e = Evaluator::new(240);
    for k in 0..=24 {
        let x = k as f32 * 10.0;
        let class = if x < 80.0 {
            1
        } else if x < 160.0 {
            4
        } else {
            7
        };
        let origin = if k % 2 == 0 { ORIGIN_DVS } else { ORIGIN_APS };
        e.push(&labelled(class, origin, x), &one_hot(usize::from(class)));
    }
    e.push(&labelled(9, ORIGIN_DVS, f32::NAN), &one_hot(4));
    let r = e.finish();
    let confusion = dir.join("confusion.png");
    let scatter = dir.join("bearing.png");
    r.write_confusion_png(&confusion).unwrap();
    r.write_bearing_scatter_png(&scatter).unwrap();

    let (w, h, rgb) = read_png(&confusion);
    assert_eq!((w, h), (110 + 560 + 20, 80 + 560 + 20));
    let pixel = |x: u32, y: u32| {
        let i = 3 * (y * w + x) as usize;
        [rgb[i], rgb[i + 1], rgb[i + 2]]
    };
    // Cell (true 4, predicted 4) is full: dark blue at its corner; (4, 5) is empty: white;
    // row 2 (absent): grey.
    let cell = |row: u32, col: u32| pixel(110 + col * 56 + 3, 80 + row * 56 + 3);
    assert_eq!(cell(4, 4), [8, 48, 107]);
    assert_eq!(cell(4, 5), [255, 255, 255]);
    assert_eq!(cell(2, 2), [235, 235, 235]);
    assert_eq!(cell(9, 4), [8, 48, 107]);

    let (w, h, rgb) = read_png(&scatter);
    assert_eq!((w, h), (80 + 480 + 30, 50 + 480 + 70));
    let coloured = rgb
        .chunks(3)
        .filter(|p| p == &[31, 119, 180] || p == &[255, 127, 14])
        .count();
    // The two legend squares (2 x 10 x 10) and 25 points of 3 x 3 pixels, apart.
    assert_eq!(coloured, 200 + 25 * 9);
    // The point at true 0, estimated 0 (x = 120, DVS) sits at the centre of the plot.
    let i = 3 * (290 * w + 320) as usize;
    assert_eq!(&rgb[i..i + 3], &[31, 119, 180]);
}

#[test]
fn a_plot_to_an_unwritable_place_is_an_error_naming_it() {
    let r = Evaluator::new(240).finish();
    let path = std::path::Path::new("/nonexistent-dir/confusion.png");
    let e = r.write_confusion_png(path).unwrap_err();
    assert!(
        e.to_string().contains("/nonexistent-dir/confusion.png"),
        "{e}"
    );
}
