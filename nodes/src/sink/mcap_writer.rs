//! The `mcap_writer` sink: a Foxglove-ready MCAP of the run (images, calibration, hand meshes
//! coloured by uncertainty, keypoints, transforms, as the Foxglove SDK's protobuf messages),
//! finished in `finish` so the file is valid after an error or Ctrl-C too. Format and topics:
//! `sharpy_io::mcap_write`.

use sharpy_graph::{DuplicateKind, Registry};
use sharpy_hand::{PerSide, Side};
use sharpy_io::{CameraEncoding, ChunkCompression, McapRecorder, MeshTopology};
use sharpy_messages::{Frame, HandStates, Uncertainties};
use sharpy_runtime::{
    BuildContext, BuildError, Flow, FrameContext, Inputs, Node, NodeError, NodeKind, Outputs, Params, Port,
};
use std::path::PathBuf;

// The node's ports: each name with its message type, for its kind and its process alike.
const FRAME: Port<Frame> = Port::new("frame");
const STATES: Port<HandStates> = Port::new("states");
const UNCERTAINTY: Port<Uncertainties> = Port::new("uncertainty");

/// Registers the `mcap_writer` kind.
pub fn register(r: &mut Registry) -> Result<(), DuplicateKind> {
    r.register(kind())?;
    Ok(())
}

/// The `mcap_writer` node kind: ports and parameters.
pub fn kind() -> NodeKind {
    NodeKind::new(
        "mcap_writer",
        "Foxglove MCAP: colour/depth images, calibration, hand meshes (grey = unobserved, red = error-prone), keypoints, transforms",
        |ctx, params| Ok(Box::new(McapSink::build(ctx, params)?)),
    )
    .input(FRAME.required("the frame (images, intrinsics, ground truth)"))
    .input(STATES.optional("tracked hands (camera-frame mesh vertices)"))
    .input(UNCERTAINTY.optional("per-segment verdicts that colour the mesh"))
    .params(McapWriterConfig::specs())
    .param(crate::model::model_param())
}

sharpy_runtime::node_config! {
    /// The `mcap_writer` node's parameters (and the shared `model`).
    pub struct McapWriterConfig {
        /// output file, relative to the run's output folder
        file: String = "recording.mcap".to_string() => path(),
        /// camera streams: foxglove RawImage/CameraCalibration (protobuf, the Foxglove SDK's schemas) or ROS 2 sensor_msgs Image/CameraInfo (CDR)
        camera_encoding: CameraEncoding = CameraEncoding::default() => choice_of(),
        /// chunk compression: lz4 (cheapest to write and read), zstd (level 1, files ~20 % smaller), or none (largest files)
        compression: ChunkCompression = ChunkCompression::default() => choice_of(),
    }
}

/// Writes the recording.
pub struct McapSink {
    path: PathBuf,
    camera: CameraEncoding,
    compression: ChunkCompression,
    recorder: Option<McapRecorder>,
    topology: PerSide<MeshTopology>,
}

impl McapSink {
    /// Loads the mesh topology of both sides; the file is created in `start`.
    pub fn build(ctx: &BuildContext, params: &Params) -> Result<Self, BuildError> {
        let topology = crate::model::load_topology(ctx, params)?;
        let c = McapWriterConfig::from_params(params)?;
        Ok(Self {
            path: ctx.out_path(&c.file),
            camera: c.camera_encoding,
            compression: c.compression,
            recorder: None,
            topology,
        })
    }
}

impl Node for McapSink {
    fn start(&mut self) -> Result<(), NodeError> {
        self.recorder = Some(
            McapRecorder::create_with(&self.path, self.camera, self.compression)
                .map_err(NodeError::from_error)?,
        );
        Ok(())
    }

    fn process(&mut self, _: &FrameContext, inputs: &Inputs, _: &mut Outputs) -> Result<Flow, NodeError> {
        let frame = inputs.require(FRAME)?;
        let states = inputs.get(STATES)?;
        let unc = inputs.get(UNCERTAINTY)?;
        let meshes = &self.topology;
        let topology = |side: Side| Some(&meshes[side]);
        let rec = self.recorder.as_mut().ok_or("recording was not opened")?;
        rec.write_frame(frame, states, unc, &topology)
            .map_err(NodeError::from_error)?;
        Ok(Flow::Continue)
    }

    fn finish(&mut self) -> Result<(), NodeError> {
        if let Some(rec) = self.recorder.as_mut() {
            rec.finish().map_err(NodeError::from_error)?;
        }
        Ok(())
    }

    fn summary(&self) -> Option<String> {
        let n = self.recorder.as_ref().map_or(0, |r| r.meshes_skipped);
        (n > 0).then(|| format!("{n} hand mesh(es) not drawn: vertex count differs from the model"))
    }
}

#[cfg(test)]
mod tests {
    //! The four file node kinds end to end through the node API: folder fixture → jsonl +
    //! mcap_writer → mcap_reader gives the same frames back.

    use super::*;
    use crate::sink::jsonl;
    use crate::source::{folder, mcap_reader};
    use sharpy_runtime::{Node, ParamValue};
    use std::collections::BTreeMap;
    use std::path::Path;
    use std::sync::Arc;

    fn build(kind: &NodeKind, ctx: &BuildContext, given: &[(&str, ParamValue)]) -> Box<dyn Node> {
        let given: BTreeMap<String, ParamValue> =
            given.iter().map(|(k, v)| (k.to_string(), v.clone())).collect();
        let params = Params::resolve(&kind.params, given).expect("params");
        (kind.factory)(ctx, &params).unwrap_or_else(|e| panic!("{}: {e}", kind.name))
    }

    #[test]
    fn folder_to_files_and_back() {
        let out = std::env::temp_dir().join(format!("sharpy-nodes-io-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&out);
        std::fs::create_dir_all(&out).expect("out dir");
        let ctx = BuildContext {
            node_id: "test".into(),
            out_dir: out.clone(),
            base_dir: Path::new(env!("CARGO_MANIFEST_DIR")).join(".."),
        };
        let fixture = ParamValue::Str("tests/fixtures/h2o_tiny".into());
        let (fk, jk, mk) = (folder::kind(), jsonl::kind(), kind());
        let mut src = build(&fk, &ctx, &[("path", fixture.clone())]);
        assert_eq!(src.expected_frames(), Some(3));
        let mut sinks = [build(&jk, &ctx, &[]), build(&mk, &ctx, &[])];
        for s in &mut sinks {
            s.start().expect("start");
        }
        let mut frames = Vec::new();
        for i in 0.. {
            let fctx = FrameContext::new(i, "src");
            let mut outs = Outputs::for_specs(&fk.outputs);
            let none = Inputs::from_parts(&[], vec![]);
            if src.process(&fctx, &none, &mut outs).expect("read") == Flow::EndOfStream {
                break;
            }
            let frame = outs.get(FRAME).expect("frame").clone();
            let packet: sharpy_runtime::Packet = Some(Arc::new(frame.clone()));
            for (s, k) in sinks.iter_mut().zip([&jk, &mk]) {
                let ins = Inputs::from_parts(&k.inputs, vec![packet.clone(), None, None]);
                s.process(&fctx, &ins, &mut Outputs::for_specs(&[]))
                    .expect("write");
            }
            frames.push(frame);
        }
        assert_eq!(frames.len(), 3);
        for s in &mut sinks {
            s.finish().expect("finish");
        }

        let rows = sharpy_io::read_rows(out.join("results.jsonl")).expect("rows");
        assert_eq!(rows.len(), 3);
        assert_eq!(rows[0].ground_truth.as_ref().map(|g| g.hands.len()), Some(2));

        let rk = mcap_reader::kind();
        let path = ParamValue::Str(out.join("recording.mcap").display().to_string());
        let mut reader = build(&rk, &ctx, &[("path", path)]);
        for (i, f) in frames.iter().enumerate() {
            let fctx = FrameContext::new(i as u64, "rd");
            let mut outs = Outputs::for_specs(&rk.outputs);
            let flow = reader
                .process(&fctx, &Inputs::from_parts(&[], vec![]), &mut outs)
                .expect("read");
            assert_eq!(flow, Flow::Continue);
            let got = outs.get(FRAME).expect("frame");
            assert_eq!(
                (&got.color, &got.depth, got.intrinsics),
                (&f.color, &f.depth, f.intrinsics)
            );
        }
        let fctx = FrameContext::new(3, "rd");
        let mut outs = Outputs::for_specs(&rk.outputs);
        assert_eq!(
            reader
                .process(&fctx, &Inputs::from_parts(&[], vec![]), &mut outs)
                .expect("end"),
            Flow::EndOfStream
        );

        // A missing folder fails at build time, naming the parameter and the path.
        let params = Params::resolve(
            &fk.params,
            [("path".to_string(), ParamValue::Str("no/such/dir".into()))].into(),
        )
        .expect("params");
        let err = (fk.factory)(&ctx, &params)
            .err()
            .expect("missing folder")
            .to_string();
        assert!(err.contains("path") && err.contains("no/such/dir"), "{err}");
    }
}
