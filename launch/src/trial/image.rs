//! CNN inputs and APS frames as ROS 2 `sensor_msgs/msg/Image` messages in CDR, as rosbag2
//! writes them, so Foxglove and rosbag2 readers show them as pictures. The fields are found by
//! name in the payload's layout ([`super::json::Plan`]), never by a hand-written offset. No IPC
//! here.

use predator_messages::layout::Primitive;

use super::json::Plan;

/// The schema name of the image channels.
pub const IMAGE_SCHEMA_NAME: &str = "sensor_msgs/msg/Image";

/// `sensor_msgs/msg/Image` as a `ros2msg` schema: the message, then each type it uses.
pub const IMAGE_SCHEMA: &str = "\
std_msgs/Header header
uint32 height
uint32 width
string encoding
uint8 is_bigendian
uint32 step
uint8[] data
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
";

/// Which picture a payload type holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Picture {
    /// A CNN input: `side` x `side` floats in `values`, rows top to bottom: `32FC1`.
    CnnInput {
        /// Offset of `side` (u16).
        side: usize,
        /// Offset of `values` (f32).
        values: usize,
        /// How many values the array holds.
        capacity: usize,
    },
    /// An APS frame: `width` x `height` ADC counts in `pixels`, row 0 at the bottom as jAER:
    /// `mono16`, turned upright.
    ApsFrame {
        /// Offset of `width` (u16).
        width: usize,
        /// Offset of `height` (u16).
        height: usize,
        /// Offset of `pixels` (u16).
        pixels: usize,
        /// How many pixels the array holds.
        capacity: usize,
    },
}

/// The offset and length of the array field `name` of `plan` if its elements are `p`.
fn array_of(plan: &Plan, name: &str, p: Primitive) -> Option<(usize, usize)> {
    match plan.field(name)? {
        (at, Plan::Array { element, len, .. }) if **element == Plan::Number(p) => Some((at, *len)),
        _ => None,
    }
}

/// The offset of the number field `name` of `plan` if it is `p`.
fn number(plan: &Plan, name: &str, p: Primitive) -> Option<usize> {
    match plan.field(name)? {
        (at, Plan::Number(q)) if *q == p => Some(at),
        _ => None,
    }
}

impl Picture {
    /// The picture of payloads of the type `type_name` (with the plan `plan`), if it is one.
    pub fn of(type_name: &str, plan: &Plan) -> Option<Self> {
        let name = type_name.rsplit("::").next()?;
        match name {
            "CnnInput" => {
                let (values, capacity) = array_of(plan, "values", Primitive::F32)?;
                Some(Self::CnnInput {
                    side: number(plan, "side", Primitive::U16)?,
                    values,
                    capacity,
                })
            }
            "ApsFrame" => {
                let (pixels, capacity) = array_of(plan, "pixels", Primitive::U16)?;
                Some(Self::ApsFrame {
                    width: number(plan, "width", Primitive::U16)?,
                    height: number(plan, "height", Primitive::U16)?,
                    pixels,
                    capacity,
                })
            }
            _ => None,
        }
    }

    /// The CDR `sensor_msgs/msg/Image` of one payload, stamped `stamp_ns`, or `None` when its
    /// size fields are out of range (the JSON channel still has it).
    pub fn encode(&self, payload: &[u8], stamp_ns: u64, frame_id: &str) -> Option<Vec<u8>> {
        let u16_at = |at: usize| {
            payload
                .get(at..at + 2)
                .map(|b| u16::from_ne_bytes([b[0], b[1]]) as usize)
        };
        let (width, height, encoding, data) = match *self {
            Self::CnnInput {
                side,
                values,
                capacity,
            } => {
                let side = u16_at(side)?;
                if side == 0 || side * side > capacity {
                    return None;
                }
                let bytes = payload.get(values..values + 4 * side * side)?;
                let data: Vec<u8> = bytes
                    .chunks_exact(4)
                    .flat_map(|c| f32::from_ne_bytes([c[0], c[1], c[2], c[3]]).to_le_bytes())
                    .collect();
                (side, side, "32FC1", data)
            }
            Self::ApsFrame {
                width,
                height,
                pixels,
                capacity,
            } => {
                let (w, h) = (u16_at(width)?, u16_at(height)?);
                if w == 0 || h == 0 || w * h > capacity {
                    return None;
                }
                let bytes = payload.get(pixels..pixels + 2 * w * h)?;
                let mut data = Vec::with_capacity(2 * w * h);
                // jAER's row 0 is the bottom; an image's is the top.
                for row in bytes.chunks_exact(2 * w).rev() {
                    for c in row.chunks_exact(2) {
                        data.extend_from_slice(&u16::from_ne_bytes([c[0], c[1]]).to_le_bytes());
                    }
                }
                (w, h, "mono16", data)
            }
        };
        let bytes_per_pixel = data.len() / (width * height);
        let mut cdr = Cdr::new();
        // std_msgs/Header: builtin_interfaces/Time stamp, string frame_id.
        cdr.i32((stamp_ns / 1_000_000_000) as i32);
        cdr.u32((stamp_ns % 1_000_000_000) as u32);
        cdr.string(frame_id);
        cdr.u32(height as u32);
        cdr.u32(width as u32);
        cdr.string(encoding);
        cdr.u8(0); // little endian
        cdr.u32((width * bytes_per_pixel) as u32);
        cdr.bytes(&data);
        Some(cdr.finish())
    }
}

/// A little-endian CDR (XCDR1) message, as ROS 2 writes it: the encapsulation header, then each
/// field aligned to its size from the start of the data.
struct Cdr {
    out: Vec<u8>,
}

impl Cdr {
    fn new() -> Self {
        Self {
            out: vec![0x00, 0x01, 0x00, 0x00],
        }
    }

    fn align(&mut self, n: usize) {
        while !(self.out.len() - 4).is_multiple_of(n) {
            self.out.push(0);
        }
    }

    fn u8(&mut self, v: u8) {
        self.out.push(v);
    }

    fn u32(&mut self, v: u32) {
        self.align(4);
        self.out.extend_from_slice(&v.to_le_bytes());
    }

    fn i32(&mut self, v: i32) {
        self.align(4);
        self.out.extend_from_slice(&v.to_le_bytes());
    }

    /// A string: its length with the NUL, the bytes, the NUL.
    fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.out.extend_from_slice(s.as_bytes());
        self.out.push(0);
    }

    /// A `uint8[]`: its length, the bytes.
    fn bytes(&mut self, b: &[u8]) {
        self.u32(b.len() as u32);
        self.out.extend_from_slice(b);
    }

    fn finish(self) -> Vec<u8> {
        self.out
    }
}

#[cfg(test)]
mod tests {
    use core::mem::{offset_of, size_of};

    use predator_messages::{ApsFrame, CnnInput};

    use super::super::json::Shape;
    use super::super::json::TopicJson;
    use super::*;

    fn plan(type_name: &str) -> Plan {
        match TopicJson::new("t", type_name, None, false).unwrap().shape {
            Shape::Fixed(p) => p,
            Shape::Slice { .. } => unreachable!(),
        }
    }

    /// An Image as a ROS 2 reader reads it back.
    struct Parsed {
        sec: i32,
        nsec: u32,
        frame: String,
        height: u32,
        width: u32,
        encoding: String,
        big_endian: u8,
        step: u32,
        data: Vec<u8>,
    }

    /// Reads the CDR Image back as a ROS 2 reader would, field by field.
    fn parse(cdr: &[u8]) -> Parsed {
        assert_eq!(&cdr[..4], &[0, 1, 0, 0]);
        let d = &cdr[4..];
        let mut at = 0usize;
        let u32_ = |at: &mut usize| {
            *at = at.next_multiple_of(4);
            let v = u32::from_le_bytes(d[*at..*at + 4].try_into().unwrap());
            *at += 4;
            v
        };
        let string = |at: &mut usize| {
            let n = u32_(at) as usize;
            let s = String::from_utf8(d[*at..*at + n - 1].to_vec()).unwrap();
            *at += n;
            s
        };
        let sec = u32_(&mut at) as i32;
        let nsec = u32_(&mut at);
        let frame = string(&mut at);
        let height = u32_(&mut at);
        let width = u32_(&mut at);
        let encoding = string(&mut at);
        let big_endian = d[at];
        at += 1;
        let step = u32_(&mut at);
        let n = u32_(&mut at) as usize;
        let data = d[at..at + n].to_vec();
        assert_eq!(at + n, d.len());
        Parsed {
            sec,
            nsec,
            frame,
            height,
            width,
            encoding,
            big_endian,
            step,
            data,
        }
    }

    #[test]
    fn a_cnn_input_is_a_32fc1_image_of_its_side_with_the_published_values() {
        let p = plan("predator::v1::CnnInput");
        let picture = Picture::of("predator::v1::CnnInput", &p).unwrap();
        let mut b = vec![0u8; size_of::<CnnInput>()];
        b[offset_of!(CnnInput, side)..][..2].copy_from_slice(&3u16.to_ne_bytes());
        for i in 0..9 {
            let v = i as f32 / 8.0;
            b[offset_of!(CnnInput, values) + 4 * i..][..4].copy_from_slice(&v.to_ne_bytes());
        }
        let p = parse(&picture.encode(&b, 2_500_000_001, "cnn").unwrap());
        assert_eq!((p.sec, p.nsec, p.frame.as_str()), (2, 500_000_001, "cnn"));
        assert_eq!(
            (p.height, p.width, p.encoding.as_str(), p.big_endian, p.step),
            (3, 3, "32FC1", 0, 12)
        );
        let values: Vec<f32> = p
            .data
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
            .collect();
        assert_eq!(values, (0..9).map(|i| i as f32 / 8.0).collect::<Vec<_>>());
        // A side out of range makes no image.
        b[offset_of!(CnnInput, side)..][..2].copy_from_slice(&500u16.to_ne_bytes());
        assert!(picture.encode(&b, 0, "cnn").is_none());
    }

    #[test]
    fn an_aps_frame_is_a_mono16_image_turned_upright() {
        let p = plan("predator::v1::ApsFrame");
        let picture = Picture::of("predator::v1::ApsFrame", &p).unwrap();
        let mut b = vec![0u8; size_of::<ApsFrame>()];
        b[offset_of!(ApsFrame, width)..][..2].copy_from_slice(&2u16.to_ne_bytes());
        b[offset_of!(ApsFrame, height)..][..2].copy_from_slice(&2u16.to_ne_bytes());
        // jAER order: bottom row (10, 11), then top row (20, 21).
        for (i, v) in [10u16, 11, 20, 21].iter().enumerate() {
            b[offset_of!(ApsFrame, pixels) + 2 * i..][..2].copy_from_slice(&v.to_ne_bytes());
        }
        let p = parse(&picture.encode(&b, 0, "aps").unwrap());
        assert_eq!(
            (p.height, p.width, p.encoding.as_str(), p.step),
            (2, 2, "mono16", 4)
        );
        let px: Vec<u16> = p
            .data
            .chunks_exact(2)
            .map(|c| u16::from_le_bytes([c[0], c[1]]))
            .collect();
        assert_eq!(px, [20, 21, 10, 11], "top row first");
        assert!(Picture::of("predator::v1::CnnOutput", &plan("predator::v1::CnnOutput")).is_none());
    }
}
