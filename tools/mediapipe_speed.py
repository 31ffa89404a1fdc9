#!/usr/bin/env python3
"""Frames per second of MediaPipe Hands' own Python pipeline on a folder of colour frames: the peer
`sharpy run examples/track_mcap.ron` is timed against (tools/speed_vs_mediapipe.sh runs both).

The frames are decoded into memory first, so only MediaPipe's work is timed: video mode
(static_image_mode=False: palm detection only while fewer than max_num_hands hands are tracked),
two hands, the full models (model_complexity=1), the settings sharpy's `mediapipe_hands` uses.

    python3 tools/mediapipe_speed.py DIR/rgb/*.png

Python only in tools/: this is a check, never on the path of `sharpy run`.
"""

import argparse
import json
import time


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("images", nargs="+", help="colour frames, in order")
    ap.add_argument("--warmup", type=int, default=3, help="frames run before the clock starts")
    args = ap.parse_args()
    import mediapipe as mp
    import numpy as np
    from PIL import Image

    frames = [np.asarray(Image.open(p).convert("RGB")) for p in args.images]
    hands_found = 0
    with mp.solutions.hands.Hands(static_image_mode=False, max_num_hands=2, model_complexity=1,
                                  min_detection_confidence=0.5, min_tracking_confidence=0.5) as hands:
        for f in frames[: args.warmup]:
            hands.process(f)
        start = time.perf_counter()
        for f in frames:
            r = hands.process(f)
            hands_found += len(r.multi_hand_landmarks or [])
        elapsed = time.perf_counter() - start
    print(json.dumps({
        "frames": len(frames),
        "seconds": round(elapsed, 3),
        "frames_per_second": round(len(frames) / elapsed, 1),
        "hands_found": hands_found,
    }))


if __name__ == "__main__":
    main()
