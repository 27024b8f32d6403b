//! Plain-file exports: CSV, JSON and MOTChallenge text in one output folder.
//!
//! | file | written | content |
//! | --- | --- | --- |
//! | `tracks.csv` | per frame | one row per object observation: `frame,pts,track_id,x,y,w,h,cx,cy,area` |
//! | `tracks_mot.txt` | per frame | MOTChallenge rows `frame+1,id,x,y,w,h,1,-1,-1,-1` (1-based frame, box in pixels as stored) |
//! | `crossings.csv` | per frame | `frame,pts,track_id,line,lane,direction` |
//! | `skipped.csv` | per skipped frame | `frame,reason` |
//! | `tracks.json` | streamed, renamed at finish | array of track summaries (fields of [`TrackSummary`] plus `open_at_end`), by id |
//! | `crossings.json` | streamed, renamed at finish | array of [`Crossing`](roadwatch::records::Crossing)s in stream order |
//! | `counts.csv` | at finish | `interval_start_s,line,lane,direction,count` per [`ExportConfig::interval_s`] interval, non-empty intervals only |
//! | `summary.json` | at finish | an [`ExportSummary`] |
//!
//! The per-frame files are buffered and flushed every [`ExportConfig::flush_frames`] frames and at
//! finish, so a run cut short keeps its rows up to the last flush. The files written at finish
//! are written to a temporary file in the folder (`.NAME.tmp`) and renamed over `NAME`, so a
//! reader never sees half of one.
//!
//! Memory stays bounded however long the run: `crossings.json` and `tracks.json` are streamed
//! into their temporary files as the run goes (a crossing at once, an ended track as soon as no
//! track with a smaller id is still open, so the file stays in id order: ids are given in
//! increasing order and every track ends), and the counts are kept per interval, line, lane and
//! direction, not per crossing. Text fields are quoted as CSV requires (RFC 4180) when they
//! hold a comma, quote or line break.
//!
//! One run per folder: a new `begin` truncates the files, and a sink holds an exclusive lock on
//! the folder's [`LOCK_FILE`] (an OS file lock, released when the sink is dropped or the process
//! ends, even by `SIGKILL`) from [`CsvJsonSink::create`] on. A second sink on the same folder,
//! in this or another process, is refused at once with [`SinkError::InUse`] naming the run that
//! holds it (its pid, input and start time, which the lock file holds as text).

use super::{FrameView, RunEnd, RunInfo, RunStatus, Sink, SinkError, interval_bucket};
use roadwatch::config::{ConfigError, check_range};
use roadwatch::records::TrackSummary;
use serde::{Deserialize, Serialize};
use std::borrow::Cow;
use std::collections::{BTreeMap, BTreeSet};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// Object observations, one CSV row each.
pub const TRACKS_CSV: &str = "tracks.csv";
/// Object observations in MOTChallenge format.
pub const TRACKS_MOT: &str = "tracks_mot.txt";
/// Crossings as CSV.
pub const CROSSINGS_CSV: &str = "crossings.csv";
/// Skipped frames as CSV.
pub const SKIPPED_CSV: &str = "skipped.csv";
/// Track summaries as JSON.
pub const TRACKS_JSON: &str = "tracks.json";
/// Crossings as JSON.
pub const CROSSINGS_JSON: &str = "crossings.json";
/// Counts per interval as CSV.
pub const COUNTS_CSV: &str = "counts.csv";
/// Run summary as JSON.
pub const SUMMARY_JSON: &str = "summary.json";
/// The output folder's lock file (see the [module docs](self)).
pub const LOCK_FILE: &str = ".roadwatch.lock";

/// Default length of a `counts.csv` interval, seconds (roadwatch choice: traffic counts are
/// customarily reported per minute, matching the store's `counts_per_minute` view).
pub const DEFAULT_INTERVAL_S: f64 = 60.0;

/// Default number of frames between flushes of the per-frame files (roadwatch choice: the same
/// bound on loss as the SQLite store's default batch, at negligible syscall cost).
pub const DEFAULT_FLUSH_FRAMES: u32 = 100;

/// Settings of the [`CsvJsonSink`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ExportConfig {
    /// Length of a `counts.csv` interval in seconds of presentation time, `0.001..=86400`.
    pub interval_s: f64,
    /// Frames between flushes of the per-frame files, `1..=1_000_000`.
    pub flush_frames: u32,
}

impl Default for ExportConfig {
    fn default() -> Self {
        ExportConfig {
            interval_s: DEFAULT_INTERVAL_S,
            flush_frames: DEFAULT_FLUSH_FRAMES,
        }
    }
}

impl ExportConfig {
    /// Checks every field's range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_range("export.interval_s", self.interval_s, 0.001, 86_400.0)?;
        check_range("export.flush_frames", self.flush_frames, 1, 1_000_000)?;
        Ok(())
    }
}

/// Crossings of one line, lane and direction over a run, as in `summary.json`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct LineCount {
    /// Counting line name.
    pub line: String,
    /// Lane along the line.
    pub lane: u32,
    /// Direction name.
    pub direction: String,
    /// Number of crossings.
    pub count: u64,
}

/// Content of `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExportSummary {
    /// The input as given by the user.
    pub input: String,
    /// Program version.
    pub version: String,
    /// Wall-clock start, RFC 3339 UTC.
    pub started_at: String,
    /// Wall-clock end, RFC 3339 UTC.
    pub ended_at: String,
    /// How the run ended.
    pub status: RunStatus,
    /// Why the run stopped early, if it did.
    pub error: Option<String>,
    /// Frame width in pixels.
    pub width: u32,
    /// Frame height in pixels.
    pub height: u32,
    /// Nominal frame rate, if known.
    pub fps: Option<f64>,
    /// Frames processed (as given at finish).
    pub frames: u64,
    /// Frames skipped (as given at finish).
    pub skipped_frames: u64,
    /// Object observations written to `tracks.csv`.
    pub objects: u64,
    /// Tracks (ended during the stream or open at its end).
    pub tracks: u64,
    /// Of which confirmed.
    pub confirmed_tracks: u64,
    /// Crossings counted.
    pub crossings: u64,
    /// Length of a `counts.csv` interval, seconds.
    pub interval_s: f64,
    /// Crossings per line, lane and direction: every lane and direction of every configured line
    /// (zero included), then any other seen in the crossings, ordered by line, lane, direction.
    pub counts: Vec<LineCount>,
    /// A live input's gaps (only for stream inputs, see [`crate::source::LiveSource`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub live: Option<LiveSummary>,
}

/// The gaps of a live run, as in `summary.json`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct LiveSummary {
    /// Gaps recorded (an open one at the end included).
    pub gaps: u64,
    /// Successful reconnections (the gaps that closed).
    pub reconnects: u64,
    /// Connection attempts made during the gaps, failed ones included.
    pub attempts: u64,
    /// Total length of the gaps, seconds.
    pub gap_seconds: f64,
}

/// One entry of `tracks.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrackRecord {
    /// The summary.
    #[serde(flatten)]
    pub summary: TrackSummary,
    /// Whether the track was still open when the stream ended.
    pub open_at_end: bool,
}

struct OpenFiles {
    tracks_csv: BufWriter<File>,
    mot: BufWriter<File>,
    crossings_csv: BufWriter<File>,
    skipped_csv: BufWriter<File>,
}

/// Writes CSV/JSON/MOT files into a folder (see the [module docs](self)).
pub struct CsvJsonSink {
    dir: PathBuf,
    /// The folder's lock file, locked for as long as the sink lives.
    lock: File,
    config: ExportConfig,
    files: Option<OpenFiles>,
    run: Option<RunInfo>,
    /// Tracks seen in a frame and not ended yet.
    open_tracks: BTreeSet<u64>,
    /// Ended tracks waiting for the smaller ids to end, by id (a second report replaces the
    /// first, as the SQLite store overwrites the row).
    ended: BTreeMap<u64, TrackRecord>,
    /// The largest id written to `tracks.json` so far (ids are written in ascending order).
    released_max: Option<u64>,
    tracks_json: Option<JsonArray>,
    crossings_json: Option<JsonArray>,
    /// Crossings per `counts.csv` interval, line, lane and direction.
    counts: BTreeMap<(i64, String, u32, String), u64>,
    /// Crossings per line, lane and direction.
    totals: BTreeMap<(String, u32, String), u64>,
    tracks: u64,
    confirmed_tracks: u64,
    crossings: u64,
    objects: u64,
    pending: u32,
    live: Option<LiveSummary>,
}

impl std::fmt::Debug for CsvJsonSink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CsvJsonSink")
            .field("dir", &self.dir)
            .field("config", &self.config)
            .field("open", &self.files.is_some())
            .finish()
    }
}

/// Quotes a CSV field if it holds a comma, quote or line break.
fn csv_field(s: &str) -> Cow<'_, str> {
    if s.contains([',', '"', '\n', '\r']) {
        Cow::Owned(format!("\"{}\"", s.replace('"', "\"\"")))
    } else {
        Cow::Borrowed(s)
    }
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> SinkError + '_ {
    move |source| SinkError::Io {
        path: path.to_path_buf(),
        source,
    }
}

impl CsvJsonSink {
    /// Creates the output folder (and its parents) if needed, with the default [`ExportConfig`].
    /// Files are created at [`Sink::begin`].
    pub fn create(dir: impl AsRef<Path>) -> Result<Self, SinkError> {
        Self::create_with_config(dir, ExportConfig::default())
    }

    /// Like [`CsvJsonSink::create`] with explicit settings.
    pub fn create_with_config(
        dir: impl AsRef<Path>,
        config: ExportConfig,
    ) -> Result<Self, SinkError> {
        let dir = dir.as_ref().to_path_buf();
        config.validate().map_err(|source| SinkError::Config {
            path: dir.clone(),
            source,
        })?;
        std::fs::create_dir_all(&dir).map_err(io_err(&dir))?;
        let lock = lock_folder(&dir)?;
        Ok(CsvJsonSink {
            dir,
            lock,
            config,
            files: None,
            run: None,
            open_tracks: BTreeSet::new(),
            ended: BTreeMap::new(),
            released_max: None,
            tracks_json: None,
            crossings_json: None,
            counts: BTreeMap::new(),
            totals: BTreeMap::new(),
            tracks: 0,
            confirmed_tracks: 0,
            crossings: 0,
            objects: 0,
            pending: 0,
            live: None,
        })
    }

    /// The output folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    fn usage(&self, message: &str) -> SinkError {
        SinkError::Usage {
            path: self.dir.clone(),
            message: message.to_string(),
        }
    }

    fn open_file(&self, name: &str, header: &str) -> Result<BufWriter<File>, SinkError> {
        let path = self.dir.join(name);
        let file = File::create(&path).map_err(io_err(&path))?;
        let mut w = BufWriter::new(file);
        if !header.is_empty() {
            writeln!(w, "{header}").map_err(io_err(&path))?;
        }
        Ok(w)
    }

    fn flush_files(&mut self) -> Result<(), SinkError> {
        let Some(files) = self.files.as_mut() else {
            return Ok(());
        };
        for (w, name) in [
            (&mut files.tracks_csv, TRACKS_CSV),
            (&mut files.mot, TRACKS_MOT),
            (&mut files.crossings_csv, CROSSINGS_CSV),
            (&mut files.skipped_csv, SKIPPED_CSV),
        ] {
            w.flush().map_err(io_err(&self.dir.join(name)))?;
        }
        self.pending = 0;
        Ok(())
    }

    fn end_item(&mut self) -> Result<(), SinkError> {
        self.pending += 1;
        if self.pending >= self.config.flush_frames {
            self.flush_files()?;
        }
        Ok(())
    }

    /// Writes the ended tracks with ids below every open track's to `tracks.json`.
    fn release_tracks(&mut self) -> Result<(), SinkError> {
        let below = self.open_tracks.first().copied().unwrap_or(u64::MAX);
        let Some(out) = self.tracks_json.as_mut() else {
            return Ok(());
        };
        while let Some(entry) = self.ended.first_entry() {
            if *entry.key() >= below {
                break;
            }
            let t = entry.remove();
            out.push(&t)?;
            self.released_max = Some(t.summary.id);
            self.tracks += 1;
            self.confirmed_tracks += u64::from(t.summary.confirmed);
        }
        Ok(())
    }

    /// Rewrites `tracks.json` with `late` replacing the entries of their ids (or added), by id.
    fn replace_tracks(&mut self, late: Vec<TrackRecord>) -> Result<(), SinkError> {
        let path = self.dir.join(TRACKS_JSON);
        let file = File::open(&path).map_err(io_err(&path))?;
        let mut tracks: BTreeMap<u64, TrackRecord> =
            serde_json::from_reader::<_, Vec<TrackRecord>>(std::io::BufReader::new(file))
                .map_err(|source| SinkError::Json {
                    path: path.clone(),
                    source,
                })?
                .into_iter()
                .map(|t| (t.summary.id, t))
                .collect();
        for t in late {
            tracks.insert(t.summary.id, t);
        }
        let tracks: Vec<TrackRecord> = tracks.into_values().collect();
        self.tracks = tracks.len() as u64;
        self.confirmed_tracks = tracks.iter().filter(|t| t.summary.confirmed).count() as u64;
        self.write_json(TRACKS_JSON, &tracks)
    }

    /// Ended and still-open tracks and crossings held in memory (for tests of the memory bound).
    pub fn held(&self) -> usize {
        self.open_tracks.len() + self.ended.len()
    }

    fn write_json<T: Serialize + ?Sized>(&self, name: &str, value: &T) -> Result<(), SinkError> {
        let path = self.dir.join(name);
        write_atomic(&path, |w| {
            serde_json::to_writer_pretty(&mut *w, value).map_err(std::io::Error::other)?;
            writeln!(w)
        })
    }

    fn write_counts(&self) -> Result<(), SinkError> {
        let path = self.dir.join(COUNTS_CSV);
        write_atomic(&path, |w| {
            writeln!(w, "interval_start_s,line,lane,direction,count")?;
            for ((bucket, line, lane, direction), count) in &self.counts {
                writeln!(
                    w,
                    "{},{},{lane},{},{count}",
                    *bucket as f64 * self.config.interval_s,
                    csv_field(line),
                    csv_field(direction)
                )?;
            }
            Ok(())
        })
    }

    fn line_counts(&self, run: &RunInfo) -> Vec<LineCount> {
        let mut totals = self.totals.clone();
        for line in &run.lines {
            for lane in 0..=line.lanes.len() as u32 {
                for direction in &line.directions {
                    totals
                        .entry((line.name.clone(), lane, direction.clone()))
                        .or_default();
                }
            }
        }
        totals
            .into_iter()
            .map(|((line, lane, direction), count)| LineCount {
                line,
                lane,
                direction,
                count,
            })
            .collect()
    }
}

impl Sink for CsvJsonSink {
    /// Creates (truncating) the per-frame files and writes their headers to disk.
    fn begin(&mut self, run: &RunInfo) -> Result<(), SinkError> {
        if self.run.is_some() {
            return Err(self.usage("a run is still open: call finish first"));
        }
        let holder = format!(
            "pid {}, run of {} started at {}\n",
            std::process::id(),
            run.input,
            run.started_at
        );
        describe_holder(&self.lock, &holder).map_err(io_err(&self.dir.join(LOCK_FILE)))?;
        let files = OpenFiles {
            tracks_csv: self.open_file(TRACKS_CSV, "frame,pts,track_id,x,y,w,h,cx,cy,area")?,
            mot: self.open_file(TRACKS_MOT, "")?,
            crossings_csv: self
                .open_file(CROSSINGS_CSV, "frame,pts,track_id,line,lane,direction")?,
            skipped_csv: self.open_file(SKIPPED_CSV, "frame,reason")?,
        };
        self.files = Some(files);
        self.tracks_json = Some(JsonArray::create(&self.dir, TRACKS_JSON)?);
        self.crossings_json = Some(JsonArray::create(&self.dir, CROSSINGS_JSON)?);
        self.run = Some(run.clone());
        self.open_tracks.clear();
        self.ended.clear();
        self.released_max = None;
        self.counts.clear();
        self.totals.clear();
        self.tracks = 0;
        self.confirmed_tracks = 0;
        self.crossings = 0;
        self.objects = 0;
        self.live = crate::source::is_stream_input(&run.input).then(LiveSummary::default);
        // Headers reach the disk at once: a run cut before its first flush still leaves valid,
        // empty CSV files.
        self.flush_files()
    }

    fn frame(&mut self, frame: &FrameView<'_>) -> Result<(), SinkError> {
        let report = frame.report;
        let Some(files) = self.files.as_mut() else {
            return Err(self.usage("no run is open: call begin first"));
        };
        let frame = report.meta.index;
        let pts = report.meta.pts_seconds;
        let tracks_path = || self.dir.join(TRACKS_CSV);
        for o in &report.objects {
            let b = o.bbox;
            writeln!(
                files.tracks_csv,
                "{frame},{pts},{},{},{},{},{},{},{},{}",
                o.track_id, b.x, b.y, b.width, b.height, o.centroid.0, o.centroid.1, o.area_px
            )
            .map_err(|e| io_err(&tracks_path())(e))?;
            writeln!(
                files.mot,
                "{},{},{},{},{},{},1,-1,-1,-1",
                frame + 1,
                o.track_id,
                b.x,
                b.y,
                b.width,
                b.height
            )
            .map_err(|e| io_err(&self.dir.join(TRACKS_MOT))(e))?;
        }
        for c in &report.crossings {
            writeln!(
                files.crossings_csv,
                "{},{},{},{},{},{}",
                c.frame,
                c.pts_seconds,
                c.track_id,
                csv_field(&c.line),
                c.lane,
                csv_field(&c.direction)
            )
            .map_err(|e| io_err(&self.dir.join(CROSSINGS_CSV))(e))?;
        }
        self.objects += report.objects.len() as u64;
        self.open_tracks
            .extend(report.objects.iter().map(|o| o.track_id));
        for c in &report.crossings {
            if let Some(out) = self.crossings_json.as_mut() {
                out.push(c)?;
            }
            self.crossings += 1;
            let bucket = interval_bucket(c.pts_seconds, self.config.interval_s);
            *self
                .counts
                .entry((bucket, c.line.clone(), c.lane, c.direction.clone()))
                .or_default() += 1;
            *self
                .totals
                .entry((c.line.clone(), c.lane, c.direction.clone()))
                .or_default() += 1;
        }
        for t in &report.ended_tracks {
            self.open_tracks.remove(&t.id);
            self.ended.insert(
                t.id,
                TrackRecord {
                    summary: t.clone(),
                    open_at_end: false,
                },
            );
        }
        self.release_tracks()?;
        self.end_item()
    }

    fn skipped_frame(&mut self, index: u64, reason: &str) -> Result<(), SinkError> {
        let Some(files) = self.files.as_mut() else {
            return Err(self.usage("no run is open: call begin first"));
        };
        // Keep the file one row per line: a reason is a single CSV field.
        let reason = reason.replace(['\n', '\r'], " ");
        writeln!(files.skipped_csv, "{index},{}", csv_field(&reason))
            .map_err(io_err(&self.dir.join(SKIPPED_CSV)))?;
        self.end_item()
    }

    fn gap(&mut self, gap: &crate::source::StreamGap) -> Result<(), SinkError> {
        let live = self.live.get_or_insert_with(LiveSummary::default);
        live.gaps += 1;
        live.reconnects += u64::from(gap.end_utc.is_some());
        live.attempts += u64::from(gap.attempts);
        live.gap_seconds += gap.duration_s;
        Ok(())
    }

    /// Flushes the per-frame files and writes `tracks.json`, `crossings.json`, `counts.csv` and
    /// `summary.json`.
    fn finish(&mut self, end: &RunEnd) -> Result<(), SinkError> {
        let Some(run) = self.run.clone() else {
            return Err(self.usage("no run is open: call begin first"));
        };
        self.flush_files()?;
        self.files = None;
        // Ids ascend; a track reported twice keeps its last report, as the SQLite store (which
        // overwrites the row) does.
        // A track reported again after it was written (rare) is replaced by rewriting the file
        // once at the end; every other track is streamed.
        let mut late = Vec::new();
        for t in &end.remaining_tracks {
            let record = TrackRecord {
                summary: t.clone(),
                open_at_end: true,
            };
            if self.released_max.is_some_and(|m| t.id <= m) {
                late.push(record);
            } else {
                self.ended.insert(t.id, record);
            }
        }
        self.open_tracks.clear();
        self.release_tracks()?;
        for out in [self.tracks_json.take(), self.crossings_json.take()]
            .into_iter()
            .flatten()
        {
            out.finish()?;
        }
        if !late.is_empty() {
            self.replace_tracks(late)?;
        }
        self.write_counts()?;
        let summary = ExportSummary {
            input: run.input.clone(),
            version: run.version.clone(),
            started_at: run.started_at.clone(),
            ended_at: end.ended_at.clone(),
            status: end.status,
            error: end.error.clone(),
            width: run.width,
            height: run.height,
            fps: run.fps,
            frames: end.frames,
            skipped_frames: end.skipped_frames,
            objects: self.objects,
            tracks: self.tracks,
            confirmed_tracks: self.confirmed_tracks,
            crossings: self.crossings,
            interval_s: self.config.interval_s,
            counts: self.line_counts(&run),
            live: self.live.take(),
        };
        self.write_json(SUMMARY_JSON, &summary)?;
        self.run = None;
        Ok(())
    }
}

/// Takes the exclusive lock on `dir`'s [`LOCK_FILE`], or says which run holds it.
fn lock_folder(dir: &Path) -> Result<File, SinkError> {
    let path = dir.join(LOCK_FILE);
    let file = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(&path)
        .map_err(io_err(&path))?;
    match fs4::FileExt::try_lock(&file) {
        Ok(()) => {
            describe_holder(&file, &format!("pid {}\n", std::process::id()))
                .map_err(io_err(&path))?;
            Ok(file)
        }
        Err(fs4::TryLockError::WouldBlock) => {
            let holder = std::fs::read_to_string(&path).unwrap_or_default();
            let holder = holder.trim();
            Err(SinkError::InUse {
                path: dir.to_path_buf(),
                holder: if holder.is_empty() {
                    "unknown".into()
                } else {
                    holder.to_string()
                },
            })
        }
        Err(fs4::TryLockError::Error(source)) => Err(SinkError::Io { path, source }),
    }
}

/// Replaces the lock file's text (who holds it).
fn describe_holder(mut file: &File, text: &str) -> std::io::Result<()> {
    use std::io::Seek;
    file.set_len(0)?;
    file.seek(std::io::SeekFrom::Start(0))?;
    file.write_all(text.as_bytes())?;
    file.flush()
}

/// Writes `path` whole: into `.NAME.tmp` beside it, flushed, then renamed over it. On failure
/// the temporary file is removed and `path` is left as it was.
/// A JSON array written one element at a time to `.NAME.tmp` in the folder, byte for byte as
/// `serde_json::to_writer_pretty` writes the whole array, and renamed over `NAME` by
/// [`JsonArray::finish`].
struct JsonArray {
    w: BufWriter<File>,
    tmp: PathBuf,
    path: PathBuf,
    len: u64,
}

impl JsonArray {
    fn create(dir: &Path, name: &str) -> Result<Self, SinkError> {
        let path = dir.join(name);
        let tmp = dir.join(format!(".{name}.tmp"));
        let w = BufWriter::new(File::create(&tmp).map_err(io_err(&tmp))?);
        Ok(JsonArray {
            w,
            tmp,
            path,
            len: 0,
        })
    }

    fn push<T: Serialize>(&mut self, value: &T) -> Result<(), SinkError> {
        // A one-element array, pretty: "[\n" + the element indented one level + "\n]".
        let text = serde_json::to_string_pretty(std::slice::from_ref(value)).map_err(|source| {
            SinkError::Json {
                path: self.tmp.clone(),
                source,
            }
        })?;
        let element = &text[2..text.len() - 2];
        let sep: &[u8] = if self.len == 0 { b"[\n" } else { b",\n" };
        self.w
            .write_all(sep)
            .and_then(|()| self.w.write_all(element.as_bytes()))
            .map_err(io_err(&self.tmp))?;
        self.len += 1;
        Ok(())
    }

    fn finish(mut self) -> Result<(), SinkError> {
        let end: &[u8] = if self.len == 0 { b"[]\n" } else { b"\n]\n" };
        let result = self
            .w
            .write_all(end)
            .and_then(|()| self.w.into_inner().map_err(|e| e.into_error()))
            .and_then(|f| f.sync_data())
            .map_err(io_err(&self.tmp))
            .and_then(|()| std::fs::rename(&self.tmp, &self.path).map_err(io_err(&self.path)));
        if result.is_err() {
            let _ = std::fs::remove_file(&self.tmp);
        }
        result
    }
}

fn write_atomic(
    path: &Path,
    body: impl FnOnce(&mut BufWriter<File>) -> std::io::Result<()>,
) -> Result<(), SinkError> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy())
        .unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.tmp"));
    let result = File::create(&tmp)
        .and_then(|file| {
            let mut w = BufWriter::new(file);
            body(&mut w)?;
            w.into_inner().map_err(|e| e.into_error())?.sync_data()
        })
        .map_err(io_err(&tmp))
        .and_then(|()| std::fs::rename(&tmp, path).map_err(io_err(path)));
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_fields_are_quoted_only_when_needed() {
        assert_eq!(csv_field("north"), "north");
        assert_eq!(csv_field("a,b"), "\"a,b\"");
        assert_eq!(csv_field("say \"hi\""), "\"say \"\"hi\"\"\"");
        assert_eq!(csv_field("two\nlines"), "\"two\nlines\"");
    }

    #[test]
    fn config_validation() {
        assert!(ExportConfig::default().validate().is_ok());
        let bad = ExportConfig {
            interval_s: 0.0,
            ..ExportConfig::default()
        };
        assert!(bad.validate().is_err());
        let bad = ExportConfig {
            interval_s: f64::NAN,
            ..ExportConfig::default()
        };
        assert!(bad.validate().is_err());
        assert!(serde_json::from_str::<ExportConfig>("{\"interval\": 5}").is_err());
    }
}
