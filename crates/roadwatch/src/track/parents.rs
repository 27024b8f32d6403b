//! The tracks a new track may come from: tracks merged into its object, tracks it split off, and
//! the merge-back rule that ends a fragment seen inside the object that continued its parent.

use super::Track;
use crate::object::{BBox, DetectedObject};
use crate::observation::Parents;

/// Margin around a new object's box within which the predicted centroid of a track not continued
/// in the same frame makes that track a parent of the new one (see
/// [`TrackerUpdate::merged_from`](super::TrackerUpdate::merged_from)), pixels.
///
/// roadwatch choice: the margin of the merge-back rule (2 px), blob edges jitter by 1-2 px.
pub const MERGE_MARGIN_PX: f32 = 2.0;

/// Whether `(x, y)` lies inside `b` grown by `margin` pixels.
fn contains(b: &BBox, x: f32, y: f32, margin: f32) -> bool {
    x >= b.x as f32 - margin
        && y >= b.y as f32 - margin
        && x < (b.x + b.width) as f32 + margin
        && y < (b.y + b.height) as f32 + margin
}

/// The first track of `previous` (continued tracks with their previous boxes) whose box holds
/// the centroid of `object`, a new object: the track it is a fragment of, if any.
pub(super) fn fragment_parent(previous: &[(u64, BBox)], object: &DetectedObject) -> Option<u64> {
    let (cx, cy) = object.centroid;
    previous
        .iter()
        .find(|(_, b)| contains(b, cx, cy, 0.0))
        .map(|&(pid, _)| pid)
}

/// The parents of a new track holding `new` in frame `frame`, as `(merged from, split from)`,
/// among the `old` tracks of the previous level (`taken[i]`: `old[i]` was continued in this
/// frame; `previous`: the boxes the continued tracks had before). Merged from: confirmed old
/// tracks not continued whose predicted centroid lies inside the new object's box. Split from:
/// the other old tracks whose box (the previous one if continued, else shifted to the
/// prediction) holds the new object's centroid.
pub(super) fn parents_of(
    new: &DetectedObject,
    old: &[Track],
    taken: &[bool],
    previous: &[(u64, BBox)],
    frame: u64,
) -> (Parents, Parents) {
    let mut merged = Parents::default();
    let mut split = Parents::default();
    let b = new.bbox;
    let (cx, cy) = new.centroid;
    for (old, &taken) in old.iter().zip(taken) {
        if taken {
            if let Some((_, pb)) = previous.iter().find(|(id, _)| *id == old.id) {
                if contains(pb, cx, cy, 0.0) {
                    split.push(old.id);
                }
            }
            continue;
        }
        let (px, py) = old.predicted_centroid(frame);
        let (lx, ly) = old.last.centroid;
        if old.confirmed && contains(&b, px, py, MERGE_MARGIN_PX) {
            merged.push(old.id);
        } else if contains(&old.last.bbox, cx - (px - lx), cy - (py - ly), 0.0) {
            split.push(old.id);
        }
    }
    (merged, split)
}

/// Whether `track`, not continued in frame `frame`, merged back into an object that continued
/// another track (`continued`: those objects' boxes with their track ids): it is unconfirmed, or
/// a fragment of that track, and its predicted centroid lies inside that box (grown by 2 px).
pub(super) fn merged_back(track: &Track, continued: &[(u64, BBox)], frame: u64) -> bool {
    let (px, py) = track.predicted_centroid(frame);
    continued.iter().any(|(id, b)| {
        (!track.confirmed || track.fragment_of == Some(*id)) && contains(b, px, py, 2.0)
    })
}
