//! Counting lines: a track is counted once per line when its reference point passes from one side
//! to the other. (Being written; the `CountingLine` type below is the shared contract.)

use serde::{Deserialize, Serialize};

/// A counting line from `start` to `end` in frame pixels.
///
/// Sides: a point `p` is on the *left* when `cross(end - start, p - start) < 0` and on the *right*
/// when it is `> 0` (image coordinates, `y` down; for a line drawn left to right, "right" is below
/// it). A crossing from left to right has direction `directions[0]`, right to left `directions[1]`.
/// `lanes` are the lane boundaries as fractions `0 < f < 1` of the way from `start` to `end`, in
/// increasing order: `n` boundaries make `n + 1` lanes, numbered 0.. from `start`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CountingLine {
    /// Name, unique among the lines.
    pub name: String,
    /// First point `[x, y]`.
    pub start: [f32; 2],
    /// Second point `[x, y]`.
    pub end: [f32; 2],
    /// Lane boundaries as fractions of the way from `start` to `end`.
    #[serde(default)]
    pub lanes: Vec<f32>,
    /// Direction names: `[left-to-right, right-to-left]`.
    #[serde(default = "default_directions")]
    pub directions: [String; 2],
}

/// Default direction names, right for a line drawn left to right across the image.
pub fn default_directions() -> [String; 2] {
    ["down".to_string(), "up".to_string()]
}
