//! Live inputs that survive: [`LiveSource`] wraps the ffmpeg source of a stream (`rtsp://`,
//! `http://`, `/dev/video0`, any URL) and reconnects when it drops.
//!
//! A stream has dropped when ffmpeg ends (end of stream, connection reset, the server gone), a read
//! fails, or no frame came for [`LiveConfig::stall_timeout_s`] (ffmpeg is then killed). The source
//! then tries again after 1 s, 2 s, 4 s ... up to [`LiveConfig::backoff_max_s`] between attempts
//! (exponential backoff from [`LiveConfig::backoff_initial_s`]; with [`LiveConfig::jitter`] each
//! wait is drawn in `[w/2, w]`), for ever unless [`LiveConfig::max_gap_s`] is set, after which the
//! source fails with the last reason. Each (re)connection is a new ffmpeg without `ffprobe`
//! ([`FfmpegSource::open_stream`]): a server that serves one client at a time is not taken by a
//! probe.
//!
//! The consumer sees one continuous stream: frame indexes go on counting across gaps (no frame is
//! reported skipped for a gap, since how many the camera produced meanwhile is unknown), so the
//! pipeline, its tracks and its counters are not reset (a track not seen again within the
//! tracker's coast limit ends as usual).
//!
//! **Time rule.** A live frame's pts is the time since the source opened, and always increases.
//! With the stream's own timestamps ([`LiveTimestamps::Stream`]: RTSP, RTMP, devices), a
//! connection's frames are the connection's start plus the stream's times; the first connection
//! starts at 0 (a run without gaps has the stream's times, as a file), and a connection after a
//! gap starts at the wall-clock time elapsed since the source opened (monotonic clock), never
//! before the previous frame plus one frame period. Timed by arrival
//! ([`LiveTimestamps::Arrival`], the default for `http(s)://`: MJPEG streams carry no times, and
//! ffmpeg would count them at 25 fps whatever the camera's rate), a frame's pts is when it was
//! read from ffmpeg, at least 1 ms after the previous one. Either way a gap in the data is a gap
//! in time, and interval counts stay on the wall clock over a month.
//!
//! Each gap becomes a [`StreamGap`] (wall-clock start and end, the index of the first frame after
//! it, the reason, the attempts), collected by the [`LiveMonitor`] the run reads
//! ([`LiveSource::monitor`]); a [`LiveNotify`] callback hears of each loss, failed attempt and
//! resumption as it happens (for messages).

use std::sync::mpsc::{Receiver, RecvTimeoutError, sync_channel};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant, SystemTime};

use roadwatch::FrameMeta;
use roadwatch::config::{ConfigError, check_range};
use serde::{Deserialize, Serialize};

use super::ffmpeg::FfmpegKiller;
use super::{DecodeError, FfmpegPrograms, FfmpegSource, FrameSource, SourceFrame, SourceInfo};

/// Default [`LiveConfig::stall_timeout_s`] (roadwatch choice: a camera at 1 fps still delivers
/// within it, and a frozen stream is noticed within seconds).
pub const DEFAULT_STALL_TIMEOUT_S: f64 = 10.0;
/// Default [`LiveConfig::backoff_initial_s`].
pub const DEFAULT_BACKOFF_INITIAL_S: f64 = 1.0;
/// Default [`LiveConfig::backoff_max_s`] (roadwatch choice: a camera back from a reboot is used
/// within half a minute, and a dead one is not hammered).
pub const DEFAULT_BACKOFF_MAX_S: f64 = 30.0;

/// The `[live]` section of a config file: how a stream input reconnects.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LiveConfig {
    /// Seconds without a frame after which a connected stream counts as dropped (also the wait
    /// for a new connection to describe its video), `0.1..=3600`.
    pub stall_timeout_s: f64,
    /// Wait before the first reconnection attempt, seconds, `0.01..=3600`.
    pub backoff_initial_s: f64,
    /// Longest wait between attempts, seconds (at least `backoff_initial_s`, at most 86400).
    pub backoff_max_s: f64,
    /// Draw each wait uniformly in `[w/2, w]` (off by default: the same failures give the same
    /// attempts).
    pub jitter: bool,
    /// Give up (the run ends with an input error) when a gap lasts longer than this, seconds;
    /// unset: never.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_gap_s: Option<f64>,
    /// Where frame times come from within a connection (see [`LiveTimestamps`]).
    pub timestamps: LiveTimestamps,
    /// How `rtsp://` inputs carry their packets (see [`RtspTransport`]).
    pub rtsp_transport: RtspTransport,
}

/// How an RTSP stream's packets travel from the camera (ffmpeg's `-rtsp_transport`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RtspTransport {
    /// Interleaved in the RTSP TCP connection (roadwatch's default: no packet is lost to a full
    /// socket buffer on a loaded host, where a lost packet would smear a frame into false
    /// foreground; a camera that drops the connection is a gap like any other).
    #[default]
    Tcp,
    /// RTP over UDP (lower latency on a clean network; a lost packet damages its frame).
    Udp,
    /// ffmpeg's own order: UDP first, then TCP.
    Auto,
}

impl RtspTransport {
    /// The ffmpeg input options for `input` (none unless it is an `rtsp://` or `rtsps://` URL).
    pub fn input_options(self, input: &str) -> &'static [&'static str] {
        let scheme = input.split_once("://").map(|(s, _)| s.to_ascii_lowercase());
        if !matches!(scheme.as_deref(), Some("rtsp" | "rtsps")) {
            return &[];
        }
        match self {
            RtspTransport::Tcp => &["-rtsp_transport", "tcp"],
            RtspTransport::Udp => &["-rtsp_transport", "udp"],
            RtspTransport::Auto => &[],
        }
    }
}

/// Where a live frame's time comes from within one connection.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LiveTimestamps {
    /// `arrival` for `http://` and `https://` inputs (MJPEG cameras, whose streams carry no
    /// times), `stream` for the others (RTSP, RTMP, UDP, devices: the camera's own clock).
    #[default]
    Auto,
    /// The stream's own timestamps.
    Stream,
    /// When each frame was read from ffmpeg (monotonic clock, on the connection's reader thread).
    Arrival,
}

impl LiveTimestamps {
    /// Whether frames of `input` are timed by their arrival.
    pub fn arrival(self, input: &str) -> bool {
        match self {
            LiveTimestamps::Auto => {
                let scheme = input.split_once("://").map(|(s, _)| s.to_ascii_lowercase());
                matches!(scheme.as_deref(), Some("http" | "https"))
            }
            LiveTimestamps::Stream => false,
            LiveTimestamps::Arrival => true,
        }
    }
}

impl Default for LiveConfig {
    fn default() -> Self {
        Self {
            stall_timeout_s: DEFAULT_STALL_TIMEOUT_S,
            backoff_initial_s: DEFAULT_BACKOFF_INITIAL_S,
            backoff_max_s: DEFAULT_BACKOFF_MAX_S,
            jitter: false,
            max_gap_s: None,
            timestamps: LiveTimestamps::Auto,
            rtsp_transport: RtspTransport::Tcp,
        }
    }
}

impl LiveConfig {
    /// Checks every field's range; errors name the keys as `live.*`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_range("live.stall_timeout_s", self.stall_timeout_s, 0.1, 3600.0)?;
        check_range(
            "live.backoff_initial_s",
            self.backoff_initial_s,
            0.01,
            3600.0,
        )?;
        check_range(
            "live.backoff_max_s",
            self.backoff_max_s,
            self.backoff_initial_s,
            86_400.0,
        )?;
        if let Some(m) = self.max_gap_s {
            check_range("live.max_gap_s", m, 0.0, 1e9)?;
        }
        Ok(())
    }

    /// The wait before attempt `n` (1-based) without jitter.
    pub fn backoff(&self, attempt: u32) -> Duration {
        let exp = self.backoff_initial_s * 2f64.powi(attempt.saturating_sub(1).min(60) as i32);
        Duration::from_secs_f64(exp.min(self.backoff_max_s))
    }

    fn stall(&self) -> Duration {
        Duration::from_secs_f64(self.stall_timeout_s)
    }
}

/// A stretch of a live run without frames, from the loss of the stream to its first frame after
/// a reconnection.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StreamGap {
    /// When the loss was noticed, RFC 3339 UTC (milliseconds).
    pub start_utc: String,
    /// When the first frame after it arrived; `None` while the gap is still open (the run stopped
    /// or gave up during it).
    pub end_utc: Option<String>,
    /// Index of the first frame after the gap (= frames received before it).
    pub start_frame: u64,
    /// Frames the camera produced during the gap, when known (never for a reconnected stream,
    /// whose new timestamps do not follow the old ones).
    pub frames_missing: Option<u64>,
    /// Why the stream was lost (ffmpeg's message, the stall).
    pub reason: String,
    /// Connection attempts made during the gap (the last one succeeded if the gap is closed).
    pub attempts: u32,
    /// Length of the gap in seconds (monotonic clock; up to now for an open gap).
    pub duration_s: f64,
}

/// What a [`LiveSource`] tells as it happens (for messages).
#[derive(Debug)]
pub enum LiveEvent<'a> {
    /// The stream was lost after `frame` frames.
    Lost {
        /// Frames received so far (the index of the next frame).
        frame: u64,
        /// Why.
        reason: &'a str,
    },
    /// A reconnection attempt failed; the next one comes after `retry_in`.
    AttemptFailed {
        /// 1-based attempt number within the gap.
        attempt: u32,
        /// What went wrong.
        why: &'a str,
        /// Wait before the next attempt.
        retry_in: Duration,
    },
    /// Frames arrive again.
    Resumed(&'a StreamGap),
}

/// Callback for [`LiveEvent`]s, called on the decoding thread.
pub type LiveNotify = Box<dyn Fn(&LiveEvent<'_>) + Send>;

#[derive(Debug, Default)]
struct GapLog {
    closed: Vec<StreamGap>,
    open: Option<(StreamGap, Instant)>,
}

/// The gaps of a [`LiveSource`], shared with the run that reads them.
#[derive(Debug, Clone, Default)]
pub struct LiveMonitor(Arc<Mutex<GapLog>>);

impl LiveMonitor {
    /// The gaps closed since the last call, oldest first.
    pub fn take_closed(&self) -> Vec<StreamGap> {
        self.0
            .lock()
            .map(|mut g| std::mem::take(&mut g.closed))
            .unwrap_or_default()
    }

    /// The gap in progress, if any (its `end_utc` is `None`, its duration up to now).
    pub fn open_gap(&self) -> Option<StreamGap> {
        let log = self.0.lock().ok()?;
        let (gap, since) = log.open.as_ref()?;
        let mut gap = gap.clone();
        gap.duration_s = since.elapsed().as_secs_f64();
        Some(gap)
    }

    fn with<T>(&self, f: impl FnOnce(&mut GapLog) -> T) -> Option<T> {
        self.0.lock().ok().map(|mut g| f(&mut g))
    }
}

type Item = (Result<Option<SourceFrame>, DecodeError>, Instant);

/// One connection: ffmpeg read on its own thread so that a stalled read can be given up.
struct Connection {
    rx: Receiver<Item>,
    killer: FfmpegKiller,
    /// The pts offset of this connection (set at its first frame).
    offset: Option<f64>,
}

impl Connection {
    fn start(source: FfmpegSource) -> Result<Self, DecodeError> {
        let killer = source.killer();
        let path = source.info().path.clone();
        let (tx, rx) = sync_channel::<Item>(2);
        let mut source = source;
        std::thread::Builder::new()
            .name("roadwatch-live".into())
            .spawn(move || {
                loop {
                    let item = source.next_frame();
                    let last = !matches!(item, Ok(Some(_)));
                    if tx.send((item, Instant::now())).is_err() || last {
                        break;
                    }
                }
            })
            .map_err(|e| DecodeError::io(&path, e))?;
        Ok(Self {
            rx,
            killer,
            offset: None,
        })
    }
}

impl Drop for Connection {
    fn drop(&mut self) {
        // The reader then gets the end of ffmpeg's output, or fails its next send, and ends.
        self.killer.kill();
    }
}

/// A stream input that reconnects when it drops (the rules are in the module documentation of `source/live.rs`).
pub struct LiveSource {
    info: SourceInfo,
    programs: FfmpegPrograms,
    config: LiveConfig,
    conn: Option<Connection>,
    index: u64,
    opened: Instant,
    last_pts: Option<f64>,
    period: f64,
    monitor: LiveMonitor,
    notify: Option<LiveNotify>,
    /// Seed of the jitter's generator (only used with `jitter = true`).
    rng: u64,
    /// Frames are timed by their arrival ([`LiveTimestamps::arrival`]).
    arrival: bool,
    done: bool,
}

impl std::fmt::Debug for LiveSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveSource")
            .field("info", &self.info)
            .field("index", &self.index)
            .finish()
    }
}

impl LiveSource {
    /// Connects to `input` once (an error if that fails: a wrong URL is reported at once, and a
    /// service manager restarts the run); later losses are reconnected.
    ///
    /// # Errors
    /// [`DecodeError::Unsupported`] for an invalid `config`; whatever
    /// [`FfmpegSource::open_stream`] returns.
    pub fn open(
        input: &str,
        programs: &FfmpegPrograms,
        config: &LiveConfig,
    ) -> Result<Self, DecodeError> {
        config
            .validate()
            .map_err(|e| DecodeError::unsupported(input, e.to_string()))?;
        let first = FfmpegSource::open_stream(
            input,
            programs,
            config.rtsp_transport.input_options(input),
            config.stall(),
        )?;
        let mut info = first.info().clone();
        info.path = input.into();
        let period = 1.0 / info.fps.unwrap_or(super::DEFAULT_IMAGE_FPS);
        let rng = SystemTime::now()
            .duration_since(SystemTime::UNIX_EPOCH)
            .map_or(1, |d| d.as_nanos() as u64 | 1);
        Ok(Self {
            info,
            programs: programs.clone(),
            config: config.clone(),
            conn: Some(Connection::start(first)?),
            index: 0,
            opened: Instant::now(),
            last_pts: None,
            period,
            monitor: LiveMonitor::default(),
            notify: None,
            rng,
            arrival: config.timestamps.arrival(input),
            done: false,
        })
    }

    /// Calls `notify` for each loss, failed attempt and resumption.
    pub fn with_notify(mut self, notify: LiveNotify) -> Self {
        self.notify = Some(notify);
        self
    }

    /// The gaps, for the run to record.
    pub fn monitor(&self) -> LiveMonitor {
        self.monitor.clone()
    }

    fn tell(&self, event: &LiveEvent<'_>) {
        if let Some(n) = &self.notify {
            n(event);
        }
    }

    /// Records the loss of the stream and drops the connection.
    fn lose(&mut self, reason: String) {
        self.conn = None;
        let gap = StreamGap {
            start_utc: utc_now(),
            end_utc: None,
            start_frame: self.index,
            frames_missing: None,
            reason,
            attempts: 0,
            duration_s: 0.0,
        };
        self.tell(&LiveEvent::Lost {
            frame: self.index,
            reason: &gap.reason,
        });
        self.monitor.with(|g| g.open = Some((gap, Instant::now())));
    }

    /// The wait before attempt `n`, with jitter if configured.
    fn wait_before(&mut self, attempt: u32) -> Duration {
        let w = self.config.backoff(attempt);
        if !self.config.jitter {
            return w;
        }
        // xorshift64: enough to spread many cameras' attempts apart.
        self.rng ^= self.rng << 13;
        self.rng ^= self.rng >> 7;
        self.rng ^= self.rng << 17;
        let u = (self.rng >> 11) as f64 / (1u64 << 53) as f64;
        w.mul_f64(0.5 + 0.5 * u)
    }

    /// Tries until a connection is open (or `max_gap_s` passes: the source fails).
    fn reconnect(&mut self) -> Result<(), DecodeError> {
        let since = self
            .monitor
            .with(|g| g.open.as_ref().map(|(_, t)| *t))
            .flatten()
            .unwrap_or_else(Instant::now);
        let mut attempt = 0u32;
        let mut wait = self.wait_before(1);
        loop {
            std::thread::sleep(wait);
            attempt += 1;
            self.monitor.with(|g| {
                if let Some((gap, _)) = g.open.as_mut() {
                    gap.attempts = attempt;
                }
            });
            let why = match FfmpegSource::open_stream(
                &self.info.path,
                &self.programs,
                self.config.rtsp_transport.input_options(&self.info.path),
                self.config.stall(),
            ) {
                Ok(s)
                    if (s.info().width, s.info().height) != (self.info.width, self.info.height) =>
                {
                    return Err(DecodeError::SizeChanged {
                        path: self.info.path.clone(),
                        index: self.index,
                        from: (self.info.width, self.info.height),
                        to: (s.info().width, s.info().height),
                    });
                }
                Ok(s) => {
                    self.conn = Some(Connection::start(s)?);
                    return Ok(());
                }
                Err(e) => e.to_string(),
            };
            wait = self.wait_before(attempt + 1);
            if let Some(max) = self.config.max_gap_s
                && (since.elapsed() + wait).as_secs_f64() > max
            {
                return Err(DecodeError::Ffmpeg {
                    path: self.info.path.clone(),
                    program: "ffmpeg".into(),
                    why: format!(
                        "stream lost for {:.0} s, more than live.max_gap_s = {max}: {why}",
                        since.elapsed().as_secs_f64()
                    ),
                });
            }
            self.tell(&LiveEvent::AttemptFailed {
                attempt,
                why: &why,
                retry_in: wait,
            });
        }
    }

    /// Renumbers and retimes a frame of the current connection, read from ffmpeg at `arrived`
    /// (module docs: time rule).
    fn stamp(&mut self, mut frame: SourceFrame, arrived: Instant) -> SourceFrame {
        let elapsed = arrived.saturating_duration_since(self.opened).as_secs_f64();
        if self.arrival {
            // The arrival time itself; never earlier than the previous frame's (+1 ms).
            let pts = self.last_pts.map_or(elapsed, |l| elapsed.max(l + 1e-3));
            frame.meta = FrameMeta {
                index: self.index,
                pts_seconds: pts,
            };
            self.index += 1;
            self.last_pts = Some(pts);
            return frame;
        }
        let last = self.last_pts;
        let period = self.period;
        let conn = self.conn.as_mut();
        let offset = conn.map_or(0.0, |c| {
            *c.offset.get_or_insert_with(|| match last {
                None => 0.0,
                Some(l) => elapsed.max(l + period),
            })
        });
        let mut pts = offset + frame.meta.pts_seconds;
        if let Some(l) = last
            && pts <= l
        {
            pts = l + period;
        }
        frame.meta = FrameMeta {
            index: self.index,
            pts_seconds: pts,
        };
        self.index += 1;
        self.last_pts = Some(pts);
        frame
    }

    /// Closes the open gap at the first frame after it.
    fn resume(&mut self) {
        let closed = self.monitor.with(|g| {
            g.open.take().map(|(mut gap, since)| {
                gap.end_utc = Some(utc_now());
                gap.duration_s = since.elapsed().as_secs_f64();
                g.closed.push(gap.clone());
                gap
            })
        });
        if let Some(Some(gap)) = closed {
            self.tell(&LiveEvent::Resumed(&gap));
        }
    }
}

impl FrameSource for LiveSource {
    fn info(&self) -> &SourceInfo {
        &self.info
    }

    /// The next frame, reconnecting as often as needed; `Err` only when the source gives up
    /// (`max_gap_s`, a new frame size) and `Ok(None)` never.
    fn next_frame(&mut self) -> Result<Option<SourceFrame>, DecodeError> {
        if self.done {
            return Ok(None);
        }
        loop {
            if self.conn.is_none() {
                if let Err(e) = self.reconnect() {
                    self.done = true;
                    return Err(e);
                }
            }
            let Some(conn) = self.conn.as_ref() else {
                continue;
            };
            let reason = match conn.rx.recv_timeout(self.config.stall()) {
                Ok((Ok(Some(frame)), arrived)) => {
                    let frame = self.stamp(frame, arrived);
                    self.resume();
                    return Ok(Some(frame));
                }
                Ok((Ok(None), _)) => "the stream ended".to_string(),
                Ok((Err(e), _)) => e.to_string(),
                Err(RecvTimeoutError::Timeout) => format!(
                    "no frame for {} s (live.stall_timeout_s)",
                    self.config.stall_timeout_s
                ),
                Err(RecvTimeoutError::Disconnected) => "the reader ended".to_string(),
            };
            self.lose(reason);
        }
    }
}

/// The wall-clock time now, RFC 3339 UTC with milliseconds.
fn utc_now() -> String {
    humantime::format_rfc3339_millis(SystemTime::now()).to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn backoff_doubles_up_to_the_maximum() {
        let c = LiveConfig::default();
        let waits: Vec<f64> = (1..=7).map(|n| c.backoff(n).as_secs_f64()).collect();
        assert_eq!(waits, vec![1.0, 2.0, 4.0, 8.0, 16.0, 30.0, 30.0]);
        assert_eq!(c.backoff(u32::MAX).as_secs_f64(), 30.0);
    }

    #[test]
    fn http_streams_are_timed_by_arrival_by_default() {
        let auto = LiveTimestamps::Auto;
        assert!(auto.arrival("http://cam/video.mjpg") && auto.arrival("HTTPS://cam/x"));
        assert!(!auto.arrival("rtsp://cam/1") && !auto.arrival("/dev/video0"));
        assert!(LiveTimestamps::Arrival.arrival("rtsp://cam/1"));
        assert!(!LiveTimestamps::Stream.arrival("http://cam/x"));
    }

    #[test]
    fn rtsp_inputs_get_their_transport_and_other_inputs_nothing() {
        let tcp = RtspTransport::default();
        assert_eq!(
            tcp.input_options("rtsp://cam/1"),
            ["-rtsp_transport", "tcp"]
        );
        assert_eq!(
            RtspTransport::Udp.input_options("RTSPS://cam/1"),
            ["-rtsp_transport", "udp"]
        );
        assert!(RtspTransport::Auto.input_options("rtsp://cam/1").is_empty());
        assert!(tcp.input_options("http://cam/video.mjpg").is_empty());
        assert!(tcp.input_options("/dev/video0").is_empty());
        let parsed: LiveConfig = serde_json::from_str(r#"{"rtsp_transport": "udp"}"#).unwrap();
        assert_eq!(parsed.rtsp_transport, RtspTransport::Udp);
        assert!(serde_json::from_str::<LiveConfig>(r#"{"rtsp_transport": "quic"}"#).is_err());
    }

    #[test]
    fn config_ranges_are_checked_with_their_keys() {
        assert!(LiveConfig::default().validate().is_ok());
        let bad = LiveConfig {
            backoff_max_s: 0.5,
            ..LiveConfig::default()
        };
        let err = bad.validate().unwrap_err().to_string();
        assert!(err.contains("live.backoff_max_s"), "{err}");
        let bad = LiveConfig {
            stall_timeout_s: 0.0,
            ..LiveConfig::default()
        };
        assert!(
            bad.validate()
                .unwrap_err()
                .to_string()
                .contains("stall_timeout_s")
        );
    }

    #[test]
    fn the_monitor_hands_out_closed_gaps_once_and_the_open_one_with_its_age() {
        let m = LiveMonitor::default();
        let gap = |f| StreamGap {
            start_utc: "t".into(),
            end_utc: None,
            start_frame: f,
            frames_missing: None,
            reason: "r".into(),
            attempts: 1,
            duration_s: 0.0,
        };
        m.with(|g| {
            g.closed.push(gap(3));
            g.open = Some((gap(9), Instant::now() - Duration::from_secs(2)));
        });
        assert_eq!(m.take_closed().len(), 1);
        assert!(m.take_closed().is_empty());
        let open = m.open_gap().unwrap();
        assert_eq!(open.start_frame, 9);
        assert!(open.duration_s >= 2.0, "{}", open.duration_s);
    }
}
