//! What the pipeline reports per frame: the records every sink (SQLite, CSV/JSON, rendering) receives.
//! Plain data, no behaviour beyond small helpers.

use crate::frame::FrameMeta;
use crate::object::BBox;
use serde::{Deserialize, Serialize};

/// The four coefficients of the paper's eq. 4, mapping the smaller object's pixel `(x, y)` onto the
/// bigger object: `x' = kx * x + dx`, `y' = ky * y + dy`. Coordinates are relative to each object's
/// centroid, so the identity is `kx = ky = 1, dx = dy = 0`; `dx`, `dy` are in pixels.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Transform {
    /// Horizontal scale.
    pub kx: f32,
    /// Vertical scale.
    pub ky: f32,
    /// Horizontal shift in pixels.
    pub dx: f32,
    /// Vertical shift in pixels.
    pub dy: f32,
}

impl Transform {
    /// The identity mapping.
    pub const IDENTITY: Transform = Transform {
        kx: 1.0,
        ky: 1.0,
        dx: 0.0,
        dy: 0.0,
    };
}

impl Default for Transform {
    fn default() -> Self {
        Self::IDENTITY
    }
}

/// One detected object as stored: everything but its pixels.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObjectRecord {
    /// Index of the object within its frame.
    pub index: u32,
    /// Track the object was assigned to.
    pub track_id: u64,
    /// Bounding box in pixels.
    pub bbox: BBox,
    /// Centroid `(x, y)` in pixels.
    pub centroid: (f32, f32),
    /// Area in pixels.
    pub area_px: u32,
    /// Mean colour, RGB 0..255.
    pub mean_rgb: [f32; 3],
}

/// A match of a current object to an object of the previous level (paper, step 5).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MatchRecord {
    /// Index of the current object within this frame.
    pub object_index: u32,
    /// Frame index of the previous object (the previous frame, or earlier if the track was missed).
    pub previous_frame: u64,
    /// Index of the previous object within its frame.
    pub previous_index: u32,
    /// Track both objects belong to.
    pub track_id: u64,
    /// Dissimilarity of the pair under the best transform, 0..=1 (eq. 3).
    pub dissimilarity: f32,
    /// The transform found by the genetic algorithm (eq. 4).
    pub transform: Transform,
    /// Centroid displacement `(dx, dy)` in pixels from the previous object to this one.
    pub displacement: (f32, f32),
}

/// A counted crossing of a counting line by a confirmed track.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Crossing {
    /// The track that crossed.
    pub track_id: u64,
    /// Name of the counting line.
    pub line: String,
    /// Lane along the line, 0-based from the line's first point.
    pub lane: u32,
    /// Direction name (the line's name for the side crossed towards).
    pub direction: String,
    /// Frame in which the reference point passed the line.
    pub frame: u64,
    /// Presentation time of that frame, seconds.
    pub pts_seconds: f64,
}

/// Rough vehicle class by image area.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SizeClass {
    /// Below the small/medium area limit (motorbikes, small cars far away).
    Small,
    /// Cars.
    Medium,
    /// Vans, buses, lorries.
    Large,
}

impl SizeClass {
    /// Lower-case name.
    pub fn as_str(&self) -> &'static str {
        match self {
            SizeClass::Small => "small",
            SizeClass::Medium => "medium",
            SizeClass::Large => "large",
        }
    }
}

/// A finished track.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrackSummary {
    /// Track id, unique within a run, starting at 1.
    pub id: u64,
    /// First frame the track was observed in.
    pub first_frame: u64,
    /// Last frame the track was observed in.
    pub last_frame: u64,
    /// Presentation time of the first frame, seconds.
    pub first_pts: f64,
    /// Presentation time of the last frame, seconds.
    pub last_pts: f64,
    /// Number of frames the track was observed in.
    pub observations: u32,
    /// Length of the centroid path in pixels.
    pub path_length_px: f32,
    /// Mean area in pixels over the observations.
    pub mean_area_px: f32,
    /// Size class from the largest observed area.
    pub size_class: SizeClass,
    /// Whether the track was confirmed (observed in enough frames).
    pub confirmed: bool,
}

/// Everything the pipeline found in one frame.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FrameReport {
    /// Frame index and time.
    pub meta: FrameMeta,
    /// Threshold applied to the filtered difference image (0..441).
    pub threshold: f32,
    /// Objects kept by segmentation, with their track ids.
    pub objects: Vec<ObjectRecord>,
    /// Matches of current objects to previous ones.
    pub matches: Vec<MatchRecord>,
    /// Crossings counted in this frame.
    pub crossings: Vec<Crossing>,
    /// Tracks that ended in this frame (left, or missed for too long).
    pub ended_tracks: Vec<TrackSummary>,
    /// The frame is held by the bootstrap replay (`background.bootstrap_mode = "replay"`): this
    /// report is a placeholder without objects, and the frame's real report comes later, in
    /// [`replayed`](Self::replayed) of the bootstrap's last frame (or from
    /// [`Pipeline::replay_held`](crate::pipeline::Pipeline::replay_held) when the stream ends
    /// first). [`into_frames`](Self::into_frames) leaves it out.
    pub held: bool,
    /// The reports of the frames held by the bootstrap replay before this one, in frame order,
    /// each with its own frame, objects, matches, crossings and ended tracks; they are older than
    /// this frame and come before it. Empty except for the bootstrap's last frame (and for the
    /// first frame of a new size while frames were held: those are replayed then).
    pub replayed: Vec<FrameReport>,
}

impl FrameReport {
    /// The reports of every frame this one delivers, in frame order: the
    /// [`replayed`](Self::replayed) ones, then this one unless it is [`held`](Self::held).
    /// A consumer that stores or counts per frame iterates these instead of the report itself.
    /// An iterator, not a list: the frames after the bootstrap (every frame but one, in a
    /// long run) deliver themselves without an allocation.
    pub fn into_frames(mut self) -> impl Iterator<Item = FrameReport> {
        let earlier = std::mem::take(&mut self.replayed);
        let this = (!self.held).then_some(self);
        earlier.into_iter().chain(this)
    }
}
