"""Run peers and roadwatch on one CDnet sequence; score all with the CDnet 2014 rules; print F-measures,
frame rates and roadwatch's ratios.

Peers (choose with --peers, default all):
  mog2, knn   OpenCV's MOG2 and KNN (opencv-python-headless) + a 5x5 median filter + connected components
              with a 30-pixel minimum area; shadows (127) count as background.
  subsense    BGSLibrary's SuBSENSE (St-Charles et al. 2015), through pybgs, default parameters.
  asbl        BGSLibrary's AdaptiveSelectiveBackgroundLearning, a selective running average on grey
              levels (threshold 15, 3x3 median inside, alpha 0.05), through pybgs, default parameters.
The BGSLibrary methods are scored on their own output (their post-processing is part of them), with no
filter added.

Each peer runs in its own process (a crash or a missing pybgs skips that peer, not the run), on all the
sequence's frames decoded into memory first; the timing covers only the per-frame work (background
subtraction and, for mog2/knn, the median filter and components), one thread: cv2.setNumThreads(1) for
opencv-python, OPENCV_FOR_THREADS_NUM=1 and OMP_NUM_THREADS=1 for the system OpenCV that pybgs links; the
`threads` column is the worker's thread count after its run, as a check. `fps` is frames per second
of wall-clock time; `cpu fps` is frames per second of the process's CPU time over the same loop, a figure
that other load on the machine disturbs less. pybgs runs in a fresh temporary directory since
BGSLibrary writes ./config/<Algorithm>.xml.

roadwatch's F and fps come from `roadwatch eval cdnet --json --threads 1`, whose `detection_fps` times
only the detection stage's calls on decoded frames (wall clock), like the peers' `fps`: the detector
with what `run` does before it (registration to the background, the bootstrap's hold and replay). Its `cpu fps` is the
whole `roadwatch eval` process's CPU time (JPEG decoding, ground truth reading and scoring included), so
it is only a lower bound and the ratio lines use wall-clock fps alone.

The whole comparison runs `--rounds` times (default 3), each round every peer then roadwatch one after
the other, so that load on a shared machine that comes and goes weighs on both sides of a round alike;
each round's ratios are printed, the table gives each method's median fps and the ratio lines the median
of the rounds' ratios.
"""
import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time

PEERS = {
    "mog2": "OpenCV MOG2",
    "knn": "OpenCV KNN",
    "subsense": "SuBSENSE",
    "asbl": "BGS sel. avg",
}
RESULT = "PEERS_RESULT "


def load(seq):
    import cv2

    with open(os.path.join(seq, "temporalROI.txt")) as f:
        first, last = map(int, f.read().split())
    roi = cv2.imread(os.path.join(seq, "ROI.bmp"), cv2.IMREAD_GRAYSCALE) > 0
    frames = [cv2.imread(os.path.join(seq, "input", f"in{i:06d}.jpg")) for i in range(1, last + 1)]
    gts = {i: cv2.imread(os.path.join(seq, "groundtruth", f"gt{i:06d}.png"), cv2.IMREAD_GRAYSCALE)
           for i in range(first, last + 1)}
    return first, last, roi, frames, gts


def n_frames(seq):
    with open(os.path.join(seq, "temporalROI.txt")) as f:
        return int(f.read().split()[1])


def score(masks, first, last, roi, gts):
    """CDnet 2014: 255 positive, 0 and 50 negative, 85 and 170 ignored, only inside ROI.bmp, frames of
    temporalROI.txt. masks[i - 1] is the boolean mask of frame i."""
    import numpy as np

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
    f = 2 * prec * rec / (prec + rec) if prec + rec else 0.0
    return {"f_measure": f, "precision": prec, "recall": rec}


def run_cv(make, frames, min_area=30):
    import cv2
    import numpy as np

    sub = make()
    masks = []
    c0, t0 = time.process_time(), time.perf_counter()
    for fr in frames:
        fg = sub.apply(fr)
        fg = np.where(fg == 255, 255, 0).astype(np.uint8)  # shadows (127) are background
        fg = cv2.medianBlur(fg, 5)
        n, labels, stats, _ = cv2.connectedComponentsWithStats(fg, connectivity=8)
        keep = np.zeros(n, dtype=bool)
        keep[1:] = stats[1:, cv2.CC_STAT_AREA] >= min_area
        masks.append(keep[labels])
    dt, dc = time.perf_counter() - t0, time.process_time() - c0
    return masks, len(frames) / dt, len(frames) / dc


def run_pybgs(make, frames):
    # The algorithm's own output, 0 or 255 per pixel; conversion to booleans is outside the timing.
    bgs = make()
    fgs = []
    c0, t0 = time.process_time(), time.perf_counter()
    for fr in frames:
        fgs.append(bgs.apply(fr))
    dt, dc = time.perf_counter() - t0, time.process_time() - c0
    return [fg > 0 for fg in fgs], len(frames) / dt, len(frames) / dc


def worker(peer, seq):
    """Runs one peer in this process and prints its result as one JSON line after RESULT."""
    import cv2

    cv2.setNumThreads(1)
    if peer in ("mog2", "knn"):
        make = {
            "mog2": lambda: cv2.createBackgroundSubtractorMOG2(history=500, varThreshold=16, detectShadows=True),
            "knn": lambda: cv2.createBackgroundSubtractorKNN(history=500, dist2Threshold=400, detectShadows=True),
        }[peer]
        run = run_cv
        version = f"opencv-python {cv2.__version__}"
    else:
        try:
            import pybgs
        except ImportError as e:
            print(RESULT + json.dumps({"skipped": f"pybgs not importable ({e})"}), flush=True)
            return
        make = {"subsense": pybgs.SuBSENSE, "asbl": pybgs.AdaptiveSelectiveBackgroundLearning}[peer]
        run = run_pybgs
        try:
            from importlib.metadata import version as dist_version

            version = "pybgs " + dist_version("pybgs")
        except Exception:  # noqa: BLE001 - the version is only a label
            version = "pybgs " + getattr(pybgs, "__version__", "?")
    first, last, roi, frames, gts = load(seq)
    masks, fps, cpu_fps = run(make, frames)
    threads = len(os.listdir("/proc/self/task")) if os.path.isdir("/proc/self/task") else 0
    out = score(masks, first, last, roi, gts)
    out.update(fps=fps, cpu_fps=cpu_fps, frames=len(frames), threads=threads, version=version)
    print(RESULT + json.dumps(out), flush=True)


def run_worker(peer, seq):
    env = dict(os.environ, OPENCV_FOR_THREADS_NUM="1", OMP_NUM_THREADS="1")
    cwd = tempfile.mkdtemp(prefix=f"peers-{peer}-")
    try:
        os.mkdir(os.path.join(cwd, "config"))
        p = subprocess.run([sys.executable, os.path.abspath(__file__), "--worker", peer, "--sequence", seq],
                           cwd=cwd, env=env, capture_output=True, text=True)
    finally:
        shutil.rmtree(cwd, ignore_errors=True)
    for line in p.stdout.splitlines():
        if line.startswith(RESULT):
            return json.loads(line[len(RESULT):])
    how = f"signal {-p.returncode}" if p.returncode < 0 else f"exit code {p.returncode}"
    tail = " | ".join(p.stderr.strip().splitlines()[-3:])
    return {"skipped": f"worker failed ({how}){': ' + tail if tail else ''}"}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sequence", required=True)
    ap.add_argument("--roadwatch", help="the roadwatch binary (required unless --worker)")
    ap.add_argument("--peers", default=",".join(PEERS),
                    help=f"comma-separated, from {','.join(PEERS)} (default all)")
    ap.add_argument("--rounds", type=int, default=3,
                    help="rounds of every peer then roadwatch, one after the other; the table shows the median "
                         "fps and the ratios the median of the rounds' ratios (default 3)")
    ap.add_argument("--worker", choices=list(PEERS), help=argparse.SUPPRESS)
    a = ap.parse_args()
    seq = os.path.abspath(a.sequence)
    if a.worker:
        worker(a.worker, seq)
        return
    if not a.roadwatch:
        ap.error("--roadwatch is required")
    peers = [p.strip() for p in a.peers.split(",") if p.strip()]
    unknown = [p for p in peers if p not in PEERS]
    if unknown:
        ap.error(f"unknown peer(s) {','.join(unknown)}; choose from {','.join(PEERS)}")

    rounds = []
    for k in range(a.rounds):
        rows = []
        for peer in peers:
            r = run_worker(peer, seq)
            if "skipped" in r:
                if k == 0:
                    print(f"{PEERS[peer]}: skipped, {r['skipped']}", flush=True)
            else:
                rows.append((PEERS[peer], r))
        rows.append(("roadwatch", run_roadwatch(a.roadwatch, seq)))
        rounds.append(rows)
        if a.rounds > 1:
            rw = rows[-1][1]
            ratios = ", ".join(f"{n} x{rw['fps'] / r['fps']:.1f} ({rw['fps']:.0f} vs {r['fps']:.0f} fps)"
                               for n, r in rows[:-1])
            print(f"round {k + 1} of {a.rounds}: roadwatch / {ratios}", flush=True)

    def median(values):
        v = sorted(values)
        return v[len(v) // 2] if len(v) % 2 else (v[len(v) // 2 - 1] + v[len(v) // 2]) / 2

    rows = rounds[-1]
    print(f"{'method':<14} {'F-measure':>10} {'precision':>10} {'recall':>8} {'fps':>8} {'cpu fps':>8} {'frames':>7} "
          f"{'threads':>7}  version")
    for i, (n, r) in enumerate(rows):
        fps = median(rs[i][1]["fps"] for rs in rounds)
        cpu = median(rs[i][1]["cpu_fps"] for rs in rounds)
        print(f"{n:<14} {r['f_measure']:>10.4f} {r['precision']:>10.4f} {r['recall']:>8.4f} {fps:>8.0f} {cpu:>8.0f} "
              f"{r['frames']:>7} {r['threads']:>7}  {r['version']}")
    what = f"median of {a.rounds} rounds' ratios" if a.rounds > 1 else "one round"
    for i, (n, r) in enumerate(rows[:-1]):
        ratio = median(rs[-1][1]["fps"] / rs[i][1]["fps"] for rs in rounds)
        print(f"roadwatch / {n}: speed x{ratio:.1f} ({what}), F {rows[-1][1]['f_measure']:.4f} vs {r['f_measure']:.4f}")


def run_roadwatch(binary, seq):
    """roadwatch's F and detection fps on `seq` (module documentation)."""
    cpu0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    out = subprocess.run([binary, "eval", "cdnet", "--json", "--threads", "1", seq],
                         check=True, capture_output=True, text=True).stdout
    cpu1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    rw_cpu = (cpu1.ru_utime + cpu1.ru_stime) - (cpu0.ru_utime + cpu0.ru_stime)
    rw_seq = json.loads(out)["sequences"][0]
    return {"f_measure": rw_seq["metrics"]["f_measure"], "precision": rw_seq["metrics"]["precision"],
            "recall": rw_seq["metrics"]["recall"], "fps": rw_seq["detection_fps"],
            "cpu_fps": n_frames(seq) / rw_cpu, "frames": n_frames(seq), "threads": 1,
            "version": "roadwatch --threads 1 (cpu fps: whole process)"}

if __name__ == "__main__":
    main()
