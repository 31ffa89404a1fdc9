//! Prints the hands MediaPipe Hands (run through tract) finds in PNG images, one JSON line each:
//! `cargo run --release -p sharpy-landmarks --example landmarks_on -- [--static] IMAGE.png...`.

use sharpy_geometry::Image;
use sharpy_landmarks::{HandTracker, TrackerConfig};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let still = args.first().is_some_and(|a| a == "--static");
    if still {
        args.remove(0);
    }
    let mut tracker = HandTracker::shipped(TrackerConfig {
        track: !still,
        ..TrackerConfig::default()
    })?;
    for path in &args {
        let rgb = image::open(path)?.to_rgb8();
        let (w, h) = rgb.dimensions();
        let pixels = rgb.pixels().map(|p| p.0).collect();
        let frame = Image::from_vec(w, h, pixels)?;
        let start = std::time::Instant::now();
        let hands = tracker.process(&frame)?;
        let ms = start.elapsed().as_secs_f64() * 1e3;
        let hands: Vec<serde_json::Value> = hands
            .iter()
            .map(|h| {
                serde_json::json!({
                    "side": h.side.name(), "side_score": h.side_score, "presence": h.presence,
                    "landmarks_px": h.points.iter().map(|p| [p[0], p[1]]).collect::<Vec<_>>(),
                })
            })
            .collect();
        println!(
            "{}",
            serde_json::json!({"image": path, "ms": ms, "palm": tracker.ran_palm_detection(), "hands": hands})
        );
    }
    Ok(())
}
