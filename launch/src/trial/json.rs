//! Any described payload as JSON, from its layout alone: the JSON Schema of a topic's samples,
//! and a sample's bytes as a JSON message (and back, for a replay). No payload is listed by hand:
//! the plan of a type is compiled from [`predator_messages::layout`], so a new payload is
//! recorded as soon as it is described there. No IPC here.
//!
//! A fixed-size payload is one JSON object, its fields in declaration order, nested structs as
//! objects and arrays as arrays. A slice topic (`dvs/events`) is `{"header": {...}, "events":
//! [...]}`: the user header and the elements, under the last part of the topic's name. Floats
//! that are not finite (NaN, infinities) are `null`, as JSON has no such numbers.

use std::io::Write as _;

use predator_messages::layout::{self, FieldType, Primitive, StructLayout};
use serde_json::{json, Map, Value};

/// Why a sample or a type cannot be turned into JSON (or back).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum JsonError {
    /// The type has no layout in `predator_messages::layout`.
    #[error(
        "no layout describes `{0}` (predator records only the payloads of messages/src/layout.rs)"
    )]
    Undescribed(String),
    /// A sample is shorter than its type.
    #[error("`{type_name}`: a sample of {got} bytes, the type has {want}")]
    Short {
        /// The type.
        type_name: String,
        /// Bytes the type needs.
        want: usize,
        /// Bytes the sample had.
        got: usize,
    },
    /// A slice's bytes are not a whole number of elements.
    #[error("`{type_name}`: {got} bytes are not a whole number of {size}-byte elements")]
    Ragged {
        /// The element type.
        type_name: String,
        /// The element's size.
        size: usize,
        /// Bytes the sample had.
        got: usize,
    },
    /// A JSON message does not fit the type (for a replay).
    #[error("`{path}`: {what}")]
    Mismatch {
        /// The field, dotted (`stamp.seq`, `events[3].x`).
        path: String,
        /// What is wrong with it.
        what: String,
    },
}

/// How to read one value of a type out of its bytes: the layout, resolved once.
#[derive(Debug, Clone, PartialEq)]
pub enum Plan {
    /// A number.
    Number(Primitive),
    /// `len` elements, `stride` bytes apart.
    Array {
        /// The element.
        element: Box<Plan>,
        /// How many.
        len: usize,
        /// Bytes from one to the next.
        stride: usize,
    },
    /// A struct: each field's name, offset and plan.
    Struct {
        /// The Rust struct's name.
        name: &'static str,
        /// Size in bytes.
        size: usize,
        /// The fields.
        fields: Vec<(&'static str, usize, Plan)>,
    },
}

impl Plan {
    /// The plan of the struct `layout`; nested structs are looked up among `all`.
    pub fn of(layout: &StructLayout, all: &[StructLayout]) -> Result<Self, JsonError> {
        let fields = layout
            .fields
            .iter()
            .map(|f| Ok((f.name, f.offset, Self::of_field(&f.ty, all)?)))
            .collect::<Result<_, JsonError>>()?;
        Ok(Self::Struct {
            name: layout.name,
            size: layout.size,
            fields,
        })
    }

    fn of_field(ty: &FieldType, all: &[StructLayout]) -> Result<Self, JsonError> {
        Ok(match ty {
            FieldType::Primitive(p) => Self::Number(*p),
            FieldType::Array { element, len } => Self::Array {
                element: Box::new(Self::of_field(element, all)?),
                len: *len,
                stride: element.size(),
            },
            FieldType::Struct { name, .. } => {
                let nested = all
                    .iter()
                    .find(|l| l.name == *name)
                    .ok_or_else(|| JsonError::Undescribed((*name).to_string()))?;
                Self::of(nested, all)?
            }
        })
    }

    /// Bytes one value takes.
    pub fn size(&self) -> usize {
        match self {
            Self::Number(p) => p.size(),
            Self::Array { len, stride, .. } => len * stride,
            Self::Struct { size, .. } => *size,
        }
    }

    /// The offset of the field `name` of a struct, with its plan.
    pub fn field(&self, name: &str) -> Option<(usize, &Plan)> {
        match self {
            Self::Struct { fields, .. } => fields
                .iter()
                .find(|(n, _, _)| *n == name)
                .map(|(_, offset, plan)| (*offset, plan)),
            _ => None,
        }
    }

    /// The JSON Schema of a value.
    pub fn schema(&self) -> Value {
        match self {
            Self::Number(p) => number_schema(*p),
            Self::Array { element, len, .. } => json!({
                "type": "array", "items": element.schema(), "minItems": len, "maxItems": len,
            }),
            Self::Struct { name, fields, .. } => {
                let mut properties = Map::new();
                for (field, _, plan) in fields {
                    properties.insert((*field).to_string(), plan.schema());
                }
                let required: Vec<&str> = fields.iter().map(|(n, _, _)| *n).collect();
                json!({
                    "title": name, "type": "object", "properties": properties,
                    "required": required, "additionalProperties": false,
                })
            }
        }
    }

    /// Appends the JSON of the value in `bytes` (at least [`Self::size`] long) to `out`.
    fn write(&self, bytes: &[u8], out: &mut Vec<u8>) {
        match self {
            Self::Number(p) => write_number(*p, bytes, out),
            Self::Array {
                element,
                len,
                stride,
            } => {
                out.push(b'[');
                for i in 0..*len {
                    if i > 0 {
                        out.push(b',');
                    }
                    element.write(&bytes[i * stride..], out);
                }
                out.push(b']');
            }
            Self::Struct { fields, .. } => {
                out.push(b'{');
                for (i, (name, offset, plan)) in fields.iter().enumerate() {
                    if i > 0 {
                        out.push(b',');
                    }
                    out.push(b'"');
                    out.extend_from_slice(name.as_bytes());
                    out.extend_from_slice(b"\":");
                    plan.write(&bytes[*offset..], out);
                }
                out.push(b'}');
            }
        }
    }

    /// Writes `value` into `bytes` (at least [`Self::size`] long) by the plan; `path` names the
    /// place in errors. Bytes the plan does not cover (padding) are left as they are.
    fn fill(&self, value: &Value, bytes: &mut [u8], path: &str) -> Result<(), JsonError> {
        let mismatch = |what: String| JsonError::Mismatch {
            path: path.to_string(),
            what,
        };
        match self {
            Self::Number(p) => fill_number(*p, value, bytes).map_err(mismatch),
            Self::Array {
                element,
                len,
                stride,
            } => {
                let items = value
                    .as_array()
                    .ok_or_else(|| mismatch(format!("not an array: {value}")))?;
                if items.len() != *len {
                    return Err(mismatch(format!(
                        "{} items, the type has {len}",
                        items.len()
                    )));
                }
                for (i, item) in items.iter().enumerate() {
                    element.fill(item, &mut bytes[i * stride..], &format!("{path}[{i}]"))?;
                }
                Ok(())
            }
            Self::Struct { fields, .. } => {
                let object = value
                    .as_object()
                    .ok_or_else(|| mismatch(format!("not an object: {value}")))?;
                for (name, offset, plan) in fields {
                    let field = object
                        .get(*name)
                        .ok_or_else(|| mismatch(format!("no field `{name}`")))?;
                    let at = if path.is_empty() {
                        (*name).to_string()
                    } else {
                        format!("{path}.{name}")
                    };
                    plan.fill(field, &mut bytes[*offset..], &at)?;
                }
                Ok(())
            }
        }
    }
}

fn number_schema(p: Primitive) -> Value {
    match p {
        Primitive::F32 | Primitive::F64 => json!({ "type": ["number", "null"] }),
        Primitive::U8 => json!({ "type": "integer", "minimum": 0, "maximum": u8::MAX }),
        Primitive::U16 => json!({ "type": "integer", "minimum": 0, "maximum": u16::MAX }),
        Primitive::U32 => json!({ "type": "integer", "minimum": 0, "maximum": u32::MAX }),
        Primitive::U64 => json!({ "type": "integer", "minimum": 0, "maximum": u64::MAX }),
        Primitive::I32 => {
            json!({ "type": "integer", "minimum": i32::MIN, "maximum": i32::MAX })
        }
        Primitive::I64 => {
            json!({ "type": "integer", "minimum": i64::MIN, "maximum": i64::MAX })
        }
    }
}

/// The `N` bytes at the start of `bytes`.
fn take<const N: usize>(bytes: &[u8]) -> [u8; N] {
    let mut a = [0u8; N];
    a.copy_from_slice(&bytes[..N]);
    a
}

fn write_number(p: Primitive, bytes: &[u8], out: &mut Vec<u8>) {
    // Writing into a Vec cannot fail.
    let _ = match p {
        Primitive::U8 => write!(out, "{}", bytes[0]),
        Primitive::U16 => write!(out, "{}", u16::from_ne_bytes(take(bytes))),
        Primitive::U32 => write!(out, "{}", u32::from_ne_bytes(take(bytes))),
        Primitive::U64 => write!(out, "{}", u64::from_ne_bytes(take(bytes))),
        Primitive::I32 => write!(out, "{}", i32::from_ne_bytes(take(bytes))),
        Primitive::I64 => write!(out, "{}", i64::from_ne_bytes(take(bytes))),
        Primitive::F32 => {
            let v = f32::from_ne_bytes(take(bytes));
            if v.is_finite() {
                write!(out, "{v}")
            } else {
                write!(out, "null")
            }
        }
        Primitive::F64 => {
            let v = f64::from_ne_bytes(take(bytes));
            if v.is_finite() {
                write!(out, "{v}")
            } else {
                write!(out, "null")
            }
        }
    };
}

fn fill_number(p: Primitive, value: &Value, bytes: &mut [u8]) -> Result<(), String> {
    fn int<T: TryFrom<i128>>(value: &Value) -> Result<T, String> {
        let wide = value
            .as_u64()
            .map(i128::from)
            .or_else(|| value.as_i64().map(i128::from))
            .ok_or_else(|| format!("not an integer: {value}"))?;
        T::try_from(wide).map_err(|_| format!("{value} is out of range"))
    }
    fn float(value: &Value) -> Result<f64, String> {
        match value {
            Value::Null => Ok(f64::NAN),
            v => v.as_f64().ok_or_else(|| format!("not a number: {v}")),
        }
    }
    let mut put = |b: &[u8]| bytes[..b.len()].copy_from_slice(b);
    match p {
        Primitive::U8 => put(&int::<u8>(value)?.to_ne_bytes()),
        Primitive::U16 => put(&int::<u16>(value)?.to_ne_bytes()),
        Primitive::U32 => put(&int::<u32>(value)?.to_ne_bytes()),
        Primitive::U64 => put(&int::<u64>(value)?.to_ne_bytes()),
        Primitive::I32 => put(&int::<i32>(value)?.to_ne_bytes()),
        Primitive::I64 => put(&int::<i64>(value)?.to_ne_bytes()),
        Primitive::F32 => put(&(float(value)? as f32).to_ne_bytes()),
        Primitive::F64 => put(&float(value)?.to_ne_bytes()),
    }
    Ok(())
}

/// The shape of a topic's samples.
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    /// One fixed-size payload.
    Fixed(Plan),
    /// A slice of elements with a user header, the elements under `key`.
    Slice {
        /// The user header's plan.
        header: Plan,
        /// The element's plan.
        element: Plan,
        /// The JSON key of the elements (`events` for `dvs/events`).
        key: String,
    },
}

/// How a topic's samples become JSON: its schema, and its encoder.
#[derive(Debug, Clone, PartialEq)]
pub struct TopicJson {
    /// The payload's type name (the element's, for a slice).
    pub type_name: String,
    /// The shape.
    pub shape: Shape,
    /// Where the stamp's `seq`, `origin_host_ns` and `published_host_ns` lie (in the payload,
    /// or in a slice's header), when the type has a `stamp`.
    stamp: Option<[usize; 3]>,
}

/// Where `plan`'s `stamp.seq`, `stamp.origin_host_ns` and `stamp.published_host_ns` lie.
fn stamp_offsets(plan: &Plan) -> Option<[usize; 3]> {
    let (at, stamp) = plan.field("stamp")?;
    let mut offsets = [0; 3];
    for (o, name) in offsets
        .iter_mut()
        .zip(["seq", "origin_host_ns", "published_host_ns"])
    {
        match stamp.field(name)? {
            (off, Plan::Number(Primitive::U64)) => *o = at + off,
            _ => return None,
        }
    }
    Some(offsets)
}

impl TopicJson {
    /// The JSON of topic `topic` whose payload type is `payload_type` (the element's, for a
    /// slice) with the user header `header_type` (`None` or `()` for none).
    pub fn new(
        topic: &str,
        payload_type: &str,
        header_type: Option<&str>,
        slice: bool,
    ) -> Result<Self, JsonError> {
        let all = layout::all();
        let plan_of = |type_name: &str| {
            all.iter()
                .find(|l| l.type_name == type_name)
                .ok_or_else(|| JsonError::Undescribed(type_name.to_string()))
                .and_then(|l| Plan::of(l, &all))
        };
        let element = plan_of(payload_type)?;
        let (shape, stamp) = if slice {
            let header = match header_type {
                Some(h) if h != "()" => plan_of(h)?,
                _ => Plan::Struct {
                    name: "NoHeader",
                    size: 0,
                    fields: Vec::new(),
                },
            };
            let stamp = stamp_offsets(&header);
            let key = topic.rsplit('/').next().unwrap_or(topic).to_string();
            (
                Shape::Slice {
                    header,
                    element,
                    key,
                },
                stamp,
            )
        } else {
            let stamp = stamp_offsets(&element);
            (Shape::Fixed(element), stamp)
        };
        Ok(Self {
            type_name: payload_type.to_string(),
            shape,
            stamp,
        })
    }

    /// The JSON Schema of one message, as the MCAP schema record holds it.
    pub fn schema(&self) -> Value {
        let mut schema = match &self.shape {
            Shape::Fixed(plan) => plan.schema(),
            Shape::Slice {
                header,
                element,
                key,
            } => json!({
                "type": "object",
                "properties": { "header": header.schema(), key.as_str(): {
                    "type": "array", "items": element.schema(),
                }},
                "required": ["header", key],
                "additionalProperties": false,
            }),
        };
        if let Value::Object(m) = &mut schema {
            m.insert(
                "$schema".into(),
                json!("https://json-schema.org/draft/2020-12/schema"),
            );
            m.insert("title".into(), json!(self.type_name));
        }
        schema
    }

    /// The sample's `seq` and `origin_host_ns`, when its type has a stamp. `header` is the user
    /// header's bytes (empty for a fixed-size payload), `payload` the payload's.
    pub fn stamp(&self, header: &[u8], payload: &[u8]) -> Option<(u64, u64)> {
        let [seq, origin, _] = self.stamp?;
        let bytes = match self.shape {
            Shape::Fixed(_) => payload,
            Shape::Slice { .. } => header,
        };
        (bytes.len() >= seq.max(origin) + 8).then(|| {
            (
                u64::from_ne_bytes(take(&bytes[seq..])),
                u64::from_ne_bytes(take(&bytes[origin..])),
            )
        })
    }

    /// Writes a new stamp into a sample's bytes (a replay's own `seq` and host times; the
    /// sensor time `origin_t_us` stays). False when the type has no stamp.
    pub fn restamp(
        &self,
        header: &mut [u8],
        payload: &mut [u8],
        seq: u64,
        origin_host_ns: u64,
        published_host_ns: u64,
    ) -> bool {
        let Some(offsets) = self.stamp else {
            return false;
        };
        let bytes = match self.shape {
            Shape::Fixed(_) => payload,
            Shape::Slice { .. } => header,
        };
        if bytes.len() < offsets.iter().max().copied().unwrap_or(0) + 8 {
            return false;
        }
        for (at, v) in offsets.iter().zip([seq, origin_host_ns, published_host_ns]) {
            bytes[*at..*at + 8].copy_from_slice(&v.to_ne_bytes());
        }
        true
    }

    /// Appends the JSON message of one sample to `out`.
    pub fn encode(
        &self,
        header: &[u8],
        payload: &[u8],
        out: &mut Vec<u8>,
    ) -> Result<(), JsonError> {
        let short = |plan: &Plan, got: usize| JsonError::Short {
            type_name: self.type_name.clone(),
            want: plan.size(),
            got,
        };
        match &self.shape {
            Shape::Fixed(plan) => {
                if payload.len() < plan.size() {
                    return Err(short(plan, payload.len()));
                }
                plan.write(payload, out);
            }
            Shape::Slice {
                header: head,
                element,
                key,
            } => {
                if header.len() < head.size() {
                    return Err(short(head, header.len()));
                }
                let size = element.size();
                if size == 0 || !payload.len().is_multiple_of(size) {
                    return Err(JsonError::Ragged {
                        type_name: self.type_name.clone(),
                        size,
                        got: payload.len(),
                    });
                }
                out.extend_from_slice(b"{\"header\":");
                head.write(header, out);
                out.extend_from_slice(b",\"");
                out.extend_from_slice(key.as_bytes());
                out.extend_from_slice(b"\":[");
                for (i, e) in payload.chunks_exact(size).enumerate() {
                    if i > 0 {
                        out.push(b',');
                    }
                    element.write(e, out);
                }
                out.extend_from_slice(b"]}");
            }
        }
        Ok(())
    }

    /// The bytes of a JSON message: the user header's (empty for a fixed-size payload) and the
    /// payload's (every element's, for a slice). Padding is zero.
    pub fn decode(&self, message: &Value) -> Result<(Vec<u8>, Vec<u8>), JsonError> {
        match &self.shape {
            Shape::Fixed(plan) => {
                let mut payload = vec![0u8; plan.size()];
                plan.fill(message, &mut payload, "")?;
                Ok((Vec::new(), payload))
            }
            Shape::Slice {
                header: head,
                element,
                key,
            } => {
                let mut header = vec![0u8; head.size()];
                let h = message.get("header").ok_or_else(|| JsonError::Mismatch {
                    path: String::new(),
                    what: "no field `header`".into(),
                })?;
                head.fill(h, &mut header, "header")?;
                let items = message
                    .get(key.as_str())
                    .and_then(Value::as_array)
                    .ok_or_else(|| JsonError::Mismatch {
                        path: key.clone(),
                        what: "no array".into(),
                    })?;
                let size = element.size();
                let mut payload = vec![0u8; size * items.len()];
                for (i, item) in items.iter().enumerate() {
                    element.fill(item, &mut payload[i * size..], &format!("{key}[{i}]"))?;
                }
                Ok((header, payload))
            }
        }
    }
}

#[cfg(test)]
#[path = "json_tests.rs"]
mod tests;
