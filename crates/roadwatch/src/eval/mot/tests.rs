//! Tests of the MOT metrics: hand-made sequences, reference values, properties.

use super::*;
use crate::object::BBox;
use proptest::prelude::*;

const EPS: f64 = 1e-12;

/// A 10 x 10 box at `(x, 0)`.
fn bx(frame: u64, id: u64, x: f64) -> MotBox {
    MotBox {
        frame,
        id,
        x,
        y: 0.0,
        w: 10.0,
        h: 10.0,
        conf: 1.0,
    }
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < EPS
}

#[test]
fn iou_of_shifted_squares() {
    // Shift 2 of two 10x10 squares: overlap 8 * 10 = 80, union 200 - 80 = 120.
    assert!(close(bx(1, 1, 0.0).iou(&bx(1, 2, 2.0)), 80.0 / 120.0));
    assert_eq!(bx(1, 1, 0.0).iou(&bx(1, 2, 10.0)), 0.0); // touching edges
    let zero = MotBox {
        w: 0.0,
        h: 0.0,
        ..bx(1, 1, 0.0)
    };
    assert_eq!(zero.iou(&zero), 0.0);
}

#[test]
fn perfect_tracking() {
    // Two objects over 3 frames, predicted exactly under other ids.
    // GT = 6, TP = 6, FN = FP = IDSW = 0 -> MOTA = 1, MOTP = 1; IDTP = 6 -> IDF1 = 1.
    let mut gt = Vec::new();
    let mut pred = Vec::new();
    for f in 1..=3 {
        gt.push(bx(f, 1, 0.0));
        gt.push(bx(f, 2, 100.0));
        pred.push(bx(f, 7, 0.0));
        pred.push(bx(f, 8, 100.0));
    }
    let m = evaluate(&gt, &pred, 0.5);
    assert_eq!((m.frames, m.gt_boxes, m.pred_boxes), (3, 6, 6));
    assert_eq!(
        (m.matches, m.misses, m.false_positives, m.id_switches),
        (6, 0, 0, 0)
    );
    assert_eq!(
        (m.mostly_tracked, m.partially_tracked, m.mostly_lost),
        (2, 0, 0)
    );
    assert_eq!(m.fragmentations, 0);
    assert_eq!((m.idtp, m.idfp, m.idfn), (6, 0, 0));
    assert_eq!(
        (m.mota, m.motp, m.idf1, m.idp, m.idr),
        (1.0, 1.0, 1.0, 1.0, 1.0)
    );
}

#[test]
fn one_identity_switch() {
    // GT id 1 in frames 1..=4; prediction id 10 in frames 1-2, id 20 in frames 3-4.
    // Frame 3: id 10 is gone, 1 is matched to 20 while its last match was 10 -> IDSW = 1.
    // TP = 4, FN = FP = 0 -> MOTA = 1 - 1/4 = 0.75.
    // IDF1: overlaps (1,10) = 2, (1,20) = 2; one of them assigned -> IDTP = 2,
    // IDFN = 4 - 2 = 2, IDFP = 4 - 2 = 2 -> IDF1 = 4 / (4 + 2 + 2) = 0.5.
    let gt: Vec<_> = (1..=4).map(|f| bx(f, 1, 0.0)).collect();
    let pred: Vec<_> = (1..=4)
        .map(|f| bx(f, if f <= 2 { 10 } else { 20 }, 0.0))
        .collect();
    let m = evaluate(&gt, &pred, 0.5);
    assert_eq!(
        (m.matches, m.misses, m.false_positives, m.id_switches),
        (4, 0, 0, 1)
    );
    assert!(close(m.mota, 0.75));
    assert_eq!(m.fragmentations, 0);
    assert_eq!((m.idtp, m.idfp, m.idfn), (2, 2, 2));
    assert!(close(m.idf1, 0.5) && close(m.idp, 0.5) && close(m.idr, 0.5));
    // HOTA at every alpha: TP 4 (DetA 1); pairs (1,10) and (1,20) matched twice each,
    // A = 2 / (4 + 2 - 2) = 0.5, AssA = (2 * 0.5 + 2 * 0.5) / 4 = 0.5 -> HOTA = sqrt(0.5).
    // AssRe = (2 * 2/4 + 2 * 2/4) / 4 = 0.5, AssPr = (2 * 2/2 + 2 * 2/2) / 4 = 1.
    let h = &m.hota;
    assert!(close(h.deta, 1.0) && close(h.assa, 0.5) && close(h.hota, 0.5f64.sqrt()));
    assert!(close(h.assre, 0.5) && close(h.asspr, 1.0));
}

#[test]
fn hota_depends_on_localisation() {
    // GT id 1 and prediction id 10 in 2 frames, shifted by 2: IoU 80/120 = 2/3.
    // alpha 0.05..=0.65 (13 values): TP 2, DetA 1, AssA 2/(2+2-2) = 1 -> HOTA_alpha 1, LocA 2/3.
    // alpha 0.70..=0.95 (6 values): TP 0, FN 2, FP 2 -> DetA 0, HOTA_alpha 0, LocA 1 (TrackEval).
    // HOTA = DetA = AssA = 13/19; LocA = (13 * 2/3 + 6) / 19.
    let gt = vec![bx(1, 1, 0.0), bx(2, 1, 0.0)];
    let pred = vec![bx(1, 10, 2.0), bx(2, 10, 2.0)];
    let h = evaluate(&gt, &pred, 0.5).hota;
    assert!(close(h.hota, 13.0 / 19.0) && close(h.deta, 13.0 / 19.0) && close(h.assa, 13.0 / 19.0));
    assert!(close(h.loca, (13.0 * 2.0 / 3.0 + 6.0) / 19.0));
    assert_eq!(h.hota_per_alpha.len(), 19);
    assert!(close(h.hota_per_alpha[12], 1.0) && close(h.hota_per_alpha[13], 0.0));
}

#[test]
fn switching_back_counts_again() {
    // GT id 1 in 3 frames, predictions 10, 20, 10: frame 2 switches 10 -> 20, frame 3 20 -> 10.
    // IDSW = 2, MOTA = 1 - 2/3.
    let gt: Vec<_> = (1..=3).map(|f| bx(f, 1, 0.0)).collect();
    let pred = vec![bx(1, 10, 0.0), bx(2, 20, 0.0), bx(3, 10, 0.0)];
    let m = evaluate(&gt, &pred, 0.5);
    assert_eq!(m.id_switches, 2);
    assert!(close(m.mota, 1.0 - 2.0 / 3.0));
}

#[test]
fn missed_frames_and_fragmentation() {
    // GT id 1 in frames 1..=5, predicted (id 10) in 1, 2, 4, 5: one FN (frame 3) and one
    // fragmentation (tracked -> untracked -> tracked); matched 4/5 = 0.8 -> mostly tracked.
    // GT id 2 in frames 1..=5, predicted (id 20) in 2, 3, 4 only: FN 2, no fragmentation
    // (untracked only at the ends); matched 3/5 = 0.6 -> partially tracked.
    // GT = 10, TP = 7, FN = 3 -> MOTA = 0.7, recall 0.7, precision 1.
    // IDTP = 4 + 3 = 7, IDFN = 3, IDFP = 0 -> IDF1 = 14 / 17, IDP = 1, IDR = 0.7.
    let mut gt = Vec::new();
    let mut pred = Vec::new();
    for f in 1..=5 {
        gt.push(bx(f, 1, 0.0));
        gt.push(bx(f, 2, 100.0));
        if f != 3 {
            pred.push(bx(f, 10, 1.0));
        }
        if (2..=4).contains(&f) {
            pred.push(bx(f, 20, 100.0));
        }
    }
    let m = evaluate(&gt, &pred, 0.5);
    assert_eq!(
        (m.matches, m.misses, m.false_positives, m.id_switches),
        (7, 3, 0, 0)
    );
    assert_eq!(m.fragmentations, 1);
    assert_eq!(
        (m.mostly_tracked, m.partially_tracked, m.mostly_lost),
        (1, 1, 0)
    );
    assert!(close(m.mota, 0.7) && close(m.recall, 0.7) && close(m.precision, 1.0));
    // MOTP: four matches at shift 1 (IoU 9/11) and three exact ones.
    assert!(close(m.motp, (4.0 * 9.0 / 11.0 + 3.0) / 7.0));
    assert_eq!((m.idtp, m.idfp, m.idfn), (7, 0, 3));
    assert!(close(m.idf1, 14.0 / 17.0) && close(m.idp, 1.0) && close(m.idr, 0.7));
}

#[test]
fn mostly_lost_and_two_fragmentations() {
    // GT id 1 in frames 1..=10, matched in frames 1, 5, 9 only: two interrupted runs
    // (2-4 and 6-8) -> 2 fragmentations; 3/10 = 0.3 -> partially tracked.
    // GT id 2 in frames 1..=10, matched only in frame 1: 1/10 < 0.2 -> mostly lost, no fragment.
    let mut gt = Vec::new();
    let mut pred = Vec::new();
    for f in 1..=10 {
        gt.push(bx(f, 1, 0.0));
        gt.push(bx(f, 2, 100.0));
        if [1, 5, 9].contains(&f) {
            pred.push(bx(f, 10, 0.0));
        }
    }
    pred.push(bx(1, 20, 100.0));
    let m = evaluate(&gt, &pred, 0.5);
    assert_eq!(m.fragmentations, 2);
    assert_eq!(
        (m.mostly_tracked, m.partially_tracked, m.mostly_lost),
        (0, 1, 1)
    );
    assert_eq!((m.matches, m.misses), (4, 16));
}

#[test]
fn a_false_positive() {
    // GT id 1 in frames 1-2, predicted exactly (id 10), plus a stray prediction (id 11) far away
    // in frame 2. TP = 2, FP = 1, FN = 0 -> MOTA = 1 - 1/2 = 0.5, precision 2/3.
    // IDTP = 2, IDFP = 1, IDFN = 0 -> IDF1 = 4 / 5.
    let gt = vec![bx(1, 1, 0.0), bx(2, 1, 0.0)];
    let pred = vec![bx(1, 10, 0.0), bx(2, 10, 0.0), bx(2, 11, 50.0)];
    let m = evaluate(&gt, &pred, 0.5);
    assert_eq!(
        (m.matches, m.misses, m.false_positives, m.id_switches),
        (2, 0, 1, 0)
    );
    assert!(close(m.mota, 0.5) && close(m.precision, 2.0 / 3.0));
    assert_eq!((m.idtp, m.idfp, m.idfn), (2, 1, 0));
    assert!(close(m.idf1, 0.8));
}

#[test]
fn below_threshold_is_a_miss_and_a_false_positive() {
    // Shift 4: IoU 6/14 = 0.43 < 0.5 -> FN 1, FP 1, MOTA = 1 - 2/1 = -1; at threshold 0.4 a match.
    let gt = vec![bx(1, 1, 0.0)];
    let pred = vec![bx(1, 10, 4.0)];
    let m = evaluate(&gt, &pred, 0.5);
    assert_eq!((m.matches, m.misses, m.false_positives), (0, 1, 1));
    assert!(close(m.mota, -1.0));
    assert_eq!((m.idtp, m.idf1), (0, 0.0));
    let m = evaluate(&gt, &pred, 0.4);
    assert_eq!((m.matches, m.misses, m.false_positives), (1, 0, 0));
    assert!(close(m.motp, 6.0 / 14.0));
}

#[test]
fn clear_mot_and_idf1_disagree() {
    // GT id 1 in frames 1..=10.
    // Tracker A: id 10 in frames 1-5, id 20 in 6-10: TP 10, IDSW 1 -> MOTA = 0.9;
    //   IDTP = 5 (one id assigned), IDFN = 5, IDFP = 5 -> IDF1 = 10 / 20 = 0.5.
    // Tracker B: id 10 in frames 1-5, nothing after: TP 5, FN 5 -> MOTA = 0.5;
    //   IDTP = 5, IDFN = 5, IDFP = 0 -> IDF1 = 10 / 15 = 2/3.
    // MOTA prefers A, IDF1 prefers B.
    let gt: Vec<_> = (1..=10).map(|f| bx(f, 1, 0.0)).collect();
    let a: Vec<_> = (1..=10)
        .map(|f| bx(f, if f <= 5 { 10 } else { 20 }, 0.0))
        .collect();
    let b: Vec<_> = (1..=5).map(|f| bx(f, 10, 0.0)).collect();
    let ma = evaluate(&gt, &a, 0.5);
    let mb = evaluate(&gt, &b, 0.5);
    assert!(close(ma.mota, 0.9) && close(ma.idf1, 0.5));
    assert!(close(mb.mota, 0.5) && close(mb.idf1, 2.0 / 3.0));
    assert!(ma.mota > mb.mota && ma.idf1 < mb.idf1);
}

#[test]
fn idf1_uses_global_assignment() {
    // GT ids 1 and 2 in frames 1..=4 at x = 0 and x = 100. Pred id 10 follows gt 1 in frames
    // 1-3 then jumps to gt 2 in frame 4; pred id 20 follows gt 2 in frames 1-3 and gt 1 in
    // frame 4. Overlaps: (1,10) = 3, (1,20) = 1, (2,20) = 3, (2,10) = 1.
    // Best assignment 1-10, 2-20: IDTP = 6, IDFP = IDFN = 2 -> IDF1 = 12 / 16 = 0.75.
    // CLEAR: frame 4 matches 1-20 and 2-10 -> 2 switches, MOTA = 1 - 2/8 = 0.75.
    let mut gt = Vec::new();
    let mut pred = Vec::new();
    for f in 1..=4 {
        gt.push(bx(f, 1, 0.0));
        gt.push(bx(f, 2, 100.0));
        let (x10, x20) = if f <= 3 { (0.0, 100.0) } else { (100.0, 0.0) };
        pred.push(bx(f, 10, x10));
        pred.push(bx(f, 20, x20));
    }
    let m = evaluate(&gt, &pred, 0.5);
    assert_eq!((m.idtp, m.idfp, m.idfn), (6, 2, 2));
    assert!(close(m.idf1, 0.75));
    assert_eq!(m.id_switches, 2);
    assert!(close(m.mota, 0.75));
}

#[test]
fn previous_correspondence_is_kept() {
    // Frame 1: gt 1 and pred 10 coincide. Frame 2: pred 10 is shifted by 2 (IoU 80/120 = 2/3,
    // still >= 0.5) and pred 11 sits exactly on gt 1 (IoU 1). The correspondence 1-10 is kept,
    // so 11 is a false positive and there is no switch (a fresh assignment would pick 11).
    // TP 2, FP 1, IDSW 0 -> MOTA = 1 - 1/2 = 0.5; MOTP = (1 + 2/3) / 2 = 5/6.
    let gt = vec![bx(1, 1, 0.0), bx(2, 1, 0.0)];
    let pred = vec![bx(1, 10, 0.0), bx(2, 10, 2.0), bx(2, 11, 0.0)];
    let m = evaluate(&gt, &pred, 0.5);
    assert_eq!((m.matches, m.false_positives, m.id_switches), (2, 1, 0));
    assert!(close(m.mota, 0.5) && close(m.motp, 5.0 / 6.0));
}

#[test]
fn correspondence_survives_a_gap() {
    // gt 1 matched to 10 in frame 1, missed in frame 2 (pred 10 absent), frame 3 has pred 10 at
    // IoU 2/3 and pred 11 exact: the earlier correspondence 1-10 is still live and kept.
    // TP 2, FN 1, FP 1, IDSW 0, one fragmentation.
    let gt = vec![bx(1, 1, 0.0), bx(2, 1, 0.0), bx(3, 1, 0.0)];
    let pred = vec![bx(1, 10, 0.0), bx(3, 10, 2.0), bx(3, 11, 0.0)];
    let m = evaluate(&gt, &pred, 0.5);
    assert_eq!(
        (m.matches, m.misses, m.false_positives, m.id_switches),
        (2, 1, 1, 0)
    );
    assert_eq!(m.fragmentations, 1);
}

#[test]
fn assignment_beats_greedy_within_a_frame() {
    // gt a (id 1) at x = 14, gt b (id 2) at x = 10; pred p (id 10) at 11, q (id 11) at 7.
    // IoU(b,p) = 9/11, IoU(a,p) = 7/13, IoU(b,q) = 7/13, IoU(a,q) = 3/17 < 0.5.
    // Greedy on the best IoU takes b-p and leaves a, q unmatched; the assignment takes
    // a-p and b-q: TP 2, MOTA 1, MOTP = 7/13.
    let gt = vec![bx(1, 1, 14.0), bx(1, 2, 10.0)];
    let pred = vec![bx(1, 10, 11.0), bx(1, 11, 7.0)];
    let m = evaluate(&gt, &pred, 0.5);
    assert_eq!((m.matches, m.misses, m.false_positives), (2, 0, 0));
    assert!(close(m.mota, 1.0) && close(m.motp, 7.0 / 13.0));
}

#[test]
fn zero_conf_ground_truth_is_ignored() {
    // Frame 1 has a scored gt (id 1) and an unscored one (id 2, conf 0) with no prediction:
    // GT = 1, no miss for id 2.
    let mut ignored = bx(1, 2, 100.0);
    ignored.conf = 0.0;
    let gt = vec![bx(1, 1, 0.0), ignored];
    let pred = vec![bx(1, 10, 0.0)];
    let m = evaluate(&gt, &pred, 0.5);
    assert_eq!(
        (m.gt_boxes, m.ignored_gt_boxes, m.gt_ids, m.misses),
        (1, 1, 1, 0)
    );
    assert_eq!(m.mota, 1.0);
}

#[test]
fn empty_inputs_are_finite() {
    let m = evaluate(&[], &[], 0.5);
    assert_eq!((m.frames, m.mota, m.motp, m.idf1), (0, 1.0, 0.0, 0.0));
    assert_eq!(m.hota.hota, 0.0);
    let m = evaluate(&[], &[bx(1, 1, 0.0)], 0.5);
    assert_eq!((m.false_positives, m.mota), (1, 0.0)); // 1 - 1/max(1, 0)
}

#[test]
fn parse_reads_fields_and_defaults() {
    let text = "1,1,10.5,20,30,40,1,-1,-1,-1\n\n 2 , 3 , 0 , 0 , 5 , 6 \n3.0,4,1,2,3,4,0,1,0.5\n";
    let b = parse_mot(text).unwrap();
    assert_eq!(b.len(), 3);
    assert_eq!(
        b[0],
        MotBox {
            frame: 1,
            id: 1,
            x: 10.5,
            y: 20.0,
            w: 30.0,
            h: 40.0,
            conf: 1.0
        }
    );
    assert_eq!(
        (b[1].frame, b[1].id, b[1].w, b[1].h, b[1].conf),
        (2, 3, 5.0, 6.0, 1.0)
    );
    assert_eq!((b[2].frame, b[2].id, b[2].conf), (3, 4, 0.0));
}

#[test]
fn parse_errors_name_the_line() {
    assert_eq!(
        parse_mot("1,1,0,0,1,1\n1,2,0,0\n"),
        Err(MotParseError::TooFewFields { line: 2, found: 4 })
    );
    assert_eq!(
        parse_mot("1,1,0,0,1,1\n\n2,1,abc,0,1,1\n"),
        Err(MotParseError::NotANumber {
            line: 3,
            field: "x",
            text: "abc".into()
        })
    );
    assert!(matches!(
        parse_mot("0,1,0,0,1,1"),
        Err(MotParseError::Invalid {
            line: 1,
            field: "frame",
            ..
        })
    ));
    assert!(matches!(
        parse_mot("1,-1,0,0,1,1"),
        Err(MotParseError::Invalid {
            line: 1,
            field: "id",
            ..
        })
    ));
    assert!(matches!(
        parse_mot("1,1.5,0,0,1,1"),
        Err(MotParseError::Invalid {
            line: 1,
            field: "id",
            ..
        })
    ));
    assert!(matches!(
        parse_mot("1,1,0,0,-1,1"),
        Err(MotParseError::Invalid {
            line: 1,
            field: "w",
            ..
        })
    ));
    assert!(matches!(
        parse_mot("1,1,0,0,1,inf"),
        Err(MotParseError::Invalid {
            line: 1,
            field: "h",
            ..
        })
    ));
    assert_eq!(
        parse_mot("1,1,0,0,1,1\n2,1,0,0,1,1\n1,1,5,5,1,1"),
        Err(MotParseError::DuplicateId {
            line: 3,
            first_line: 1,
            frame: 1,
            id: 1
        })
    );
    let msg = parse_mot("1,1,0,0,1,1\n1,2,x,0,1,1")
        .unwrap_err()
        .to_string();
    assert!(msg.contains("line 2") && msg.contains("`x`"), "{msg}");
}

#[test]
fn format_writes_mot_lines() {
    let b = [MotBox {
        frame: 3,
        id: 7,
        x: 1.5,
        y: 2.0,
        w: 10.0,
        h: 20.25,
        conf: 0.5,
    }];
    assert_eq!(format_mot(&b), "3,7,1.5,2,10,20.25,0.5,-1,-1,-1\n");
}

#[test]
fn from_record_is_one_based() {
    let bbox = BBox {
        x: 3,
        y: 4,
        width: 5,
        height: 6,
    };
    let b = MotBox::from_bbox(0, 9, &bbox);
    assert_eq!(
        b,
        MotBox {
            frame: 1,
            id: 9,
            x: 3.0,
            y: 4.0,
            w: 5.0,
            h: 6.0,
            conf: 1.0
        }
    );
}

#[test]
fn table_lists_the_headline_metrics() {
    let gt: Vec<_> = (1..=4).map(|f| bx(f, 1, 0.0)).collect();
    let t = evaluate(&gt, &gt, 0.5).to_string();
    for key in [
        "MOTA",
        "MOTP",
        "IDF1",
        "ID switches",
        "fragmentations",
        "100.0%",
    ] {
        assert!(t.contains(key), "{key} missing in\n{t}");
    }
}

/// A random sequence (4 objects, 17 frames, jittered boxes, dropped frames, id changes and
/// clutter), made by a Python script and scored by py-motmetrics 1.4.0 (CLEAR-MOT, IDF1) and
/// TrackEval (HOTA); both agree on every CLEAR field here. The numbers below are theirs.
const REFERENCE_GT: &str = "\
1,1,48.72,22.87,26.48,18.71,1,-1,-1,-1
2,1,46.59,21.1,26.48,18.71,1,-1,-1,-1
2,2,149.33,22.06,30.72,15.61,1,-1,-1,-1
3,1,44.46,19.33,26.48,18.71,1,-1,-1,-1
3,2,149.76,23.95,30.72,15.61,1,-1,-1,-1
4,1,42.34,17.56,26.48,18.71,1,-1,-1,-1
4,2,150.19,25.84,30.72,15.61,1,-1,-1,-1
4,4,144.07,27.82,34.13,13.88,1,-1,-1,-1
5,1,40.21,15.79,26.48,18.71,1,-1,-1,-1
5,2,150.62,27.74,30.72,15.61,1,-1,-1,-1
5,4,146.84,26.0,34.13,13.88,1,-1,-1,-1
6,1,38.08,14.01,26.48,18.71,1,-1,-1,-1
6,2,151.04,29.63,30.72,15.61,1,-1,-1,-1
6,4,149.61,24.18,34.13,13.88,1,-1,-1,-1
7,1,35.95,12.24,26.48,18.71,1,-1,-1,-1
7,2,151.47,31.53,30.72,15.61,1,-1,-1,-1
8,1,33.82,10.47,26.48,18.71,1,-1,-1,-1
8,2,151.9,33.42,30.72,15.61,1,-1,-1,-1
9,1,31.69,8.7,26.48,18.71,1,-1,-1,-1
9,2,152.33,35.31,30.72,15.61,1,-1,-1,-1
10,1,29.57,6.93,26.48,18.71,1,-1,-1,-1
10,2,152.75,37.21,30.72,15.61,1,-1,-1,-1
11,1,27.44,5.16,26.48,18.71,1,-1,-1,-1
11,2,153.18,39.1,30.72,15.61,1,-1,-1,-1
12,1,25.31,3.39,26.48,18.71,1,-1,-1,-1
12,2,153.61,41.0,30.72,15.61,1,-1,-1,-1
12,3,58.35,10.72,22.02,21.15,1,-1,-1,-1
13,1,23.18,1.61,26.48,18.71,1,-1,-1,-1
13,2,154.04,42.89,30.72,15.61,1,-1,-1,-1
13,3,60.1,10.81,22.02,21.15,1,-1,-1,-1
14,1,21.05,-0.16,26.48,18.71,1,-1,-1,-1
14,3,61.85,10.91,22.02,21.15,1,-1,-1,-1
15,1,18.92,-1.93,26.48,18.71,1,-1,-1,-1
15,3,63.6,11.01,22.02,21.15,1,-1,-1,-1
16,3,65.34,11.1,22.02,21.15,1,-1,-1,-1
17,3,67.09,11.2,22.02,21.15,1,-1,-1,-1
";
const REFERENCE_PRED: &str = "\
1,1000,49.19,23.23,21.7,20.08,1,-1,-1,-1
2,1000,53.65,27.61,22.77,21.42,1,-1,-1,-1
2,1001,154.17,19.41,26.11,14.07,1,-1,-1,-1
3,1000,44.58,19.59,23.71,17.21,1,-1,-1,-1
3,1001,151.49,22.08,24.73,13.61,1,-1,-1,-1
4,1000,42.12,22.05,25.95,16.99,1,-1,-1,-1
4,1001,150.59,26.13,31.48,16.32,1,-1,-1,-1
4,1003,143.75,24.57,35.18,13.77,1,-1,-1,-1
5,1000,45.31,22.31,29.74,15.46,1,-1,-1,-1
5,1001,153.72,21.31,33.67,18.2,1,-1,-1,-1
5,1004,156.22,29.98,20.0,15.0,1,-1,-1,-1
6,1000,38.54,13.41,28.93,21.35,1,-1,-1,-1
6,1001,156.43,32.75,29.41,14.82,1,-1,-1,-1
6,1003,151.48,26.04,32.13,13.07,1,-1,-1,-1
7,1000,35.05,10.94,26.78,16.92,1,-1,-1,-1
7,1001,146.77,34.32,32.93,16.58,1,-1,-1,-1
7,1005,78.68,20.62,20.0,15.0,1,-1,-1,-1
7,1006,92.18,0.47,20.0,15.0,1,-1,-1,-1
8,1001,159.63,36.62,36.18,18.67,1,-1,-1,-1
9,1000,31.28,8.77,22.13,15.74,1,-1,-1,-1
9,1001,155.73,30.86,36.39,15.06,1,-1,-1,-1
9,1007,109.43,101.02,20.0,15.0,1,-1,-1,-1
10,1000,32.1,6.52,27.26,17.86,1,-1,-1,-1
10,1001,152.6,36.99,29.76,14.3,1,-1,-1,-1
10,1008,108.2,17.27,20.0,15.0,1,-1,-1,-1
10,1009,197.56,119.29,20.0,15.0,1,-1,-1,-1
11,1000,27.04,5.23,21.52,18.9,1,-1,-1,-1
12,1001,153.32,44.54,29.76,16.24,1,-1,-1,-1
12,1002,58.63,11.06,18.36,17.21,1,-1,-1,-1
13,1000,18.71,-1.29,27.6,15.68,1,-1,-1,-1
13,1001,158.58,45.63,31.43,16.32,1,-1,-1,-1
13,1002,59.8,9.03,22.6,19.55,1,-1,-1,-1
13,1010,200.94,2.08,20.0,15.0,1,-1,-1,-1
14,1000,19.6,0.5,31.7,18.97,1,-1,-1,-1
14,1002,66.14,6.9,20.75,23.08,1,-1,-1,-1
14,1011,108.3,4.41,20.0,15.0,1,-1,-1,-1
14,1012,154.5,116.87,20.0,15.0,1,-1,-1,-1
15,1000,14.0,-5.78,25.3,22.33,1,-1,-1,-1
15,1002,63.38,12.82,21.09,20.77,1,-1,-1,-1
16,1002,65.15,10.96,18.98,17.71,1,-1,-1,-1
16,1013,190.56,92.89,20.0,15.0,1,-1,-1,-1
16,1014,193.95,21.92,20.0,15.0,1,-1,-1,-1
17,1002,67.45,3.48,24.57,25.19,1,-1,-1,-1
";

#[test]
fn agrees_with_reference_implementations() {
    let gt = parse_mot(REFERENCE_GT).unwrap();
    let pred = parse_mot(REFERENCE_PRED).unwrap();
    let m = evaluate(&gt, &pred, 0.5);
    // py-motmetrics: num_frames 17, num_matches 24 (+ 4 switches, which it counts apart),
    // num_misses 8, num_false_positives 15, num_switches 4, num_fragmentations 6.
    assert_eq!(m.frames, 17);
    assert_eq!((m.matches, m.misses, m.false_positives), (28, 8, 15));
    assert_eq!((m.id_switches, m.fragmentations), (4, 6));
    assert_eq!(
        (m.mostly_tracked, m.partially_tracked, m.mostly_lost),
        (2, 2, 0)
    );
    assert!(close(m.mota, 0.25));
    // py-motmetrics reports MOTP as mean distance 1 - IoU = 0.33297507447457825.
    assert!((m.motp - (1.0 - 0.33297507447457825)).abs() < 1e-9);
    assert_eq!((m.idtp, m.idfp, m.idfn), (26, 17, 10));
    assert!((m.idf1 - 0.6582278481012658).abs() < 1e-12);
    // TrackEval HOTA means over the 19 alphas.
    assert!((m.hota.hota - 0.46358936503582215).abs() < 1e-9);
    assert!((m.hota.deta - 0.40593708546484836).abs() < 1e-9);
    assert!((m.hota.assa - 0.5311807484720464).abs() < 1e-9);
    assert!((m.hota.loca - 0.7303232040560317).abs() < 1e-9);
}

/// Smallest total over all one-to-one assignments of min(rows, cols) pairs.
fn brute_force(cost: &[f64], rows: usize, cols: usize) -> f64 {
    fn rec(
        cost: &[f64],
        rows: usize,
        cols: usize,
        r: usize,
        used: &mut [bool],
        left: usize,
    ) -> f64 {
        if left == 0 {
            return 0.0;
        }
        if r == rows {
            return f64::INFINITY;
        }
        // Either skip row r (only if enough rows remain) or assign it to a free column.
        let mut best = if rows - r > left {
            rec(cost, rows, cols, r + 1, used, left)
        } else {
            f64::INFINITY
        };
        for c in 0..cols {
            if !used[c] {
                used[c] = true;
                let v = cost[r * cols + c] + rec(cost, rows, cols, r + 1, used, left - 1);
                used[c] = false;
                best = best.min(v);
            }
        }
        best
    }
    rec(cost, rows, cols, 0, &mut vec![false; cols], rows.min(cols))
}

fn matrix() -> impl Strategy<Value = (usize, usize, Vec<f64>)> {
    (0usize..=5, 0usize..=5).prop_flat_map(|(r, c)| {
        (
            Just(r),
            Just(c),
            proptest::collection::vec(-20i32..20, r * c),
        )
            .prop_map(|(r, c, v)| (r, c, v.into_iter().map(f64::from).collect()))
    })
}

proptest! {
    #[test]
    fn assignment_is_optimal((rows, cols, cost) in matrix()) {
        let a = min_cost_assignment(&cost, rows, cols);
        prop_assert_eq!(a.len(), rows);
        let cols_used: Vec<usize> = a.iter().flatten().copied().collect();
        prop_assert_eq!(cols_used.len(), rows.min(cols));
        let mut sorted = cols_used.clone();
        sorted.sort_unstable();
        sorted.dedup();
        prop_assert_eq!(sorted.len(), cols_used.len());
        let total: f64 = a.iter().enumerate()
            .filter_map(|(r, c)| c.map(|c| cost[r * cols + c])).sum();
        prop_assert_eq!(total, brute_force(&cost, rows, cols));
    }

    #[test]
    fn format_then_parse_round_trips(
        rows in proptest::collection::btree_map(
            (1u64..50, 0u64..20),
            (-1e4f64..1e4, -1e4f64..1e4, 0f64..1e3, 0f64..1e3, -1f64..1.0),
            0..30,
        )
    ) {
        let boxes: Vec<MotBox> = rows.into_iter()
            .map(|((frame, id), (x, y, w, h, conf))| MotBox { frame, id, x, y, w, h, conf })
            .collect();
        prop_assert_eq!(parse_mot(&format_mot(&boxes)).unwrap(), boxes);
    }

    #[test]
    fn predicting_the_truth_is_perfect(
        rows in proptest::collection::btree_map((1u64..20, 0u64..6), 0u32..3, 1..40)
    ) {
        // Distinct (frame, id); boxes of one frame overlap their neighbours but never coincide
        // (x = 7 id + d, d < 3), so the exact pairing is the unique best assignment.
        let gt: Vec<MotBox> = rows
            .into_iter()
            .map(|((f, id), d)| bx(f, id, (7 * id) as f64 + f64::from(d)))
            .collect();
        let pred: Vec<MotBox> = gt.iter().map(|b| MotBox { id: b.id + 100, ..*b }).collect();
        let m = evaluate(&gt, &pred, 0.5);
        prop_assert_eq!(m.matches, gt.len() as u64);
        prop_assert_eq!(m.id_switches, 0);
        prop_assert_eq!(m.idtp, gt.len() as u64);
    }
}
