//! Building datasets from small recordings written here.

use predator_accumulator::{Accumulator, AccumulatorParams};
use predator_dataset::build::{collect_samples, is_train, BuildError, Sizes};
use predator_dataset::{
    build_dataset, BuildOptions, Dataset, DatasetMeta, Progress, Sample, Split, AUGMENTED_EXPOSURE,
    AUGMENTED_MIRROR, ORIGIN_APS, ORIGIN_DVS,
};
use predator_messages::{CnnInput, DvsEvent};
use predator_oracle::truth::{class_of, SizeThresholds};
use predator_sensor::aedat2::{Aedat2Writer, Chip};
use predator_sensor::labels::{Label, Labels};

use crate::common::{same, write_aedat31, write_recording, Script, TempDir, Written};

fn build(recs: &[&Written], out: &std::path::Path, opts: &BuildOptions) -> DatasetMeta {
    let paths: Vec<_> = recs.iter().map(|r| r.path.clone()).collect();
    build_dataset(&paths, out, opts, &mut |_| {}).unwrap()
}

fn originals(samples: &[Sample]) -> Vec<&Sample> {
    samples.iter().filter(|s| s.augmented == 0).collect()
}

/// The CNN inputs of `w` made directly by the accumulator from the events and frames the
/// recording was written from: (origin, last_t_us, values).
fn accumulator_inputs(w: &Written, params: &AccumulatorParams) -> Vec<(u8, i64, Vec<f32>)> {
    let mut acc = Accumulator::new(params, 240, 180).unwrap();
    let mut out = Vec::new();
    acc.push_events(&w.events, |f| {
        out.push((ORIGIN_DVS, f.last_t_us(), f.values().to_vec()))
    });
    let mut input = Box::<CnnInput>::default();
    for f in &w.frames {
        acc.push_aps(f, &mut input).unwrap();
        out.push((ORIGIN_APS, input.last_t_us, input.image().unwrap().to_vec()));
    }
    out
}

fn thresholds_of(labels: &[Label]) -> SizeThresholds {
    SizeThresholds::from_widths(
        labels
            .iter()
            .filter_map(|l| l.target.map(|t| f64::from(t.width))),
    )
    .unwrap()
}

#[test]
fn every_labelled_input_is_the_accumulators_own_with_the_label_valid_at_its_time() {
    let dir = TempDir::new("build-labels");
    let w = write_recording(dir.path(), "rec", &Script::default());
    let out = dir.join("ds");
    let meta = build(&[&w], &out, &BuildOptions::default());
    let d = Dataset::open(&out).unwrap();
    let mut all = d.load(Split::Train).unwrap();
    all.extend(d.load(Split::Test).unwrap());
    let mut got: Vec<&Sample> = originals(&all);
    got.sort_by_key(|s| (s.origin, s.t_us));

    // Widths 20/30/40 in thirds: mean 30, sd about 8.2, so all three size classes occur.
    let sizes = thresholds_of(&w.labels);
    assert!((meta.small_below_px - sizes.small_below).abs() < 1e-9);
    assert!((meta.xl_above_px - sizes.xl_above).abs() < 1e-9);
    assert!(sizes.small_below > 20.0 && sizes.xl_above < 40.0);

    let labels = Labels::new(w.labels.clone(), 50_000);
    let mut expected: Vec<(u8, i64, Vec<f32>, Label)> = accumulator_inputs(&w, &meta_params(&meta))
        .into_iter()
        .filter_map(|(o, t, v)| labels.at(t).map(|l| (o, t, v, *l)))
        .collect();
    expected.sort_by_key(|e| (e.0, e.1));
    assert_eq!(got.len(), expected.len());
    assert!(expected.len() > 40, "{} inputs", expected.len());
    for (s, (origin, t, values, label)) in got.iter().zip(&expected) {
        assert_eq!((s.origin, s.t_us), (*origin, *t));
        assert_eq!(&s.values, values, "input at {t} µs");
        let target = label.target.map(|t| (f64::from(t.x), f64::from(t.width)));
        assert_eq!(usize::from(s.class), class_of(target, 240, sizes));
        match label.target {
            Some(t) => {
                assert_eq!(s.target_x_px, t.x as f32);
                assert_eq!(s.target_width_px, t.width as f32);
            }
            None => assert!(s.target_x_px.is_nan() && s.target_width_px.is_nan()),
        }
    }
    // The unlabelled span left its inputs out; N, S, M and XL all occur.
    assert!(got.iter().all(|s| !(750_000..800_000).contains(&s.t_us)));
    let classes: Vec<u8> = got.iter().map(|s| s.class).collect();
    assert!(classes.contains(&9));
    for size in 0..3u8 {
        assert!(
            classes.iter().any(|c| *c < 9 && c % 3 == size),
            "size {size}"
        );
    }
    assert!(got.iter().any(|s| s.origin == ORIGIN_APS));
    assert_eq!(meta.recordings[0].inputs, got.len() as u64);
    assert_eq!(meta.recordings[0].path, w.path.display().to_string());
    assert_eq!((meta.sensor_width, meta.sensor_height), (240, 180));
}

fn meta_params(meta: &DatasetMeta) -> AccumulatorParams {
    serde_json::from_value(meta.accumulator.clone()).unwrap()
}

#[test]
fn the_first_80_percent_of_each_recording_is_train_and_the_rest_test() {
    let dir = TempDir::new("build-split");
    let a = write_recording(dir.path(), "a", &Script::default());
    let b = write_recording(
        dir.path(),
        "b",
        &Script {
            seed: 9,
            seconds: 0.6,
            ..Script::default()
        },
    );
    let out = dir.join("ds");
    let meta = build(&[&a, &b], &out, &BuildOptions::default());
    let d = Dataset::open(&out).unwrap();
    let (train, test) = (d.load(Split::Train).unwrap(), d.load(Split::Test).unwrap());
    for (index, w) in [&a, &b].into_iter().enumerate() {
        let times = w
            .events
            .iter()
            .map(|e| e.t_us)
            .chain(w.frames.iter().map(|f| f.exposure_end_t_us));
        let (first, last) = (times.clone().min().unwrap(), times.max().unwrap());
        let split = first as f64 + 0.8 * (last - first) as f64;
        let mine = |s: &&Sample| s.recording == index as u32;
        assert!(train.iter().filter(mine).all(|s| (s.t_us as f64) < split));
        assert!(test.iter().filter(mine).all(|s| (s.t_us as f64) >= split));
        assert!(train.iter().filter(mine).count() > 0);
        assert!(test.iter().filter(mine).count() > 0);
        assert!(test.iter().filter(mine).all(|s| s.augmented == 0));
        let info = &meta.recordings[index];
        assert_eq!(info.train, train.iter().filter(mine).count() as u64);
        assert_eq!(info.test, test.iter().filter(mine).count() as u64);
        assert!(is_train(first, first, last, 0.8) && !is_train(last, first, last, 0.8));
    }
    // One size scale over both recordings' labels.
    let mut labels = a.labels.clone();
    labels.extend(b.labels.iter().copied());
    let sizes = thresholds_of(&labels);
    assert!((meta.small_below_px - sizes.small_below).abs() < 1e-9);
    // The metadata's counts are the files'.
    assert_eq!(meta.train.total, train.len() as u64);
    assert_eq!(meta.test.total, test.len() as u64);
    // dataset.json holds what build_dataset returned (floats to the last digit or so).
    let mut read = d.meta().clone();
    assert!((read.small_below_px - meta.small_below_px).abs() < 1e-12);
    assert!((read.xl_above_px - meta.xl_above_px).abs() < 1e-12);
    (read.small_below_px, read.xl_above_px) = (meta.small_below_px, meta.xl_above_px);
    assert_eq!(read, meta);
}

#[test]
fn the_train_split_holds_each_original_mirrored_and_each_aps_one_exposure_shifted() {
    let dir = TempDir::new("build-augment");
    let w = write_recording(dir.path(), "rec", &Script::default());
    let out = dir.join("ds");
    let opts = BuildOptions::default();
    let meta = build(&[&w], &out, &opts);
    let train = Dataset::open(&out).unwrap().load(Split::Train).unwrap();
    let orig = originals(&train);
    let aps = orig.iter().filter(|s| s.origin == ORIGIN_APS).count();
    assert!(aps > 0);
    // original + mirror, and for APS 2 shifts x (shifted, shifted + mirrored).
    assert_eq!(train.len(), 2 * orig.len() + 4 * aps);
    assert_eq!(meta.augmentation.exposure_shifts, vec![-0.1, 0.1]);
    assert!(meta.augmentation.mirror);
    let side = 36;
    for o in &orig {
        let copies: Vec<&Sample> = train
            .iter()
            .filter(|s| s.t_us == o.t_us && s.origin == o.origin && s.augmented != 0)
            .collect();
        let mirror = copies
            .iter()
            .find(|s| s.augmented == AUGMENTED_MIRROR)
            .unwrap();
        for (row_m, row_o) in mirror.values.chunks(side).zip(o.values.chunks(side)) {
            let reversed: Vec<f32> = row_o.iter().rev().copied().collect();
            assert_eq!(row_m, &reversed[..]);
        }
        let expected_class = match o.class {
            c @ 0..=2 => c + 6,
            c @ 6..=8 => c - 6,
            c => c,
        };
        assert_eq!(mirror.class, expected_class);
        if o.has_target() {
            assert_eq!(mirror.target_x_px, 239.0 - o.target_x_px);
            assert_eq!(mirror.target_width_px, o.target_width_px);
        } else {
            assert!(mirror.target_x_px.is_nan());
        }
        let shifted: Vec<&&Sample> = copies
            .iter()
            .filter(|s| s.augmented == AUGMENTED_EXPOSURE)
            .collect();
        if o.origin == ORIGIN_APS {
            assert_eq!(shifted.len(), 2);
            for (s, shift) in shifted.iter().zip([-0.1f32, 0.1]) {
                assert_eq!(s.class, o.class);
                for (a, b) in s.values.iter().zip(&o.values) {
                    assert_eq!(*a, (b + shift).clamp(0.0, 1.0));
                }
            }
            let both = copies
                .iter()
                .filter(|s| s.augmented == AUGMENTED_MIRROR | AUGMENTED_EXPOSURE)
                .count();
            assert_eq!(both, 2);
        } else {
            assert!(shifted.is_empty());
        }
    }
}

#[test]
fn augmentation_can_be_switched_off() {
    let dir = TempDir::new("build-noaug");
    let w = write_recording(dir.path(), "rec", &Script::default());
    let out = dir.join("ds");
    let opts = BuildOptions {
        mirror: false,
        exposure_shifts: vec![],
        ..BuildOptions::default()
    };
    build(&[&w], &out, &opts);
    let train = Dataset::open(&out).unwrap().load(Split::Train).unwrap();
    assert!(!train.is_empty());
    assert!(train.iter().all(|s| s.augmented == 0));
}

#[test]
fn train_fraction_zero_puts_a_held_out_recording_wholly_in_test() {
    let dir = TempDir::new("build-heldout");
    let w = write_recording(dir.path(), "rec", &Script::default());
    let out = dir.join("ds");
    let opts = BuildOptions {
        train_fraction: 0.0,
        ..BuildOptions::default()
    };
    let meta = build(&[&w], &out, &opts);
    assert_eq!(meta.train.total, 0);
    assert_eq!(meta.test.total, meta.recordings[0].inputs);
}

#[test]
fn the_accumulator_parameters_are_the_options_and_are_stored() {
    let dir = TempDir::new("build-params");
    let w = write_recording(dir.path(), "rec", &Script::default());
    let out = dir.join("ds");
    let mut opts = BuildOptions {
        mirror: false,
        exposure_shifts: vec![],
        ..BuildOptions::default()
    };
    opts.accumulator.side = 54;
    opts.accumulator.events_per_frame = 2000;
    opts.accumulator.aps_enabled = false;
    let meta = build(&[&w], &out, &opts);
    assert_eq!(meta.side, 54);
    assert_eq!(meta_params(&meta), opts.accumulator);
    let test = Dataset::open(&out).unwrap().load(Split::Test).unwrap();
    assert!(test.iter().all(|s| s.values.len() == 54 * 54));
    assert!(test.iter().all(|s| s.origin == ORIGIN_DVS));
    // About 300k events / 2001 per frame, most of them labelled.
    assert!(meta.recordings[0].inputs > 100, "{:?}", meta.recordings[0]);
}

#[test]
fn a_recording_without_labels_is_an_error_naming_it() {
    let dir = TempDir::new("build-nolabels");
    let w = write_recording(dir.path(), "rec", &Script::default());
    std::fs::remove_file(&w.labels_path).unwrap();
    let e = build_dataset(
        std::slice::from_ref(&w.path),
        &dir.join("ds"),
        &BuildOptions::default(),
        &mut |_| {},
    )
    .unwrap_err();
    match &e {
        BuildError::NoLabels { recording } => assert_eq!(recording, &w.path),
        e => panic!("{e}"),
    }
    assert!(e.to_string().contains("rec.aedat"), "{e}");
}

#[test]
fn a_bad_labels_file_or_recording_is_an_error_naming_the_file() {
    let dir = TempDir::new("build-badfiles");
    let w = write_recording(dir.path(), "rec", &Script::default());
    std::fs::write(&w.labels_path, "#!TargetLocations-2.0\n1 2 3\n").unwrap();
    let e = build_dataset(
        std::slice::from_ref(&w.path),
        &dir.join("ds"),
        &BuildOptions::default(),
        &mut |_| {},
    )
    .unwrap_err();
    assert!(
        matches!(&e, BuildError::Labels { file, .. } if file == &w.labels_path),
        "{e}"
    );
    let fake = dir.join("fake.aedat");
    std::fs::write(&fake, "not a recording").unwrap();
    std::fs::write(dir.join("fake-targets.txt"), "1 0 10 10 0 20 20\n").unwrap();
    let e = build_dataset(
        &[fake],
        &dir.join("ds"),
        &BuildOptions::default(),
        &mut |_| {},
    )
    .unwrap_err();
    assert!(matches!(e, BuildError::Recording(_)), "{e}");
    assert!(e.to_string().contains("fake.aedat"), "{e}");
}

#[test]
fn fixed_size_thresholds_make_the_classes_and_are_stored() {
    let dir = TempDir::new("build-fixed-sizes");
    let w = write_recording(dir.path(), "rec", &Script::default());
    // Widths 20/30/40: below 25 is S, above 35 XL, whatever their mean and spread.
    let opts = BuildOptions {
        size_thresholds_px: Some([25.0, 35.0]),
        ..BuildOptions::default()
    };
    let out = dir.join("ds");
    let meta = build(&[&w], &out, &opts);
    assert_eq!((meta.small_below_px, meta.xl_above_px), (25.0, 35.0));
    let sizes = SizeThresholds {
        small_below: 25.0,
        xl_above: 35.0,
    };
    assert_ne!(sizes, thresholds_of(&w.labels));
    let d = Dataset::open(&out).unwrap();
    let test = d.load(Split::Test).unwrap();
    assert!(!test.is_empty());
    for s in &test {
        let target = (!s.target_x_px.is_nan())
            .then(|| (f64::from(s.target_x_px), f64::from(s.target_width_px)));
        assert_eq!(usize::from(s.class), class_of(target, 240, sizes));
    }
    // With a target 30 px wide all M, 20 px all S and 40 all XL.
    for (width, size) in [(20.0f32, 0u8), (30.0, 1), (40.0, 2)] {
        assert!(
            test.iter()
                .filter(|s| s.target_width_px == width)
                .all(|s| s.class % 3 == size),
            "{width}"
        );
    }
}

/// Writes `<stem>-distances.txt` beside `w`: for each label, `distance(label)` (NaN without a
/// target).
fn write_distances_of(w: &Written, distance: impl Fn(&Label) -> f32) -> std::path::PathBuf {
    let rows: Vec<(i64, f32)> = w
        .labels
        .iter()
        .map(|l| {
            (
                l.t_us,
                if l.target.is_some() {
                    distance(l)
                } else {
                    f32::NAN
                },
            )
        })
        .collect();
    let path = predator_sensor::distances::path_beside(&w.path);
    let file = std::fs::File::create(&path).unwrap();
    predator_sensor::distances::write_distances(file, &rows).unwrap();
    path
}

#[test]
fn sizes_by_distance_come_from_the_distances_file_whatever_the_width() {
    let dir = TempDir::new("build-distance-sizes");
    let w = write_recording(dir.path(), "rec", &Script::default());
    // The distance follows the label's time, not its width: 0.5 m (XL), 1.5 m (M), 3 m (S) in
    // turn, so every width meets every size.
    let metres = |l: &Label| [0.5f32, 1.5, 3.0][(l.t_us / 10_000 % 3) as usize];
    write_distances_of(&w, metres);
    let opts = BuildOptions {
        size_distances_m: Some([0.9, 2.4]),
        train_fraction: 0.0,
        ..BuildOptions::default()
    };
    let out = dir.join("ds");
    let meta = build(&[&w], &out, &opts);
    assert_eq!(meta.size_distances_m, Some([0.9, 2.4]));
    assert_eq!((meta.small_below_px, meta.xl_above_px), (0.0, 0.0));
    // dataset.json keeps it.
    let reopened = Dataset::open(&out).unwrap();
    assert_eq!(reopened.meta().size_distances_m, Some([0.9, 2.4]));
    let test = reopened.load(Split::Test).unwrap();
    let labels = Labels::new(w.labels.clone(), 50_000);
    let zero = SizeThresholds {
        small_below: 0.0,
        xl_above: 0.0,
    };
    let mut sizes_seen = [0usize; 3];
    for s in &test {
        let label = labels.at(s.t_us).unwrap();
        let side_only = class_of(
            label.target.map(|t| (f64::from(t.x), f64::from(t.width))),
            240,
            zero,
        );
        let expected = match label.target {
            None => side_only,
            Some(_) => {
                let size = [2, 1, 0][(label.t_us / 10_000 % 3) as usize];
                sizes_seen[size] += 1;
                side_only / 3 * 3 + size
            }
        };
        assert_eq!(usize::from(s.class), expected, "input at {} µs", s.t_us);
    }
    assert!(sizes_seen.iter().all(|&n| n > 3), "{sizes_seen:?}");
    // Evaluation on the recording with the dataset's sizes labels it the same way.
    let c = collect_samples(
        std::slice::from_ref(&w.path),
        &opts.accumulator,
        Some(Sizes::Distances {
            xl_within_m: 0.9,
            small_beyond_m: 2.4,
        }),
        &mut |_| {},
    )
    .unwrap();
    assert_eq!(c.samples.len(), test.len());
    assert!(c.samples.iter().zip(&test).all(|(a, b)| same(a, b)));
}

#[test]
fn sizes_by_distance_refuse_a_missing_or_incomplete_distances_file_naming_it() {
    let dir = TempDir::new("build-distance-missing");
    let w = write_recording(dir.path(), "rec", &Script::default());
    let opts = BuildOptions {
        size_distances_m: Some([0.9, 2.4]),
        ..BuildOptions::default()
    };
    let paths = [w.path.clone()];
    let e = build_dataset(&paths, &dir.join("ds"), &opts, &mut |_| {}).unwrap_err();
    assert!(matches!(e, BuildError::DistancesIo { .. }), "{e}");
    assert!(e.to_string().contains("rec-distances.txt"), "{e}");
    // A label with a target whose distance is NaN: named with its time.
    let first = w.labels.iter().find(|l| l.target.is_some()).unwrap().t_us;
    let file = write_distances_of(&w, |l| if l.t_us == first { f32::NAN } else { 1.0 });
    let e = build_dataset(&paths, &dir.join("ds"), &opts, &mut |_| {}).unwrap_err();
    match &e {
        BuildError::NoDistance { file: f, t_us } => assert_eq!((f, *t_us), (&file, first)),
        other => panic!("{other}"),
    }
    assert!(e.to_string().contains(&format!("{first} µs")), "{e}");
    // A malformed line: the file and the line.
    std::fs::write(&file, "10 1.0\n20 far\n").unwrap();
    let e = build_dataset(&paths, &dir.join("ds"), &opts, &mut |_| {}).unwrap_err();
    assert!(matches!(e, BuildError::Distances { .. }), "{e}");
    assert!(
        e.to_string().contains("rec-distances.txt") && e.to_string().contains("line 2"),
        "{e}"
    );
}

#[test]
fn options_out_of_range_are_refused_naming_the_parameter() {
    let mut bad = BuildOptions {
        train_fraction: 1.5,
        ..BuildOptions::default()
    };
    assert_eq!(bad.validate().unwrap_err().parameter(), "train_fraction");
    bad.train_fraction = 0.8;
    bad.exposure_shifts = vec![0.1, f32::NAN];
    assert_eq!(
        bad.validate().unwrap_err().parameter(),
        "exposure_shifts[1]"
    );
    bad.exposure_shifts = vec![];
    for (widths, distances, parameter) in [
        (Some([110.0, 40.0]), None, "size_thresholds_px[1]"),
        (Some([0.0, 40.0]), None, "size_thresholds_px[0]"),
        (None, Some([2.4, 0.9]), "size_distances_m[1]"),
        (None, Some([0.0, 0.9]), "size_distances_m[0]"),
    ] {
        bad.size_thresholds_px = widths;
        bad.size_distances_m = distances;
        assert_eq!(bad.validate().unwrap_err().parameter(), parameter);
    }
    // Distances or widths, not both.
    bad.size_distances_m = Some([0.9, 2.4]);
    bad.size_thresholds_px = Some([55.0, 152.0]);
    assert_eq!(bad.validate().unwrap_err().parameter(), "size_distances_m");
    bad.size_thresholds_px = None;
    bad.size_distances_m = None;
    bad.accumulator.side = 40;
    assert_eq!(bad.validate().unwrap_err().parameter(), "accumulator.side");
    let e = build_dataset(&[], std::path::Path::new("unused"), &bad, &mut |_| {}).unwrap_err();
    assert!(matches!(e, BuildError::Options(_)), "{e}");
    let e = build_dataset(
        &[],
        std::path::Path::new("unused"),
        &BuildOptions::default(),
        &mut |_| {},
    )
    .unwrap_err();
    assert!(matches!(e, BuildError::NoRecordings), "{e}");
    // The options read from JSON with defaults for what is missing, and refuse unknown keys.
    let o: BuildOptions = serde_json::from_str(r#"{"mirror": false}"#).unwrap();
    assert!(!o.mirror && o.train_fraction == 0.8);
    assert!(serde_json::from_str::<BuildOptions>(r#"{"mirorr": false}"#).is_err());
}

#[test]
fn progress_counts_the_bytes_of_each_recording_up_to_its_size() {
    let dir = TempDir::new("build-progress");
    let a = write_recording(dir.path(), "a", &Script::default());
    let b = write_recording(
        dir.path(),
        "b",
        &Script {
            seconds: 0.3,
            ..Script::default()
        },
    );
    let mut reports: Vec<Progress> = Vec::new();
    let meta = build_dataset(
        &[a.path.clone(), b.path.clone()],
        &dir.join("ds"),
        &BuildOptions::default(),
        &mut |p| reports.push(p),
    )
    .unwrap();
    for (i, w) in [&a, &b].into_iter().enumerate() {
        let size = std::fs::metadata(&w.path).unwrap().len();
        let mine: Vec<&Progress> = reports.iter().filter(|p| p.recording == i).collect();
        assert!(mine.len() > 2);
        assert!(mine.windows(2).all(|p| p[0].bytes_read <= p[1].bytes_read));
        assert!(mine
            .iter()
            .all(|p| p.bytes_total == size && p.recordings == 2));
        let last = mine.last().unwrap();
        assert!(last.done && last.bytes_read == size);
        assert_eq!(last.inputs, meta.recordings[i].inputs);
        assert_eq!(mine.iter().filter(|p| p.done).count(), 1);
    }
    // Recording 0 is reported entirely before recording 1.
    let first_b = reports.iter().position(|p| p.recording == 1).unwrap();
    assert!(reports[..first_b].iter().all(|p| p.recording == 0));
    // No scratch files are left behind.
    let names: Vec<String> = std::fs::read_dir(dir.join("ds"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    let mut names = names;
    names.sort();
    assert_eq!(names, ["dataset.json", "test.bin", "train.bin"]);
}

#[test]
fn the_same_recordings_give_the_same_dataset() {
    let dir = TempDir::new("build-determinism");
    let w = write_recording(dir.path(), "rec", &Script::default());
    let (x, y) = (dir.join("x"), dir.join("y"));
    build(&[&w], &x, &BuildOptions::default());
    build(&[&w], &y, &BuildOptions::default());
    for split in Split::ALL {
        let a = Dataset::open(&x).unwrap().load(split).unwrap();
        let b = Dataset::open(&y).unwrap().load(split).unwrap();
        assert_eq!(a.len(), b.len());
        assert!(a.iter().zip(&b).all(|(p, q)| same(p, q)));
    }
}

#[test]
fn collected_samples_are_the_inputs_a_held_out_build_writes() {
    let dir = TempDir::new("build-collect");
    let w = write_recording(dir.path(), "rec", &Script::default());
    let out = dir.join("ds");
    let opts = BuildOptions {
        train_fraction: 0.0,
        ..BuildOptions::default()
    };
    build(&[&w], &out, &opts);
    let test = Dataset::open(&out).unwrap().load(Split::Test).unwrap();
    let mut reports = 0;
    let c = collect_samples(
        std::slice::from_ref(&w.path),
        &opts.accumulator,
        None,
        &mut |_| reports += 1,
    )
    .unwrap();
    assert!(reports > 1);
    assert_eq!((c.sensor_width, c.sensor_height), (240, 180));
    assert_eq!(c.samples.len(), test.len());
    assert!(c.samples.iter().zip(&test).all(|(a, b)| same(a, b)));
    // Thresholds given from elsewhere are used as they are: everything below 1000 px is S.
    let sizes = SizeThresholds {
        small_below: 1000.0,
        xl_above: 2000.0,
    };
    let c = collect_samples(
        std::slice::from_ref(&w.path),
        &opts.accumulator,
        Some(Sizes::Widths(sizes)),
        &mut |_| {},
    )
    .unwrap();
    assert!(c.samples.iter().all(|s| s.class == 9 || s.class % 3 == 0));
    assert_eq!(c.sizes, Some(Sizes::Widths(sizes)));
}

#[test]
fn recordings_of_different_sensors_are_refused_naming_the_odd_one() {
    let dir = TempDir::new("build-sensors");
    let a = write_recording(dir.path(), "a", &Script::default());
    let odd = dir.join("odd.aedat");
    let file = std::fs::File::create(&odd).unwrap();
    let mut writer = Aedat2Writer::with_chip(file, Chip::Davis346).unwrap();
    let events: Vec<DvsEvent> = (0..20_000)
        .map(|i| DvsEvent::new(i, (i % 346) as u16, (i % 260) as u16, i % 2 == 0))
        .collect();
    writer.write_events(&events).unwrap();
    writer.finish().unwrap();
    std::fs::write(dir.join("odd-targets.txt"), "0 0 100 100 0 30 20\n").unwrap();
    let e = build_dataset(
        &[a.path.clone(), odd.clone()],
        &dir.join("ds"),
        &BuildOptions::default(),
        &mut |_| {},
    )
    .unwrap_err();
    match e {
        BuildError::SensorSize {
            recording,
            width: 346,
            height: 260,
            expected_width: 240,
            expected_height: 180,
        } => assert_eq!(recording, odd),
        e => panic!("{e}"),
    }
}

#[test]
fn an_aedat_3_1_recording_of_the_same_data_gives_the_same_dataset() {
    let dir = TempDir::new("build-aedat31");
    let w = write_recording(dir.path(), "rec", &Script::default());
    let v3 = dir.join("rec31.aedat");
    write_aedat31(&v3, &w.events, &w.frames);
    std::fs::copy(&w.labels_path, dir.join("rec31-targets.txt")).unwrap();
    let (x, y) = (dir.join("x"), dir.join("y"));
    build(&[&w], &x, &BuildOptions::default());
    build_dataset(&[v3], &y, &BuildOptions::default(), &mut |_| {}).unwrap();
    for split in Split::ALL {
        let sorted = |dir: &std::path::Path| {
            let mut s = Dataset::open(dir).unwrap().load(split).unwrap();
            s.sort_by_key(|s| (s.origin, s.t_us, s.augmented));
            s
        };
        let (a, b) = (sorted(&x), sorted(&y));
        assert!(!a.is_empty());
        assert!(a.iter().any(|s| s.origin == ORIGIN_APS));
        assert_eq!(a.len(), b.len(), "{split:?}");
        assert!(a.iter().zip(&b).all(|(p, q)| same(p, q)), "{split:?}");
    }
}
