//! What the probe says about a sample: a line for people, a JSON object for scripts, and a
//! terminal picture for images. No IPC here.

use std::collections::VecDeque;

pub mod target;

use predator_messages::{
    text_of, ApsFrame, CnnInput, CnnOutput, ControllerState, DvsEvent, EventBatchHeader, NodeStats,
    PreyPosition, Stamp, CNN_OUTPUT_NAMES, FSM_NAMES, INPUT_ORIGIN_APS, STOP_NAMES,
};
use serde_json::{json, Map, Value};

/// A message the probe can show.
pub trait Describe {
    /// Its stamp.
    fn stamp(&self) -> Stamp;
    /// One short line of its contents.
    fn summary(&self) -> String;
    /// Its contents as JSON fields.
    fn fields(&self, out: &mut Map<String, Value>);
    /// A square image (side, values in 0..=1, rows top to bottom), when it has one.
    fn image(&self) -> Option<(usize, &[f32])> {
        None
    }
}

impl Describe for CnnInput {
    fn stamp(&self) -> Stamp {
        self.stamp
    }
    fn summary(&self) -> String {
        let origin = if self.origin == INPUT_ORIGIN_APS {
            "aps"
        } else {
            "dvs"
        };
        match self.image() {
            Some(v) => {
                let mean = v.iter().sum::<f32>() / v.len() as f32;
                format!(
                    "{origin} {s}x{s} events={} filtered={} span={:.1} ms mean={mean:.3}",
                    self.event_count,
                    self.filtered_events,
                    (self.last_t_us - self.first_t_us) as f64 / 1000.0,
                    s = self.side
                )
            }
            None => format!("malformed: side {}", self.side),
        }
    }
    fn fields(&self, out: &mut Map<String, Value>) {
        let origin = if self.origin == INPUT_ORIGIN_APS {
            "aps"
        } else {
            "dvs"
        };
        out.insert("origin".into(), json!(origin));
        out.insert("side".into(), json!(self.side));
        out.insert("first_t_us".into(), json!(self.first_t_us));
        out.insert("last_t_us".into(), json!(self.last_t_us));
        out.insert("event_count".into(), json!(self.event_count));
        out.insert("filtered_events".into(), json!(self.filtered_events));
        if let Some(v) = CnnInput::image(self) {
            let side = self.side as usize;
            let rows: Vec<Value> = v.chunks(side).map(|r| json!(r)).collect();
            out.insert("values".into(), Value::Array(rows));
        }
    }
    fn image(&self) -> Option<(usize, &[f32])> {
        CnnInput::image(self).map(|v| (self.side as usize, v))
    }
}

impl Describe for CnnOutput {
    fn stamp(&self) -> Stamp {
        self.stamp
    }
    fn summary(&self) -> String {
        let (best, p) = argmax(&self.probabilities);
        format!(
            "{} p={p:.2} inference={} µs input_seq={}",
            CNN_OUTPUT_NAMES[best], self.inference_us, self.input_seq
        )
    }
    fn fields(&self, out: &mut Map<String, Value>) {
        out.insert("input_seq".into(), json!(self.input_seq));
        out.insert("inference_us".into(), json!(self.inference_us));
        out.insert("probabilities".into(), json!(self.probabilities));
        out.insert(
            "best".into(),
            json!(CNN_OUTPUT_NAMES[argmax(&self.probabilities).0]),
        );
    }
}

fn argmax(p: &[f32]) -> (usize, f32) {
    p.iter().copied().enumerate().fold(
        (0, f32::MIN),
        |best, (i, v)| if v > best.1 { (i, v) } else { best },
    )
}

impl Describe for ApsFrame {
    fn stamp(&self) -> Stamp {
        self.stamp
    }
    fn summary(&self) -> String {
        format!(
            "{}x{} exposure={:.2} ms",
            self.width,
            self.height,
            (self.exposure_end_t_us - self.exposure_start_t_us) as f64 / 1000.0
        )
    }
    fn fields(&self, out: &mut Map<String, Value>) {
        out.insert("width".into(), json!(self.width));
        out.insert("height".into(), json!(self.height));
        out.insert(
            "exposure_start_t_us".into(),
            json!(self.exposure_start_t_us),
        );
        out.insert("exposure_end_t_us".into(), json!(self.exposure_end_t_us));
        out.insert("frame_start_t_us".into(), json!(self.frame_start_t_us));
        out.insert("frame_end_t_us".into(), json!(self.frame_end_t_us));
    }
}

impl Describe for PreyPosition {
    fn stamp(&self) -> Stamp {
        self.stamp
    }
    fn summary(&self) -> String {
        format!(
            "side={} size={} angle={:.1}° bearing={:.1}° distance={:.2} m",
            self.side, self.size, self.angle_deg, self.bearing_deg, self.distance_m
        )
    }
    fn fields(&self, out: &mut Map<String, Value>) {
        out.insert("cnn_seq".into(), json!(self.cnn_seq));
        out.insert("angle_raw_deg".into(), json!(self.angle_raw_deg));
        out.insert("angle_deg".into(), json!(self.angle_deg));
        out.insert("bearing_deg".into(), json!(self.bearing_deg));
        out.insert("distance_raw_m".into(), json!(self.distance_raw_m));
        out.insert("distance_m".into(), json!(self.distance_m));
        out.insert("side_raw".into(), json!(self.side_raw));
        out.insert("side".into(), json!(self.side));
        out.insert("size_raw".into(), json!(self.size_raw));
        out.insert("size".into(), json!(self.size));
        out.insert("flags".into(), json!(self.flags));
    }
}

impl Describe for ControllerState {
    fn stamp(&self) -> Stamp {
        self.stamp
    }
    fn summary(&self) -> String {
        format!(
            "fsm={} stop={} v={:.2} m/s w={:.2} rad/s nearest={:.2} m prey_age={:.1} ms scan_age={:.1} ms",
            name_of(&FSM_NAMES, self.fsm_state),
            name_of(&STOP_NAMES, self.stop_reason),
            self.linear_mps,
            self.angular_radps,
            self.nearest_obstacle_m,
            self.prey_age_ms,
            self.scan_age_ms
        )
    }
    fn fields(&self, out: &mut Map<String, Value>) {
        out.insert("fsm_state".into(), json!(self.fsm_state));
        out.insert("fsm".into(), json!(name_of(&FSM_NAMES, self.fsm_state)));
        out.insert(
            "stop_reason".into(),
            json!(name_of(&STOP_NAMES, self.stop_reason)),
        );
        // JSON has no infinity: a missing input is null.
        out.insert("prey_age_ms".into(), finite(self.prey_age_ms));
        out.insert("scan_age_ms".into(), finite(self.scan_age_ms));
        out.insert("linear_mps".into(), json!(self.linear_mps));
        out.insert("angular_radps".into(), json!(self.angular_radps));
        out.insert("nearest_obstacle_m".into(), finite(self.nearest_obstacle_m));
    }
}

/// A name from `names` by index, or the number when out of range.
fn name_of(names: &[&str], value: u8) -> String {
    names
        .get(usize::from(value))
        .map_or_else(|| value.to_string(), |n| (*n).to_string())
}

/// A float as JSON, `null` when it is not finite.
fn finite(v: f32) -> Value {
    if v.is_finite() {
        json!(v)
    } else {
        Value::Null
    }
}

impl Describe for NodeStats {
    fn stamp(&self) -> Stamp {
        self.stamp
    }
    fn summary(&self) -> String {
        format!(
            "{} pid={} in={} out={} dropped={} stale={} in/s={:.0} out/s={:.0} p50={:.0} p90={:.0} p99={:.0} µs",
            text_of(&self.node),
            self.pid,
            self.samples_in,
            self.samples_out,
            self.dropped,
            self.stale,
            self.in_rate_hz,
            self.out_rate_hz,
            self.p50_latency_us,
            self.p90_latency_us,
            self.p99_latency_us
        )
    }
    fn fields(&self, out: &mut Map<String, Value>) {
        out.insert("node".into(), json!(text_of(&self.node)));
        out.insert("pid".into(), json!(self.pid));
        out.insert("samples_in".into(), json!(self.samples_in));
        out.insert("samples_out".into(), json!(self.samples_out));
        out.insert("dropped".into(), json!(self.dropped));
        out.insert("stale".into(), json!(self.stale));
        out.insert("rejected".into(), json!(self.rejected));
        out.insert("in_rate_hz".into(), json!(self.in_rate_hz));
        out.insert("out_rate_hz".into(), json!(self.out_rate_hz));
        out.insert("latency_samples".into(), json!(self.latency_samples));
        out.insert("p50_latency_us".into(), json!(self.p50_latency_us));
        out.insert("p90_latency_us".into(), json!(self.p90_latency_us));
        out.insert("p99_latency_us".into(), json!(self.p99_latency_us));
    }
}

impl Describe for predator_messages::GroundTruth {
    fn stamp(&self) -> Stamp {
        self.stamp
    }
    fn summary(&self) -> String {
        if self.has_target == 1 {
            format!(
                "target at ({:.0}, {:.0}) {:.0}x{:.0} px, label {}",
                self.x_px, self.y_px, self.width_px, self.height_px, self.label_frame
            )
        } else {
            format!("no target, label {}", self.label_frame)
        }
    }
    fn fields(&self, out: &mut Map<String, Value>) {
        out.insert("label_frame".into(), json!(self.label_frame));
        out.insert("has_target".into(), json!(self.has_target == 1));
        out.insert("type_id".into(), json!(self.type_id));
        out.insert("x_px".into(), json!(self.x_px));
        out.insert("y_px".into(), json!(self.y_px));
        out.insert("width_px".into(), json!(self.width_px));
        out.insert("height_px".into(), json!(self.height_px));
        out.insert("valid_for_us".into(), json!(self.valid_for_us));
        // NaN (unknown) becomes null in JSON.
        out.insert("bearing_deg".into(), finite(self.bearing_deg));
        out.insert("distance_m".into(), finite(self.distance_m));
    }
}

fn body_kind(kind: u8) -> &'static str {
    match kind {
        predator_messages::BODY_PREDATOR => "predator",
        predator_messages::BODY_PREY => "prey",
        predator_messages::BODY_PERSON => "person",
        _ => "unknown",
    }
}

impl Describe for predator_messages::WorldState {
    fn stamp(&self) -> Stamp {
        self.stamp
    }
    fn summary(&self) -> String {
        let Some(bodies) = self.bodies() else {
            return format!("malformed: {} bodies", self.body_count);
        };
        let list: Vec<String> = bodies
            .iter()
            .map(|b| {
                format!(
                    "{} ({:.2}, {:.2}) {:.0} deg",
                    body_kind(b.kind),
                    b.x_m,
                    b.y_m,
                    b.yaw_rad.to_degrees()
                )
            })
            .collect();
        format!(
            "t={:.3} s {}",
            self.sim_time_us as f64 / 1e6,
            list.join(", ")
        )
    }
    fn fields(&self, out: &mut Map<String, Value>) {
        out.insert("sim_time_us".into(), json!(self.sim_time_us));
        let bodies: Vec<Value> = self
            .bodies()
            .unwrap_or(&[])
            .iter()
            .map(|b| {
                json!({
                    "kind": body_kind(b.kind), "x_m": b.x_m, "y_m": b.y_m, "yaw_rad": b.yaw_rad,
                    "vx_mps": b.vx_mps, "vy_mps": b.vy_mps, "wz_radps": b.wz_radps,
                })
            })
            .collect();
        out.insert("bodies".into(), Value::Array(bodies));
        out.insert("obstacles".into(), json!(self.obstacle_count));
    }
}

impl Describe for predator_messages::ChaseSummary {
    fn stamp(&self) -> Stamp {
        self.stamp
    }
    fn summary(&self) -> String {
        format!(
            "t={:.1} s captures={} collisions={} predator drove {:.1} m",
            self.sim_time_us as f64 / 1e6,
            self.captures,
            self.collisions,
            self.predator_distance_m
        )
    }
    fn fields(&self, out: &mut Map<String, Value>) {
        out.insert("sim_time_us".into(), json!(self.sim_time_us));
        out.insert("captures".into(), json!(self.captures));
        out.insert("collisions".into(), json!(self.collisions));
        out.insert(
            "predator_distance_m".into(),
            json!(self.predator_distance_m),
        );
        let listed = (self.listed_captures as usize).min(self.time_to_capture_s.len());
        out.insert(
            "time_to_capture_s".into(),
            json!(&self.time_to_capture_s[..listed]),
        );
    }
}

impl Describe for predator_messages::EventCredit {
    fn stamp(&self) -> Stamp {
        self.stamp
    }
    fn summary(&self) -> String {
        format!(
            "reader pid {} consumed batch {}",
            self.reader_pid, self.consumed_seq
        )
    }
    fn fields(&self, out: &mut Map<String, Value>) {
        out.insert("consumed_seq".into(), json!(self.consumed_seq));
        out.insert("reader_pid".into(), json!(self.reader_pid));
    }
}

/// A DVS event batch as the probe sees it.
pub struct EventBatchView<'a> {
    /// The batch header.
    pub header: EventBatchHeader,
    /// The events.
    pub events: &'a [DvsEvent],
}

impl Describe for EventBatchView<'_> {
    fn stamp(&self) -> Stamp {
        self.header.stamp
    }
    fn summary(&self) -> String {
        let on = self.events.iter().filter(|e| e.is_on()).count();
        format!(
            "events={} on={on} off={} span={} µs sensor={}x{}{}",
            self.events.len(),
            self.events.len() - on,
            self.header.last_t_us - self.header.first_t_us,
            self.header.width,
            self.header.height,
            if self.header.flags & predator_messages::BATCH_END_OF_STREAM != 0 {
                " END"
            } else {
                ""
            }
        )
    }
    fn fields(&self, out: &mut Map<String, Value>) {
        let on = self.events.iter().filter(|e| e.is_on()).count();
        out.insert("events".into(), json!(self.events.len()));
        out.insert("on".into(), json!(on));
        out.insert("off".into(), json!(self.events.len() - on));
        out.insert("first_t_us".into(), json!(self.header.first_t_us));
        out.insert("last_t_us".into(), json!(self.header.last_t_us));
        out.insert("width".into(), json!(self.header.width));
        out.insert("height".into(), json!(self.header.height));
        out.insert("skipped_events".into(), json!(self.header.skipped_events));
        out.insert(
            "end_of_stream".into(),
            json!(self.header.flags & predator_messages::BATCH_END_OF_STREAM != 0),
        );
    }
}

/// Arrival rate over the last second.
#[derive(Debug, Default)]
pub struct RateMeter {
    arrivals: VecDeque<u64>,
}

impl RateMeter {
    /// Adds an arrival at `now_ns` and returns the rate in Hz over the last second.
    pub fn arrive(&mut self, now_ns: u64) -> f64 {
        self.arrivals.push_back(now_ns);
        while self
            .arrivals
            .front()
            .is_some_and(|t| now_ns.saturating_sub(*t) > 1_000_000_000)
        {
            self.arrivals.pop_front();
        }
        let n = self.arrivals.len();
        if n < 2 {
            return 0.0;
        }
        let span = (now_ns - self.arrivals[0]) as f64 / 1e9;
        if span > 0.0 {
            (n - 1) as f64 / span
        } else {
            0.0
        }
    }
}

/// What the probe prints for one sample.
pub struct Line<'a> {
    /// The topic.
    pub topic: &'a str,
    /// The type name.
    pub type_name: &'a str,
    /// Arrival rate in Hz.
    pub rate_hz: f64,
    /// Host time of arrival in ns.
    pub now_ns: u64,
}

/// The JSON object for one sample.
pub fn json_line(line: &Line<'_>, msg: &dyn Describe) -> String {
    let stamp = msg.stamp();
    let mut m = Map::new();
    m.insert("service".into(), json!(line.topic));
    m.insert("type".into(), json!(line.type_name));
    m.insert("seq".into(), json!(stamp.seq));
    m.insert("origin_t_us".into(), json!(stamp.origin_t_us));
    m.insert(
        "latency_us".into(),
        json!(micros(line.now_ns, stamp.origin_host_ns)),
    );
    m.insert(
        "hop_latency_us".into(),
        json!(micros(line.now_ns, stamp.published_host_ns)),
    );
    m.insert(
        "rate_hz".into(),
        json!((line.rate_hz * 10.0).round() / 10.0),
    );
    msg.fields(&mut m);
    Value::Object(m).to_string()
}

/// The line for people for one sample.
pub fn text_line(line: &Line<'_>, msg: &dyn Describe) -> String {
    let stamp = msg.stamp();
    format!(
        "seq={:<8} t={:>12.6} s  lat={:>10}  hop={:>10}  {:>7.1} Hz  {}",
        stamp.seq,
        stamp.origin_t_us as f64 / 1e6,
        crate::report::format_us(micros(line.now_ns, stamp.origin_host_ns) as f32),
        crate::report::format_us(micros(line.now_ns, stamp.published_host_ns) as f32),
        line.rate_hz,
        msg.summary()
    )
}

fn micros(now_ns: u64, then_ns: u64) -> f64 {
    (now_ns.saturating_sub(then_ns) as f64 / 100.0).round() / 10.0
}

/// Draws a grey image in the terminal: two pixel rows per text row (upper half block, 24-bit
/// colour), `side` columns wide.
pub fn render_image(side: usize, values: &[f32]) -> String {
    let grey = |v: f32| (v.clamp(0.0, 1.0) * 255.0).round() as u8;
    let mut out = String::new();
    for pair in (0..side).step_by(2) {
        for col in 0..side {
            let top = grey(values[pair * side + col]);
            let bottom = if pair + 1 < side {
                grey(values[(pair + 1) * side + col])
            } else {
                0
            };
            out += &format!("\x1b[38;2;{top};{top};{top}m\x1b[48;2;{bottom};{bottom};{bottom}m▀");
        }
        out += "\x1b[0m\n";
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn input(side: u16) -> CnnInput {
        CnnInput {
            stamp: Stamp {
                seq: 7,
                origin_t_us: 1_000,
                origin_host_ns: 1_000_000,
                published_host_ns: 1_500_000,
            },
            first_t_us: 0,
            last_t_us: 1_000,
            event_count: 5001,
            filtered_events: 3,
            side,
            origin: 0,
            reserved: [0; 5],
            values: [0.5; predator_messages::CNN_MAX_SIDE * predator_messages::CNN_MAX_SIDE],
        }
    }

    #[test]
    fn json_lines_carry_seq_latency_and_rows_top_to_bottom() {
        let mut i = input(2);
        i.values[0] = 1.0; // top-left
        let line = Line {
            topic: "cnn/input",
            type_name: "predator::v1::CnnInput",
            rate_hz: 100.04,
            now_ns: 3_000_000,
        };
        let v: Value = serde_json::from_str(&json_line(&line, &i)).unwrap();
        assert_eq!(v["seq"], 7);
        assert_eq!(v["latency_us"], 2000.0);
        assert_eq!(v["hop_latency_us"], 1500.0);
        assert_eq!(v["values"], json!([[1.0, 0.5], [0.5, 0.5]]));
        assert_eq!(v["rate_hz"], 100.0);
    }

    #[test]
    fn a_malformed_side_shows_no_image() {
        let i = input(200);
        assert!(Describe::image(&i).is_none());
        assert!(i.summary().contains("malformed"));
    }

    #[test]
    fn images_take_two_rows_per_line() {
        let s = render_image(3, &[0.0, 0.5, 1.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0]);
        assert_eq!(s.lines().count(), 2);
        assert!(s.starts_with("\x1b[38;2;0;0;0m\x1b[48;2;255;255;255m▀"));
    }

    #[test]
    fn rates_count_the_last_second() {
        let mut r = RateMeter::default();
        let mut rate = 0.0;
        for k in 0..200u64 {
            rate = r.arrive(k * 10_000_000);
        }
        assert!((rate - 100.0).abs() < 1.0, "{rate}");
    }
}
