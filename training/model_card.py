"""Writes a model card (markdown) for an exported detector from its training state and assessment.

Facts come from the files, not from memory: the training log (sittings, data folders and their
manifests' seeds and frame counts, steps, cumulative training time, machine, the held-out curve),
the assessment folder written by ``assess.sh`` (``eval.json``, ``check_onnx.txt``, the tour runs'
``metrics.json``) and a notes file with what a person saw (the real-frame check, known weaknesses).

Example:
  python model_card.py --state state/rgbd --assess ../target/assess-rgbd --notes notes.md \\
      --onnx ../models/detector_rgbd.onnx --out ../models/detector_rgbd.md
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os


WEIGHTS = {"ema": "the moving average of the weights", "model": "the last raw weights"}


def read_log(path: str):
    """The log's records, in order."""
    with open(path) as f:
        return [json.loads(line) for line in f if line.strip()]


def data_summary(folders, work):
    """(folder, seed, frames, view) per training data folder, from each export's manifest; the
    log names the folders under `work` (older logs gave whole paths)."""
    out = []
    for d in (f if os.path.isabs(f) else os.path.join(work, f) for f in folders):
        try:
            with open(os.path.join(d, "manifest.json")) as f:
                m = json.load(f)
            view = m.get("view", "third_person").replace("_", " ")
            out.append((os.path.basename(d.rstrip("/")), m.get("seed"), len(m["frames"]), view))
        except OSError:
            out.append((os.path.basename(d.rstrip("/")), None, None, None))
    return out


def fmt(x, nd=2):
    """A number for a table ("–" when missing)."""
    return "–" if x is None else f"{x:.{nd}f}"


def main():
    """Parses arguments and writes the card."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--state", required=True)
    p.add_argument("--assess", required=True)
    p.add_argument("--onnx", required=True, help="the shipped file (its size and SHA-256 go in the card)")
    p.add_argument("--notes", help="markdown with the real-frame check and known weaknesses")
    p.add_argument("--calibration", help="the model's calibration (NAME.calibration.json from examples/calibrate_detector.ron)")
    p.add_argument("--weights", choices=tuple(WEIGHTS), default="ema", help="which weights export.py took")
    p.add_argument("--out", required=True)
    p.add_argument("--work", default=os.environ.get("WORK", os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "target", "training-work")),
                   help="where data.sh rendered the training data (env WORK; default the repository's target/training-work)")
    a = p.parse_args()

    log = read_log(os.path.join(a.state, "log.jsonl"))
    cooldown = next((r for r in log if r.get("event") == "cooldown"), None)
    if cooldown is not None:  # a cooldown branch: the stable run's history up to the branch point
        stable = os.path.join(os.path.dirname(os.path.abspath(__file__)), cooldown["from"], "log.jsonl")
        # (a sitting that resumed at the branch step came after the branch)
        at = cooldown["step"]
        log = [r for r in read_log(stable)
               if r.get("step", 0) < at or (r.get("step", 0) == at and r.get("event") != "resume")] + log
    sittings = [r for r in log if r.get("event") in ("start", "resume", "cooldown")]
    evals = [r for r in log if r.get("event") == "eval"]
    last = [r for r in log if "step" in r][-1]
    first = sittings[0]
    data = data_summary(sittings[-1]["data"], a.work)
    with open(a.onnx, "rb") as f:
        blob = f.read()
    lines = [
        f"# Detector model card: `{os.path.basename(a.onnx)}`",
        "",
        f"- Contract: dense layout, input `image`{' + `depth`' if first['input'] == 'rgbd' else ''} "
        f"({first['input'].upper()}), 160×120; {len(blob) / 1e6:.1f} MB, SHA-256 "
        f"`{hashlib.sha256(blob).hexdigest()[:16]}…`; {first['parameters']:,} parameters "
        f"(training/model.py `DenseNet`), exported from {WEIGHTS[a.weights]}.",
        f"- Training: {last['step']:,} AdamW steps × batch 16 in {last['train_seconds'] / 3600:.1f} h of "
        f"training time over {len(sittings)} sittings ({sittings[0]['date']} – {sittings[-1]['date']}), "
        f"{first['machine']}, {first['device']}, threads {', '.join(sorted({str(r['threads']) for r in sittings}))}, "
        f"torch {first['torch']}; learning rate 2e-3 after a 300-step warm-up"
        + (f", then decayed linearly to zero over the last {cooldown['cooldown_steps']:,} steps "
           f"(a cooldown from step {cooldown['step']:,})." if cooldown else ", constant."),
        "- Training data (`sharpy synth export --randomize`, 320×240; randomisations in "
        "training/README.md):",
    ]
    for name, seed, frames, view in data:
        lines.append(f"  - `{name}`: seed {seed}, {frames} frames, {view}")
    lines += [
        "- Held out: seed 999 (per-pixel figures), 998 (egocentric), 997 (hand–hand occlusion), 4242 "
        "(Rust per-pixel test), the tour's 0, 7001 and 7002 (tracking gates); none was used for training.",
        "",
        "## Held-out per-pixel figures (seed 999, 200 frames, full frame)",
        "",
        "| step | weights | IoU | side | \\|F − F_gt\\| R, G, B | d(F) correct |",
        "|---|---|---|---|---|---|",
    ]
    for r in evals:
        f = r["f_error_per_channel"]
        lines.append(f"| {r['step']} | {r.get('weights', 'ema')} | {fmt(r['mask_iou'])} | "
                     f"{fmt(100 * r['side_accuracy'], 1)} % | "
                     f"{f[0]:.3f}, {f[1]:.3f}, {f[2]:.3f} | {fmt(100 * r.get('label_accuracy', 0), 1)} % |")
    lines += ["", "Final model (`evaluate.py`; full frame and the tracking crop):", ""]
    for name, what in (("eval.json", "seed 999, third person"), ("eval_ego.json", "seed 998, egocentric")):
        path = os.path.join(a.assess, name)
        if not os.path.exists(path):
            continue
        with open(path) as fh:
            for r in json.load(fh)["results"]:
                lines.append(f"- {what}, {r['mode']}: IoU {fmt(r['mask_iou'], 3)}, side "
                             f"{fmt(100 * r['side_accuracy'], 1)} %, F {r['f_error_per_channel']}, "
                             f"d(F) {fmt(100 * r.get('label_accuracy', 0), 1)} %")
    path = os.path.join(a.assess, "eval_occlusion.json")
    if os.path.exists(path):
        with open(path) as fh:
            buckets = json.load(fh).get("by_visibility", [])
        if buckets:
            lines += ["", "A hand partly hidden by the other (seed 997, tracking crop, `evaluate.py "
                      "--by-visibility`; visible share = its pixels over the larger hand's):", "",
                      "| visible share | hands | its pixels given its side | and F in its segment |",
                      "|---|---|---|---|"]
            for b in buckets:
                lo, hi = b["visible_share"]
                lines.append(f"| {lo:.2f}–{hi:.2f} | {b['hands']} | {100 * b['side']:.1f} % | "
                             f"{100 * b['d_f']:.1f} % |")
    lines += ["", "## Tracking (`examples/track_learned.ron`, the tour, 300 frames at 640×480)", "",
              "| seed | MEPE mm | PCK@15 % | PCK@30 % | AUC | shape mm | missed | false-hand frames |",
              "|---|---|---|---|---|---|---|---|"]
    for seed in (0, 7001, 7002):
        path = os.path.join(a.assess, f"tour{seed}", "metrics.json")
        if not os.path.exists(path):
            continue
        with open(path) as fh:
            m = json.load(fh)
        s = m["all"]
        lines.append(f"| {seed} | {fmt(s['mepe_mm'])} | {fmt(s['pck15_pct'], 1)} | {fmt(s['pck30_pct'], 1)} | "
                     f"{fmt(s['auc_0_50'], 3)} | {fmt(s['shape_error_mm'])} | {s['missed']} of "
                     f"{s['truth_hands']} | {m.get('false_hand_frames', 0)} of {m['frames']} |")
    lines.append("")
    for name, what in (("crossing", "two hands, `crossing` (the right passes in front of the left)"),
                       ("mismatched", "the tour rendered from the `mismatched` hand")):
        path = os.path.join(a.assess, name, "metrics.json")
        if not os.path.exists(path):
            continue
        with open(path) as fh:
            m = json.load(fh)
        per = "; ".join(f"{s['side']} MEPE {fmt(s['mepe_mm'])} mm, PCK@30 {fmt(s['pck30_pct'], 1)} %, "
                        f"missed {s['missed']} of {s['truth_hands']}" for s in m["sides"] if s["truth_hands"])
        lines.append(f"- {what}: {per}; false-hand frames {m.get('false_hand_frames', 0)} of {m['frames']}")
    check = os.path.join(a.assess, "check_onnx.txt")
    if os.path.exists(check):
        with open(check) as fh:
            lines += ["", "## Export checks (`check_onnx.py`)", "", "```", fh.read().strip(), "```"]
    if a.calibration:
        with open(a.calibration) as fh:
            c = json.load(fh)
        m = c["measurement"]
        p50, p90, p99 = m["pixel_l1_p50_p90_p99"]
        lines += ["", "## Calibration (`models/detector.calibration.json`)", "",
                  f"- ε_2d = {c['eps_2d']:.4f} (L1 error of F in [0, 1]³ units) for τ_2d = {m['tau_2d']}: "
                  f"{100 * m['coverage']:.0f} % of {m['segments']} truly visible segments would pass the "
                  f"uncertainty's 2D test were the fit exact (segments of ≥ {m['min_pixels']} px).",
                  f"- Per-pixel L1 error of F on the true hand: median {p50:.3f}, 90th percentile {p90:.3f}, "
                  f"99th {p99:.3f} over {m['pixels']:,} pixels of {m['frames']} frames.",
                  "- Measured by `examples/calibrate_detector.ron` (tour seed 31, random shape; no test "
                  f"uses it) for the model with CRC-32 {c['model_crc32']:08x}; rerun after any retraining."]
    if a.notes:
        with open(a.notes) as fh:
            lines += ["", fh.read().strip()]
    with open(a.out, "w") as fh:
        fh.write("\n".join(lines) + "\n")
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
