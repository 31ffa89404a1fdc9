//! Loading an ONNX detector with tract and checking it against the contract (see the module docs
//! of [`super`]): the input `image` [1, 3, H, W] f32 (RGB) or the inputs `image` and `depth`
//! [1, 1, H, W] f32 (RGB-D), and the outputs of the `dense` or the `yolact` layout. The input
//! shapes are fixed before tract optimises the model, once.

use super::decode::{Planes, YolactRaw};
use std::path::Path;
use tract::prelude::*;
use tract_linalg::multithread::{Executor, multithread_tract_scope};

/// Which output layout a model follows, chosen from its output names.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Layout {
    /// `logits` [1, 3, Ho, Wo] and `correspondence` [1, 3, Hc, Wc].
    Dense,
    /// `loc`, `conf`, `mask_coeff`, `proto`, `priors` and `correspondence`.
    Yolact,
}

/// The outputs of one inference, in the layout's terms.
#[derive(Clone, Debug, PartialEq)]
pub enum RawOutputs {
    /// Dense layout: logits (3 planes) and the correspondence map (3 planes).
    Dense {
        /// Background / left / right logits.
        logits: Planes,
        /// Correspondence map.
        correspondence: Planes,
    },
    /// Yolact layout: the raw tensors and the correspondence map.
    Yolact {
        /// Boxes, scores, coefficients, prototypes, priors.
        raw: YolactRaw,
        /// Correspondence map.
        correspondence: Planes,
    },
}

impl RawOutputs {
    /// Whether every value the model produced is finite.
    pub fn is_finite(&self) -> bool {
        let finite = |v: &[f32]| v.iter().all(|x| x.is_finite());
        match self {
            Self::Dense {
                logits,
                correspondence,
            } => finite(&logits.data) && finite(&correspondence.data),
            Self::Yolact { raw, correspondence } => {
                [&raw.loc, &raw.conf, &raw.mask_coeff, &raw.proto, &raw.priors]
                    .iter()
                    .all(|v| finite(v))
                    && finite(&correspondence.data)
            }
        }
    }
}

/// A panic hook that stays silent on a thread while it parses a model (and passes every other
/// panic to the hook it replaced).
mod quiet_panics {
    use std::cell::Cell;
    use std::sync::Once;

    thread_local! {
        /// Whether this thread's panics are expected and caught.
        pub static QUIET: Cell<bool> = const { Cell::new(false) };
    }

    /// Wraps the process's panic hook, once.
    pub fn install() {
        static ONCE: Once = Once::new();
        ONCE.call_once(|| {
            let previous = std::panic::take_hook();
            std::panic::set_hook(Box::new(move |info| {
                if !QUIET.with(Cell::get) {
                    previous(info);
                }
            }));
        });
    }
}

/// A loaded, checked and optimised detector network.
#[derive(Debug)]
pub struct NetworkModel {
    runnable: Runnable,
    layout: Layout,
    /// Output index per contract name, in the order of [`Layout`]'s tensors.
    outputs: Vec<(String, usize, Vec<usize>)>,
    width: usize,
    height: usize,
    /// Where the model takes the depth plane (the RGB-D contract): `depth`'s input index (`image`
    /// is the other one); `None` for an RGB model.
    depth_at: Option<usize>,
    /// tract's matrix-multiply executor: one thread, or a private pool.
    executor: Executor,
}

fn e(msg: impl std::fmt::Display) -> String {
    msg.to_string()
}

fn show(shape: &[Option<i64>]) -> String {
    let dims: Vec<String> = shape
        .iter()
        .map(|d| d.map_or("?".to_string(), |v| v.to_string()))
        .collect();
    format!("[{}]", dims.join(", "))
}

/// The bytes of a model file; the error names the file (and says when it does not exist).
pub fn read_model_file(path: &Path) -> Result<Vec<u8>, String> {
    let file = path.display().to_string();
    if !path.is_file() {
        return Err(format!("model file {file} does not exist"));
    }
    std::fs::read(path).map_err(|err| format!("model file {file}: {err}"))
}

impl NetworkModel {
    /// Loads `path`, fixes the input to [1, 3, `height`, `width`] f32, checks the outputs against
    /// the contract and optimises. Errors name the file, the tensor and the expected shape.
    pub fn load(path: &Path, width: usize, height: usize) -> Result<Self, String> {
        Self::from_bytes(
            &path.display().to_string(),
            &read_model_file(path)?,
            width,
            height,
        )
    }

    /// [`NetworkModel::load`] from the bytes of an ONNX file (the shipped model is embedded in the
    /// binary); `file` names it in errors.
    pub fn from_bytes(file: &str, bytes: &[u8], width: usize, height: usize) -> Result<Self, String> {
        // tract's ONNX parser panics on some malformed files (a dangling reference in the graph):
        // that is a bad input, reported as one, without the panic's message on this thread.
        quiet_panics::install();
        quiet_panics::QUIET.with(|q| q.set(true));
        let loaded = std::panic::catch_unwind(|| Self::parse(file, bytes, width, height));
        quiet_panics::QUIET.with(|q| q.set(false));
        loaded.unwrap_or_else(|panic| {
            let why = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_default();
            Err(format!(
                "{file}: not a loadable ONNX model: the parser failed ({why})"
            ))
        })
    }

    /// [`Self::from_bytes`] without its guard.
    fn parse(file: &str, bytes: &[u8], width: usize, height: usize) -> Result<Self, String> {
        let onnx = tract::onnx().map_err(e)?;
        let mut model = onnx
            .load_buffer(bytes)
            .map_err(|err| format!("{file}: not a loadable ONNX model: {err:#}"))?;
        let expected_image =
            format!("`image` [1, 3, {height}, {width}] f32 (RGB in [0, 1], `input_size` {width}x{height})");
        let expected_depth = format!("`depth` [1, 1, {height}, {width}] f32 (the depth plane)");
        let n_in = model.input_count().map_err(e)?;
        let names: Vec<String> = (0..n_in)
            .map(|i| model.input_name(i).map_err(e))
            .collect::<Result<_, _>>()?;
        let (image_at, depth_at) = match names.iter().map(String::as_str).collect::<Vec<_>>()[..] {
            [_] => (0, None),
            ["image", "depth"] => (0, Some(1)),
            ["depth", "image"] => (1, Some(0)),
            _ => {
                return Err(format!(
                    "{file}: the model has inputs [{}]; expected {expected_image} (RGB model) or {expected_image} and {expected_depth} (RGB-D model)",
                    names.join(", ")
                ));
            }
        };
        let mut fixed = vec![(image_at, 3usize, expected_image)];
        if let Some(d) = depth_at {
            fixed.push((d, 1, expected_depth));
        }
        for (at, channels, expected) in &fixed {
            let in_name = &names[*at];
            let fact = model.input_fact(*at).map_err(e)?.to_string();
            let dims: Vec<&str> = fact.split(',').collect();
            let want = [1usize, *channels, height, width];
            let parts: Vec<&str> = dims.iter().take(dims.len().saturating_sub(1)).copied().collect();
            let bad_rank = !parts.is_empty() && parts.len() != 4;
            let bad_dim = parts
                .iter()
                .zip(want)
                .any(|(d, w)| d.trim().parse::<usize>().is_ok_and(|v| v != w));
            let bad_type = dims.last().is_some_and(|t| {
                let t = t.trim();
                !t.is_empty()
                    && t != "f32"
                    && t != "?"
                    && !t.chars().next().is_some_and(|c| c.is_ascii_digit())
            });
            if bad_rank || bad_dim || bad_type {
                return Err(format!(
                    "{file}: input `{in_name}` is {fact}; expected {expected}"
                ));
            }
            model
                .set_input_fact(*at, format!("1,{channels},{height},{width},f32").as_str())
                .map_err(|err| format!("{file}: cannot fix input `{in_name}` to {expected}: {err:#}"))?;
        }
        let expected_in = fixed
            .iter()
            .map(|f| f.2.clone())
            .collect::<Vec<_>>()
            .join(" and ");
        // Output names come from the ONNX graph (tract may rename nodes when it simplifies).
        let names = (0..model.output_count().map_err(e)?)
            .map(|i| model.output_name(i).map_err(e))
            .collect::<Result<Vec<_>, _>>()?;
        let typed = model.into_model().map_err(|err| {
            format!("{file}: tract cannot analyse the model with input {expected_in}: {err:#}")
        })?;
        let mut found = Vec::new();
        for (i, name) in names.into_iter().enumerate() {
            let fact = typed.output_fact(i).map_err(e)?;
            let shape: Vec<Option<i64>> = fact.dims().map_err(e)?.map(|d| d.to_int64().ok()).collect();
            let dt = fact.datum_type().map_err(e)?;
            found.push((name, i, shape, dt));
        }
        let has = |n: &str| found.iter().any(|f| f.0 == n);
        let (layout, spec): (Layout, Vec<(&str, Vec<&str>)>) = if has("logits") {
            (
                Layout::Dense,
                vec![
                    ("logits", vec!["1", "3", "Ho", "Wo"]),
                    ("correspondence", vec!["1", "3", "Hc", "Wc"]),
                ],
            )
        } else if has("loc") {
            (
                Layout::Yolact,
                vec![
                    ("loc", vec!["1", "P", "4"]),
                    ("conf", vec!["1", "P", "3"]),
                    ("mask_coeff", vec!["1", "P", "K"]),
                    ("proto", vec!["1", "Hp", "Wp", "K"]),
                    ("priors", vec!["P", "4"]),
                    ("correspondence", vec!["1", "3", "Hc", "Wc"]),
                ],
            )
        } else {
            let names: Vec<&str> = found.iter().map(|f| f.0.as_str()).collect();
            return Err(format!(
                "{file}: outputs [{}] fit neither layout: `dense` needs `logits` [1, 3, Ho, Wo] and `correspondence` [1, 3, Hc, Wc]; `yolact` needs `loc` [1, P, 4], `conf` [1, P, 3], `mask_coeff` [1, P, K], `proto` [1, Hp, Wp, K], `priors` [P, 4] and `correspondence` [1, 3, Hc, Wc]",
                names.join(", ")
            ));
        };
        let mut symbols: Vec<(&str, i64)> = Vec::new();
        let mut outputs = Vec::new();
        for (name, want) in &spec {
            let expect = format!("[{}] f32", want.join(", "));
            let Some((_, idx, shape, dt)) = found.iter().find(|f| f.0 == *name) else {
                return Err(format!(
                    "{file}: output `{name}` is missing; the {layout:?} layout expects it as {expect}"
                ));
            };
            let refuse = |why: &str| {
                format!(
                    "{file}: output `{name}` is {} {dt:?}; expected {expect}{why}",
                    show(shape)
                )
            };
            if *dt != DatumType::F32 || shape.len() != want.len() {
                return Err(refuse(""));
            }
            let mut dims = Vec::new();
            for (d, w) in shape.iter().zip(want) {
                let Some(d) = *d else {
                    return Err(refuse(" (every dimension must be known once the input is fixed)"));
                };
                if let Ok(v) = w.parse::<i64>() {
                    if d != v {
                        return Err(refuse(""));
                    }
                } else if let Some((_, v)) = symbols.iter().find(|s| s.0 == *w) {
                    if *v != d {
                        return Err(refuse(&format!(" ({w} = {v} from an earlier output)")));
                    }
                } else {
                    symbols.push((*w, d));
                }
                if d <= 0 {
                    return Err(refuse(" (dimensions must be positive)"));
                }
                dims.push(d as usize);
            }
            outputs.push((name.to_string(), *idx, dims));
        }
        let runnable = typed
            .into_runnable()
            .map_err(|err| format!("{file}: tract cannot optimise the model: {err:#}"))?;
        Ok(NetworkModel {
            runnable,
            layout,
            outputs,
            width,
            height,
            depth_at,
            executor: Executor::SingleThread,
        })
    }

    /// Runs inference on `threads` threads (a private pool; 1 = the calling thread only). The
    /// pool splits each matrix product by output panels, so every value is computed by one thread
    /// in the same order and the outputs are bit-identical for any count. Fails when the system
    /// refuses the threads.
    pub fn with_threads(mut self, threads: usize) -> Result<Self, String> {
        let threads = threads.max(1);
        self.executor = if threads == 1 {
            Executor::SingleThread
        } else {
            let pool = rayon::ThreadPoolBuilder::new()
                .thread_name(|i| format!("sharpy-network-{i}"))
                .num_threads(threads)
                .build()
                .map_err(|err| format!("cannot start {threads} inference threads: {err}"))?;
            Executor::MultiThread(std::sync::Arc::new(pool))
        };
        Ok(self)
    }

    /// Threads inference runs on.
    pub fn threads(&self) -> usize {
        match &self.executor {
            Executor::MultiThread(pool) => pool.current_num_threads(),
            _ => 1,
        }
    }

    /// The layout the model follows.
    pub fn layout(&self) -> Layout {
        self.layout
    }

    /// Network input size (width, height).
    pub fn input_size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// Whether the model takes a depth plane beside the colour (the RGB-D contract).
    pub fn takes_depth(&self) -> bool {
        self.depth_at.is_some()
    }

    /// Runs the model on `image` ([3, H, W] planes, RGB in [0, 1]) and, for an RGB-D model, `depth`
    /// (one [H, W] plane, [`super::depth_plane`]); an RGB model ignores `depth`.
    pub fn run(&self, image: &[f32], depth: Option<&[f32]>) -> Result<RawOutputs, String> {
        let mut inputs = vec![Tensor::from_slice(&[1, 3, self.height, self.width], image).map_err(e)?];
        if let Some(at) = self.depth_at {
            let depth = depth.ok_or("internal: the RGB-D model needs the depth plane")?;
            let plane = Tensor::from_slice(&[1, 1, self.height, self.width], depth).map_err(e)?;
            inputs.insert(at, plane);
        }
        let result = multithread_tract_scope(self.executor.clone(), || self.runnable.run(inputs))
            .map_err(|err| format!("inference failed: {err:#}"))?;
        let take = |k: usize| -> Result<(Vec<usize>, Vec<f32>), String> {
            let (name, idx, dims) = self.outputs.get(k).ok_or("internal: output table")?;
            let t = result
                .get(*idx)
                .ok_or_else(|| format!("output `{name}` was not produced"))?;
            let data = t
                .as_slice::<f32>()
                .map_err(|err| format!("output `{name}`: {err}"))?;
            if data.len() != dims.iter().product::<usize>() {
                return Err(format!(
                    "output `{name}` has {} values, expected shape {dims:?}",
                    data.len()
                ));
            }
            Ok((dims.clone(), data.to_vec()))
        };
        let planes = |(d, data): (Vec<usize>, Vec<f32>)| Planes {
            channels: d[1],
            height: d[2],
            width: d[3],
            data,
        };
        Ok(match self.layout {
            Layout::Dense => RawOutputs::Dense {
                logits: planes(take(0)?),
                correspondence: planes(take(1)?),
            },
            Layout::Yolact => {
                let (loc_d, loc) = take(0)?;
                let (_, conf) = take(1)?;
                let (coeff_d, mask_coeff) = take(2)?;
                let (proto_d, proto) = take(3)?;
                let (_, priors) = take(4)?;
                let correspondence = planes(take(5)?);
                RawOutputs::Yolact {
                    raw: YolactRaw {
                        priors_count: loc_d[1],
                        k: coeff_d[2],
                        proto_height: proto_d[1],
                        proto_width: proto_d[2],
                        loc,
                        conf,
                        mask_coeff,
                        proto,
                        priors,
                    },
                    correspondence,
                }
            }
        })
    }
}
