//! `sharpy run`: check the graph, build its nodes, run it with a progress bar and Ctrl-C
//! handling, then print the statistics table and write `stats.json` next to the outputs.

use super::{DEFAULT_GRAPH, DEFAULT_GRAPH_NAME, RunArgs};
use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use sharpy_graph::CheckedGraph;
use sharpy_runtime::{RunError, RunOptions};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// Runs a graph; the exit code is 0 on success, 1 on a failure, 130 when interrupted.
pub fn run(args: RunArgs) -> Result<ExitCode> {
    let registry = sharpy_nodes::registry();
    let (graph_path, graph) = match &args.graph {
        Some(p) => (p.clone(), sharpy_graph::load(p)?),
        None => {
            let p = PathBuf::from(DEFAULT_GRAPH_NAME);
            let g = sharpy_graph::parse_graph(DEFAULT_GRAPH, &p)?;
            (p, g)
        }
    };
    let mut checked: CheckedGraph = sharpy_graph::check(&graph, &graph_path, &registry, &args.set)?;
    if let Some(t) = args.threads {
        if t == 0 || t > sharpy_graph::check::MAX_THREADS {
            anyhow::bail!(
                "--threads {t}: expected 1 to {}",
                sharpy_graph::check::MAX_THREADS
            );
        }
        checked.threads = t;
    }
    let out_dir = args.out.clone().unwrap_or_else(|| default_out_dir(&graph_path));
    std::fs::create_dir_all(&out_dir)
        .with_context(|| format!("cannot create the output folder {}", out_dir.display()))?;
    let spec = checked.instantiate(&out_dir)?;
    let expected: Option<u64> = spec
        .nodes
        .iter()
        .filter(|n| n.inputs.is_empty())
        .filter_map(|n| n.node.expected_frames())
        .min();

    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = Arc::clone(&stop);
        // A second handler cannot be installed (tests may run several graphs in one process);
        // then Ctrl-C simply keeps its default behaviour.
        let _ = ctrlc::set_handler(move || stop.store(true, Ordering::SeqCst));
    }
    let interactive = std::io::stderr().is_terminal() && !args.quiet;
    let bar = progress_bar(expected, interactive);
    let progress: Box<dyn Fn(u64) + Send + Sync> = {
        let bar = bar.clone();
        let step = expected.map_or(100, |n| (n / 10).max(1));
        Box::new(move |done| match &bar {
            Some(bar) => bar.set_position(done),
            None => {
                if done % step == 0 {
                    match expected {
                        Some(n) => eprintln!("frame {done}/{n}"),
                        None => eprintln!("frame {done}"),
                    }
                }
            }
        })
    };
    eprintln!("{}", checked.summary());
    let report = sharpy_runtime::run(
        spec,
        RunOptions {
            threads: checked.threads,
            max_in_flight: checked.max_in_flight,
            stop,
            progress: Some(progress),
        },
    );
    if let Some(bar) = bar {
        bar.finish_and_clear();
    }

    println!("{}", report.stats.table());
    for (node, summary) in &report.summaries {
        println!("\n[{node}]\n{summary}");
    }
    let stats_path = out_dir.join("stats.json");
    let json = serde_json::to_string_pretty(&report.stats).context("cannot serialise the statistics")?;
    std::fs::write(&stats_path, json).with_context(|| format!("cannot write {}", stats_path.display()))?;
    eprintln!("outputs in {}", out_dir.display());

    for e in &report.finish_errors {
        eprintln!("error: {e}");
    }
    match &report.error {
        None if report.finish_errors.is_empty() => Ok(ExitCode::SUCCESS),
        None => Ok(ExitCode::FAILURE),
        Some(e @ RunError::Interrupted { .. }) => {
            eprintln!("{e}; outputs were flushed");
            Ok(ExitCode::from(130))
        }
        Some(e) => {
            eprintln!("error: {e}");
            Ok(ExitCode::FAILURE)
        }
    }
}

/// Where `run` writes when `--out` is not given: `out/GRAPH-STEM`.
pub(super) fn default_out_dir(graph: &Path) -> PathBuf {
    let stem = graph
        .file_stem()
        .map_or("graph".into(), |s| s.to_string_lossy().into_owned());
    Path::new("out").join(stem)
}

fn progress_bar(expected: Option<u64>, interactive: bool) -> Option<ProgressBar> {
    if !interactive {
        return None;
    }
    let bar = match expected {
        Some(n) => ProgressBar::new(n),
        None => ProgressBar::new_spinner(),
    };
    let style = ProgressStyle::with_template(
        "{spinner} [{elapsed_precise}] {bar:40} {pos}/{len} frames ({per_sec}, eta {eta})",
    )
    .unwrap_or_else(|_| ProgressStyle::default_bar());
    bar.set_style(style);
    Some(bar)
}
