//! `sharpy model …`: the hand model's command-line face — export the built-in hand (MANO `.npz`,
//! OBJ, PLY coloured by correspondence or label), pose a model from MANO parameters, build the prior.

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use serde::Deserialize;
use sharpy_hand::pose::{HandPose, ManoInput, NUM_HAND_POSE};
use sharpy_hand::{CorrespondenceSpace, HandModel, PosePrior, Side, Skinner};
use std::path::{Path, PathBuf};

/// `sharpy model` subcommands.
#[derive(Subcommand)]
pub enum ModelCommand {
    /// Write a model: .npz (MANO format), .obj or .ply (with --colors: coloured by c(v), plus
    /// FILE.labels.ply coloured by segment label).
    Export {
        #[command(flatten)]
        model: ModelArgs,
        /// Colour a .ply by the correspondence space (and write a label-coloured twin).
        #[arg(long)]
        colors: bool,
        /// Output file (.npz, .obj or .ply).
        #[arg(long)]
        out: PathBuf,
    },
    /// Pose a model: P.json = {"pose": [48], "betas": [10], "trans": [3]} (MANO axis-angle, flat
    /// hand mean; or "pca": [k] with "global_rot": [3]); writes vertices and 21 keypoints (.json)
    /// or a mesh (.obj).
    Pose {
        #[command(flatten)]
        model: ModelArgs,
        /// Parameters (JSON).
        #[arg(long)]
        params: PathBuf,
        /// Output file (.json or .obj).
        #[arg(long)]
        out: PathBuf,
    },
    /// Compute the PCA pose prior from the built-in pose corpus or a JSON list of 23-vectors.
    Prior {
        /// A JSON file with a list of anatomical poses (23 numbers each); default: built-in corpus.
        #[arg(long)]
        corpus: Option<PathBuf>,
        /// Output file (.json).
        #[arg(long)]
        out: PathBuf,
    },
    /// Print a model's size and proportions.
    Info {
        #[command(flatten)]
        model: ModelArgs,
    },
}

/// Which model to use.
#[derive(Args)]
pub struct ModelArgs {
    /// Use the built-in procedural hand.
    #[arg(long, conflicts_with = "model")]
    builtin: bool,
    /// A MANO-format .npz file.
    #[arg(long)]
    model: Option<PathBuf>,
    /// Left or right hand.
    #[arg(long, default_value = "right")]
    side: String,
}

impl ModelArgs {
    fn load(&self) -> Result<HandModel> {
        let side = match self.side.as_str() {
            "left" => Side::Left,
            "right" => Side::Right,
            s => bail!("--side {s:?}: expected left or right"),
        };
        match (&self.model, self.builtin) {
            (Some(path), _) => Ok(sharpy_hand::npz::load_npz(path, side)?),
            (None, true) => Ok(sharpy_hand::builtin::builtin_hand(side)),
            (None, false) => bail!("say which model: --builtin or --model FILE.npz"),
        }
    }
}

/// Runs a `sharpy model` subcommand.
pub fn run(cmd: ModelCommand) -> Result<()> {
    match cmd {
        ModelCommand::Export { model, colors, out } => export(&model.load()?, colors, &out),
        ModelCommand::Pose { model, params, out } => pose(&model.load()?, &params, &out),
        ModelCommand::Prior { corpus, out } => prior(corpus.as_deref(), &out),
        ModelCommand::Info { model } => {
            print!("{}", info(&model.load()?));
            Ok(())
        }
    }
}

fn extension(path: &Path) -> String {
    path.extension()
        .map(|e| e.to_string_lossy().to_lowercase())
        .unwrap_or_default()
}

fn export(model: &HandModel, colors: bool, out: &Path) -> Result<()> {
    match extension(out).as_str() {
        "npz" => sharpy_hand::npz::save_npz(model, out)?,
        "obj" => sharpy_hand::export::write_obj(out, &model.v_template, &model.faces)?,
        "ply" if colors => {
            let space = CorrespondenceSpace::new(model)
                .with_context(|| format!("cannot build the correspondence space of {}", out.display()))?;
            let rgb: Vec<[u8; 3]> = space
                .colors()
                .iter()
                .map(|c| c.map(|x| (x.clamp(0.0, 1.0) * 255.0).round() as u8))
                .collect();
            sharpy_hand::export::write_ply(out, &model.v_template, &model.faces, Some(&rgb))?;
            let labels: Vec<[u8; 3]> = space
                .vertex_labels()
                .iter()
                .map(|&l| sharpy_hand::segments::label_color(l))
                .collect();
            let twin = out.with_extension("labels.ply");
            sharpy_hand::export::write_ply(&twin, &model.v_template, &model.faces, Some(&labels))?;
            eprintln!("wrote {} and {}", out.display(), twin.display());
            return Ok(());
        }
        "ply" => sharpy_hand::export::write_ply(out, &model.v_template, &model.faces, None)?,
        e => bail!(
            "{}: unknown extension {e:?}; use .npz, .obj or .ply",
            out.display()
        ),
    }
    eprintln!("wrote {}", out.display());
    Ok(())
}

/// The parameter file of `sharpy model pose`.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PoseFile {
    /// 48 axis-angle values (global + 15 joints).
    #[serde(default)]
    pose: Option<Vec<f64>>,
    /// PCA coefficients of the hand pose (instead of `pose`).
    #[serde(default)]
    pca: Option<Vec<f64>>,
    /// Global rotation when `pca` is used.
    #[serde(default)]
    global_rot: Option<Vec<f64>>,
    #[serde(default)]
    betas: Option<Vec<f64>>,
    #[serde(default)]
    trans: Option<Vec<f64>>,
    /// As manopth (default true).
    #[serde(default)]
    flat_hand_mean: Option<bool>,
}

fn fixed<const N: usize>(file: &Path, field: &str, v: Option<Vec<f64>>) -> Result<[f64; N]> {
    let v = v.unwrap_or_else(|| vec![0.0; N]);
    let arr: [f64; N] = v.as_slice().try_into().map_err(|_| {
        anyhow::anyhow!(
            "{}: \"{field}\" must have {N} numbers, got {}",
            file.display(),
            v.len()
        )
    })?;
    Ok(arr)
}

fn pose(model: &HandModel, params: &Path, out: &Path) -> Result<()> {
    let text =
        std::fs::read_to_string(params).with_context(|| format!("cannot read {}", params.display()))?;
    let p: PoseFile = serde_json::from_str(&text)
        .with_context(|| format!("{}: not a valid parameter file", params.display()))?;
    let (global_rot, hand_pose) = match (p.pose, p.pca) {
        (Some(full), None) => {
            let full: [f64; 48] = fixed(params, "pose", Some(full))?;
            let mut hand = [0.0; NUM_HAND_POSE];
            hand.copy_from_slice(&full[3..]);
            ([full[0], full[1], full[2]], HandPose::AxisAngle(hand))
        }
        (None, Some(pca)) => (fixed(params, "global_rot", p.global_rot)?, HandPose::Pca(pca)),
        (Some(_), Some(_)) => bail!("{}: give either \"pose\" or \"pca\", not both", params.display()),
        (None, None) => bail!("{}: missing \"pose\" (48 numbers) or \"pca\"", params.display()),
    };
    let input = ManoInput {
        global_rot,
        hand_pose,
        betas: fixed(params, "betas", p.betas)?,
        trans: fixed(params, "trans", p.trans)?,
        flat_hand_mean: p.flat_hand_mean.unwrap_or(true),
    };
    let mano = input
        .resolve(model)
        .with_context(|| format!("{}", params.display()))?;
    let skinner = Skinner::new(model).context("the model cannot be skinned")?;
    let mut posed = skinner.output();
    skinner.forward(&mano, &mut posed);
    match extension(out).as_str() {
        "obj" => sharpy_hand::export::write_obj(out, &posed.vertices, &model.faces)?,
        "json" => {
            let json = serde_json::json!({
                "vertices": posed.vertices,
                "keypoints": posed.keypoints,
                "joints": posed.joints,
            });
            std::fs::write(out, serde_json::to_string(&json)?)
                .with_context(|| format!("cannot write {}", out.display()))?;
        }
        e => bail!("{}: unknown extension {e:?}; use .json or .obj", out.display()),
    }
    eprintln!("wrote {}", out.display());
    Ok(())
}

fn prior(corpus: Option<&Path>, out: &Path) -> Result<()> {
    let prior = match corpus {
        Some(path) => PosePrior::from_corpus(&PosePrior::load_corpus(path)?)?,
        None => PosePrior::builtin(),
    };
    prior.save(out)?;
    let ratios = prior.explained_variance_ratio();
    let top10: f64 = ratios.iter().take(10).sum();
    eprintln!(
        "wrote {} ({} components; the first 10 explain {:.1} % of the variance)",
        out.display(),
        prior.n_components(),
        top10 * 100.0
    );
    Ok(())
}

fn info(model: &HandModel) -> String {
    let v = &model.v_template;
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for p in v {
        for a in 0..3 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    format!(
        "{} hand: {} vertices, {} faces\nbounding box (m): x {:.3}..{:.3}, y {:.3}..{:.3}, z {:.3}..{:.3}\n",
        model.side.name(),
        v.len(),
        model.faces.len(),
        lo[0],
        hi[0],
        lo[1],
        hi[1],
        lo[2],
        hi[2]
    )
}
