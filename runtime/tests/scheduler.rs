//! Scheduler tests with the tests' own small nodes: order, fan-out, feedback, back-pressure,
//! determinism across thread counts, failures, panics and stop requests — each under a timeout.

use sharpy_runtime::{
    EdgeSpec, Flow, FrameContext, InputSpec, Inputs, Node, NodeError, NodeInstance, OutputSpec, Outputs,
    PipelineSpec, RunError, RunOptions, RunReport, run,
};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// Emits 0, 1, 2, … up to `n` frames; records how far it ran ahead of the sink.
struct Counter {
    n: u64,
    sink_done: Arc<AtomicU64>,
    max_ahead: Arc<AtomicU64>,
}

impl Node for Counter {
    fn process(&mut self, ctx: &FrameContext, _: &Inputs, out: &mut Outputs) -> Result<Flow, NodeError> {
        if ctx.frame >= self.n {
            return Ok(Flow::EndOfStream);
        }
        let ahead = ctx.frame.saturating_sub(self.sink_done.load(Ordering::SeqCst));
        self.max_ahead.fetch_max(ahead, Ordering::SeqCst);
        out.put("out", ctx.frame * 3 + 1)?;
        Ok(Flow::Continue)
    }
    fn expected_frames(&self) -> Option<u64> {
        Some(self.n)
    }
}

/// A pure function of its input, with a CPU-bound or sleeping delay, optionally failing.
struct Map {
    spin: Duration,
    fail_at: Option<u64>,
    panic_at: Option<u64>,
}

impl Node for Map {
    fn process(&mut self, ctx: &FrameContext, inp: &Inputs, out: &mut Outputs) -> Result<Flow, NodeError> {
        if self.fail_at == Some(ctx.frame) {
            let cause = std::io::Error::new(std::io::ErrorKind::InvalidData, "bad bytes");
            return Err(NodeError::with_context("synthetic failure", cause));
        }
        if self.panic_at == Some(ctx.frame) {
            panic!("synthetic panic");
        }
        if !self.spin.is_zero() {
            std::thread::sleep(self.spin);
        }
        if let Some(x) = inp.get::<u64>("in")? {
            out.put("out", x.wrapping_mul(2654435761).rotate_left(7))?;
        }
        Ok(Flow::Continue)
    }
}

/// out = in + previous out (feedback through `prev`, delay 1).
struct Accumulate;

impl Node for Accumulate {
    fn process(&mut self, _: &FrameContext, inp: &Inputs, out: &mut Outputs) -> Result<Flow, NodeError> {
        let x = *inp.require::<u64>("in")?;
        let prev = inp.get::<u64>("prev")?.copied().unwrap_or(0);
        out.put("out", x.wrapping_add(prev))?;
        Ok(Flow::Continue)
    }
}

/// Adds two inputs.
struct Add;

impl Node for Add {
    fn process(&mut self, _: &FrameContext, inp: &Inputs, out: &mut Outputs) -> Result<Flow, NodeError> {
        let a = *inp.require::<u64>("a")?;
        let b = *inp.require::<u64>("b")?;
        out.put("out", a.wrapping_add(b))?;
        Ok(Flow::Continue)
    }
}

/// What a sink saw: (frame, value) in order.
type Seen = Arc<Mutex<Vec<(u64, Option<u64>)>>>;

/// Records every frame it sees; counts finish calls.
struct Collect {
    seen: Seen,
    sink_done: Arc<AtomicU64>,
    finished: Arc<AtomicU64>,
    spin: Duration,
}

impl Node for Collect {
    fn process(&mut self, ctx: &FrameContext, inp: &Inputs, _: &mut Outputs) -> Result<Flow, NodeError> {
        if !self.spin.is_zero() {
            std::thread::sleep(self.spin);
        }
        let v = inp.get::<u64>("in")?.copied();
        self.seen.lock().map_err(|_| "poisoned")?.push((ctx.frame, v));
        self.sink_done.store(ctx.frame + 1, Ordering::SeqCst);
        Ok(Flow::Continue)
    }
    fn finish(&mut self) -> Result<(), NodeError> {
        self.finished.fetch_add(1, Ordering::SeqCst);
        Ok(())
    }
}

fn u64_in(name: &'static str) -> InputSpec {
    InputSpec::required::<u64>(name, "a number")
}
fn u64_opt(name: &'static str) -> InputSpec {
    InputSpec::optional::<u64>(name, "a number")
}
fn u64_out() -> OutputSpec {
    OutputSpec::of::<u64>("out", "a number")
}

fn inst(
    id: &str,
    node: impl Node + 'static,
    inputs: Vec<InputSpec>,
    outputs: Vec<OutputSpec>,
) -> NodeInstance {
    NodeInstance {
        id: id.to_string(),
        kind: "test".to_string(),
        node: Box::new(node),
        inputs,
        outputs,
    }
}

fn edge(from: (usize, usize), to: (usize, usize)) -> EdgeSpec {
    EdgeSpec {
        from,
        to,
        delay: 0,
        capacity: 4,
    }
}

struct Probe {
    seen: Seen,
    sink_done: Arc<AtomicU64>,
    max_ahead: Arc<AtomicU64>,
    finished: Arc<AtomicU64>,
}

impl Probe {
    fn new() -> Self {
        Probe {
            seen: Arc::default(),
            sink_done: Arc::default(),
            max_ahead: Arc::default(),
            finished: Arc::default(),
        }
    }
    fn counter(&self, n: u64) -> Counter {
        Counter {
            n,
            sink_done: self.sink_done.clone(),
            max_ahead: self.max_ahead.clone(),
        }
    }
    fn collect(&self, spin: Duration) -> Collect {
        Collect {
            seen: self.seen.clone(),
            sink_done: self.sink_done.clone(),
            finished: self.finished.clone(),
            spin,
        }
    }
    fn seen(&self) -> Vec<(u64, Option<u64>)> {
        self.seen.lock().expect("the sink's lock").clone()
    }
}

fn map(spin_us: u64) -> Map {
    Map {
        spin: Duration::from_micros(spin_us),
        fail_at: None,
        panic_at: None,
    }
}

/// Runs on another thread and fails the test instead of hanging.
fn run_with_timeout(spec: PipelineSpec, options: RunOptions) -> RunReport {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(run(spec, options));
    });
    rx.recv_timeout(Duration::from_secs(60))
        .expect("run did not finish within 60 s")
}

fn opts(threads: usize) -> RunOptions {
    RunOptions {
        threads,
        ..RunOptions::default()
    }
}

/// source → a → b → sink, plus source → c → add(b, c) → sink2 (fan-out and a diamond).
fn diamond(probe: &Probe, probe2: &Probe, n: u64) -> PipelineSpec {
    PipelineSpec {
        nodes: vec![
            inst("source", probe.counter(n), vec![], vec![u64_out()]),
            inst("a", map(0), vec![u64_opt("in")], vec![u64_out()]),
            inst("b", map(50), vec![u64_opt("in")], vec![u64_out()]),
            inst("c", map(20), vec![u64_opt("in")], vec![u64_out()]),
            inst("add", Add, vec![u64_in("a"), u64_in("b")], vec![u64_out()]),
            inst("sink", probe.collect(Duration::ZERO), vec![u64_opt("in")], vec![]),
            inst(
                "sink2",
                probe2.collect(Duration::ZERO),
                vec![u64_opt("in")],
                vec![],
            ),
        ],
        edges: vec![
            edge((0, 0), (1, 0)),
            edge((1, 0), (2, 0)),
            edge((2, 0), (5, 0)),
            edge((0, 0), (3, 0)),
            edge((2, 0), (4, 0)),
            edge((3, 0), (4, 1)),
            edge((4, 0), (6, 0)),
        ],
    }
}

#[test]
fn every_frame_reaches_every_sink_once_in_order() {
    let (p, p2) = (Probe::new(), Probe::new());
    let report = run_with_timeout(diamond(&p, &p2, 200), opts(2));
    assert!(report.error.is_none(), "{:?}", report.error);
    assert_eq!(report.stats.frames, 200);
    for probe in [&p, &p2] {
        let seen = probe.seen();
        assert_eq!(seen.len(), 200);
        assert!(
            seen.iter()
                .enumerate()
                .all(|(i, (f, v))| *f == i as u64 && v.is_some())
        );
        assert_eq!(probe.finished.load(Ordering::SeqCst), 1);
    }
    let source = &report.stats.nodes[0];
    assert_eq!(source.calls, 200);
    assert!(report.stats.nodes.iter().all(|n| n.calls == 200));
}

#[test]
fn one_and_two_threads_give_identical_outputs() {
    let results: Vec<_> = [1, 2, 2]
        .into_iter()
        .map(|threads| {
            let (p, p2) = (Probe::new(), Probe::new());
            let report = run_with_timeout(diamond(&p, &p2, 300), opts(threads));
            assert!(report.error.is_none());
            (p.seen(), p2.seen())
        })
        .collect();
    assert_eq!(results[0], results[1]);
    assert_eq!(results[1], results[2]);
}

#[test]
fn feedback_edge_delivers_nothing_first_then_previous_output() {
    let p = Probe::new();
    let spec = PipelineSpec {
        nodes: vec![
            inst("source", p.counter(50), vec![], vec![u64_out()]),
            inst(
                "acc",
                Accumulate,
                vec![u64_in("in"), u64_opt("prev")],
                vec![u64_out()],
            ),
            inst("sink", p.collect(Duration::ZERO), vec![u64_opt("in")], vec![]),
        ],
        edges: vec![
            edge((0, 0), (1, 0)),
            EdgeSpec {
                from: (1, 0),
                to: (1, 1),
                delay: 1,
                capacity: 1,
            },
            edge((1, 0), (2, 0)),
        ],
    };
    let report = run_with_timeout(spec, opts(2));
    assert!(report.error.is_none(), "{:?}", report.error);
    let got: Vec<u64> = p.seen().iter().map(|(_, v)| v.unwrap()).collect();
    let mut want = Vec::new();
    let mut acc = 0u64;
    for f in 0..50u64 {
        acc += f * 3 + 1;
        want.push(acc);
    }
    assert_eq!(got, want);
}

#[test]
fn a_slow_sink_throttles_the_source_on_a_long_stream() {
    let p = Probe::new();
    let spec = PipelineSpec {
        nodes: vec![
            inst("source", p.counter(20_000), vec![], vec![u64_out()]),
            inst("map", map(0), vec![u64_opt("in")], vec![u64_out()]),
            inst(
                "sink",
                p.collect(Duration::from_micros(20)),
                vec![u64_opt("in")],
                vec![],
            ),
        ],
        edges: vec![edge((0, 0), (1, 0)), edge((1, 0), (2, 0))],
    };
    let options = RunOptions {
        max_in_flight: 3,
        ..opts(2)
    };
    let report = run_with_timeout(spec, options);
    assert!(report.error.is_none());
    assert_eq!(p.seen().len(), 20_000);
    // The source may be at most max_in_flight frames ahead of the sink's completed frames.
    assert!(
        p.max_ahead.load(Ordering::SeqCst) <= 3,
        "{}",
        p.max_ahead.load(Ordering::SeqCst)
    );
}

/// source → bad → sink, the sink taking `sink_spin` per frame.
fn failing_chain(p: &Probe, failing: Map, sink_spin: Duration) -> PipelineSpec {
    PipelineSpec {
        nodes: vec![
            inst("source", p.counter(1_000_000), vec![], vec![u64_out()]),
            inst("bad", failing, vec![u64_opt("in")], vec![u64_out()]),
            inst("sink", p.collect(sink_spin), vec![u64_opt("in")], vec![]),
        ],
        edges: vec![edge((0, 0), (1, 0)), edge((1, 0), (2, 0))],
    }
}

#[test]
fn a_failing_node_stops_the_graph_and_sinks_finish() {
    for threads in [1, 2] {
        let p = Probe::new();
        let failing = Map {
            fail_at: Some(7),
            ..map(0)
        };
        let report = run_with_timeout(failing_chain(&p, failing, Duration::ZERO), opts(threads));
        match &report.error {
            Some(RunError::NodeFailed {
                node, frame, message, ..
            }) => {
                assert_eq!((node.as_str(), *frame), ("bad", 7));
                assert_eq!(message, "synthetic failure: bad bytes");
                // The library error stays reachable, with its type, behind the run's error.
                let source = report.error.as_ref().and_then(|e| std::error::Error::source(e));
                let io = source
                    .and_then(|s| s.downcast_ref::<sharpy_runtime::Cause>())
                    .and_then(|c| c.get().downcast_ref::<std::io::Error>());
                assert_eq!(io.map(|e| e.kind()), Some(std::io::ErrorKind::InvalidData));
            }
            other => panic!("unexpected {other:?}"),
        }
        let seen = p.seen();
        assert_eq!(seen.len(), 7, "frames before the failure all reach the sink");
        assert_eq!(p.finished.load(Ordering::SeqCst), 1);
    }
}

#[test]
fn frames_in_flight_when_a_node_fails_still_reach_a_slow_sink() {
    // The sink takes 20 ms a frame, so the source and "bad" run frames ahead of it: when "bad"
    // fails on frame 3, frames 0–2 are still on their way and must not be dropped.
    for threads in [1, 2] {
        let p = Probe::new();
        let failing = Map {
            fail_at: Some(3),
            ..map(0)
        };
        let spec = failing_chain(&p, failing, Duration::from_millis(20));
        let report = run_with_timeout(spec, opts(threads));
        assert!(
            matches!(&report.error, Some(RunError::NodeFailed { frame: 3, .. })),
            "{:?}",
            report.error
        );
        let frames: Vec<u64> = p.seen().iter().map(|(f, _)| *f).collect();
        assert_eq!(frames, vec![0, 1, 2], "{threads} thread(s)");
        assert_eq!(p.finished.load(Ordering::SeqCst), 1);
    }
}

#[test]
fn a_panicking_node_is_reported_not_propagated() {
    let p = Probe::new();
    let panicking = Map {
        panic_at: Some(3),
        ..map(0)
    };
    let report = run_with_timeout(failing_chain(&p, panicking, Duration::ZERO), opts(2));
    match &report.error {
        Some(RunError::NodePanicked { node, frame, message }) => {
            assert_eq!((node.as_str(), *frame), ("bad", 3));
            assert!(message.contains("synthetic panic"));
        }
        other => panic!("unexpected {other:?}"),
    }
    assert_eq!(p.seen().len(), 3);
    assert_eq!(p.finished.load(Ordering::SeqCst), 1);
}

#[test]
fn a_stop_request_drains_and_finishes() {
    let p = Probe::new();
    let stop = Arc::new(AtomicBool::new(false));
    let spec = failing_chain(&p, map(100), Duration::ZERO);
    let options = RunOptions {
        stop: stop.clone(),
        ..opts(2)
    };
    let stopper = {
        let stop = stop.clone();
        std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(100));
            stop.store(true, Ordering::SeqCst);
        })
    };
    let report = run_with_timeout(spec, options);
    stopper.join().unwrap();
    let frames = match report.error {
        Some(RunError::Interrupted { frames }) => frames,
        other => panic!("unexpected {other:?}"),
    };
    let seen = p.seen();
    assert!(frames > 0 && frames as usize == seen.len());
    assert!(seen.iter().enumerate().all(|(i, (f, _))| *f == i as u64));
    assert_eq!(p.finished.load(Ordering::SeqCst), 1);
}

struct FailStart;
impl Node for FailStart {
    fn process(&mut self, _: &FrameContext, _: &Inputs, _: &mut Outputs) -> Result<Flow, NodeError> {
        Ok(Flow::Continue)
    }
    fn start(&mut self) -> Result<(), NodeError> {
        Err(NodeError::new("cannot open device"))
    }
}

#[test]
fn a_failing_start_finishes_the_nodes_already_started() {
    let p = Probe::new();
    let spec = PipelineSpec {
        nodes: vec![
            inst("sink", p.collect(Duration::ZERO), vec![u64_opt("in")], vec![]),
            inst("source", FailStart, vec![], vec![u64_out()]),
        ],
        edges: vec![edge((1, 0), (0, 0))],
    };
    let report = run_with_timeout(spec, opts(2));
    assert!(
        matches!(&report.error, Some(RunError::Lifecycle { node, stage: "start", .. }) if node == "source")
    );
    assert_eq!(p.finished.load(Ordering::SeqCst), 1);
}

#[test]
fn a_bad_hand_built_pipeline_is_refused() {
    let p = Probe::new();
    let spec = PipelineSpec {
        nodes: vec![inst("source", p.counter(3), vec![], vec![u64_out()])],
        edges: vec![edge((0, 0), (5, 0))],
    };
    let report = run_with_timeout(spec, opts(1));
    assert!(matches!(report.error, Some(RunError::Invalid(_))));
}

#[test]
fn absence_is_delivered_as_nothing() {
    // A producer that sets no output still advances its consumers by one frame.
    struct Sometimes;
    impl Node for Sometimes {
        fn process(&mut self, ctx: &FrameContext, _: &Inputs, out: &mut Outputs) -> Result<Flow, NodeError> {
            if ctx.frame == 10 {
                return Ok(Flow::EndOfStream);
            }
            if ctx.frame.is_multiple_of(2) {
                out.put("out", ctx.frame)?;
            }
            Ok(Flow::Continue)
        }
    }
    let p = Probe::new();
    let spec = PipelineSpec {
        nodes: vec![
            inst("source", Sometimes, vec![], vec![u64_out()]),
            inst("sink", p.collect(Duration::ZERO), vec![u64_opt("in")], vec![]),
        ],
        edges: vec![edge((0, 0), (1, 0))],
    };
    let report = run_with_timeout(spec, opts(2));
    assert!(report.error.is_none());
    let seen = p.seen();
    assert_eq!(seen.len(), 10);
    assert!(seen.iter().all(|(f, v)| f.is_multiple_of(2) == v.is_some()));
}
