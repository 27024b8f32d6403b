//! CDnet 2014 change-detection scoring (Wang et al., CVPR Workshops 2014).
//!
//! Ground-truth masks use five labels: [`GT_STATIC`] (0) and [`GT_SHADOW`] (50) are negative,
//! [`GT_MOTION`] (255) is positive, [`GT_OUTSIDE_ROI`] (85) and [`GT_UNKNOWN`] (170) are not scored.
//! A pixel is scored only where the spatial region of interest is nonzero and its label is scored.
//! Counts are summed over the scored pixels of all scored frames, then turned into [`Metrics`].

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Ground-truth label of a static (background) pixel: negative.
pub const GT_STATIC: u8 = 0;
/// Ground-truth label of a hard shadow: negative.
pub const GT_SHADOW: u8 = 50;
/// Ground-truth label of a pixel outside the region of interest: not scored.
pub const GT_OUTSIDE_ROI: u8 = 85;
/// Ground-truth label of an unknown (motion-blurred) pixel: not scored.
pub const GT_UNKNOWN: u8 = 170;
/// Ground-truth label of a moving pixel: positive.
pub const GT_MOTION: u8 = 255;

/// The buffers given to [`Confusion::add_frame`] or [`ShadowScore::add_frame`] do not have the
/// same length.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[error("buffer lengths differ: mask {mask}, ground truth {gt}, region of interest {roi}")]
pub struct LengthMismatch {
    /// Length of the detection mask.
    pub mask: usize,
    /// Length of the ground truth.
    pub gt: usize,
    /// Length of the region of interest.
    pub roi: usize,
}

impl LengthMismatch {
    /// `Ok` when a detection of `mask` pixels, the ground truth and the region of interest have
    /// the same length.
    fn check(mask: usize, gt: &[u8], roi: &[u8]) -> Result<(), Self> {
        if mask == gt.len() && mask == roi.len() {
            Ok(())
        } else {
            Err(Self {
                mask,
                gt: gt.len(),
                roi: roi.len(),
            })
        }
    }
}

/// Pixel counts of a binary classification against ground truth.
///
/// ```
/// use roadwatch::eval::cdnet::{Confusion, GT_MOTION, GT_SHADOW, GT_STATIC, GT_UNKNOWN};
///
/// // One frame of four pixels: mask (0/255), ground-truth labels, region of interest.
/// let mask = [255, 255, 0, 255];
/// let gt = [GT_MOTION, GT_SHADOW, GT_STATIC, GT_UNKNOWN];
/// let roi = [255; 4];
/// let mut confusion = Confusion::default();
/// confusion.add_frame(&mask, &gt, &roi)?;
/// assert_eq!((confusion.tp, confusion.fp, confusion.tn, confusion.fn_), (1, 1, 1, 0));
/// let metrics = confusion.metrics();
/// assert_eq!((metrics.recall, metrics.precision), (1.0, 0.5));
/// assert!((metrics.f_measure - 2.0 / 3.0).abs() < 1e-12);
/// # Ok::<(), roadwatch::eval::cdnet::LengthMismatch>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Confusion {
    /// True positives: detected and labelled motion.
    pub tp: u64,
    /// False positives: detected but labelled static or shadow.
    pub fp: u64,
    /// False negatives: not detected but labelled motion.
    pub fn_: u64,
    /// True negatives: not detected and labelled static or shadow.
    pub tn: u64,
}

impl Confusion {
    /// Adds one frame. `mask` is the detection (nonzero = foreground, e.g. a [`crate::Mask`]'s
    /// `as_raw()` of 0/1), `gt` the CDnet labels, `roi` the spatial region of interest (nonzero =
    /// scored); all three row-major with the same length.
    pub fn add_frame(&mut self, mask: &[u8], gt: &[u8], roi: &[u8]) -> Result<(), LengthMismatch> {
        LengthMismatch::check(mask.len(), gt, roi)?;
        let (mut tp, mut fp, mut fn_, mut tn) = (0u64, 0u64, 0u64, 0u64);
        for ((&m, &g), &r) in mask.iter().zip(gt).zip(roi) {
            if r == 0 {
                continue;
            }
            let detected = m != 0;
            match g {
                GT_MOTION => {
                    if detected {
                        tp += 1;
                    } else {
                        fn_ += 1;
                    }
                }
                GT_STATIC | GT_SHADOW => {
                    if detected {
                        fp += 1;
                    } else {
                        tn += 1;
                    }
                }
                _ => {}
            }
        }
        self.tp += tp;
        self.fp += fp;
        self.fn_ += fn_;
        self.tn += tn;
        Ok(())
    }

    /// Adds another confusion's counts to this one.
    pub fn merge(&mut self, other: &Confusion) {
        self.tp += other.tp;
        self.fp += other.fp;
        self.fn_ += other.fn_;
        self.tn += other.tn;
    }

    /// Number of scored pixels.
    pub fn total(&self) -> u64 {
        self.tp + self.fp + self.fn_ + self.tn
    }

    /// The CDnet metrics of these counts.
    pub fn metrics(&self) -> Metrics {
        Metrics::from_confusion(self)
    }
}

/// The CDnet 2014 metrics. A ratio whose denominator is zero is reported as 0.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Metrics {
    /// TP / (TP + FN).
    pub recall: f64,
    /// TN / (TN + FP).
    pub specificity: f64,
    /// False positive rate, FP / (FP + TN).
    pub fpr: f64,
    /// False negative rate, FN / (TP + FN).
    pub fnr: f64,
    /// Percentage of wrong classifications, 100 * (FN + FP) / (TP + FN + FP + TN).
    pub pwc: f64,
    /// TP / (TP + FP).
    pub precision: f64,
    /// 2 * precision * recall / (precision + recall).
    pub f_measure: f64,
}

fn ratio(num: f64, den: f64) -> f64 {
    if den > 0.0 { num / den } else { 0.0 }
}

impl Metrics {
    /// Computes the metrics exactly as CDnet 2014 defines them.
    pub fn from_confusion(c: &Confusion) -> Self {
        let (tp, fp, fn_, tn) = (c.tp as f64, c.fp as f64, c.fn_ as f64, c.tn as f64);
        let recall = ratio(tp, tp + fn_);
        let precision = ratio(tp, tp + fp);
        Metrics {
            recall,
            specificity: ratio(tn, tn + fp),
            fpr: ratio(fp, fp + tn),
            fnr: ratio(fn_, tp + fn_),
            pwc: 100.0 * ratio(fn_ + fp, tp + fn_ + fp + tn),
            precision,
            f_measure: ratio(2.0 * precision * recall, precision + recall),
        }
    }
}

/// How the hard shadows (label [`GT_SHADOW`]) fare, beyond the CDnet metrics (which count them as
/// static like any other background): the share of scored shadow pixels marked foreground, and the
/// detected objects (connected components of the mask) made mostly of shadow, i.e. shadows taken
/// for vehicles of their own.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct ShadowScore {
    /// Scored pixels labelled shadow.
    pub shadow_px: u64,
    /// Of those, the ones marked foreground.
    pub shadow_detected_px: u64,
    /// Components with at least one scored pixel.
    pub objects: u64,
    /// Components more than half of whose scored pixels are labelled shadow.
    pub shadow_objects: u64,
}

impl ShadowScore {
    /// Adds one frame: `labels` the detection's components (0 background, `1..=count`), `gt` the
    /// CDnet labels, `roi` the spatial region of interest (nonzero = scored); all three row-major
    /// with the same length. `per_object` is scratch (two counters per component).
    pub fn add_frame(
        &mut self,
        labels: &[u32],
        count: u32,
        gt: &[u8],
        roi: &[u8],
        per_object: &mut Vec<[u64; 2]>,
    ) -> Result<(), LengthMismatch> {
        LengthMismatch::check(labels.len(), gt, roi)?;
        per_object.clear();
        per_object.resize(count as usize + 1, [0; 2]);
        for ((&l, &g), &r) in labels.iter().zip(gt).zip(roi) {
            let scored = r != 0 && matches!(g, GT_MOTION | GT_STATIC | GT_SHADOW);
            if !scored {
                continue;
            }
            let shadow = g == GT_SHADOW;
            self.shadow_px += u64::from(shadow);
            if l != 0 {
                self.shadow_detected_px += u64::from(shadow);
                // Labels above `count` are counted as one more component (not expected).
                let o = &mut per_object[(l as usize).min(count as usize)];
                o[0] += 1;
                o[1] += u64::from(shadow);
            }
        }
        for &[scored, shadow] in per_object.iter().skip(1) {
            self.objects += u64::from(scored > 0);
            self.shadow_objects += u64::from(2 * shadow > scored);
        }
        Ok(())
    }

    /// Adds another score's counts to this one.
    pub fn merge(&mut self, other: &ShadowScore) {
        self.shadow_px += other.shadow_px;
        self.shadow_detected_px += other.shadow_detected_px;
        self.objects += other.objects;
        self.shadow_objects += other.shadow_objects;
    }

    /// `shadow_detected_px / shadow_px` (0 without shadow pixels).
    pub fn detected_fraction(&self) -> f64 {
        if self.shadow_px == 0 {
            0.0
        } else {
            self.shadow_detected_px as f64 / self.shadow_px as f64
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_computed_case() {
        // Pixels (mask, gt, roi):
        // 0: (1,255,1) TP   1: (0,255,1) FN   2: (1,0,1) FP   3: (0,0,1) TN
        // 4: (1,50,1) FP    5: (0,50,1) TN    6: (1,85,1) -   7: (1,170,1) -
        // 8: (1,255,0) -    9: (0,0,0) -      10: (1,255,1) TP 11: (0,0,1) TN
        let mask = [1, 0, 1, 0, 1, 0, 1, 1, 1, 0, 1, 0];
        let gt = [255, 255, 0, 0, 50, 50, 85, 170, 255, 0, 255, 0];
        let roi = [1, 1, 1, 1, 1, 1, 1, 1, 0, 0, 255, 1];
        let mut c = Confusion::default();
        c.add_frame(&mask, &gt, &roi).unwrap();
        assert_eq!(
            c,
            Confusion {
                tp: 2,
                fp: 2,
                fn_: 1,
                tn: 3
            }
        );
        let m = c.metrics();
        let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
        assert!(close(m.recall, 2.0 / 3.0));
        assert!(close(m.specificity, 3.0 / 5.0));
        assert!(close(m.fpr, 2.0 / 5.0));
        assert!(close(m.fnr, 1.0 / 3.0));
        assert!(close(m.pwc, 100.0 * 3.0 / 8.0));
        assert!(close(m.precision, 0.5));
        // F = 2 * 0.5 * 2/3 / (0.5 + 2/3) = (2/3) / (7/6) = 4/7.
        assert!(close(m.f_measure, 4.0 / 7.0));
    }

    #[test]
    fn shadow_score_by_hand() {
        // One row of 10 pixels, three components:
        //   label 1 on pixels 0-3: gt 255, 255, 50, 170 -> 3 scored, 1 shadow: not a shadow object;
        //   label 2 on pixels 4-6: gt 50, 50, 0       -> 3 scored, 2 shadow: a shadow object;
        //   label 3 on pixel 7:    gt 50, outside the ROI -> no scored pixel: not an object.
        // Pixel 8 is shadow and background (not detected); pixel 9 is unscored (85).
        let labels = [1, 1, 1, 1, 2, 2, 2, 3, 0, 0];
        let gt = [255, 255, 50, 170, 50, 50, 0, 50, 50, 85];
        let roi = [1, 1, 1, 1, 1, 1, 1, 0, 1, 1];
        let mut s = ShadowScore::default();
        let mut scratch = Vec::new();
        s.add_frame(&labels, 3, &gt, &roi, &mut scratch).unwrap();
        assert_eq!(
            s,
            ShadowScore {
                shadow_px: 4,
                shadow_detected_px: 3,
                objects: 2,
                shadow_objects: 1
            }
        );
        assert!((s.detected_fraction() - 0.75).abs() < 1e-12);
        // Exactly half shadow is not "more than half".
        let mut t = ShadowScore::default();
        t.add_frame(&[1, 1], 1, &[50, 0], &[1, 1], &mut scratch)
            .unwrap();
        assert_eq!(t.shadow_objects, 0);
        assert_eq!(t.objects, 1);
        s.merge(&t);
        assert_eq!(s.shadow_px, 5);
        assert_eq!(s.objects, 3);
        assert!(
            t.add_frame(&[1], 1, &[50, 0], &[1, 1], &mut scratch)
                .is_err()
        );
        assert_eq!(ShadowScore::default().detected_fraction(), 0.0);
    }

    #[test]
    fn merge_adds_and_lengths_are_checked() {
        let mut a = Confusion {
            tp: 1,
            fp: 2,
            fn_: 3,
            tn: 4,
        };
        a.merge(&Confusion {
            tp: 10,
            fp: 20,
            fn_: 30,
            tn: 40,
        });
        assert_eq!((a.tp, a.fp, a.fn_, a.tn), (11, 22, 33, 44));
        assert_eq!(a.total(), 110);
        assert!(a.add_frame(&[0, 1], &[0], &[1, 1]).is_err());
        assert_eq!(Confusion::default().metrics(), Metrics::default());
    }
}
