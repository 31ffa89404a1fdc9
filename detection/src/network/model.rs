//! Loading an ONNX detector with tract, checking it against the contract (see the module docs of
//! [`super`]) and running it: the first step of the learned detector, before the decoding.
//!
//! The contract: the input `image` [1, 3, H, W] f32 (RGB) or the inputs `image` and `depth`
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

/// Why a model cannot be loaded or run. Loading errors name the model (its file, or the shipped
/// model), the tensor and the shape the contract expects.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// The model file does not exist.
    #[error("model file {file} does not exist")]
    Missing {
        /// The file.
        file: String,
    },
    /// The model file could not be read.
    #[error("model file {file}: {source}")]
    Read {
        /// The file.
        file: String,
        /// Why it could not be read.
        source: std::io::Error,
    },
    /// The bytes are not an ONNX model tract can load (its parser failed or panicked).
    #[error("{file}: not a loadable ONNX model: {reason}")]
    NotOnnx {
        /// The model.
        file: String,
        /// tract's words.
        reason: String,
    },
    /// The model's inputs are neither the RGB nor the RGB-D contract's.
    #[error(
        "{file}: the model has inputs [{}]; expected {expected_image} (RGB model) or {expected_image} and {expected_depth} (RGB-D model)",
        .inputs.join(", ")
    )]
    Inputs {
        /// The model.
        file: String,
        /// Its input names.
        inputs: Vec<String>,
        /// The `image` input the contract expects.
        expected_image: String,
        /// The `depth` input the contract expects.
        expected_depth: String,
    },
    /// An input's declared shape or type cannot be the contract's.
    #[error("{file}: input `{input}` is {fact}; expected {expected}")]
    InputShape {
        /// The model.
        file: String,
        /// The input's name.
        input: String,
        /// Its shape and type as the model declares them.
        fact: String,
        /// What the contract expects.
        expected: String,
    },
    /// tract refused to fix an input to the contract's shape.
    #[error("{file}: cannot fix input `{input}` to {expected}: {reason}")]
    FixInput {
        /// The model.
        file: String,
        /// The input's name.
        input: String,
        /// What the contract expects.
        expected: String,
        /// tract's words.
        reason: String,
    },
    /// tract cannot infer the model's shapes and types with the fixed inputs.
    #[error("{file}: tract cannot analyse the model with input {inputs}: {reason}")]
    Analyse {
        /// The model.
        file: String,
        /// The inputs as fixed.
        inputs: String,
        /// tract's words.
        reason: String,
    },
    /// The output names fit neither layout.
    #[error(
        "{file}: outputs [{}] fit neither layout: `dense` needs `logits` [1, 3, Ho, Wo] and `correspondence` [1, 3, Hc, Wc]; `yolact` needs `loc` [1, P, 4], `conf` [1, P, 3], `mask_coeff` [1, P, K], `proto` [1, Hp, Wp, K], `priors` [P, 4] and `correspondence` [1, 3, Hc, Wc]",
        .outputs.join(", ")
    )]
    Layout {
        /// The model.
        file: String,
        /// Its output names.
        outputs: Vec<String>,
    },
    /// An output the layout needs is missing.
    #[error("{file}: output `{output}` is missing; the {layout:?} layout expects it as {expected}")]
    MissingOutput {
        /// The model.
        file: String,
        /// The output's name.
        output: String,
        /// The layout the other outputs chose.
        layout: Layout,
        /// Its shape and type in the contract.
        expected: String,
    },
    /// An output's shape or type is not the layout's.
    #[error("{file}: output `{output}` is {shape}; expected {expected}{why}")]
    OutputShape {
        /// The model.
        file: String,
        /// The output's name.
        output: String,
        /// Its shape and type once the input is fixed (`?` for an unknown dimension).
        shape: String,
        /// Its shape and type in the contract.
        expected: String,
        /// Which rule it breaks, in parentheses, when the shapes alone do not say.
        why: String,
    },
    /// tract cannot optimise the model into a runnable plan.
    #[error("{file}: tract cannot optimise the model: {reason}")]
    Optimise {
        /// The model.
        file: String,
        /// tract's words.
        reason: String,
    },
    /// tract failed on a model it had loaded (reading its inputs, outputs or facts).
    #[error("{file}: {reason}")]
    Tract {
        /// The model.
        file: String,
        /// tract's words.
        reason: String,
    },
    /// The inference thread pool could not be started.
    #[error("cannot start {threads} inference threads: {reason}")]
    Threads {
        /// Threads asked for.
        threads: usize,
        /// The system's words.
        reason: String,
    },
    /// An input for inference does not fit the model.
    #[error("inference input: {0}")]
    Input(String),
    /// Inference failed.
    #[error("inference failed: {0}")]
    Inference(String),
    /// An output of inference is missing or not what the model declared.
    #[error("output `{output}`: {reason}")]
    Output {
        /// The output's name.
        output: String,
        /// What is wrong with it.
        reason: String,
    },
}

/// tract's failure on the model `file`, once loaded (reading its inputs, outputs or facts).
fn tract_failed(file: &str, err: impl std::fmt::Display) -> ModelError {
    ModelError::Tract {
        file: file.to_string(),
        reason: format!("{err:#}"),
    }
}

fn show(shape: &[Option<i64>]) -> String {
    let dims: Vec<String> = shape
        .iter()
        .map(|d| d.map_or("?".to_string(), |v| v.to_string()))
        .collect();
    format!("[{}]", dims.join(", "))
}

/// The bytes of a model file; the error names the file (and says when it does not exist).
pub fn read_model_file(path: &Path) -> Result<Vec<u8>, ModelError> {
    let file = path.display().to_string();
    if !path.is_file() {
        return Err(ModelError::Missing { file });
    }
    std::fs::read(path).map_err(|source| ModelError::Read { file, source })
}

impl NetworkModel {
    /// Loads `path`, fixes the input to [1, 3, `height`, `width`] f32, checks the outputs against
    /// the contract and optimises. Errors name the file, the tensor and the expected shape.
    pub fn load(path: &Path, width: usize, height: usize) -> Result<Self, ModelError> {
        Self::from_bytes(
            &path.display().to_string(),
            &read_model_file(path)?,
            width,
            height,
        )
    }

    /// [`NetworkModel::load`] from the bytes of an ONNX file (the shipped model is embedded in the
    /// binary); `file` names it in errors.
    pub fn from_bytes(file: &str, bytes: &[u8], width: usize, height: usize) -> Result<Self, ModelError> {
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
            Err(ModelError::NotOnnx {
                file: file.to_string(),
                reason: format!("the parser failed ({why})"),
            })
        })
    }

    /// [`Self::from_bytes`] without its guard.
    fn parse(file: &str, bytes: &[u8], width: usize, height: usize) -> Result<Self, ModelError> {
        let onnx = tract::onnx().map_err(|err| tract_failed(file, err))?;
        let mut model = onnx.load_buffer(bytes).map_err(|err| ModelError::NotOnnx {
            file: file.to_string(),
            reason: format!("{err:#}"),
        })?;
        let expected_image =
            format!("`image` [1, 3, {height}, {width}] f32 (RGB in [0, 1], `input_size` {width}x{height})");
        let expected_depth = format!("`depth` [1, 1, {height}, {width}] f32 (the depth plane)");
        let n_in = model.input_count().map_err(|err| tract_failed(file, err))?;
        let names: Vec<String> = (0..n_in)
            .map(|i| model.input_name(i).map_err(|err| tract_failed(file, err)))
            .collect::<Result<_, _>>()?;
        let (image_at, depth_at) = match names.iter().map(String::as_str).collect::<Vec<_>>()[..] {
            [_] => (0, None),
            ["image", "depth"] => (0, Some(1)),
            ["depth", "image"] => (1, Some(0)),
            _ => {
                return Err(ModelError::Inputs {
                    file: file.to_string(),
                    inputs: names,
                    expected_image,
                    expected_depth,
                });
            }
        };
        let mut fixed = vec![(image_at, 3usize, expected_image)];
        if let Some(d) = depth_at {
            fixed.push((d, 1, expected_depth));
        }
        for (at, channels, expected) in &fixed {
            let in_name = &names[*at];
            let fact = model
                .input_fact(*at)
                .map_err(|err| tract_failed(file, err))?
                .to_string();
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
                return Err(ModelError::InputShape {
                    file: file.to_string(),
                    input: in_name.clone(),
                    fact,
                    expected: expected.clone(),
                });
            }
            model
                .set_input_fact(*at, format!("1,{channels},{height},{width},f32").as_str())
                .map_err(|err| ModelError::FixInput {
                    file: file.to_string(),
                    input: in_name.clone(),
                    expected: expected.clone(),
                    reason: format!("{err:#}"),
                })?;
        }
        let expected_in = fixed
            .iter()
            .map(|f| f.2.clone())
            .collect::<Vec<_>>()
            .join(" and ");
        // Output names come from the ONNX graph (tract may rename nodes when it simplifies).
        let names = (0..model.output_count().map_err(|err| tract_failed(file, err))?)
            .map(|i| model.output_name(i).map_err(|err| tract_failed(file, err)))
            .collect::<Result<Vec<_>, _>>()?;
        let typed = model.into_model().map_err(|err| ModelError::Analyse {
            file: file.to_string(),
            inputs: expected_in,
            reason: format!("{err:#}"),
        })?;
        let mut found = Vec::new();
        for (i, name) in names.into_iter().enumerate() {
            let fact = typed.output_fact(i).map_err(|err| tract_failed(file, err))?;
            let shape: Vec<Option<i64>> = fact
                .dims()
                .map_err(|err| tract_failed(file, err))?
                .map(|d| d.to_int64().ok())
                .collect();
            let dt = fact.datum_type().map_err(|err| tract_failed(file, err))?;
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
            return Err(ModelError::Layout {
                file: file.to_string(),
                outputs: found.iter().map(|f| f.0.clone()).collect(),
            });
        };
        let mut symbols: Vec<(&str, i64)> = Vec::new();
        let mut outputs = Vec::new();
        for (name, want) in &spec {
            let expect = format!("[{}] f32", want.join(", "));
            let Some((_, idx, shape, dt)) = found.iter().find(|f| f.0 == *name) else {
                return Err(ModelError::MissingOutput {
                    file: file.to_string(),
                    output: name.to_string(),
                    layout,
                    expected: expect,
                });
            };
            let refuse = |why: &str| ModelError::OutputShape {
                file: file.to_string(),
                output: name.to_string(),
                shape: format!("{} {dt:?}", show(shape)),
                expected: expect.clone(),
                why: why.to_string(),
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
        let runnable = typed.into_runnable().map_err(|err| ModelError::Optimise {
            file: file.to_string(),
            reason: format!("{err:#}"),
        })?;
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
    pub fn with_threads(mut self, threads: usize) -> Result<Self, ModelError> {
        let threads = threads.max(1);
        self.executor = if threads == 1 {
            Executor::SingleThread
        } else {
            let pool = rayon::ThreadPoolBuilder::new()
                .thread_name(|i| format!("sharpy-network-{i}"))
                .num_threads(threads)
                .build()
                .map_err(|err| ModelError::Threads {
                    threads,
                    reason: err.to_string(),
                })?;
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
    pub fn run(&self, image: &[f32], depth: Option<&[f32]>) -> Result<RawOutputs, ModelError> {
        let tensor = |shape: &[usize], data: &[f32], what: &str| {
            Tensor::from_slice(shape, data)
                .map_err(|err| ModelError::Input(format!("{what} for shape {shape:?}: {err:#}")))
        };
        let mut inputs = vec![tensor(&[1, 3, self.height, self.width], image, "image")?];
        if let Some(at) = self.depth_at {
            let depth = depth.ok_or_else(|| {
                ModelError::Input("the RGB-D model needs the depth plane beside the image".to_string())
            })?;
            inputs.insert(at, tensor(&[1, 1, self.height, self.width], depth, "depth")?);
        }
        let result = multithread_tract_scope(self.executor.clone(), || self.runnable.run(inputs))
            .map_err(|err| ModelError::Inference(format!("{err:#}")))?;
        let take = |k: usize| -> Result<(Vec<usize>, Vec<f32>), ModelError> {
            let (name, idx, dims) = self.outputs.get(k).ok_or_else(|| ModelError::Output {
                output: format!("#{k}"),
                reason: "internal: not in the model's output table".to_string(),
            })?;
            let refuse = |reason: String| ModelError::Output {
                output: name.clone(),
                reason,
            };
            let t = result
                .get(*idx)
                .ok_or_else(|| refuse("was not produced".to_string()))?;
            let data = t.as_slice::<f32>().map_err(|err| refuse(err.to_string()))?;
            if data.len() != dims.iter().product::<usize>() {
                return Err(refuse(format!(
                    "has {} values, expected shape {dims:?}",
                    data.len()
                )));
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
