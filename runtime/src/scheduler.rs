//! The scheduler: runs a checked pipeline on a fixed pool of worker threads. Each node processes
//! frames strictly in order; different nodes, and successive frames in different nodes, overlap.
//!
//! Every edge is a bounded crossbeam channel. A node runs frame f when every connected input holds
//! a packet and every outgoing edge has room (the producer is blocked otherwise); sources may run
//! at most `max_in_flight` frames ahead of the slowest sink, which bounds memory for any stream
//! length. Scheduling decisions are taken under one lock; data moves through the channels.

use crate::error::{PipelineError, RunError};
use crate::message::Packet;
use crate::node::{Flow, FrameContext, InputSpec, Inputs, Node, OutputSpec, Outputs};
use crate::stats::{DurationHistogram, NodeStats, RunStats};
use crossbeam_channel::{Receiver, Sender, bounded, unbounded};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};

/// A built node with its declared ports.
pub struct NodeInstance {
    /// Node id.
    pub id: String,
    /// Node kind name.
    pub kind: String,
    /// The node.
    pub node: Box<dyn Node>,
    /// Declared inputs, in port order.
    pub inputs: Vec<InputSpec>,
    /// Declared outputs, in port order.
    pub outputs: Vec<OutputSpec>,
}

/// An edge between an output port and an input port, by index.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct EdgeSpec {
    /// (node index, output port index).
    pub from: (usize, usize),
    /// (node index, input port index).
    pub to: (usize, usize),
    /// Frames of delay: the input receives the output of frame f − delay, "nothing" before.
    pub delay: u32,
    /// Packets the edge holds before its producer is blocked (at least 1).
    pub capacity: usize,
}

/// A pipeline ready to run: nodes and edges, already validated by the graph loader.
pub struct PipelineSpec {
    /// The nodes, in graph order.
    pub nodes: Vec<NodeInstance>,
    /// The edges.
    pub edges: Vec<EdgeSpec>,
}

/// Progress callback: called with the number of frames that have reached every sink.
pub type ProgressFn = Box<dyn Fn(u64) + Send + Sync>;

/// How to run a pipeline.
pub struct RunOptions {
    /// Worker threads (at least 1).
    pub threads: usize,
    /// Frames a source may run ahead of the slowest sink (at least 1).
    pub max_in_flight: usize,
    /// Set to request a clean stop (Ctrl-C): sources stop, frames in flight drain, nodes finish.
    pub stop: Arc<AtomicBool>,
    /// Called as frames complete.
    pub progress: Option<ProgressFn>,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            threads: 2,
            max_in_flight: 4,
            stop: Arc::new(AtomicBool::new(false)),
            progress: None,
        }
    }
}

/// The outcome of a run. Produced even when the run failed: sinks have been finished.
#[derive(Debug)]
pub struct RunReport {
    /// Per-node statistics.
    pub stats: RunStats,
    /// Why the run stopped early, if it did.
    pub error: Option<RunError>,
    /// Errors from `finish` hooks (reported, never hiding `error`).
    pub finish_errors: Vec<RunError>,
    /// End-of-run summaries of nodes that have one: (node id, text).
    pub summaries: Vec<(String, String)>,
}

impl RunReport {
    /// The first error of the run, if any: the run's own, else the first finish error.
    pub fn first_error(&self) -> Option<&RunError> {
        self.error.as_ref().or(self.finish_errors.first())
    }
}

/// A packet tagged with the frame at which its consumer reads it.
struct Tagged {
    frame: u64,
    packet: Packet,
}

struct Edge {
    tx: Sender<Tagged>,
    rx: Receiver<Tagged>,
    /// Frames of delay.
    delay: u64,
    /// Packets the edge may hold before its producer waits: capacity + delay, since a feedback
    /// edge holds its `delay` packets by design.
    room: usize,
}

struct NodeState {
    id: String,
    kind: String,
    /// `None` while a worker runs it.
    node: Option<Box<dyn Node>>,
    next_frame: u64,
    running: bool,
    /// Has no connected inputs: paced by `max_in_flight`.
    source_like: bool,
    /// Nobody consumes its outputs: counts for "frames complete".
    sink_like: bool,
    hist: DurationHistogram,
    wait: Duration,
    last_end: Instant,
}

struct State {
    nodes: Vec<NodeState>,
    /// First frame index that does not exist (set by a source's end of stream, a failure or a stop).
    end_frame: Option<u64>,
    failure: Option<RunError>,
    interrupted: bool,
    /// Tasks queued or running.
    active: usize,
    done: bool,
    /// Frames that reached every sink.
    completed: u64,
}

impl State {
    /// Ends the stream before `frame` (a source's end, or a node failing there), never later
    /// than an end already set.
    fn end_stream_at(&mut self, frame: u64) {
        self.end_frame = Some(self.end_frame.map_or(frame, |e| e.min(frame)));
    }
}

struct Shared {
    state: Mutex<State>,
    finished: Condvar,
    edges: Vec<Edge>,
    /// Per node, per input port: the edge feeding it.
    inputs_of: Vec<Vec<Option<usize>>>,
    /// Per node, per output port: the edges it feeds.
    outputs_of: Vec<Vec<Vec<usize>>>,
    input_specs: Vec<Vec<InputSpec>>,
    output_specs: Vec<Vec<OutputSpec>>,
    /// Node indices to run; `None` tells a worker to exit.
    tasks: Sender<Option<usize>>,
    task_rx: Receiver<Option<usize>>,
    /// Workers waiting for a task right now ([`FrameContext::idle_workers`]).
    idle: AtomicUsize,
    max_in_flight: u64,
    stop: Arc<AtomicBool>,
    progress: Option<ProgressFn>,
}

/// Runs a pipeline to the end of its streams, a failure, or a stop request. A node failing on
/// frame k ends the stream there: the frames before k still run through every node. Every node
/// that was started is finished (sinks flush) before this returns.
pub fn run(spec: PipelineSpec, options: RunOptions) -> RunReport {
    let started = Instant::now();
    let threads = options.threads.max(1);
    let PipelineSpec { mut nodes, edges } = spec;

    if let Err(e) = check_indices(&nodes, &edges) {
        let mut report = empty_report(&nodes, threads, started);
        report.error = Some(RunError::Invalid(e));
        return report;
    }
    if let Err((i, e)) = start_all(&mut nodes) {
        let mut report = empty_report(&nodes, threads, started);
        report.error = Some(RunError::Lifecycle {
            node: nodes[i].id.clone(),
            stage: "start",
            message: e.message,
            cause: e.cause,
        });
        report.finish_errors = finish_all(nodes.iter_mut().take(i).map(|n| (n.id.as_str(), &mut n.node)));
        return report;
    }

    let shared = Arc::new(Shared::new(nodes, &edges, options));
    {
        let mut st = shared.lock();
        shared.schedule(&mut st);
    }
    let workers: Vec<_> = (0..threads)
        .map(|_| {
            let shared = Arc::clone(&shared);
            std::thread::spawn(move || {
                loop {
                    shared.idle.fetch_add(1, Ordering::Relaxed);
                    let task = shared.task_rx.recv();
                    shared.idle.fetch_sub(1, Ordering::Relaxed);
                    let Ok(Some(i)) = task else { break };
                    shared.run_task(i);
                }
            })
        })
        .collect();
    {
        let mut st = shared.lock();
        while !st.done {
            // The timeout lets a stop request reach a graph whose nodes are all slow.
            let (guard, _) = shared
                .finished
                .wait_timeout(st, Duration::from_millis(20))
                .unwrap_or_else(|p| p.into_inner());
            st = guard;
            if !st.done && st.end_frame.is_none() && shared.stop.load(Ordering::Relaxed) {
                shared.schedule(&mut st);
            }
        }
    }
    for _ in 0..threads {
        let _ = shared.tasks.send(None);
    }
    for w in workers {
        let _ = w.join();
    }

    let wall = started.elapsed();
    let mut st = shared.lock();
    let frames = st.completed;
    let mut error = st.failure.take();
    if error.is_none() && st.interrupted {
        error = Some(RunError::Interrupted { frames });
    }
    if error.is_none()
        && let Some(stalled) = stalled_message(&st)
    {
        error = Some(RunError::Stalled(stalled));
    }
    let mut stats = run_stats(&st, frames, wall, threads);
    for (ns, n) in stats.nodes.iter_mut().zip(&st.nodes) {
        ns.warnings = n.node.as_ref().map_or(0, |node| node.warnings());
    }
    let mut nodes: Vec<(String, Box<dyn Node>)> = st
        .nodes
        .iter_mut()
        .filter_map(|n| n.node.take().map(|node| (n.id.clone(), node)))
        .collect();
    drop(st);
    let finish_errors = finish_all(nodes.iter_mut().map(|(id, node)| (id.as_str(), node)));
    let summaries = nodes
        .iter()
        .filter_map(|(id, node)| node.summary().map(|s| (id.clone(), s)))
        .collect();
    RunReport {
        stats,
        error,
        finish_errors,
        summaries,
    }
}

/// Re-checks what the graph loader guarantees, so that a hand-built pipeline cannot make the
/// scheduler index out of bounds.
fn check_indices(nodes: &[NodeInstance], edges: &[EdgeSpec]) -> Result<(), PipelineError> {
    if nodes.is_empty() {
        return Err(PipelineError::NoNodes);
    }
    let mut fed: Vec<Vec<bool>> = nodes.iter().map(|n| vec![false; n.inputs.len()]).collect();
    for e in edges {
        let from_ok = nodes.get(e.from.0).is_some_and(|n| e.from.1 < n.outputs.len());
        let to_ok = nodes.get(e.to.0).is_some_and(|n| e.to.1 < n.inputs.len());
        if !from_ok || !to_ok {
            return Err(PipelineError::NoSuchPort {
                from: e.from,
                to: e.to,
            });
        }
        let (src, dst) = (&nodes[e.from.0], &nodes[e.to.0]);
        let (out, inp) = (&src.outputs[e.from.1], &dst.inputs[e.to.1]);
        if out.ty != inp.ty {
            return Err(PipelineError::TypeMismatch {
                input: format!("{}.{}", dst.id, inp.name),
                expects: inp.ty.name(),
                output: format!("{}.{}", src.id, out.name),
                carries: out.ty.name(),
            });
        }
        if std::mem::replace(&mut fed[e.to.0][e.to.1], true) {
            return Err(PipelineError::TwoEdges {
                node: dst.id.clone(),
                input: inp.name,
            });
        }
    }
    Ok(())
}

/// Runs `f`, turning a panic into an error.
fn guarded(f: impl FnOnce() -> Result<(), crate::NodeError>) -> Result<(), crate::NodeError> {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(result) => result,
        Err(p) => Err(crate::NodeError::new(format!("panicked: {}", panic_message(&*p)))),
    }
}

fn panic_message(p: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        s.to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "a non-string panic payload".to_string()
    }
}

fn start_all(nodes: &mut [NodeInstance]) -> Result<(), (usize, crate::NodeError)> {
    for (i, inst) in nodes.iter_mut().enumerate() {
        guarded(|| inst.node.start()).map_err(|m| (i, m))?;
    }
    Ok(())
}

fn finish_all<'a>(nodes: impl Iterator<Item = (&'a str, &'a mut Box<dyn Node>)>) -> Vec<RunError> {
    let mut errors = Vec::new();
    for (id, node) in nodes {
        if let Err(e) = guarded(|| node.finish()) {
            errors.push(RunError::Lifecycle {
                node: id.to_string(),
                stage: "finish",
                message: e.message,
                cause: e.cause,
            });
        }
    }
    errors
}

fn empty_report(nodes: &[NodeInstance], threads: usize, started: Instant) -> RunReport {
    let none = DurationHistogram::default();
    RunReport {
        stats: RunStats {
            frames: 0,
            wall_s: started.elapsed().as_secs_f64(),
            fps: 0.0,
            threads,
            nodes: nodes
                .iter()
                .map(|n| NodeStats::from_histogram(&n.id, &n.kind, &none, Duration::ZERO))
                .collect(),
        },
        error: None,
        finish_errors: Vec::new(),
        summaries: Vec::new(),
    }
}

fn run_stats(st: &State, frames: u64, wall: Duration, threads: usize) -> RunStats {
    let wall_s = wall.as_secs_f64();
    RunStats {
        frames,
        wall_s,
        fps: if wall_s > 0.0 { frames as f64 / wall_s } else { 0.0 },
        threads,
        nodes: st
            .nodes
            .iter()
            .map(|n| NodeStats::from_histogram(&n.id, &n.kind, &n.hist, n.wait))
            .collect(),
    }
}

/// When nothing runs but some node has not reached the end: say who waits where. Reported as an
/// error instead of hanging; it indicates a runtime bug, since validated graphs always progress.
fn stalled_message(st: &State) -> Option<String> {
    if st.failure.is_some() {
        return None;
    }
    let waiting: Vec<String> = st
        .nodes
        .iter()
        .filter(|n| st.end_frame.is_none_or(|e| n.next_frame < e))
        .map(|n| format!("\"{}\" at frame {}", n.id, n.next_frame))
        .collect();
    if waiting.is_empty() {
        None
    } else {
        Some(format!("no node can run; waiting: {}", waiting.join(", ")))
    }
}

impl Shared {
    fn new(nodes: Vec<NodeInstance>, edges: &[EdgeSpec], options: RunOptions) -> Self {
        let mut inputs_of: Vec<Vec<Option<usize>>> =
            nodes.iter().map(|n| vec![None; n.inputs.len()]).collect();
        let mut outputs_of: Vec<Vec<Vec<usize>>> =
            nodes.iter().map(|n| vec![Vec::new(); n.outputs.len()]).collect();
        let mut channels = Vec::with_capacity(edges.len());
        for (k, e) in edges.iter().enumerate() {
            let delay = u64::from(e.delay);
            let room = e.capacity.max(1) + e.delay as usize;
            let (tx, rx) = bounded(room);
            for d in 0..delay {
                // The first `delay` frames of a feedback edge read an explicit "nothing".
                let _ = tx.try_send(Tagged {
                    frame: d,
                    packet: None,
                });
            }
            channels.push(Edge { tx, rx, delay, room });
            inputs_of[e.to.0][e.to.1] = Some(k);
            outputs_of[e.from.0][e.from.1].push(k);
        }
        let now = Instant::now();
        let input_specs = nodes.iter().map(|n| n.inputs.clone()).collect();
        let output_specs = nodes.iter().map(|n| n.outputs.clone()).collect();
        let states = nodes
            .into_iter()
            .enumerate()
            .map(|(i, inst)| NodeState {
                source_like: inputs_of[i].iter().all(|e| e.is_none()),
                sink_like: outputs_of[i].iter().all(|e| e.is_empty()),
                id: inst.id,
                kind: inst.kind,
                node: Some(inst.node),
                next_frame: 0,
                running: false,
                hist: DurationHistogram::default(),
                wait: Duration::ZERO,
                last_end: now,
            })
            .collect();
        let (tasks, task_rx) = unbounded();
        Shared {
            state: Mutex::new(State {
                nodes: states,
                end_frame: None,
                failure: None,
                interrupted: false,
                active: 0,
                done: false,
                completed: 0,
            }),
            finished: Condvar::new(),
            edges: channels,
            inputs_of,
            outputs_of,
            input_specs,
            output_specs,
            tasks,
            task_rx,
            idle: AtomicUsize::new(0),
            max_in_flight: options.max_in_flight.max(1) as u64,
            stop: options.stop,
            progress: options.progress,
        }
    }

    fn lock(&self) -> MutexGuard<'_, State> {
        // Node code never runs under the lock, so it is never poisoned by a node's panic; if it
        // were, the state is still consistent enough to stop cleanly.
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Frames every sink has completed.
    fn sinks_done(st: &State) -> u64 {
        let done = st
            .nodes
            .iter()
            .filter(|n| n.sink_like)
            .map(|n| n.next_frame)
            .min()
            .unwrap_or(0);
        st.end_frame.map_or(done, |e| done.min(e))
    }

    fn is_ready(&self, st: &State, i: usize) -> bool {
        let n = &st.nodes[i];
        if n.running || n.node.is_none() {
            return false;
        }
        let f = n.next_frame;
        if st.end_frame.is_some_and(|e| f >= e) {
            return false;
        }
        if n.source_like && f >= Self::sinks_done(st) + self.max_in_flight {
            return false;
        }
        let inputs_ready = self.inputs_of[i]
            .iter()
            .flatten()
            .all(|&e| !self.edges[e].rx.is_empty());
        let room = self.outputs_of[i]
            .iter()
            .flatten()
            .all(|&e| self.edges[e].rx.len() < self.edges[e].room);
        inputs_ready && room
    }

    /// Starts every ready node; marks the run done when nothing runs and nothing can.
    fn schedule(&self, st: &mut State) {
        if st.failure.is_none() && st.end_frame.is_none() && self.stop.load(Ordering::Relaxed) {
            // Stop request: end the stream after the frames every source has produced, so the
            // frames in flight still reach the sinks.
            let produced = st
                .nodes
                .iter()
                .filter(|n| n.source_like)
                .map(|n| n.next_frame)
                .min()
                .unwrap_or(0);
            st.end_frame = Some(produced);
            st.interrupted = true;
        }
        // Downstream nodes first: draining keeps queues short.
        for i in (0..st.nodes.len()).rev() {
            if self.is_ready(st, i) {
                st.nodes[i].running = true;
                st.active += 1;
                let _ = self.tasks.send(Some(i));
            }
        }
        if st.active == 0 {
            st.done = true;
            self.finished.notify_all();
        }
    }

    /// Runs node `i` on its next frame on the calling worker.
    fn run_task(&self, i: usize) {
        let (node, frame, id) = {
            let mut st = self.lock();
            let n = &mut st.nodes[i];
            (n.node.take(), n.next_frame, n.id.clone())
        };
        let Some(mut node) = node else {
            let mut st = self.lock();
            st.failure
                .get_or_insert(RunError::Invalid(PipelineError::ScheduledTwice { node: id }));
            st.end_frame = Some(0);
            st.active -= 1;
            self.schedule(&mut st);
            return;
        };
        let began = Instant::now();
        let outcome = self.process(i, &mut node, frame, &id);
        let elapsed = began.elapsed();

        let mut st = self.lock();
        let before = Self::sinks_done(&st);
        {
            let n = &mut st.nodes[i];
            n.node = Some(node);
            n.running = false;
            n.wait += began.saturating_duration_since(n.last_end);
            n.last_end = Instant::now();
        }
        match outcome {
            Ok(Flow::Continue) => {
                let n = &mut st.nodes[i];
                n.hist.record(elapsed);
                n.next_frame += 1;
            }
            Ok(Flow::EndOfStream) => st.end_stream_at(frame),
            Err(e) => {
                // Like an end of stream at this frame: the frames before it, already past this
                // node, still reach every sink, so that no result already produced is lost.
                st.end_stream_at(frame);
                st.failure.get_or_insert(e);
            }
        }
        st.active -= 1;
        let after = Self::sinks_done(&st);
        if after > before {
            st.completed = after;
            if let Some(progress) = &self.progress {
                progress(after);
            }
        }
        self.schedule(&mut st);
    }

    /// Pops the inputs, runs `process`, pushes the outputs.
    fn process(&self, i: usize, node: &mut Box<dyn Node>, frame: u64, id: &str) -> Result<Flow, RunError> {
        let port_error = |message: String| RunError::Port {
            node: id.to_string(),
            frame,
            message,
        };
        let mut packets = Vec::with_capacity(self.inputs_of[i].len());
        for (p, edge) in self.inputs_of[i].iter().enumerate() {
            let Some(e) = edge else {
                packets.push(None);
                continue;
            };
            match self.edges[*e].rx.try_recv() {
                Ok(t) if t.frame == frame => packets.push(t.packet),
                Ok(t) => {
                    return Err(port_error(format!(
                        "input \"{}\" received frame {} instead of {frame}",
                        self.input_specs[i][p].name, t.frame
                    )));
                }
                Err(_) => {
                    return Err(port_error(format!(
                        "input \"{}\" was empty",
                        self.input_specs[i][p].name
                    )));
                }
            }
        }
        let inputs = Inputs::from_parts(&self.input_specs[i], packets);
        let mut outputs = Outputs::for_specs(&self.output_specs[i]);
        let ctx = FrameContext::new(frame, id).with_idle_workers(&self.idle);
        let flow = match catch_unwind(AssertUnwindSafe(|| node.process(&ctx, &inputs, &mut outputs))) {
            Ok(Ok(flow)) => flow,
            Ok(Err(e)) => {
                return Err(RunError::NodeFailed {
                    node: id.to_string(),
                    frame,
                    message: e.message,
                    cause: e.cause,
                });
            }
            Err(p) => {
                return Err(RunError::NodePanicked {
                    node: id.to_string(),
                    frame,
                    message: panic_message(&*p),
                });
            }
        };
        if flow == Flow::EndOfStream {
            return Ok(flow);
        }
        for (p, edges) in self.outputs_of[i].iter().enumerate() {
            for &e in edges {
                let edge = &self.edges[e];
                let tagged = Tagged {
                    frame: frame + edge.delay,
                    packet: outputs.packets[p].clone(),
                };
                if edge.tx.try_send(tagged).is_err() {
                    return Err(port_error(format!(
                        "output \"{}\" had no room",
                        self.output_specs[i][p].name
                    )));
                }
            }
        }
        Ok(flow)
    }
}
