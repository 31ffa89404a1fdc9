//! `sharpy synth export`: renders synthetic frames to a folder of PNGs plus `manifest.json`, the
//! training data for the learned detector. The work is done by `sharpy_nodes::synth_export`.

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use sharpy_nodes::source::synthetic::{HandSet, SEQUENCE_NAMES, Sequence, SynthConfig, View, load_photos};
use sharpy_nodes::synth_export::{ExportOptions, export};
use std::path::PathBuf;

/// `sharpy synth …` subcommands.
#[derive(Subcommand)]
pub enum SynthCommand {
    /// Write colour, mask, correspondence and depth PNGs and a manifest for training.
    Export(ExportArgs),
}

/// Arguments of `sharpy synth export`.
#[derive(Args)]
pub struct ExportArgs {
    /// Sequence: tour, abduction, hyperextension, fist, ball_rotation, hidden_finger, crossing, random.
    #[arg(long, default_value_t = SynthConfig::default().sequence.name().to_string())]
    pub sequence: String,
    /// Number of frames.
    #[arg(long, default_value_t = SynthConfig::default().frames)]
    pub frames: usize,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    /// Seed (same seed, same files).
    #[arg(long, default_value_t = SynthConfig::default().seed)]
    pub seed: u64,
    /// Hands: right, left or both.
    #[arg(long, default_value_t = SynthConfig::default().hands.name().to_string())]
    pub side: String,
    /// Image width (px).
    #[arg(long, default_value_t = SynthConfig::default().width)]
    pub width: u32,
    /// Image height (px).
    #[arg(long, default_value_t = SynthConfig::default().height)]
    pub height: u32,
    /// Every frame a fresh random scene: poses, shapes, one or two overlapping hands, distance,
    /// rotation, skin tone, lighting, background, clutter, blur (ignores --sequence and --side).
    #[arg(long)]
    pub randomize: bool,
    /// Camera viewpoint of randomized frames: third_person (facing the person, hands upright at
    /// any turn) or egocentric (head-mounted, looking down over a table at the backs of the
    /// hands, forearms entering from the bottom).
    #[arg(long, default_value_t = SynthConfig::default().view.name().to_string())]
    pub view: String,
    /// A folder of .png photographs (freely licensed; `training/data.sh` makes one) that texture
    /// the wall, table and clutter of randomized frames, each with some probability.
    #[arg(long)]
    pub photos: Option<PathBuf>,
    /// Share (0–1) of the two-hand third-person randomized frames in which one hand is placed
    /// partly in front of the other (hand–hand occlusion).
    #[arg(long, default_value_t = SynthConfig::default().occlusion)]
    pub occlusion: f64,
    /// Share (0–1) of the randomized hands not holding a ball that make a closing or closed fist.
    #[arg(long, default_value_t = SynthConfig::default().fists)]
    pub fists: f64,
    /// Share (0–1) of the third-person randomized hands turned by up to 180° (edge-on, the back
    /// to the camera) instead of up to 80°.
    #[arg(long, default_value_t = SynthConfig::default().wide_turns)]
    pub wide_turns: f64,
    /// Share (0–1) of the randomized hands neither holding a ball nor in a fist that bend their
    /// fingers back (hyperextended MCP and DIP joints).
    #[arg(long, default_value_t = SynthConfig::default().hyperextension)]
    pub hyperextension: f64,
    /// No sensor noise (ideal depth, clean colour).
    #[arg(long)]
    pub no_noise: bool,
    /// A calibration.json whose depth camera (intrinsics, depth → colour extrinsic, depth unit)
    /// also films each frame, beside the export's camera (its colour entry is replaced by the
    /// export's own): depth_camera/N.png in that camera's size and units, and depth_camera.json.
    /// A recording whose depth is not registered, with the truth (depth/) known.
    #[arg(long)]
    pub depth_camera: Option<PathBuf>,
}

/// Runs a `synth` subcommand.
pub fn run(cmd: SynthCommand) -> Result<()> {
    match cmd {
        SynthCommand::Export(args) => run_export(args),
    }
}

fn run_export(args: ExportArgs) -> Result<()> {
    let Some(sequence) = Sequence::from_name(&args.sequence) else {
        bail!(
            "--sequence {}: expected one of {}",
            args.sequence,
            SEQUENCE_NAMES.join(", ")
        );
    };
    let Some(hands) = HandSet::from_name(&args.side) else {
        bail!("--side {}: expected left, right or both", args.side);
    };
    let Some(view) = View::from_name(&args.view) else {
        bail!("--view {}: expected third_person or egocentric", args.view);
    };
    let photos = match &args.photos {
        Some(dir) => load_photos(dir)?,
        None => SynthConfig::default().photos,
    };
    if !(0.0..=1.0).contains(&args.occlusion) {
        bail!("--occlusion {}: expected a share between 0 and 1", args.occlusion);
    }
    if !(0.0..=1.0).contains(&args.fists) {
        bail!("--fists {}: expected a share between 0 and 1", args.fists);
    }
    if !(0.0..=1.0).contains(&args.wide_turns) {
        bail!(
            "--wide-turns {}: expected a share between 0 and 1",
            args.wide_turns
        );
    }
    if !(0.0..=1.0).contains(&args.hyperextension) {
        bail!(
            "--hyperextension {}: expected a share between 0 and 1",
            args.hyperextension
        );
    }
    if args.frames == 0 {
        bail!("--frames must be at least 1");
    }
    if !(16..=4096).contains(&args.width) || !(16..=4096).contains(&args.height) {
        bail!("--width/--height must be within 16..4096");
    }
    let opts = ExportOptions {
        out: args.out.clone(),
        synth: SynthConfig {
            sequence,
            frames: args.frames,
            seed: args.seed,
            hands,
            width: args.width,
            height: args.height,
            randomize: args.randomize,
            view,
            photos,
            occlusion: args.occlusion,
            fists: args.fists,
            wide_turns: args.wide_turns,
            hyperextension: args.hyperextension,
            noise: !args.no_noise,
            ..SynthConfig::default()
        },
        depth_camera: args
            .depth_camera
            .as_deref()
            .map(sharpy_io::read_calibration)
            .transpose()
            .context("--depth-camera")?,
    };
    let start = std::time::Instant::now();
    let mut last = 0;
    let manifest = export(&opts, &mut |done, total| {
        let pct = done * 10 / total.max(1);
        if pct > last || done == total {
            last = pct;
            eprintln!("synth export: {done}/{total} frames");
        }
    })
    .with_context(|| format!("exporting to {}", args.out.display()))?;
    let depth_camera = if args.depth_camera.is_some() {
        ", depth_camera/, depth_camera.json"
    } else {
        ""
    };
    println!(
        "wrote {} frames to {} in {:.1} s (manifest.json, color/, mask/, correspondence/, depth/{depth_camera})",
        manifest.frames.len(),
        args.out.display(),
        start.elapsed().as_secs_f64()
    );
    Ok(())
}
