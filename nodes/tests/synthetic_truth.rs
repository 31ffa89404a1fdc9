//! Ground truth of the synthetic source: determinism per seed, keypoints inside the hand mask,
//! depth of hand pixels on the posed mesh, visible fractions under occlusion (ball rotation).

use sharpy_hand::{ManoParams, Skinner};
use sharpy_nodes::source::synthetic::{Assets, Generator, HandSet, Sequence, SynthConfig, View};
use std::sync::Arc;

fn config(sequence: Sequence, hands: HandSet, noise: bool) -> SynthConfig {
    SynthConfig {
        sequence,
        frames: 40,
        hands,
        width: 160,
        height: 120,
        noise,
        seed: 11,
        ..SynthConfig::default()
    }
}

#[test]
fn same_seed_gives_identical_frames_and_other_seeds_differ() {
    let assets = Arc::new(Assets::builtin().expect("builtin hands"));
    let mut a =
        Generator::with_assets(config(Sequence::Tour, HandSet::Both, true), assets.clone()).expect("a");
    let mut b =
        Generator::with_assets(config(Sequence::Tour, HandSet::Both, true), assets.clone()).expect("b");
    // Frames do not depend on what was rendered before: b renders 25 first, then 7.
    let b25 = b.frame(25).expect("b25");
    let b7 = b.frame(7).expect("b7");
    assert_eq!(a.frame(7).expect("a7"), b7);
    assert_eq!(a.frame(25).expect("a25"), b25);
    let mut other = config(Sequence::Tour, HandSet::Both, true);
    other.seed = 12;
    let mut c = Generator::with_assets(other, assets).expect("c");
    assert_ne!(c.frame(7).expect("c7").depth, b7.depth);
}

#[test]
fn keypoints_project_inside_the_hand_mask() {
    for seq in [Sequence::Abduction, Sequence::Fist, Sequence::Random] {
        let mut g = Generator::new(config(seq, HandSet::Both, false)).expect("generator");
        for i in [0, 13, 27] {
            let f = g.frame(i).expect("frame");
            let gt = f.ground_truth.as_ref().expect("truth");
            let index = gt.hand_index.as_ref().expect("index");
            assert_eq!(gt.hands.len(), 2);
            for (k, hand) in gt.hands.iter().enumerate() {
                // Joints lie inside the finger; a keypoint is "in the mask" if its pixel or a
                // neighbour (thin fingers at 160×120) belongs to the hand.
                let mut inside = 0;
                for kp in &hand.keypoints {
                    let uv = f.intrinsics.project(*kp).expect("in front");
                    let (u, v) = (uv[0].round() as i64, uv[1].round() as i64);
                    let hit = (-1..=1).any(|dy| {
                        (-1..=1)
                            .any(|dx| index.get((u + dx) as u32, (v + dy) as u32) == Some(&((k + 1) as u8)))
                    });
                    inside += hit as usize;
                }
                assert!(
                    inside >= 19,
                    "{seq:?} frame {i} hand {k}: only {inside}/21 keypoints in the mask"
                );
            }
        }
    }
}

#[test]
fn hand_depth_lies_on_the_posed_mesh() {
    let mut g = Generator::new(config(Sequence::Abduction, HandSet::Right, true)).expect("generator");
    let f = g.frame(5).expect("frame");
    let gt = f.ground_truth.as_ref().expect("truth");
    let hand = &gt.hands[0];
    let index = gt.hand_index.as_ref().expect("index");
    // Re-skin the hand from its ground-truth MANO parameters.
    let model = sharpy_hand::builtin::builtin_hand(hand.side);
    let skinner = Skinner::new(&model).expect("skinner");
    let pose = hand.pose.as_ref().expect("synthetic truth has a pose");
    let params = ManoParams::from_slices(&pose.pose_axis_angle, &pose.betas, &pose.trans).expect("params");
    let mut out = skinner.output();
    skinner.forward(&params, &mut out);
    let verts: Vec<[f32; 3]> = out.vertices.iter().map(|v| v.map(|c| c as f32)).collect();
    let mut raster = sharpy_geometry::Rasterizer::default();
    let vis = raster
        .render(&verts, &model.faces, &f.intrinsics)
        .expect("render");
    let (mut n, mut sum2, mut far) = (0usize, 0.0f64, 0usize);
    for (x, y, &k) in index.pixels() {
        let d = *f.depth.get(x, y).expect("depth");
        if k != 1 || d == 0 {
            continue;
        }
        let Some(s) = vis.sample(x, y) else { continue };
        let err = d as f64 * 1e-3 - s.depth as f64;
        // Flying pixels at silhouettes are allowed to be far; everything else is noise only.
        if err.abs() > 0.01 {
            far += 1;
            continue;
        }
        sum2 += err * err;
        n += 1;
    }
    let rms = (sum2 / n as f64).sqrt();
    assert!(n > 300, "{n} hand pixels");
    assert!(rms < 0.003, "rms {rms} m");
    assert!((far as f64) < 0.1 * n as f64, "{far} of {n} pixels off the mesh");
    // The ground-truth keypoints are the re-skinned ones.
    for (a, b) in hand.keypoints.iter().zip(&out.keypoints) {
        assert!((0..3).all(|i| (a[i] - b[i]).abs() < 1e-9));
    }
}

#[test]
fn ball_rotation_hides_fingers_in_turn() {
    let mut g = Generator::new(SynthConfig {
        frames: 120,
        ..config(Sequence::BallRotation, HandSet::Right, false)
    })
    .expect("generator");
    let open = g.frame(0).expect("open");
    let open_vis = open.ground_truth.as_ref().expect("truth").hands[0]
        .segment_visible
        .expect("vis");
    // Per finger (labels 4f+1..4f+3), the visible fraction over the rotation.
    let finger = |v: &[f32], f: usize| (1..4).map(|s| v[4 * f + s]).sum::<f32>() / 3.0;
    let mut min_per_finger = [1.0f32; 5];
    let mut max_per_finger = [0.0f32; 5];
    for i in (20..100).step_by(4) {
        let f = g.frame(i).expect("frame");
        let v = f.ground_truth.as_ref().expect("truth").hands[0]
            .segment_visible
            .expect("vis");
        for (k, (lo, hi)) in min_per_finger
            .iter_mut()
            .zip(max_per_finger.iter_mut())
            .enumerate()
        {
            *lo = lo.min(finger(&v, k));
            *hi = hi.max(finger(&v, k));
        }
    }
    for (k, &min) in min_per_finger.iter().enumerate() {
        let before = finger(&open_vis, k);
        assert!(before > 0.25, "finger {k} visible {before} with the open hand");
        assert!(min < 0.5 * before, "finger {k}: never hidden (min {min})");
    }
    // Not all fingers at once: the fingers are hidden in turn.
    assert!(
        max_per_finger.iter().filter(|&&m| m > 0.25).count() >= 3,
        "{max_per_finger:?}"
    );
}

#[test]
fn egocentric_view_shows_hands_from_behind_entering_from_below() {
    let cfg = SynthConfig {
        sequence: Sequence::Random,
        frames: 40,
        width: 320,
        height: 240,
        seed: 11,
        randomize: true,
        view: View::Egocentric,
        ..SynthConfig::default()
    };
    let mut generator = Generator::new(cfg).expect("generator");
    let intr = *generator.intrinsics();
    let (mut hands, mut pairs) = (0, 0);
    for i in 0..40 {
        let frame = generator.frame(i).expect("frame");
        let truth = frame.ground_truth.expect("truth").hands;
        for h in &truth {
            let (wrist, middle_mcp) = (h.keypoints[0], h.keypoints[9]);
            // The wrist in the image's lower half, the palm pointing away from the camera.
            let v = intr.fy * wrist[1] / wrist[2] + intr.cy;
            assert!(v > intr.cy, "frame {i}: wrist at v = {v:.0} px, above the centre");
            assert!(
                middle_mcp[2] > wrist[2],
                "frame {i}: knuckles nearer than the wrist"
            );
            // The forearm leaves towards the camera: the knuckles lie above the wrist in the image.
            assert!(middle_mcp[1] / middle_mcp[2] < wrist[1] / wrist[2], "frame {i}");
            hands += 1;
        }
        if let [left, right] = &truth[..] {
            // Seen from the person's own eyes: the left hand on the image's left.
            assert!(
                left.keypoints[0][0] < right.keypoints[0][0],
                "frame {i}: hands crossed"
            );
            pairs += 1;
        }
    }
    assert!(
        hands >= 50 && pairs >= 10,
        "{hands} hands, {pairs} two-hand frames"
    );
}

#[test]
fn photos_texture_the_scene_and_leave_the_hands_alone() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("photos");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("dir");
    // A missing or empty folder is an error that names it.
    let err = sharpy_nodes::source::synthetic::load_photos(&dir.join("none"))
        .expect_err("missing")
        .to_string();
    assert!(err.contains("none"), "{err}");
    let err = sharpy_nodes::source::synthetic::load_photos(&dir)
        .expect_err("empty")
        .to_string();
    assert!(err.contains("no .png files"), "{err}");
    let img = image::RgbImage::from_fn(32, 24, |x, y| image::Rgb([(x * 8) as u8, (y * 10) as u8, 200]));
    img.save(dir.join("a.png")).expect("png");
    let photos = sharpy_nodes::source::synthetic::load_photos(&dir).expect("photos");
    let cfg = |photos| SynthConfig {
        sequence: Sequence::Random,
        frames: 12,
        width: 160,
        height: 120,
        seed: 21,
        randomize: true,
        photos,
        ..SynthConfig::default()
    };
    let mut plain = Generator::new(cfg(Default::default())).expect("generator");
    let mut textured = Generator::new(cfg(photos)).expect("generator");
    let mut differs = 0;
    for i in 0..12 {
        let (a, b) = (plain.frame(i).expect("frame"), textured.frame(i).expect("frame"));
        let (ta, tb) = (a.ground_truth.expect("truth"), b.ground_truth.expect("truth"));
        // The same hands in the same places: the photographs draw from their own stream.
        assert_eq!(ta.hands.len(), tb.hands.len());
        for (x, y) in ta.hands.iter().zip(&tb.hands) {
            assert_eq!(x.keypoints, y.keypoints, "frame {i}");
        }
        differs += (a.color != b.color) as usize;
    }
    assert!(differs >= 6, "only {differs} of 12 frames textured");
}

#[test]
fn occlusion_puts_one_hand_partly_in_front_of_the_other() {
    let cfg = |occlusion| SynthConfig {
        sequence: Sequence::Random,
        frames: 40,
        width: 320,
        height: 240,
        seed: 31,
        randomize: true,
        occlusion,
        ..SynthConfig::default()
    };
    let mut plain = Generator::new(cfg(0.0)).expect("generator");
    let mut occluded = Generator::new(cfg(1.0)).expect("generator");
    let visible = |h: &sharpy_messages::HandTruth| {
        let v = h.segment_visible.expect("visibility");
        v.iter().sum::<f32>() / v.len() as f32
    };
    let (mut pairs, mut hidden_more) = (0, 0);
    for i in 0..40 {
        let (a, b) = (plain.frame(i).expect("frame"), occluded.frame(i).expect("frame"));
        let (ta, tb) = (
            a.ground_truth.expect("truth").hands,
            b.ground_truth.expect("truth").hands,
        );
        assert_eq!(ta.len(), tb.len(), "frame {i}: the same hands");
        let [x, y] = &tb[..] else {
            // A one-hand frame is left as it was.
            assert_eq!(ta[0].keypoints, tb[0].keypoints, "frame {i}");
            assert_eq!(a.color, b.color, "frame {i}");
            continue;
        };
        pairs += 1;
        let (front, back) = if x.keypoints[0][2] < y.keypoints[0][2] {
            (x, y)
        } else {
            (y, x)
        };
        let dz = back.keypoints[0][2] - front.keypoints[0][2];
        assert!(
            (0.03 - 1e-9..=0.15 + 1e-9).contains(&dz) || front.keypoints[0][2] >= 0.25 - 1e-9,
            "frame {i}: the front wrist {dz:.3} m nearer"
        );
        // Side by side in the image: the wrists within about a hand's width of each other.
        let u = |k: &[f64; 3]| k[0] / k[2];
        assert!(
            (u(&front.keypoints[0]) - u(&back.keypoints[0])).abs() < 0.31,
            "frame {i}"
        );
        let before = ta.iter().find(|h| h.side == back.side).expect("same side");
        hidden_more += (visible(back) < visible(before)) as usize;
    }
    assert!(pairs >= 10, "{pairs} two-hand frames");
    assert!(
        hidden_more * 10 >= pairs * 7,
        "the hand behind is more hidden than without occlusion in only {hidden_more} of {pairs} frames"
    );
}

/// Over the frames of `cfg`: how many hands there are, and how many of them `pred` holds for.
/// Randomized training frames, 60 at 160×120, of a seed (the randomisation tests' base).
fn randomized(seed: u64) -> SynthConfig {
    SynthConfig {
        sequence: Sequence::Random,
        frames: 60,
        width: 160,
        height: 120,
        seed,
        randomize: true,
        ..SynthConfig::default()
    }
}

fn hands_where(cfg: SynthConfig, pred: impl Fn(&sharpy_messages::HandTruth) -> bool) -> (usize, usize) {
    let frames = cfg.frames as u64;
    let mut g = Generator::new(cfg).expect("generator");
    let (mut hands, mut hits) = (0, 0);
    for i in 0..frames {
        for h in g.frame(i).expect("frame").ground_truth.expect("truth").hands {
            hands += 1;
            hits += pred(&h) as usize;
        }
    }
    (hands, hits)
}

#[test]
fn fists_close_the_hands_that_hold_no_ball() {
    let cfg = |fists| SynthConfig {
        fists,
        ..randomized(41)
    };
    // A closed hand: the middle fingertip nearer the wrist than 1.2 × its knuckle is.
    let closed = |h: &sharpy_messages::HandTruth| {
        let d = |a: usize| sharpy_core::vec3::norm(sharpy_core::vec3::sub(h.keypoints[a], h.keypoints[0]));
        d(12) < 1.2 * d(9)
    };
    let (n0, plain) = hands_where(cfg(0.0), closed);
    let (n1, fisted) = hands_where(cfg(1.0), closed);
    assert_eq!(n0, n1, "the same hands");
    // Without the option under a third of the random poses close so far; with it about every hand
    // without a ball does (a fifth hold one).
    assert!(plain * 3 < n0, "{plain} of {n0} closed without fists");
    assert!(fisted * 10 >= n1 * 7, "{fisted} of {n1} closed with fists");
}

#[test]
fn wide_turns_show_the_backs_of_the_hands() {
    let cfg = |wide_turns| SynthConfig {
        wide_turns,
        ..randomized(43)
    };
    use sharpy_core::vec3::{cross, dot, sub};
    // The palm's normal (index knuckle × pinky knuckle about the wrist, mirrored for the left
    // hand) against the ray from the camera to the wrist: the back of the hand faces the camera
    // when they point the same way.
    let back_shown = |h: &sharpy_messages::HandTruth| {
        let k = &h.keypoints;
        let n = cross(sub(k[5], k[0]), sub(k[17], k[0]));
        let s = if h.side == sharpy_hand::Side::Left {
            -1.0
        } else {
            1.0
        };
        s * dot(n, k[0]) > 0.0
    };
    let (n0, plain) = hands_where(cfg(0.0), back_shown);
    let (n1, wide) = hands_where(cfg(1.0), back_shown);
    assert_eq!(n0, n1, "the same hands");
    // Up to 80° from the palm-to-camera orientation the palm stays in view; up to 180° about a
    // random axis the back shows in about a third of the hands.
    assert!(plain * 20 <= n0, "{plain} of {n0} backs without wide turns");
    assert!(wide * 5 >= n1, "{wide} of {n1} backs with wide turns");
}

#[test]
fn hyperextension_bends_the_fingers_back() {
    let cfg = |hyperextension| SynthConfig {
        hyperextension,
        ..randomized(47)
    };
    // Bent back: some finger's MCP beyond −0.35 rad, past what a random pose reaches (−0.3).
    let bent_back = |h: &sharpy_messages::HandTruth| {
        h.pose
            .as_ref()
            .is_some_and(|p| (0..4).any(|k| p.pose_anatomical[4 * k] < -0.35))
    };
    let (n0, plain) = hands_where(cfg(0.0), bent_back);
    let (n1, back) = hands_where(cfg(1.0), bent_back);
    assert_eq!(n0, n1, "the same hands");
    assert_eq!(plain, 0, "{plain} of {n0} bent back without the option");
    // A fifth of the hands hold a ball; of the others nearly all bend some finger that far.
    assert!(back * 10 >= n1 * 7, "{back} of {n1} bent back with the option");
}
