//! Runtime overhead benchmarks: the cost of one packet hop (a chain of trivial nodes), and the
//! speed-up of a chain of CPU-bound nodes on 2 threads over 1 (targets: < 5 µs/hop, ≥ 1.7×).

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use sharpy_runtime::{
    EdgeSpec, Flow, FrameContext, InputSpec, Inputs, Node, NodeError, NodeInstance, OutputSpec, Outputs,
    PipelineSpec, RunOptions, run,
};
use std::hint::black_box;

struct Source(u64);
impl Node for Source {
    fn process(&mut self, ctx: &FrameContext, _: &Inputs, out: &mut Outputs) -> Result<Flow, NodeError> {
        if ctx.frame >= self.0 {
            return Ok(Flow::EndOfStream);
        }
        out.put("out", ctx.frame)?;
        Ok(Flow::Continue)
    }
}

/// Passes its input on after `work` rounds of integer hashing (0 = a pure hop).
struct Work(u32);
impl Node for Work {
    fn process(&mut self, _: &FrameContext, inp: &Inputs, out: &mut Outputs) -> Result<Flow, NodeError> {
        let mut x = *inp.require::<u64>("in")?;
        for _ in 0..self.0 {
            x = black_box(
                x.wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407),
            );
        }
        out.put("out", x)?;
        Ok(Flow::Continue)
    }
}

fn chain(frames: u64, stages: usize, work: u32) -> PipelineSpec {
    let mut nodes = vec![NodeInstance {
        id: "source".into(),
        kind: "bench".into(),
        node: Box::new(Source(frames)),
        inputs: vec![],
        outputs: vec![OutputSpec::of::<u64>("out", "")],
    }];
    let mut edges = Vec::new();
    for s in 0..stages {
        nodes.push(NodeInstance {
            id: format!("stage{s}"),
            kind: "bench".into(),
            node: Box::new(Work(work)),
            inputs: vec![InputSpec::required::<u64>("in", "")],
            outputs: vec![OutputSpec::of::<u64>("out", "")],
        });
        edges.push(EdgeSpec {
            from: (s, 0),
            to: (s + 1, 0),
            delay: 0,
            capacity: 4,
        });
    }
    PipelineSpec { nodes, edges }
}

fn options(threads: usize) -> RunOptions {
    RunOptions {
        threads,
        ..RunOptions::default()
    }
}

fn hop_overhead(c: &mut Criterion) {
    let (frames, stages) = (2_000u64, 8usize);
    let mut g = c.benchmark_group("hop");
    // One element = one packet hop (a node call with one input and one output).
    g.throughput(Throughput::Elements(frames * stages as u64));
    for threads in [1, 2] {
        g.bench_function(format!("chain8_threads{threads}"), |b| {
            b.iter(|| {
                let r = run(chain(frames, stages, 0), options(threads));
                assert!(r.error.is_none());
            })
        });
    }
    g.finish();
}

fn parallel_speedup(c: &mut Criterion) {
    // 4 stages of ~0.3 ms each: enough work that overlap across frames dominates.
    let mut g = c.benchmark_group("cpu_chain");
    g.sample_size(10);
    for threads in [1, 2] {
        g.bench_function(format!("4x300us_threads{threads}"), |b| {
            b.iter(|| {
                let r = run(chain(100, 4, 300_000), options(threads));
                assert!(r.error.is_none());
            })
        });
    }
    g.finish();
}

criterion_group!(benches, hop_overhead, parallel_speedup);
criterion_main!(benches);
