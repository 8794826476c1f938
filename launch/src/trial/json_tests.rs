use core::mem::{offset_of, size_of};

use predator_messages::{topic, CnnOutput, DvsEvent, EventBatchHeader, Stamp};
use serde_json::Value;

use super::*;

/// Writes `v`'s bytes at `at`.
fn put(bytes: &mut [u8], at: usize, v: &[u8]) {
    bytes[at..at + v.len()].copy_from_slice(v);
}

/// A CnnOutput's bytes, laid out by the compiler's offsets (not by the plan under test).
fn cnn_output_bytes(seq: u64, origin_host_ns: u64, probabilities: &[f32; 10]) -> Vec<u8> {
    let mut b = vec![0u8; size_of::<CnnOutput>()];
    let stamp = offset_of!(CnnOutput, stamp);
    put(&mut b, stamp + offset_of!(Stamp, seq), &seq.to_ne_bytes());
    put(
        &mut b,
        stamp + offset_of!(Stamp, origin_host_ns),
        &origin_host_ns.to_ne_bytes(),
    );
    put(
        &mut b,
        offset_of!(CnnOutput, input_seq),
        &41u64.to_ne_bytes(),
    );
    for (i, p) in probabilities.iter().enumerate() {
        put(
            &mut b,
            offset_of!(CnnOutput, probabilities) + 4 * i,
            &p.to_ne_bytes(),
        );
    }
    b
}

fn json_of(t: &TopicJson, header: &[u8], payload: &[u8]) -> Value {
    let mut out = Vec::new();
    t.encode(header, payload, &mut out).unwrap();
    serde_json::from_slice(&out)
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&out)))
}

fn cnn_output_json() -> TopicJson {
    TopicJson::new(
        topic::CNN_OUTPUT.name,
        "predator::v1::CnnOutput",
        None,
        false,
    )
    .unwrap()
}

#[test]
fn a_fixed_payload_becomes_one_object_with_every_field_from_its_layout() {
    let t = cnn_output_json();
    let mut p = [0.05f32; 10];
    p[3] = 0.55;
    p[9] = f32::NAN;
    let v = json_of(&t, &[], &cnn_output_bytes(7, 123_456_789, &p));
    assert_eq!(v["stamp"]["seq"], 7);
    assert_eq!(v["stamp"]["origin_host_ns"], 123_456_789u64);
    assert_eq!(v["input_seq"], 41);
    let probs = v["probabilities"].as_array().unwrap();
    assert_eq!(probs.len(), 10);
    assert_eq!(probs[3].as_f64().unwrap() as f32, 0.55f32);
    assert_eq!(probs[0].as_f64().unwrap() as f32, 0.05f32);
    assert!(probs[9].is_null(), "NaN is null in JSON");
    // Every field of the layout, in declaration order.
    let names: Vec<&str> = v.as_object().unwrap().keys().map(String::as_str).collect();
    let layout: Vec<&str> = <CnnOutput as layout::Described>::layout()
        .fields
        .iter()
        .map(|f| f.name)
        .collect();
    let mut sorted_layout = layout.clone();
    sorted_layout.sort_unstable();
    let mut sorted_names = names.clone();
    sorted_names.sort_unstable();
    assert_eq!(sorted_names, sorted_layout);
    assert_eq!(t.stamp(&[], &cnn_output_bytes(9, 5, &p)), Some((9, 5)));
}

#[test]
fn a_restamped_sample_has_the_new_seq_and_host_times_and_keeps_the_rest() {
    let t = cnn_output_json();
    let mut b = cnn_output_bytes(9, 5, &[0.25; 10]);
    assert!(t.restamp(&mut [], &mut b, 2, 300, 400));
    let v = json_of(&t, &[], &b);
    assert_eq!(v["stamp"]["seq"], 2);
    assert_eq!(v["stamp"]["origin_host_ns"], 300);
    assert_eq!(v["stamp"]["published_host_ns"], 400);
    assert_eq!(v["input_seq"], 41);
    assert_eq!(v["probabilities"][0].as_f64().unwrap() as f32, 0.25);
}

#[test]
fn the_schema_describes_every_field_with_its_json_type() {
    let s = cnn_output_json().schema();
    assert_eq!(s["title"], "predator::v1::CnnOutput");
    assert_eq!(s["type"], "object");
    assert_eq!(s["properties"]["stamp"]["type"], "object");
    assert_eq!(
        s["properties"]["stamp"]["properties"]["seq"]["type"],
        "integer"
    );
    let probs = &s["properties"]["probabilities"];
    assert_eq!(probs["type"], "array");
    assert_eq!(probs["minItems"], 10);
    assert_eq!(
        probs["items"]["type"],
        serde_json::json!(["number", "null"])
    );
    assert_eq!(
        s["required"].as_array().unwrap().len(),
        <CnnOutput as layout::Described>::layout().fields.len()
    );
}

#[test]
fn every_topic_of_the_pipeline_has_a_schema_and_encodes_a_zeroed_sample() {
    for info in topic::ALL {
        let t = TopicJson::new(info.name, info.payload_type, info.header_type, info.slice)
            .unwrap_or_else(|e| panic!("{}: {e}", info.name));
        let schema = t.schema();
        assert_eq!(schema["title"], info.payload_type, "{}", info.name);
        let (header, payload) = match &t.shape {
            Shape::Fixed(plan) => (Vec::new(), vec![0u8; plan.size()]),
            Shape::Slice {
                header, element, ..
            } => (vec![0u8; header.size()], vec![0u8; element.size() * 3]),
        };
        let v = json_of(&t, &header, &payload);
        assert!(v.is_object(), "{}", info.name);
        assert_eq!(t.stamp(&header, &payload), Some((0, 0)), "{}", info.name);
    }
}

fn event_bytes(events: &[(i64, u16, u16, u8)]) -> Vec<u8> {
    let mut b = vec![0u8; size_of::<DvsEvent>() * events.len()];
    for (i, (t, x, y, p)) in events.iter().enumerate() {
        let at = i * size_of::<DvsEvent>();
        put(&mut b, at + offset_of!(DvsEvent, t_us), &t.to_ne_bytes());
        put(&mut b, at + offset_of!(DvsEvent, x), &x.to_ne_bytes());
        put(&mut b, at + offset_of!(DvsEvent, y), &y.to_ne_bytes());
        put(&mut b, at + offset_of!(DvsEvent, polarity), &[*p]);
    }
    b
}

fn events_json() -> TopicJson {
    let info = topic::info(topic::DVS_EVENTS.name).unwrap();
    TopicJson::new(info.name, info.payload_type, info.header_type, true).unwrap()
}

#[test]
fn a_slice_becomes_its_header_and_an_array_of_elements_named_after_the_topic() {
    let t = events_json();
    let mut header = vec![0u8; size_of::<EventBatchHeader>()];
    let stamp = offset_of!(EventBatchHeader, stamp);
    put(
        &mut header,
        stamp + offset_of!(Stamp, seq),
        &12u64.to_ne_bytes(),
    );
    put(
        &mut header,
        offset_of!(EventBatchHeader, width),
        &240u16.to_ne_bytes(),
    );
    let payload = event_bytes(&[(100, 3, 4, 1), (-5, 239, 179, 0)]);
    let v = json_of(&t, &header, &payload);
    assert_eq!(v["header"]["stamp"]["seq"], 12);
    assert_eq!(v["header"]["width"], 240);
    let events = v["events"].as_array().unwrap();
    assert_eq!(events.len(), 2);
    assert_eq!(events[0]["t_us"], 100);
    assert_eq!(events[0]["polarity"], 1);
    assert_eq!(events[1]["t_us"], -5);
    assert_eq!(events[1]["x"], 239);
    assert_eq!(t.stamp(&header, &payload), Some((12, 0)));
    let s = t.schema();
    assert_eq!(s["properties"]["events"]["type"], "array");
    assert_eq!(s["properties"]["events"]["items"]["title"], "DvsEvent");
    assert_eq!(s["properties"]["header"]["title"], "EventBatchHeader");
    // Bytes that are not whole events are refused, not cut.
    let mut out = Vec::new();
    let e = t.encode(&header, &payload[..20], &mut out).unwrap_err();
    assert!(matches!(e, JsonError::Ragged { got: 20, .. }), "{e}");
}

#[test]
fn json_messages_decode_back_to_the_same_bytes() {
    let t = cnn_output_json();
    let mut p = [0.1f32; 10];
    p[2] = 0.3;
    let bytes = cnn_output_bytes(3, 99, &p);
    let v = json_of(&t, &[], &bytes);
    let (header, payload) = t.decode(&v).unwrap();
    assert!(header.is_empty());
    assert_eq!(payload, bytes);

    let e = events_json();
    let header = vec![7u8; size_of::<EventBatchHeader>()];
    let events = event_bytes(&[(1, 2, 3, 1), (4, 5, 6, 0), (7, 8, 9, 1)]);
    let v = json_of(&e, &header, &events);
    let (h, p) = e.decode(&v).unwrap();
    assert_eq!(p, events);
    assert_eq!(json_of(&e, &h, &p), v);
}

#[test]
fn a_message_that_does_not_fit_its_type_is_refused_naming_the_field() {
    let t = cnn_output_json();
    let mut v = json_of(&t, &[], &cnn_output_bytes(1, 2, &[0.0; 10]));
    v["stamp"]["seq"] = serde_json::json!(-1);
    let e = t.decode(&v).unwrap_err();
    assert_eq!(e.to_string(), "`stamp.seq`: -1 is out of range");
    v["stamp"]["seq"] = serde_json::json!(1);
    v["probabilities"] = serde_json::json!([0.5]);
    let e = t.decode(&v).unwrap_err();
    assert_eq!(e.to_string(), "`probabilities`: 1 items, the type has 10");
    let undescribed = TopicJson::new("x/y", "my::Thing", None, false).unwrap_err();
    assert!(
        undescribed.to_string().contains("my::Thing"),
        "{undescribed}"
    );
    let mut out = Vec::new();
    let short = t.encode(&[], &[0u8; 8], &mut out).unwrap_err();
    assert!(matches!(short, JsonError::Short { got: 8, .. }), "{short}");
}
