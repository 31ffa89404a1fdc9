//! The "previous hands" the `network` detector's tracking crop is built from, taken from a
//! synthetic frame's ground truth: shared by `tests/learned_targets.rs` and `benches/network.rs`
//! (the latter includes this file with `#[path]`).

use sharpy_geometry::Image;
use sharpy_messages::{BBox, DetectedHand, Frame, Hands};

/// Tight box of the pixels of `index` equal to `value`, if any.
pub fn truth_box(index: &Image<u8>, value: u8) -> Option<BBox> {
    let (mut x0, mut y0, mut x1, mut y1) = (u32::MAX, u32::MAX, 0, 0);
    for (x, y, &v) in index.pixels() {
        if v == value {
            (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x + 1), y1.max(y + 1));
        }
    }
    (x1 > x0).then_some(BBox { x0, y0, x1, y1 })
}

/// `frame`'s hands as detections on their true boxes (full mask, zero F), labelled as frame
/// `label`: the previous-frame input of the tracking crop. Panics without a hand-index image.
pub fn truth_hands(frame: &Frame, label: u64) -> Hands {
    let gt = frame.ground_truth.as_ref().expect("truth");
    let index = gt.hand_index.as_ref().expect("hand index");
    let hands = gt
        .hands
        .iter()
        .enumerate()
        .filter_map(|(k, h)| {
            let bbox = truth_box(index, (k + 1) as u8)?;
            Some(DetectedHand {
                side: h.side,
                score: 1.0,
                bbox,
                mask: Image::new(bbox.width(), bbox.height(), 255),
                correspondence: Image::new(bbox.width(), bbox.height(), [0.0; 3]),
                detector: None,
                landmarks: None,
            })
        })
        .collect();
    Hands { frame: label, hands }
}
