//! The file format: round trips, and every kind of bad file.

use std::path::Path;

use predator_dataset::{
    record_bytes, Dataset, DatasetError, DatasetMeta, DatasetWriter, RecordingInfo, Sample, Split,
    HEADER_BYTES,
};

use crate::common::{same, sample, TempDir};

fn meta(side: u16, recordings: usize) -> DatasetMeta {
    let mut m = DatasetMeta::new(side, 240, 180);
    m.recordings = (0..recordings)
        .map(|i| RecordingInfo {
            path: format!("rec{i}.aedat"),
            ..Default::default()
        })
        .collect();
    m
}

/// A valid dataset of side 36: 5 train samples, 3 test samples.
fn write_valid(dir: &Path) -> (Vec<Sample>, Vec<Sample>) {
    let train: Vec<Sample> = (0..5u64)
        .map(|i| {
            let mut s = sample((i * 2 % 10) as u8, (i % 2) as u8, 36, i + 1);
            s.augmented = (i % 4) as u8;
            s.recording = (i % 2) as u32;
            s
        })
        .collect();
    let test: Vec<Sample> = (0..3u64)
        .map(|i| sample(9 - i as u8, 0, 36, 100 + i))
        .collect();
    let mut w = DatasetWriter::create(dir, 36).unwrap();
    for s in &train {
        w.push(Split::Train, s).unwrap();
    }
    for s in &test {
        w.push(Split::Test, s).unwrap();
    }
    w.finish(meta(36, 2)).unwrap();
    (train, test)
}

/// Overwrites bytes of `file` at `offset`.
fn patch(file: &Path, offset: usize, bytes: &[u8]) {
    let mut data = std::fs::read(file).unwrap();
    data[offset..offset + bytes.len()].copy_from_slice(bytes);
    std::fs::write(file, data).unwrap();
}

fn record_offset(record: usize) -> usize {
    HEADER_BYTES + record * record_bytes(36)
}

fn first_error(dir: &Path, split: Split) -> DatasetError {
    let dataset = Dataset::open(dir).unwrap();
    dataset.load(split).unwrap_err()
}

#[test]
fn samples_and_metadata_round_trip_exactly_for_every_side() {
    for side in [36u16, 54, 72] {
        let dir = TempDir::new("roundtrip");
        let samples: Vec<Sample> = (0..4u64)
            .map(|i| sample(i as u8 * 3, (i % 2) as u8, side, i + 7))
            .collect();
        let mut w = DatasetWriter::create(dir.path(), side).unwrap();
        for s in &samples {
            w.push(Split::Test, s).unwrap();
        }
        let mut m = meta(side, 1);
        m.small_below_px = 12.5;
        m.xl_above_px = 40.25;
        m.augmentation.mirror = true;
        m.augmentation.exposure_shifts = vec![-0.1, 0.1];
        m.accumulator = serde_json::json!({"side": side});
        w.finish(m.clone()).unwrap();

        let d = Dataset::open(dir.path()).unwrap();
        let back = d.load(Split::Test).unwrap();
        assert_eq!(back.len(), samples.len());
        assert!(back.iter().zip(&samples).all(|(a, b)| same(a, b)));
        assert!(d.load(Split::Train).unwrap().is_empty());
        // The writer's counts replace whatever the metadata held.
        assert_eq!(d.meta().test.total, 4);
        assert_eq!(d.meta().test.per_class[0], 1);
        assert_eq!(d.meta().test.per_class[9], 1);
        assert_eq!((d.meta().test.dvs, d.meta().test.aps), (2, 2));
        assert_eq!(d.meta().small_below_px, 12.5);
        assert_eq!(d.meta().augmentation, m.augmentation);
        assert_eq!(d.meta().accumulator, m.accumulator);
        let expected = HEADER_BYTES + 4 * record_bytes(side);
        let len = std::fs::metadata(dir.join("test.bin")).unwrap().len();
        assert_eq!(len as usize, expected);
    }
}

#[test]
fn the_binary_layout_is_the_documented_one() {
    let dir = TempDir::new("layout");
    let mut s = sample(7, 1, 36, 2);
    s.augmented = 3;
    s.recording = 0x0102_0304;
    s.t_us = -2;
    s.target_x_px = 1.5;
    s.target_width_px = 2.0;
    let mut w = DatasetWriter::create(dir.path(), 36).unwrap();
    w.push(Split::Train, &s).unwrap();
    w.finish(meta(36, 1)).unwrap();
    let bytes = std::fs::read(dir.join("train.bin")).unwrap();
    assert_eq!(&bytes[..4], b"PRDS");
    assert_eq!(&bytes[4..16], &[1, 0, 0, 0, 36, 0, 0, 0, 0, 0, 0, 0]);
    let r = &bytes[16..];
    assert_eq!(&r[..8], &[7, 1, 3, 0, 4, 3, 2, 1]);
    assert_eq!(&r[8..16], &(-2i64).to_le_bytes());
    assert_eq!(&r[16..20], &1.5f32.to_le_bytes());
    assert_eq!(&r[20..24], &2.0f32.to_le_bytes());
    assert_eq!(&r[24..28], &s.values[0].to_le_bytes());
    assert_eq!(r.len(), 24 + 4 * 36 * 36);
}

#[test]
fn the_reader_streams_the_samples_in_file_order() {
    let dir = TempDir::new("stream");
    let (train, _) = write_valid(dir.path());
    let d = Dataset::open(dir.path()).unwrap();
    let reader = d.samples(Split::Train).unwrap();
    assert_eq!(reader.records(), 5);
    let read: Vec<Sample> = reader.map(Result::unwrap).collect();
    assert!(read.iter().zip(&train).all(|(a, b)| same(a, b)));
}

#[test]
fn a_missing_or_unparsable_dataset_json_is_an_error_naming_it() {
    let dir = TempDir::new("json");
    write_valid(dir.path());
    let json = dir.join("dataset.json");
    let text = std::fs::read_to_string(&json).unwrap();

    std::fs::remove_file(&json).unwrap();
    match Dataset::open(dir.path()).unwrap_err() {
        DatasetError::Io { file, .. } => assert_eq!(file, json),
        e => panic!("{e}"),
    }
    std::fs::write(&json, "{ not json").unwrap();
    match Dataset::open(dir.path()).unwrap_err() {
        DatasetError::BadJson { file, .. } => assert_eq!(file, json),
        e => panic!("{e}"),
    }
    let unknown = text.replacen('{', "{\"extra\": 1,", 1);
    std::fs::write(&json, unknown).unwrap();
    assert!(matches!(
        Dataset::open(dir.path()).unwrap_err(),
        DatasetError::BadJson { .. }
    ));
    let other = text.replace("predator-dataset-1", "predator-dataset-2");
    std::fs::write(&json, other).unwrap();
    match Dataset::open(dir.path()).unwrap_err() {
        DatasetError::Format { file, found } => {
            assert_eq!(file, json);
            assert_eq!(found, "predator-dataset-2");
        }
        e => panic!("{e}"),
    }
    let side = text.replace("\"side\": 36", "\"side\": 40");
    assert_ne!(side, text);
    std::fs::write(&json, side).unwrap();
    assert!(matches!(
        Dataset::open(dir.path()).unwrap_err(),
        DatasetError::BadSide { side: 40, .. }
    ));
}

#[test]
fn a_missing_split_file_is_an_error_naming_it() {
    let dir = TempDir::new("missing");
    write_valid(dir.path());
    std::fs::remove_file(dir.join("test.bin")).unwrap();
    match Dataset::open(dir.path()).unwrap_err() {
        DatasetError::Io { file, .. } => assert_eq!(file, dir.join("test.bin")),
        e => panic!("{e}"),
    }
}

#[test]
fn a_bad_binary_header_is_an_error_naming_the_file() {
    let cases: [(usize, &[u8]); 4] = [
        (0, b"PRDX"),
        (4, &2u32.to_le_bytes()),
        (8, &54u32.to_le_bytes()),
        (12, &1u32.to_le_bytes()),
    ];
    for (offset, bytes) in cases {
        let dir = TempDir::new("header");
        write_valid(dir.path());
        let file = dir.join("train.bin");
        patch(&file, offset, bytes);
        let e = Dataset::open(dir.path()).unwrap_err();
        let named = match &e {
            DatasetError::BadMagic { file, found } => {
                assert_eq!(found, b"PRDX");
                file
            }
            DatasetError::Version {
                file,
                found: 2,
                expected: 1,
            } => file,
            DatasetError::SideMismatch {
                file,
                found: 54,
                expected: 36,
            } => file,
            DatasetError::Reserved { file, value: 1 } => file,
            e => panic!("offset {offset}: {e}"),
        };
        assert_eq!(named, &file, "{e}");
        assert!(e.to_string().contains("train.bin"), "{e}");
    }
}

#[test]
fn a_truncated_file_names_the_record_cut_short() {
    let dir = TempDir::new("truncated");
    write_valid(dir.path());
    let file = dir.join("train.bin");
    let data = std::fs::read(&file).unwrap();
    std::fs::write(&file, &data[..data.len() - 10]).unwrap();
    match Dataset::open(dir.path()).unwrap_err() {
        DatasetError::Truncated { file: f, record } => {
            assert_eq!(f, file);
            assert_eq!(record, 4);
        }
        e => panic!("{e}"),
    }
    std::fs::write(&file, &data[..8]).unwrap();
    assert!(matches!(
        Dataset::open(dir.path()).unwrap_err(),
        DatasetError::Truncated { record: 0, .. }
    ));
}

#[test]
fn a_file_with_more_or_fewer_records_than_counted_is_refused() {
    let dir = TempDir::new("count");
    write_valid(dir.path());
    let file = dir.join("test.bin");
    let data = std::fs::read(&file).unwrap();
    let mut longer = data.clone();
    longer.extend_from_slice(&data[HEADER_BYTES..HEADER_BYTES + record_bytes(36)]);
    std::fs::write(&file, longer).unwrap();
    match Dataset::open(dir.path()).unwrap_err() {
        DatasetError::CountMismatch {
            file: f,
            expected: 3,
            found: 4,
        } => assert_eq!(f, file),
        e => panic!("{e}"),
    }
    std::fs::write(&file, &data[..HEADER_BYTES + record_bytes(36)]).unwrap();
    assert!(matches!(
        Dataset::open(dir.path()).unwrap_err(),
        DatasetError::CountMismatch {
            expected: 3,
            found: 1,
            ..
        }
    ));
}

#[test]
fn a_bad_record_is_an_error_naming_the_file_and_the_record() {
    let value_at = |record: usize, index: usize| record_offset(record) + 24 + 4 * index;
    let cases: Vec<(usize, Vec<u8>)> = vec![
        (record_offset(3), vec![10]),    // class
        (record_offset(3) + 1, vec![2]), // origin
        (record_offset(3) + 2, vec![4]), // augmented
        (record_offset(3) + 3, vec![1]), // reserved
        (record_offset(3) + 4, vec![2]), // recording 2 of 2
        (value_at(3, 5), f32::NAN.to_le_bytes().to_vec()),
        (value_at(3, 5), 1.5f32.to_le_bytes().to_vec()),
        (value_at(3, 5), (-0.25f32).to_le_bytes().to_vec()),
    ];
    for (k, (offset, bytes)) in cases.into_iter().enumerate() {
        let dir = TempDir::new("record");
        write_valid(dir.path());
        let file = dir.join("train.bin");
        patch(&file, offset, &bytes);
        // The records before it read fine, then the error, then nothing more.
        let d = Dataset::open(dir.path()).unwrap();
        let items: Vec<_> = d.samples(Split::Train).unwrap().collect();
        assert_eq!(items.len(), 4, "case {k}");
        assert!(items[..3].iter().all(Result::is_ok));
        let e = first_error(dir.path(), Split::Train);
        let (f, record) = match &e {
            DatasetError::BadClass {
                file,
                record,
                class: 10,
            } => (file, record),
            DatasetError::BadOrigin {
                file,
                record,
                origin: 2,
            } => (file, record),
            DatasetError::BadAugmented {
                file,
                record,
                augmented,
                reserved,
            } => {
                assert!(*augmented == 4 || *reserved == 1, "{e}");
                (file, record)
            }
            DatasetError::BadRecording {
                file,
                record,
                recording: 2,
                recordings: 2,
            } => (file, record),
            DatasetError::BadValue {
                file,
                record,
                index: 5,
                value,
            } => {
                assert!(value.is_nan() || *value == 1.5 || *value == -0.25);
                (file, record)
            }
            e => panic!("case {k}: {e}"),
        };
        assert_eq!((f, *record), (&file, 3), "case {k}: {e}");
        assert!(e.to_string().contains("record 3"), "{e}");
    }
}

#[test]
fn the_writer_refuses_what_a_reader_would_refuse() {
    let dir = TempDir::new("writer");
    assert!(matches!(
        DatasetWriter::create(dir.path(), 40).unwrap_err(),
        DatasetError::BadSide { side: 40, .. }
    ));
    let mut w = DatasetWriter::create(dir.path(), 36).unwrap();
    let good = sample(1, 0, 36, 1);
    w.push(Split::Train, &good).unwrap();
    let mut short = good.clone();
    short.values.pop();
    match w.push(Split::Train, &short).unwrap_err() {
        DatasetError::SampleLength {
            record: 1,
            expected: 1296,
            found: 1295,
            ..
        } => {}
        e => panic!("{e}"),
    }
    let mut bad = good.clone();
    bad.class = 10;
    assert!(matches!(
        w.push(Split::Test, &bad).unwrap_err(),
        DatasetError::BadClass { record: 0, .. }
    ));
    let mut bad = good.clone();
    bad.values[7] = 1.01;
    assert!(matches!(
        w.push(Split::Train, &bad).unwrap_err(),
        DatasetError::BadValue { index: 7, .. }
    ));
    assert_eq!(w.counts(Split::Train).total, 1);
    match w.finish(meta(54, 1)).unwrap_err() {
        DatasetError::SideMismatch {
            found: 54,
            expected: 36,
            ..
        } => {}
        e => panic!("{e}"),
    }
    // A refused finish leaves no dataset.json: the folder does not open.
    assert!(Dataset::open(dir.path()).is_err());
}

#[test]
fn creating_a_dataset_over_an_old_one_removes_its_metadata_first() {
    let dir = TempDir::new("overwrite");
    write_valid(dir.path());
    let w = DatasetWriter::create(dir.path(), 36).unwrap();
    assert!(!dir.join("dataset.json").exists());
    w.finish(meta(36, 0)).unwrap();
    let d = Dataset::open(dir.path()).unwrap();
    assert_eq!(d.meta().train.total + d.meta().test.total, 0);
}
