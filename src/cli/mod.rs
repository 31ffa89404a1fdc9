//! Command-line parsing and dispatch. Each subcommand lives in its own module; errors are
//! reported once, here, with their full cause chain.

mod eval;
mod graph_cmds;
mod model;
mod run;
mod synth;

use clap::{Parser, Subcommand};
use sharpy_graph::Override;
use std::path::PathBuf;
use std::process::ExitCode;

/// The default pipeline, run by `sharpy` with no arguments: the learned pipeline.
#[cfg(feature = "network")]
pub const DEFAULT_GRAPH: &str = include_str!("../../examples/track_learned.ron");
/// Name shown for the embedded default graph.
#[cfg(feature = "network")]
pub const DEFAULT_GRAPH_NAME: &str = "examples/track_learned.ron";
/// The default pipeline of a build without the learned detector: the ground-truth detector.
#[cfg(not(feature = "network"))]
pub const DEFAULT_GRAPH: &str = include_str!("../../examples/track_synthetic.ron");
/// Name shown for the embedded default graph.
#[cfg(not(feature = "network"))]
pub const DEFAULT_GRAPH_NAME: &str = "examples/track_synthetic.ron";

/// sharpy — hand pose and shape tracking for RGB-D cameras, in pure Rust.
#[derive(Parser)]
#[command(name = "sharpy", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// Run a pipeline graph (the built-in default when GRAPH is omitted).
    Run(RunArgs),
    /// Check a graph and the files its parameters name (models, recordings) without running it.
    Check {
        /// The graph file (RON).
        graph: PathBuf,
        /// Override a parameter: NODE.PARAM=VALUE (repeatable).
        #[arg(long = "set", value_name = "NODE.PARAM=VALUE")]
        set: Vec<Override>,
    },
    /// Print a graph in Graphviz DOT (feedback edges dashed).
    Dot {
        /// The graph file (RON).
        graph: PathBuf,
    },
    /// Recompute the accuracy table (MEPE, PCK, AUC, shape, failures) from a results JSONL.
    Eval(eval::EvalArgs),
    /// List node kinds with their ports and parameters.
    Nodes {
        /// Show only this kind.
        kind: Option<String>,
    },
    /// The hand model: export, pose, prior, info.
    #[command(subcommand)]
    Model(model::ModelCommand),
    /// Synthetic data: export training sets.
    #[command(subcommand)]
    Synth(synth::SynthCommand),
}

/// Arguments of `sharpy run`.
#[derive(clap::Args, Default)]
pub struct RunArgs {
    /// The graph file (RON); default: the built-in synthetic pipeline.
    pub graph: Option<PathBuf>,
    /// Output folder (default: out/<graph file stem>/).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Worker threads (overrides the graph's `threads`).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Override a parameter: NODE.PARAM=VALUE (repeatable).
    #[arg(long = "set", value_name = "NODE.PARAM=VALUE")]
    pub set: Vec<Override>,
    /// Print plain log lines instead of a progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// Parses the command line and runs it; the exit code says how it went.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        None => run::run(RunArgs::default()),
        Some(Command::Run(args)) => run::run(args),
        Some(Command::Check { graph, set }) => graph_cmds::check(&graph, &set).map(|()| ExitCode::SUCCESS),
        Some(Command::Dot { graph }) => graph_cmds::dot(&graph).map(|()| ExitCode::SUCCESS),
        Some(Command::Eval(args)) => eval::eval(&args).map(|()| ExitCode::SUCCESS),
        Some(Command::Nodes { kind }) => graph_cmds::nodes(kind.as_deref()).map(|()| ExitCode::SUCCESS),
        Some(Command::Model(cmd)) => model::run(cmd).map(|()| ExitCode::SUCCESS),
        Some(Command::Synth(cmd)) => synth::run(cmd).map(|()| ExitCode::SUCCESS),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {}", report(&e));
            ExitCode::FAILURE
        }
    }
}

/// The error and its causes, each cause once: most error types write their cause into their own
/// message already, so a cause the text so far contains is not repeated.
fn report(e: &anyhow::Error) -> String {
    let mut text = e.to_string();
    for cause in e.chain().skip(1) {
        let c = cause.to_string();
        if !text.contains(&c) {
            text = format!("{text}: {c}");
        }
    }
    text
}
