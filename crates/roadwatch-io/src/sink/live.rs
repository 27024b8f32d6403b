//! The live state of a run, for the live page and API (`roadwatch run --http`): [`LiveSink`]
//! publishes every frame's counts, index and time, and (throttled, feature `render`) a JPEG of
//! the annotated frame into a shared [`LiveState`], which the HTTP server
//! (`crate::serve`, feature `http`) reads.
//!
//! The pipeline never waits for a viewer: publishing takes two short locks, and a viewer always
//! gets the newest frame (frames a slow viewer did not fetch are dropped).
//!
//! Unlike the other sinks, this one looks at the wall clock: the frame rate, the lag behind the
//! stream and the JPEG throttle are about what a person watching sees now.

use super::{FrameNeeds, FrameView, RunEnd, RunInfo, RunStatus, Sink, SinkError};
use roadwatch::count::CountingLine;
use roadwatch::records::{Crossing, FrameReport, TrackSummary};
use serde::Serialize;
use std::collections::{BTreeMap, HashSet, VecDeque};
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant, SystemTime};

/// Crossings kept in memory for the interval counts of the live API (roadwatch choice: a day of
/// a busy road; older ones are dropped, the running totals keep counting them).
pub const MAX_LIVE_CROSSINGS: usize = 100_000;

/// Vehicles kept for `/api/v1/vehicles` (roadwatch choice: the most recent ones).
pub const MAX_LIVE_VEHICLES: usize = 1_000;

/// Default of the JPEG throttle: at most this many annotated frames per second are encoded.
pub const DEFAULT_LIVE_FPS: f64 = 5.0;

/// Quality of the live JPEG frames (roadwatch choice: small frames, boxes still legible).
pub const LIVE_JPEG_QUALITY: u8 = 75;

/// Wall-clock window over which the processing rate is measured.
const FPS_WINDOW: Duration = Duration::from_secs(2);

/// Where the run is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LiveStatus {
    /// No run has begun yet.
    Waiting,
    /// Frames are coming.
    Running,
    /// The run ended having processed its whole input.
    Complete,
    /// The run ended early (error, interruption).
    Incomplete,
}

impl LiveStatus {
    /// Lower-case name, as in the API.
    pub fn as_str(&self) -> &'static str {
        match self {
            LiveStatus::Waiting => "waiting",
            LiveStatus::Running => "running",
            LiveStatus::Complete => "complete",
            LiveStatus::Incomplete => "incomplete",
        }
    }
}

/// One vehicle of the live API: a track that crossed a counting line, once it ended.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VehicleRow {
    /// Track id.
    pub track_id: u64,
    /// First presentation time of the track, seconds.
    pub first_pts: f64,
    /// Last presentation time of the track, seconds.
    pub last_pts: f64,
    /// Size class by image area (`small`, `medium`, `large`).
    pub size_class: Option<String>,
    /// Length class from the calibrated length, when measured.
    pub class: Option<String>,
    /// Length in metres, when measured.
    pub length_m: Option<f64>,
    /// Mean speed in km/h, when measured.
    pub mean_speed_kmh: Option<f64>,
}

impl VehicleRow {
    /// A row from a finished track (no metric measures: those are stored at the end of the run).
    pub fn of_track(t: &TrackSummary) -> Self {
        VehicleRow {
            track_id: t.id,
            first_pts: t.first_pts,
            last_pts: t.last_pts,
            size_class: Some(t.size_class.as_str().to_string()),
            class: None,
            length_m: None,
            mean_speed_kmh: None,
        }
    }
}

/// A snapshot of the run's progress, for `/api/v1/health` and `/metrics`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LiveHealth {
    /// Where the run is.
    pub status: LiveStatus,
    /// The input as given.
    pub input: Option<String>,
    /// Frames processed.
    pub frames: u64,
    /// Frames skipped (undecodable).
    pub skipped_frames: u64,
    /// Processing rate over the last two seconds, frames per wall-clock second.
    pub fps: f64,
    /// How far the processing is behind the stream's own clock: wall-clock time since the first
    /// frame minus the presentation time it covered, at least 0 (0 for a file read faster than
    /// real time).
    pub lag_seconds: f64,
    /// Index of the last processed frame.
    pub last_frame_index: Option<u64>,
    /// Presentation time of the last processed frame, seconds.
    pub last_pts: Option<f64>,
    /// When the last frame was processed, seconds since the Unix epoch.
    pub last_frame_unix_s: Option<f64>,
    /// Seconds since the last frame was processed.
    pub last_frame_age_seconds: Option<f64>,
    /// Times the live source reconnected.
    pub reconnects: u64,
    /// Viewers of the MJPEG stream now.
    pub viewers: usize,
}

/// The newest annotated frame, JPEG-encoded.
#[derive(Debug, Clone)]
pub struct LiveFrame {
    /// Increases by one with every frame published.
    pub seq: u64,
    /// The JPEG file's bytes.
    pub jpeg: Arc<Vec<u8>>,
}

#[derive(Debug)]
struct Inner {
    status: LiveStatus,
    input: Option<String>,
    lines: Vec<CountingLine>,
    frames: u64,
    skipped: u64,
    first_pts: Option<f64>,
    last_pts: Option<f64>,
    last_index: Option<u64>,
    first_frame_at: Option<Instant>,
    last_frame_at: Option<Instant>,
    last_frame_wall: Option<SystemTime>,
    recent: VecDeque<Instant>,
    totals: BTreeMap<(String, u32, String), u64>,
    crossings: VecDeque<Crossing>,
    crossed: HashSet<u64>,
    vehicles: VecDeque<VehicleRow>,
}

/// What the live page and API read: the run's counts, progress and newest frame, shared between
/// the pipeline's thread (through [`LiveSink`]) and the server's.
#[derive(Debug)]
pub struct LiveState {
    inner: Mutex<Inner>,
    frame: Mutex<Option<LiveFrame>>,
    reconnects: AtomicU64,
    viewers: AtomicUsize,
    max_fps: f64,
}

impl LiveState {
    /// An empty state; annotated frames are encoded at most `max_fps` times a second (a value
    /// that is not a positive finite number means [`DEFAULT_LIVE_FPS`]).
    pub fn new(max_fps: f64) -> Self {
        LiveState {
            inner: Mutex::new(Inner {
                status: LiveStatus::Waiting,
                input: None,
                lines: Vec::new(),
                frames: 0,
                skipped: 0,
                first_pts: None,
                last_pts: None,
                last_index: None,
                first_frame_at: None,
                last_frame_at: None,
                last_frame_wall: None,
                recent: VecDeque::new(),
                totals: BTreeMap::new(),
                crossings: VecDeque::new(),
                crossed: HashSet::new(),
                vehicles: VecDeque::new(),
            }),
            frame: Mutex::new(None),
            reconnects: AtomicU64::new(0),
            viewers: AtomicUsize::new(0),
            max_fps: if max_fps.is_finite() && max_fps > 0.0 {
                max_fps
            } else {
                DEFAULT_LIVE_FPS
            },
        }
    }

    /// The JPEG throttle, frames per second.
    pub fn max_fps(&self) -> f64 {
        self.max_fps
    }

    /// Counts one reconnection of the live source (called by the stream source).
    pub fn record_reconnect(&self) {
        self.reconnects.fetch_add(1, Ordering::Relaxed);
    }

    /// Times the live source reconnected.
    pub fn reconnects(&self) -> u64 {
        self.reconnects.load(Ordering::Relaxed)
    }

    /// A viewer of the MJPEG stream came (`true`) or left (`false`); frames are encoded only
    /// while someone watches.
    pub fn viewer(&self, came: bool) {
        if came {
            self.viewers.fetch_add(1, Ordering::Relaxed);
        } else {
            // Never below zero, whatever the order of calls.
            let _ = self
                .viewers
                .fetch_update(Ordering::Relaxed, Ordering::Relaxed, |v| v.checked_sub(1));
        }
    }

    /// Viewers of the MJPEG stream now.
    pub fn viewers(&self) -> usize {
        self.viewers.load(Ordering::Relaxed)
    }

    /// The newest annotated frame, if any was encoded.
    pub fn frame(&self) -> Option<LiveFrame> {
        lock(&self.frame).clone()
    }

    /// Publishes a JPEG as the newest frame.
    pub fn set_frame(&self, jpeg: Vec<u8>) {
        let mut f = lock(&self.frame);
        let seq = f.as_ref().map_or(1, |f| f.seq + 1);
        *f = Some(LiveFrame {
            seq,
            jpeg: Arc::new(jpeg),
        });
    }

    /// Starts a run: counts, crossings and vehicles start afresh.
    pub fn begin(&self, run: &RunInfo) {
        let mut s = lock(&self.inner);
        let fresh = LiveState::new(self.max_fps).inner.into_inner();
        *s = fresh.unwrap_or_else(|e| e.into_inner());
        s.status = LiveStatus::Running;
        s.input = Some(run.input.clone());
        s.lines = run.lines.clone();
    }

    /// Adds one processed frame.
    pub fn publish(&self, report: &FrameReport) {
        let now = Instant::now();
        let mut s = lock(&self.inner);
        s.status = LiveStatus::Running;
        s.frames += 1;
        s.last_index = Some(report.meta.index);
        let p0 = *s.first_pts.get_or_insert(report.meta.pts_seconds);
        s.last_pts = Some(report.meta.pts_seconds);
        let t0 = *s.first_frame_at.get_or_insert(now);
        // The lag is measured from the frame that came with the least delay: frames reported
        // late together (the bootstrap's held frames, all with its last one) would otherwise
        // hide the lag by the time they were held.
        let ahead = report.meta.pts_seconds - p0 - now.duration_since(t0).as_secs_f64();
        if ahead > 0.0 {
            s.first_frame_at = t0.checked_sub(Duration::from_secs_f64(ahead)).or(Some(t0));
        }
        s.last_frame_at = Some(now);
        s.last_frame_wall = Some(SystemTime::now());
        s.recent.push_back(now);
        while s
            .recent
            .front()
            .is_some_and(|t| now.duration_since(*t) > FPS_WINDOW)
        {
            s.recent.pop_front();
        }
        for c in &report.crossings {
            *s.totals
                .entry((c.line.clone(), c.lane, c.direction.clone()))
                .or_insert(0) += 1;
            s.crossed.insert(c.track_id);
            s.crossings.push_back(c.clone());
            if s.crossings.len() > MAX_LIVE_CROSSINGS {
                s.crossings.pop_front();
            }
        }
        for t in &report.ended_tracks {
            s.add_vehicle(t);
        }
    }

    /// Records a skipped frame.
    pub fn skipped(&self) {
        lock(&self.inner).skipped += 1;
    }

    /// Ends the run.
    pub fn finish(&self, end: &RunEnd) {
        let mut s = lock(&self.inner);
        for t in &end.remaining_tracks {
            s.add_vehicle(t);
        }
        s.status = match end.status {
            RunStatus::Complete => LiveStatus::Complete,
            RunStatus::Incomplete => LiveStatus::Incomplete,
        };
    }

    /// The run's counting lines.
    pub fn lines(&self) -> Vec<CountingLine> {
        lock(&self.inner).lines.clone()
    }

    /// Running totals per `(line, lane, direction)`, ordered by line, lane, direction.
    pub fn totals(&self) -> Vec<((String, u32, String), u64)> {
        lock(&self.inner)
            .totals
            .iter()
            .map(|(k, v)| (k.clone(), *v))
            .collect()
    }

    /// The crossings kept (the last [`MAX_LIVE_CROSSINGS`]), in stream order.
    pub fn crossings(&self) -> Vec<Crossing> {
        lock(&self.inner).crossings.iter().cloned().collect()
    }

    /// The vehicles kept (the last [`MAX_LIVE_VEHICLES`]), in the order their tracks ended.
    pub fn vehicles(&self) -> Vec<VehicleRow> {
        lock(&self.inner).vehicles.iter().cloned().collect()
    }

    /// The run's progress now.
    pub fn health(&self) -> LiveHealth {
        let now = Instant::now();
        let s = lock(&self.inner);
        let fps = match (s.recent.front(), s.recent.back()) {
            (Some(a), Some(b)) if s.recent.len() > 1 && b > a => {
                (s.recent.len() - 1) as f64 / b.duration_since(*a).as_secs_f64()
            }
            _ => 0.0,
        };
        let lag_seconds = match (s.first_frame_at, s.first_pts, s.last_pts) {
            (Some(t0), Some(p0), Some(p1)) if s.status == LiveStatus::Running => {
                (now.duration_since(t0).as_secs_f64() - (p1 - p0)).max(0.0)
            }
            _ => 0.0,
        };
        LiveHealth {
            status: s.status,
            input: s.input.clone(),
            frames: s.frames,
            skipped_frames: s.skipped,
            fps,
            lag_seconds,
            last_frame_index: s.last_index,
            last_pts: s.last_pts,
            last_frame_unix_s: s.last_frame_wall.and_then(|t| {
                t.duration_since(SystemTime::UNIX_EPOCH)
                    .ok()
                    .map(|d| d.as_secs_f64())
            }),
            last_frame_age_seconds: s.last_frame_at.map(|t| now.duration_since(t).as_secs_f64()),
            reconnects: self.reconnects(),
            viewers: self.viewers(),
        }
    }
}

impl Inner {
    fn add_vehicle(&mut self, t: &TrackSummary) {
        if self.crossed.remove(&t.id) {
            self.vehicles.push_back(VehicleRow::of_track(t));
            if self.vehicles.len() > MAX_LIVE_VEHICLES {
                self.vehicles.pop_front();
            }
        }
    }
}

/// A poisoned lock still holds usable counts (a panic elsewhere must not stop the page).
fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// The sink that feeds a [`LiveState`]: counts and progress for every frame, and (feature
/// `render`, while someone watches) at most [`LiveState::max_fps`] annotated JPEG frames a
/// second.
pub struct LiveSink {
    state: Arc<LiveState>,
    #[cfg(feature = "render")]
    frames: Option<LiveFrames>,
}

impl std::fmt::Debug for LiveSink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveSink").finish_non_exhaustive()
    }
}

impl LiveSink {
    /// A sink publishing into `state`.
    pub fn new(state: Arc<LiveState>) -> Self {
        LiveSink {
            state,
            #[cfg(feature = "render")]
            frames: None,
        }
    }
}

impl Sink for LiveSink {
    fn needs(&self) -> FrameNeeds {
        if cfg!(feature = "render") {
            FrameNeeds {
                image: true,
                mask: true,
                background: true,
            }
        } else {
            FrameNeeds::NONE
        }
    }

    fn begin(&mut self, run: &RunInfo) -> Result<(), SinkError> {
        self.state.begin(run);
        #[cfg(feature = "render")]
        {
            self.frames = Some(LiveFrames::new(run.lines.clone()));
        }
        Ok(())
    }

    fn frame(&mut self, frame: &FrameView<'_>) -> Result<(), SinkError> {
        #[cfg(feature = "render")]
        if let Some(frames) = self.frames.as_mut() {
            frames.frame(&self.state, frame)?;
        }
        self.state.publish(frame.report);
        Ok(())
    }

    fn skipped_frame(&mut self, _index: u64, _reason: &str) -> Result<(), SinkError> {
        self.state.skipped();
        Ok(())
    }

    fn finish(&mut self, end: &RunEnd) -> Result<(), SinkError> {
        self.state.finish(end);
        Ok(())
    }
}

/// The annotated frames of the live view: every frame is composed (the annotator's trails and
/// running counts need each one), and encoded only when due and watched.
#[cfg(feature = "render")]
struct LiveFrames {
    annotator: crate::render::Annotator,
    composed: roadwatch::RgbFrame,
    last_encoded: Option<Instant>,
}

#[cfg(feature = "render")]
impl LiveFrames {
    fn new(lines: Vec<CountingLine>) -> Self {
        LiveFrames {
            annotator: crate::render::Annotator::new(lines, super::annotated::TRAIL_LEN),
            composed: roadwatch::RgbFrame::new(1, 1),
            last_encoded: None,
        }
    }

    fn frame(&mut self, state: &LiveState, frame: &FrameView<'_>) -> Result<(), SinkError> {
        let (Some(image), Some(mask)) = (frame.image, frame.mask_at_input_size()) else {
            return Ok(());
        };
        let background = match frame.background {
            Some(bg) => upscaled(bg, frame.scale, image),
            None => image.clone(),
        };
        self.annotator.set_camera_shift(frame.camera_shift);
        self.annotator.annotate_into(
            image,
            &background,
            &mask,
            frame.report,
            &mut self.composed,
        )?;
        let now = Instant::now();
        let due = self
            .last_encoded
            .is_none_or(|t| now.duration_since(t).as_secs_f64() >= 1.0 / state.max_fps());
        if due && state.viewers() > 0 {
            self.last_encoded = Some(now);
            state.set_frame(encode_jpeg(&self.composed)?);
        }
        Ok(())
    }
}

/// A processed-size background at the input size (nearest neighbour); the input frame where the
/// sizes do not fit.
#[cfg(feature = "render")]
fn upscaled(
    bg: &roadwatch::RgbFrame,
    scale: u32,
    image: &roadwatch::RgbFrame,
) -> roadwatch::RgbFrame {
    if scale <= 1 {
        return bg.clone();
    }
    let mut up = roadwatch::RgbFrame::new(image.width(), image.height());
    match roadwatch::resample::upscale_rgb_nearest(bg, scale, &mut up) {
        Ok(()) => up,
        Err(_) => image.clone(),
    }
}

/// The frame as a JPEG file of [`LIVE_JPEG_QUALITY`].
#[cfg(feature = "render")]
pub fn encode_jpeg(frame: &roadwatch::RgbFrame) -> Result<Vec<u8>, SinkError> {
    let mut out = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, LIVE_JPEG_QUALITY)
        .encode(
            frame.as_raw(),
            frame.width(),
            frame.height(),
            image::ExtendedColorType::Rgb8,
        )
        .map_err(|source| SinkError::Image {
            path: std::path::PathBuf::from("live view (JPEG)"),
            source,
        })?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use roadwatch::FrameMeta;

    fn crossing(track_id: u64, line: &str, lane: u32, direction: &str, pts: f64) -> Crossing {
        Crossing {
            track_id,
            line: line.into(),
            lane,
            direction: direction.into(),
            frame: (pts * 10.0) as u64,
            pts_seconds: pts,
        }
    }

    fn report(index: u64, crossings: Vec<Crossing>) -> FrameReport {
        FrameReport {
            meta: FrameMeta {
                index,
                pts_seconds: index as f64 / 10.0,
            },
            crossings,
            ..FrameReport::default()
        }
    }

    #[test]
    fn totals_and_progress_follow_the_reports() {
        let s = LiveState::new(5.0);
        s.publish(&report(0, vec![crossing(1, "A", 0, "north", 0.0)]));
        s.publish(&report(
            1,
            vec![
                crossing(2, "A", 0, "north", 0.1),
                crossing(3, "A", 1, "south", 0.1),
            ],
        ));
        s.skipped();
        s.record_reconnect();
        assert_eq!(
            s.totals(),
            vec![
                (("A".into(), 0, "north".into()), 2),
                (("A".into(), 1, "south".into()), 1)
            ]
        );
        let h = s.health();
        assert_eq!(
            (h.frames, h.skipped_frames, h.last_frame_index, h.reconnects),
            (2, 1, Some(1), 1)
        );
        assert_eq!(s.crossings().len(), 3);
    }

    #[test]
    fn only_tracks_that_crossed_become_vehicles() {
        let s = LiveState::new(5.0);
        let track = |id| TrackSummary {
            id,
            first_frame: 0,
            last_frame: 3,
            first_pts: 0.0,
            last_pts: 0.3,
            observations: 4,
            path_length_px: 10.0,
            mean_area_px: 100.0,
            size_class: roadwatch::records::SizeClass::Medium,
            confirmed: true,
        };
        s.publish(&report(0, vec![crossing(7, "A", 0, "north", 0.0)]));
        let mut r = report(1, vec![]);
        r.ended_tracks = vec![track(7), track(8)];
        s.publish(&r);
        let v = s.vehicles();
        assert_eq!(v.len(), 1);
        assert_eq!(
            (v[0].track_id, v[0].size_class.as_deref()),
            (7, Some("medium"))
        );
    }

    #[test]
    fn frames_reported_together_after_a_hold_do_not_hide_the_lag() {
        // The bootstrap replay reports its 45 held frames (4.5 s of stream time here) at once:
        // the lag is then measured from the last of them, not from the first.
        let s = LiveState::new(5.0);
        for i in 0..45 {
            s.publish(&report(i, vec![]));
        }
        std::thread::sleep(Duration::from_millis(300));
        s.publish(&report(45, vec![]));
        // 0.3 s of wall time at least, 0.1 s of stream time.
        let lag = s.health().lag_seconds;
        assert!(lag >= 0.19, "lag {lag}");
    }

    #[test]
    fn frames_keep_only_the_newest_and_viewers_never_go_negative() {
        let s = LiveState::new(0.0);
        assert_eq!(s.max_fps(), DEFAULT_LIVE_FPS);
        assert!(s.frame().is_none());
        s.set_frame(vec![1]);
        s.set_frame(vec![2]);
        let f = s.frame().unwrap();
        assert_eq!((f.seq, f.jpeg.as_slice()), (2, &[2u8][..]));
        s.viewer(false);
        s.viewer(true);
        assert_eq!(s.viewers(), 1);
    }
}
