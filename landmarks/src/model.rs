//! Loading a MediaPipe TFLite model with tract and checking its tensors: one input
//! [1, S, S, 3] f32 (RGB in [0, 1], NHWC) and outputs of the shapes the stage expects.

use crate::LandmarksError;
use tract_linalg::multithread::{Executor, multithread_tract_scope};
use tract_tflite::prelude::*;

/// A loaded, checked and optimised TFLite model with a square RGB input.
#[derive(Debug)]
pub struct TfliteModel {
    name: String,
    runnable: std::sync::Arc<TypedRunnableModel>,
    size: usize,
    /// Each output's element count, in the model's order.
    output_lens: Vec<usize>,
    executor: Executor,
}

impl TfliteModel {
    /// Parses `bytes` (named `name` in errors), checks that the input is [1, `size`, `size`, 3]
    /// f32 and that the outputs have the element counts `outputs` (in order), and optimises.
    pub fn from_bytes(
        name: &str,
        bytes: &[u8],
        size: usize,
        outputs: &[usize],
    ) -> Result<Self, LandmarksError> {
        let bad = |reason: String| LandmarksError::Model {
            model: name.to_string(),
            reason,
        };
        // The flatbuffer reader panics on some malformed files: that is a bad input, reported.
        let parsed = std::panic::catch_unwind(|| tract_tflite::tflite().model_for_read(&mut &bytes[..]))
            .map_err(|_| bad("not a TFLite model (the parser failed)".into()))?
            .map_err(|err| bad(format!("not a loadable TFLite model: {err:#}")))?;
        let inputs = parsed.input_outlets().map_err(|e| bad(format!("{e:#}")))?.len();
        let want_in = format!("one input [1, {size}, {size}, 3] f32");
        if inputs != 1 {
            return Err(bad(format!("the model has {inputs} inputs; expected {want_in}")));
        }
        let fact = parsed.input_fact(0).map_err(|e| bad(format!("{e:#}")))?;
        let dims: Vec<Option<i64>> = fact.shape.iter().map(|d| d.to_i64().ok()).collect();
        if fact.datum_type != f32::datum_type()
            || dims != [Some(1), Some(size as i64), Some(size as i64), Some(3)]
        {
            return Err(bad(format!("the input is {fact:?}; expected {want_in}")));
        }
        let mut output_lens = Vec::new();
        for (i, outlet) in parsed
            .output_outlets()
            .map_err(|e| bad(format!("{e:#}")))?
            .iter()
            .enumerate()
        {
            let fact = parsed.outlet_fact(*outlet).map_err(|e| bad(format!("{e:#}")))?;
            let len = fact
                .shape
                .as_concrete()
                .map(|d| d.iter().product::<usize>())
                .ok_or_else(|| bad(format!("output {i} has no fixed shape ({fact:?})")))?;
            if fact.datum_type != f32::datum_type() {
                return Err(bad(format!("output {i} is {fact:?}; expected f32")));
            }
            output_lens.push(len);
        }
        if output_lens.len() < outputs.len() || output_lens[..outputs.len()] != *outputs {
            return Err(bad(format!(
                "the outputs have {output_lens:?} values; expected {outputs:?} (in this order)"
            )));
        }
        // Links the x86_64 depthwise kernel in (tract picks its kernels at the first run).
        let _ = crate::depthwise::depthwise_kernel();
        let runnable = parsed
            .into_optimized()
            .and_then(|m| m.into_runnable())
            .map_err(|err| bad(format!("tract cannot optimise it: {err:#}")))?;
        Ok(Self {
            name: name.to_string(),
            runnable,
            size,
            output_lens,
            executor: Executor::SingleThread,
        })
    }

    /// Runs inference on `threads` threads of a private pool (1: the calling thread). tract splits
    /// each matrix product by output panels, so the outputs are bit-identical for any count.
    pub fn with_threads(mut self, threads: usize) -> Result<Self, LandmarksError> {
        self.executor = if threads <= 1 {
            Executor::SingleThread
        } else {
            let pool = rayon::ThreadPoolBuilder::new()
                .thread_name(|i| format!("sharpy-landmarks-{i}"))
                .num_threads(threads)
                .build()
                .map_err(|err| {
                    LandmarksError::Threads(format!("cannot start {threads} inference threads: {err}"))
                })?;
            Executor::MultiThread(std::sync::Arc::new(pool))
        };
        Ok(self)
    }

    /// Side of the square input, pixels.
    pub fn input_size(&self) -> usize {
        self.size
    }

    /// Runs the model on `input` ([S, S, 3] RGB in [0, 1]) and returns each output's values.
    pub fn run(&self, input: &[f32]) -> Result<Vec<Vec<f32>>, LandmarksError> {
        let fail = |reason: String| LandmarksError::Inference {
            model: self.name.clone(),
            reason,
        };
        let tensor =
            Tensor::from_shape(&[1, self.size, self.size, 3], input).map_err(|e| fail(format!("{e:#}")))?;
        let result =
            multithread_tract_scope(self.executor.clone(), || self.runnable.run(tvec!(tensor.into())))
                .map_err(|e| fail(format!("{e:#}")))?;
        result
            .iter()
            .zip(&self.output_lens)
            .map(|(t, len)| {
                let view = t.view();
                let data = view.as_slice::<f32>().map_err(|e| fail(format!("{e:#}")))?;
                if data.len() != *len {
                    return Err(fail(format!(
                        "an output has {} values, expected {len}",
                        data.len()
                    )));
                }
                Ok(data.to_vec())
            })
            .collect()
    }
}
