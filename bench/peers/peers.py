"""Run OpenCV MOG2 and KNN (+ median filter + connected components) and roadwatch on one CDnet
sequence; score all with the CDnet 2014 rules; print F-measures, frame rates and ratios.

Timing covers background subtraction, the median filter and connected components on frames already
decoded in memory, one thread (cv2.setNumThreads(1)). roadwatch's figure comes from
`roadwatch eval cdnet --json --threads 1`-style runs, which include JPEG decoding, so the ratio is
conservative for roadwatch.
"""
import argparse
import json
import os
import subprocess
import time

import cv2
import numpy as np


def load(seq):
    with open(os.path.join(seq, "temporalROI.txt")) as f:
        first, last = map(int, f.read().split())
    roi = cv2.imread(os.path.join(seq, "ROI.bmp"), cv2.IMREAD_GRAYSCALE) > 0
    frames = [cv2.imread(os.path.join(seq, "input", f"in{i:06d}.jpg")) for i in range(1, last + 1)]
    gts = {i: cv2.imread(os.path.join(seq, "groundtruth", f"gt{i:06d}.png"), cv2.IMREAD_GRAYSCALE)
           for i in range(first, last + 1)}
    return first, last, roi, frames, gts


def score(masks, first, last, roi, gts):
    tp = fp = fn = tn = 0
    for i in range(first, last + 1):
        gt = gts[i]
        m = masks[i - 1]
        scored = roi & ((gt == 255) | (gt == 0) | (gt == 50))
        pos = gt == 255
        tp += int(np.count_nonzero(m & pos & scored))
        fp += int(np.count_nonzero(m & ~pos & scored))
        fn += int(np.count_nonzero(~m & pos & scored))
        tn += int(np.count_nonzero(~m & ~pos & scored))
    prec = tp / (tp + fp) if tp + fp else 0.0
    rec = tp / (tp + fn) if tp + fn else 0.0
    return 2 * prec * rec / (prec + rec) if prec + rec else 0.0


def run_cv(make, frames, min_area=30):
    sub = make()
    masks = []
    t0 = time.perf_counter()
    for fr in frames:
        fg = sub.apply(fr)
        fg = np.where(fg == 255, 255, 0).astype(np.uint8)  # shadows (127) are background
        fg = cv2.medianBlur(fg, 5)
        n, labels, stats, _ = cv2.connectedComponentsWithStats(fg, connectivity=8)
        keep = np.zeros(n, dtype=bool)
        keep[1:] = stats[1:, cv2.CC_STAT_AREA] >= min_area
        masks.append(keep[labels])
    dt = time.perf_counter() - t0
    return masks, len(frames) / dt


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sequence", required=True)
    ap.add_argument("--roadwatch", required=True)
    a = ap.parse_args()
    cv2.setNumThreads(1)
    first, last, roi, frames, gts = load(a.sequence)
    rows = []
    for name, make in [
        ("OpenCV MOG2", lambda: cv2.createBackgroundSubtractorMOG2(history=500, varThreshold=16, detectShadows=True)),
        ("OpenCV KNN", lambda: cv2.createBackgroundSubtractorKNN(history=500, dist2Threshold=400, detectShadows=True)),
    ]:
        masks, fps = run_cv(make, frames)
        rows.append((name, score(masks, first, last, roi, gts), fps))
    out = subprocess.run([a.roadwatch, "eval", "cdnet", "--json", "--threads", "1", a.sequence],
                         check=True, capture_output=True, text=True).stdout
    rw = json.loads(out)["sequences"][0]
    rows.append(("roadwatch", rw["metrics"]["f_measure"], rw["detection_fps"]))
    print(f"{'method':<14} {'F-measure':>10} {'fps':>10}")
    for n, f, fps in rows:
        print(f"{n:<14} {f:>10.4f} {fps:>10.0f}")
    for n, f, fps in rows[:-1]:
        print(f"roadwatch / {n}: speed x{rw['detection_fps'] / fps:.1f}, F {rw['metrics']['f_measure']:.4f} vs {f:.4f}")


if __name__ == "__main__":
    main()
