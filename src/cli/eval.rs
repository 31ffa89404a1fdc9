//! `sharpy eval RESULTS.jsonl`: the metrics table (MEPE, PCK@15/30, AUC, shape error, failure rate
//! per side) recomputed from a results file alone, exactly as the `metrics` sink computes it.

use anyhow::{Context, Result};
use std::path::{Path, PathBuf};

/// Arguments of `sharpy eval`.
#[derive(clap::Args)]
#[command(
    after_help = "Uncertainty flags (when the results carry per-segment verdicts) are scored per segment and \
frame against the truth: a segment is truly unreliable when its keypoint is more than 15 mm from the truth, \
when its true visible fraction is below tau_v (0.08), or when its observations are wrong: more than half of \
the pixels the detector labels with the segment show, in the ground-truth correspondence image, another \
segment or no hand (recorded per segment as `wrong_observations` where the run had ground truth)."
)]
pub struct EvalArgs {
    /// The `jsonl` sink's results file (one row per frame, with `ground_truth`).
    pub results: PathBuf,
    /// Hand model for the shape error: `builtin` or a right-hand MANO-format .npz.
    #[arg(long, default_value = sharpy_hand::npz::BUILTIN_MODEL)]
    pub model: String,
    /// Also write the report as JSON (the `metrics` sink's `metrics.json` format).
    #[arg(long)]
    pub json: Option<PathBuf>,
}

/// Prints the table; writes the JSON report when asked.
pub fn eval(args: &EvalArgs) -> Result<()> {
    let report = sharpy_tracking::metrics::evaluate_file(&args.results, &args.model)?;
    if report.frames == 0 {
        anyhow::bail!(
            "{}: no row has ground truth, nothing to evaluate",
            args.results.display()
        );
    }
    println!("{}", report.table());
    // Uncertainty flags vs truth, when the results carry per-segment verdicts.
    let rows = sharpy_io::read_rows(&args.results)?;
    let criteria = sharpy_tracking::uncertainty::eval::TruthCriteria::default();
    if let Some(u) = sharpy_tracking::uncertainty::eval::evaluate_rows(&rows, criteria)
        .with_context(|| format!("uncertainty evaluation of {}", args.results.display()))?
    {
        println!("{}", u.table());
    }
    if let Some(out) = &args.json {
        write_json(out, &report)?;
    }
    Ok(())
}

fn write_json(out: &Path, report: &impl serde::Serialize) -> Result<()> {
    let text = serde_json::to_string_pretty(report).context("serialising the report")?;
    std::fs::write(out, text + "\n").with_context(|| format!("cannot write {}", out.display()))
}
