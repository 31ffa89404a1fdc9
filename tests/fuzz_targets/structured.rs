//! Structure-aware inputs: the fuzzer's bytes are read as choices (`arbitrary::Unstructured`)
//! that build a well-formed file of the format, so that mutations explore what lies past its
//! framing — the graph checker behind the RON syntax, the camera-message decoders and frame pairing
//! behind MCAP's chunks, CRCs and compression — which flipping bytes of a whole file rarely reaches.

use arbitrary::{Result, Unstructured};
use ron::Value;
use ron::value::Number;
use sharpy_runtime::{NodeKind, ParamKind, ParamSpec};
use std::any::TypeId;
use std::collections::BTreeMap;

/// The fuzzer's choices, and how often a generated field is broken on purpose: chosen once per
/// input (never, 1 in 64, 1 in 16 or 1 in 4), so that some inputs are well-formed throughout and
/// get deep, and others test the checks on the way.
pub struct Gen<'a, 'b> {
    u: &'b mut Unstructured<'a>,
    odds: u32,
}

impl<'a, 'b> Gen<'a, 'b> {
    /// Reads the breaking odds from the input's first choice.
    pub fn new(u: &'b mut Unstructured<'a>) -> Result<Self> {
        let odds = [0, 64, 16, 4][u.int_in_range(0..=3usize)?];
        Ok(Gen { u, odds })
    }

    /// Whether to break this field.
    fn broken(&mut self) -> Result<bool> {
        Ok(self.odds > 0 && self.u.ratio(1, self.odds)?)
    }

    /// A number in `range`.
    fn int<T: arbitrary::unstructured::Int>(&mut self, range: std::ops::RangeInclusive<T>) -> Result<T> {
        self.u.int_in_range(range)
    }

    /// Any value of `T`.
    fn any<T: for<'x> arbitrary::Arbitrary<'x>>(&mut self) -> Result<T> {
        self.u.arbitrary()
    }

    /// One of `items`.
    fn pick<'i, T>(&mut self, items: &'i [T]) -> Result<&'i T> {
        self.u.choose(items)
    }

    /// One of `usual`, or (broken, or nothing usual) any short text.
    fn name(&mut self, usual: &[&str]) -> Result<String> {
        if usual.is_empty() || self.broken()? {
            let s: String = self.any()?;
            return Ok(s.chars().take(24).collect());
        }
        Ok(self.pick(usual)?.to_string())
    }

    /// A number at the edges of what a check must get right.
    fn edgy_float(&mut self) -> Result<f64> {
        Ok(match self.int(0..=7)? {
            0 => 0.0,
            1 => -1.0,
            2 => f64::INFINITY,
            3 => f64::NAN,
            4 => 1e300,
            5 => f64::MIN_POSITIVE,
            _ => self.any()?,
        })
    }
}

/// A parameter value within its declaration (type and range), or, broken, any RON value (nested
/// lists and maps up to `depth`).
fn value(g: &mut Gen<'_, '_>, spec: Option<&ParamSpec>, depth: u32) -> Result<Value> {
    if let Some(spec) = spec
        && !g.broken()?
    {
        let float = |x: f64| Value::Number(Number::F64(x.into()));
        return Ok(match &spec.kind {
            ParamKind::Bool => Value::Bool(g.any()?),
            ParamKind::Int { min, max } => {
                let lo = (*min).max(-1000);
                Value::Number(Number::I64(g.int(lo..=(*max).min(100_000).max(lo))?))
            }
            ParamKind::Float { min, max } => {
                let (lo, hi) = (min.max(-1e3), max.min(1e5));
                float(lo + (hi - lo) * g.int(0..=1000u32)? as f64 / 1000.0)
            }
            ParamKind::FloatList { len } => {
                let n = match len {
                    Some(n) => *n,
                    None => g.int(0..=6)?,
                };
                Value::Seq(
                    (0..n)
                        .map(|_| Ok(float(g.int(0..=100u32)? as f64 / 10.0)))
                        .collect::<Result<_>>()?,
                )
            }
            ParamKind::Choice(options) => Value::String(g.name(options)?),
            ParamKind::Str | ParamKind::Path => {
                Value::String(g.name(&["x.jsonl", "/dev/null", "../outside", "a/b/c.mcap", "results"])?)
            }
        });
    }
    Ok(match g.int(0..=6)? {
        0 => Value::Bool(g.any()?),
        1 => Value::Number(Number::I64(g.any()?)),
        2 => Value::Number(Number::F64(g.edgy_float()?.into())),
        3 => Value::Unit,
        4 if depth > 0 => {
            let n = g.int(0..=4)?;
            Value::Seq((0..n).map(|_| value(g, None, depth - 1)).collect::<Result<_>>()?)
        }
        5 if depth > 0 => {
            let mut m = ron::Map::new();
            for _ in 0..g.int(0..=3)? {
                m.insert(Value::String(g.name(&["a", "b"])?), value(g, None, depth - 1)?);
            }
            Value::Map(m)
        }
        _ => Value::String(g.name(&["right", "both", "lm", "tour", ""])?),
    })
}

/// RON text of a value (`ron` escapes what needs it).
fn ron_text(v: &Value) -> String {
    ron::to_string(v).unwrap_or_else(|_| "()".into())
}

/// A graph file built from the registry — node kinds, parameter names and port names mostly real
/// (unique ids, required parameters given, edges between ports of one type), their values and
/// wiring chosen by the fuzzer — and `--set` overrides of the same kind.
pub fn graph_file(
    g: &mut Gen<'_, '_>,
    registry: &sharpy_graph::Registry,
) -> Result<(String, Vec<sharpy_graph::Override>)> {
    let kinds: Vec<&NodeKind> = registry.kinds().collect();
    let ids = [
        "source", "detect", "match", "init", "refine", "unc", "sink", "a", "b", "c",
    ];
    let mut nodes: Vec<(String, Option<&NodeKind>)> = Vec::new();
    let mut decls = Vec::new();
    for i in 0..g.int(0..=ids.len())? {
        let kind = if g.broken()? { None } else { Some(*g.pick(&kinds)?) };
        let kind_name = match kind {
            Some(k) => k.name.to_string(),
            None => g.name(&[])?,
        };
        let id = if g.broken()? {
            g.name(&ids)?
        } else {
            ids[i].to_string()
        };
        let mut params = ron::Map::new();
        if let Some(k) = kind {
            for spec in &k.params {
                // Required ones always (unless broken), the others now and then.
                let wanted = if spec.default.is_none() {
                    !g.broken()?
                } else {
                    g.int(0..=5)? == 0
                };
                if wanted {
                    params.insert(Value::String(spec.name.into()), value(g, Some(spec), 3)?);
                }
            }
        }
        if g.broken()? {
            let pname = g.name(&["frames", "side", "solvr"])?;
            params.insert(Value::String(pname), value(g, None, 3)?);
        }
        decls.push(format!(
            "(id: {}, kind: {}, params: {})",
            ron_text(&Value::String(id.clone())),
            ron_text(&Value::String(kind_name)),
            ron_text(&Value::Map(params))
        ));
        nodes.push((id, kind));
    }
    // Every node's ports with their node's position and type, for wiring.
    let ports = |output: bool| -> Vec<(String, usize, TypeId, bool)> {
        let mut v = Vec::new();
        for (n, (id, kind)) in nodes.iter().enumerate() {
            let Some(k) = kind else { continue };
            if output {
                v.extend(
                    k.outputs
                        .iter()
                        .map(|p| (format!("{id}.{}", p.name), n, p.ty.id, false)),
                );
            } else {
                v.extend(
                    k.inputs
                        .iter()
                        .map(|p| (format!("{id}.{}", p.name), n, p.ty.id, p.required)),
                );
            }
        }
        v
    };
    let (outputs, mut inputs) = (ports(true), ports(false));
    let mut edges = Vec::new();
    fn edge(
        g: &mut Gen<'_, '_>,
        edges: &mut Vec<String>,
        from: String,
        to: String,
        delay: u32,
    ) -> Result<()> {
        let capacity = if g.int(0..=5)? == 0 {
            let c = if g.broken()? { 0 } else { g.int(1..=5usize)? };
            format!(", capacity: Some({c})")
        } else {
            String::new()
        };
        edges.push(format!(
            "(from: {}, to: {}, delay: {delay}{capacity})",
            ron_text(&Value::String(from)),
            ron_text(&Value::String(to))
        ));
        Ok(())
    }
    type Port = (String, usize, TypeId, bool);
    // Connects `inputs[i]` from an output of its type: an earlier node's, or a later one's over
    // a one-frame delay (a feedback edge), as a well-formed graph has it.
    fn connect(
        g: &mut Gen<'_, '_>,
        edges: &mut Vec<String>,
        outputs: &[Port],
        inputs: &mut Vec<Port>,
        i: usize,
    ) -> Result<()> {
        let (to, node, ty, _) = inputs.swap_remove(i);
        let from: Vec<&Port> = outputs.iter().filter(|o| o.2 == ty && o.1 != node).collect();
        if from.is_empty() {
            return Ok(());
        }
        let o = g.pick(&from)?;
        let delay = if o.1 < node { 0 } else { 1 };
        edge(g, edges, o.0.clone(), to, delay)
    }
    for _ in 0..g.int(0..=8)? {
        if g.broken()? {
            let from = g.name(&["source.frame", "x.y", "nodot", "a.b.c"])?;
            let to = g.name(&["detect.frame", "x.y", ".", "a."])?;
            let delay = g.int(0..=3)?;
            edge(g, &mut edges, from, to, delay)?;
        } else if !inputs.is_empty() {
            let i = g.int(0..=inputs.len() - 1)?;
            connect(g, &mut edges, &outputs, &mut inputs, i)?;
        }
    }
    // Every required input connected, unless broken.
    while let Some(i) = inputs.iter().position(|p| p.3) {
        if g.broken()? {
            inputs.swap_remove(i);
        } else {
            connect(g, &mut edges, &outputs, &mut inputs, i)?;
        }
    }
    let threads = if g.int(0..=3)? == 0 {
        let t = if g.broken()? { 0 } else { g.int(1..=9usize)? };
        format!("threads: {t},")
    } else {
        String::new()
    };
    let text = format!(
        "({threads} nodes: [{}], edges: [{}])",
        decls.join(", "),
        edges.join(", ")
    );
    let mut overrides = Vec::new();
    for _ in 0..g.int(0..=3)? {
        let (node, kind) = if nodes.is_empty() || g.broken()? {
            (g.name(&ids)?, None)
        } else {
            let (id, k) = g.pick(&nodes)?;
            (id.clone(), *k)
        };
        let spec = match kind {
            Some(k) if !k.params.is_empty() && !g.broken()? => Some(g.pick(&k.params)?),
            _ => None,
        };
        let param = match spec {
            Some(s) => s.name.to_string(),
            None => g.name(&["solvr"])?,
        };
        let v = value(g, spec, 1)?;
        if let Ok(o) = format!("{node}.{param}={}", ron_text(&v)).parse() {
            overrides.push(o);
        }
    }
    Ok((text, overrides))
}

/// The camera channels a recording may have, as (schema name, schema encoding, message encoding),
/// in pairs of image and calibration per wire format; then some the reader must pass over.
const CHANNELS: &[(&str, &str, &str)] = &[
    ("sensor_msgs/msg/Image", "ros2msg", "cdr"),
    ("sensor_msgs/msg/CameraInfo", "ros2msg", "cdr"),
    ("foxglove.RawImage", "protobuf", "protobuf"),
    ("foxglove.CameraCalibration", "protobuf", "protobuf"),
    ("foxglove.RawImage", "jsonschema", "json"),
    ("foxglove.CameraCalibration", "jsonschema", "json"),
    ("foxglove.CompressedImage", "protobuf", "protobuf"),
    ("std_msgs/msg/String", "ros2msg", "cdr"),
];

const TOPICS: &[&str] = &["/camera/color", "/camera/depth", "/camera/calibration", "/other"];
const ENCODINGS: &[&str] = &[
    "rgb8", "bgr8", "rgba8", "bgra8", "mono8", "16UC1", "mono16", "32FC1", "8UC3", "",
];

/// The camera of a generated recording: what its colour, depth and calibration messages agree on
/// unless a field is broken.
struct Camera {
    width: u32,
    height: u32,
    color: String,
}

/// A side of an image: the camera's, or (broken) a small or absurd one.
fn size(g: &mut Gen<'_, '_>, camera: &Camera) -> Result<(u32, u32)> {
    if !g.broken()? {
        return Ok((camera.width, camera.height));
    }
    let side = |g: &mut Gen<'_, '_>| -> Result<u32> {
        Ok(if g.int(0..=3)? == 0 {
            g.any()?
        } else {
            g.int(0..=12)?
        })
    };
    Ok((side(g)?, side(g)?))
}

/// An image message's fields, consistent with the camera and its topic (step = width × bytes per
/// pixel, data = step × height) unless broken; the data is capped to keep runs fast.
struct ImageFields {
    stamp: u64,
    width: u32,
    height: u32,
    encoding: String,
    step: u32,
    big_endian: bool,
    data: Vec<u8>,
}

fn image_fields(g: &mut Gen<'_, '_>, stamp: u64, camera: &Camera, topic: &str) -> Result<ImageFields> {
    let (width, height) = size(g, camera)?;
    let encoding = match topic {
        _ if g.broken()? => g.name(ENCODINGS)?,
        "/camera/color" => camera.color.clone(),
        "/camera/depth" => "16UC1".into(),
        _ => g.name(ENCODINGS)?,
    };
    let bpp = match encoding.as_str() {
        "rgb8" | "bgr8" | "8UC3" => 3,
        "rgba8" | "bgra8" | "32FC1" => 4,
        "16UC1" | "mono16" => 2,
        _ => 1,
    };
    let step = if g.broken()? {
        g.any()?
    } else {
        width.saturating_mul(bpp)
    };
    let len = if g.broken()? {
        g.int(0..=64)?
    } else {
        (step as usize).saturating_mul(height as usize).min(1 << 14)
    };
    let mut data = vec![0u8; len];
    g.u.fill_buffer(&mut data)?;
    Ok(ImageFields {
        stamp,
        width,
        height,
        encoding,
        step,
        big_endian: g.broken()?,
        data,
    })
}

/// A calibration's K: the pinhole of the camera, with degenerate entries when broken.
fn k_matrix(g: &mut Gen<'_, '_>, camera: &Camera) -> Result<Vec<f64>> {
    let (cx, cy) = (camera.width as f64 / 2.0, camera.height as f64 / 2.0);
    let mut k = vec![40.0, 0.0, cx, 0.0, 40.0, cy, 0.0, 0.0, 1.0];
    if g.broken()? {
        let i = g.int(0..=8)?;
        k[i] = g.edgy_float()?;
    }
    if g.broken()? {
        k.truncate(g.int(0..=8)?);
    }
    Ok(k)
}

/// A protobuf timestamp of `ns`.
fn proto_time(ns: u64) -> foxglove::schemas::Timestamp {
    let sec = u32::try_from(ns / 1_000_000_000).unwrap_or(u32::MAX);
    foxglove::schemas::Timestamp::new_checked(sec, (ns % 1_000_000_000) as u32).unwrap_or_default()
}

/// One message's payload on a channel of `CHANNELS[c]` and `topic`: a well-formed message of the
/// channel's type, or (broken) raw bytes.
fn payload(g: &mut Gen<'_, '_>, c: usize, stamp: u64, camera: &Camera, topic: &str) -> Result<Vec<u8>> {
    use base64::Engine;
    use foxglove::Encode;
    if g.broken()? {
        let n = g.int(0..=64)?;
        return g.u.bytes(n).map(<[u8]>::to_vec);
    }
    let (schema, _, encoding) = CHANNELS[c];
    let image = schema.ends_with("Image");
    Ok(match (encoding, image) {
        ("cdr", true) => {
            let f = image_fields(g, stamp, camera, topic)?;
            let mut w = sharpy_io::cdr::CdrWriter::default();
            w.time_ns(f.stamp);
            w.string("camera");
            w.u32(f.height);
            w.u32(f.width);
            w.string(&f.encoding);
            w.u8(f.big_endian as u8);
            w.u32(f.step);
            w.bytes(&f.data);
            w.finish()
        }
        ("cdr", false) => {
            let (width, height) = size(g, camera)?;
            let mut k = k_matrix(g, camera)?;
            k.resize(9, 0.0);
            let mut w = sharpy_io::cdr::CdrWriter::default();
            w.time_ns(stamp);
            w.string("camera");
            w.u32(height);
            w.u32(width);
            w.string("plumb_bob");
            w.f64_seq(&[0.0; 5]);
            w.f64_array(&k);
            w.f64_array(&[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]);
            w.f64_array(&[0.0; 12]);
            w.finish()
        }
        ("protobuf", true) => {
            let f = image_fields(g, stamp, camera, topic)?;
            let m = foxglove::schemas::RawImage {
                timestamp: Some(proto_time(f.stamp)),
                frame_id: "camera".into(),
                width: f.width,
                height: f.height,
                encoding: f.encoding,
                step: f.step,
                data: f.data.into(),
            };
            let mut b = Vec::new();
            let _ = m.encode(&mut b);
            b
        }
        ("protobuf", false) => {
            let (width, height) = size(g, camera)?;
            let m = foxglove::schemas::CameraCalibration {
                timestamp: Some(proto_time(stamp)),
                frame_id: "camera".into(),
                width,
                height,
                k: k_matrix(g, camera)?,
                ..Default::default()
            };
            let mut b = Vec::new();
            let _ = m.encode(&mut b);
            b
        }
        (_, true) => {
            let f = image_fields(g, stamp, camera, topic)?;
            serde_json::json!({
                "timestamp": {"sec": f.stamp / 1_000_000_000, "nsec": f.stamp % 1_000_000_000},
                "width": f.width, "height": f.height, "encoding": f.encoding, "step": f.step,
                "data": base64::engine::general_purpose::STANDARD.encode(&f.data),
            })
            .to_string()
            .into_bytes()
        }
        (_, false) => {
            let (width, height) = size(g, camera)?;
            // JSON has no NaN or infinity: those become null.
            let k: Vec<serde_json::Value> = k_matrix(g, camera)?
                .into_iter()
                .map(serde_json::Value::from)
                .collect();
            serde_json::json!({
                "timestamp": {"sec": stamp / 1_000_000_000, "nsec": 0},
                "width": width, "height": height, "K": k,
            })
            .to_string()
            .into_bytes()
        }
    })
}

/// A complete MCAP file written by the mcap crate's writer: a camera (colour, depth and
/// calibration in one wire format) and up to two more channels of `CHANNELS`, up to 8 frames of
/// messages, chunked or not, compressed or not.
pub fn mcap_file(g: &mut Gen<'_, '_>) -> Result<Vec<u8>> {
    let compression = match g.int(0..=2)? {
        0 => None,
        1 => Some(mcap::Compression::Zstd),
        _ => Some(mcap::Compression::Lz4),
    };
    let opts = mcap::WriteOptions::new()
        .compression(compression)
        .use_chunks(g.int(0..=3)? > 0)
        .chunk_size(Some(g.int(64..=65536)?));
    let Ok(mut w) = opts.create(std::io::Cursor::new(Vec::new())) else {
        return Err(arbitrary::Error::IncorrectFormat);
    };
    let mut channels = Vec::new();
    let mut add = |w: &mut mcap::Writer<std::io::Cursor<Vec<u8>>>, c: usize, topic: &str| {
        let (schema, schema_encoding, message_encoding) = CHANNELS[c];
        let id = w
            .add_schema(schema, schema_encoding, b"")
            .and_then(|s| w.add_channel(s, topic, message_encoding, &BTreeMap::new()));
        if let Ok(id) = id {
            channels.push((id, c, topic.to_string()));
        }
    };
    if !g.broken()? {
        let wire = 2 * g.int(0..=2usize)?;
        add(&mut w, wire, "/camera/color");
        add(&mut w, wire, "/camera/depth");
        add(&mut w, wire + 1, "/camera/calibration");
    }
    for _ in 0..g.int(0..=2)? {
        let c = g.int(0..=CHANNELS.len() - 1)?;
        let topic = g.name(TOPICS)?;
        add(&mut w, c, &topic);
    }
    let camera = Camera {
        width: g.int(1..=12)?,
        height: g.int(1..=12)?,
        color: g.name(&["rgb8", "bgr8", "rgba8", "bgra8"])?,
    };
    // Frame by frame, 33 ms apart, a message on every channel at the frame's time (calibrations
    // on the first frame and now and then); broken: a time back, anywhere, a channel left out.
    let mut t: u64 = 1_000_000_000;
    let mut seq = 0u32;
    'frames: for frame in 0..g.int(0..=8u32)? {
        t = match g.broken()? {
            true if g.any()? => t.saturating_sub(g.int(1..=100_000_000)?),
            true => g.any()?,
            false => t.saturating_add(33_000_000),
        };
        for (channel_id, c, topic) in &channels {
            let calibration = !CHANNELS[*c].0.ends_with("Image");
            if (calibration && frame > 0 && g.int(0..=3)? > 0) || g.broken()? {
                continue;
            }
            let stamp = if g.broken()? { g.any()? } else { t };
            let data = payload(g, *c, stamp, &camera, topic)?;
            let header = mcap::records::MessageHeader {
                channel_id: *channel_id,
                sequence: seq,
                log_time: t,
                publish_time: t,
            };
            seq += 1;
            if w.write_to_known_channel(&header, &data).is_err() {
                break 'frames;
            }
        }
    }
    if w.finish().is_err() {
        return Err(arbitrary::Error::IncorrectFormat);
    }
    Ok(w.into_inner().into_inner())
}
