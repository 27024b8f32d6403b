//! Scene configuration: size, length, lanes, traffic, sensor noise and illumination drift.

use roadwatch::config::{ConfigError, check_range};
use serde::{Deserialize, Serialize};

/// Default seed of every random choice (vehicles, spawn times, texture, noise). Roadwatch choice: any
/// fixed value; tests vary it.
pub const DEFAULT_SEED: u64 = 1;
/// Default frame width in pixels. Source: the CDnet 2014 highway sequence (320x240).
pub const DEFAULT_WIDTH_PX: u32 = 320;
/// Default frame height in pixels. Source: the CDnet 2014 highway sequence (320x240).
pub const DEFAULT_HEIGHT_PX: u32 = 240;
/// Default number of frames. Roadwatch choice: 12 s at 30 fps, long enough for 20+ vehicles to pass.
pub const DEFAULT_FRAMES: u32 = 360;
/// Default number of lanes. Roadwatch choice: two towards the camera (down the image) and two away (up).
pub const DEFAULT_LANES: u32 = 4;
/// Default number of vehicles to plan. Roadwatch choice: enough that at least 20 fully pass in
/// [`DEFAULT_FRAMES`] frames after the planner drops the ones that do not fit.
pub const DEFAULT_VEHICLES: u32 = 24;
/// Default standard deviation of the per-pixel, per-channel Gaussian sensor noise, in grey levels
/// (0..255). Roadwatch choice: a clean but not noiseless small camera.
pub const DEFAULT_NOISE_SIGMA: f32 = 2.5;
/// Default relative amplitude of the slow global gain change over the whole sequence (0.08 = the
/// gain moves smoothly by 8 % from the first to the last frame). Roadwatch choice: clouds passing.
pub const DEFAULT_ILLUMINATION_DRIFT: f32 = 0.08;
/// Default frame rate in frames per second. Source: the CDnet 2014 highway sequence (30 fps).
pub const DEFAULT_FPS: f32 = 30.0;

/// Fewest lanes: at least one per direction plus a second lane for overtaking. Roadwatch choice.
pub const MIN_LANES: u32 = 3;
/// Fewest frames accepted. Roadwatch choice: shorter scenes are allowed for quick tests, but the
/// "20 vehicles pass" promise needs about [`DEFAULT_FRAMES`].
pub const MIN_FRAMES: u32 = 30;
/// Most frames accepted (about an hour at 30 fps; the plan is kept in memory). Roadwatch choice.
pub const MAX_FRAMES: u32 = 108_000;
/// Smallest accepted frame width in pixels. Roadwatch choice: room for three lanes.
pub const MIN_WIDTH_PX: u32 = 160;
/// Smallest accepted frame height in pixels. Roadwatch choice.
pub const MIN_HEIGHT_PX: u32 = 120;
/// Largest accepted frame side in pixels. Roadwatch choice: rendering cost stays reasonable.
pub const MAX_SIDE_PX: u32 = 4096;
/// Most vehicles accepted. Roadwatch choice.
pub const MAX_VEHICLES: u32 = 10_000;

/// How vehicles may interact.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SceneMode {
    /// Vehicles never touch in the image: any two silhouettes stay at least
    /// [`crate::MIN_GAP_PX`] apart in every frame, across lanes too.
    #[default]
    Separated,
    /// Like `Separated`, plus planned overtakes: a faster vehicle pulls out from behind a slower
    /// one in the same lane, passes it in the neighbouring lane of the same direction and cuts
    /// back in; the two silhouettes touch or overlap (occlusion) while it does.
    Overtaking,
}

/// A stress condition of the generalisation suite (issue 9, point 7): each one adds a single
/// difficulty to the plain scene, so that a failure points at one stage of the pipeline.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Condition {
    /// The plain scene: the road is empty in the first frame.
    #[default]
    Plain,
    /// Vehicles are already on the road in the first frame (the traffic starts
    /// [`FIRST_FRAME_LEAD_IN`] frames before it).
    FirstFrame,
    /// Each lane towards the camera holds a queue of [`QUEUE_VEHICLES`] vehicles that stop just
    /// before the counting line for [`QUEUE_STOP_SECONDS`] and then leave.
    Queue,
    /// Platoons of [`PLATOON_VEHICLES`] vehicles at the same speed with 0 to
    /// [`PLATOON_MAX_GAP_PX`] px between them (they may touch).
    Platoon,
    /// A stronger perspective ([`DISTANCE_SCALE_TOP`]) and the counting line far up the image
    /// ([`DISTANCE_LINE_FRACTION`]), where vehicles are about 15 px long.
    Distance,
    /// Each vehicle casts a hard shadow on its right side, [`SHADOW_WIDTH_FRACTION`] of its width
    /// wide, darkening the road to [`SHADOW_GAIN`].
    CastShadow,
    /// The whole image shifts by up to [`JITTER_PX`] px in x and y, independently per frame.
    Jitter,
    /// Tree-like textured regions on both verges oscillate sideways by [`SWAY_AMPLITUDE_PX`].
    Sway,
    /// Every frame goes through a JPEG encoder at quality [`JPEG_QUALITY`].
    Jpeg,
    /// The camera slides: the image moves steadily by [`DRIFT_X_PX`] and [`DRIFT_Y_PX`] over the
    /// clip, and shakes by up to [`DRIFT_JITTER_PX`] around that, independently per frame.
    Drift,
    /// The camera is knocked: at frame [`KNOCK_FRAME`] the image jumps by [`KNOCK_PX`] and stays
    /// there, shaking by up to [`DRIFT_JITTER_PX`] throughout.
    Knock,
}

impl Condition {
    /// Every condition, plain first.
    pub const ALL: [Condition; 11] = [
        Condition::Plain,
        Condition::FirstFrame,
        Condition::Queue,
        Condition::Platoon,
        Condition::Distance,
        Condition::CastShadow,
        Condition::Jitter,
        Condition::Sway,
        Condition::Jpeg,
        Condition::Drift,
        Condition::Knock,
    ];

    /// Whether this is [`Condition::Plain`].
    pub fn is_plain(&self) -> bool {
        *self == Condition::Plain
    }

    /// Whether vehicles of this condition may touch in the image (only platoons do).
    pub fn vehicles_touch(self) -> bool {
        self == Condition::Platoon
    }

    /// Frames the condition needs at the default size and frame rate: the queue needs its stop
    /// plus the time to arrive and leave.
    pub fn frames(self) -> u32 {
        match self {
            Condition::Queue => DEFAULT_FRAMES + (QUEUE_STOP_SECONDS * DEFAULT_FPS) as u32,
            _ => DEFAULT_FRAMES,
        }
    }
}

/// Frames of traffic planned before the first frame of [`Condition::FirstFrame`]. Roadwatch
/// choice: about one crossing of the frame, so the first frame holds vehicles everywhere.
pub const FIRST_FRAME_LEAD_IN: u32 = 90;
/// Vehicles in each queue of [`Condition::Queue`]. Roadwatch choice.
pub const QUEUE_VEHICLES: u32 = 3;
/// How long each vehicle of a queue stands still. Source: issue 9 (a queue that stops for 10 s).
pub const QUEUE_STOP_SECONDS: f32 = 10.0;
/// Vehicles in each platoon of [`Condition::Platoon`]. Roadwatch choice.
pub const PLATOON_VEHICLES: u32 = 3;
/// Platoons per scene of [`Condition::Platoon`]. Roadwatch choice.
pub const PLATOONS: u32 = 3;
/// Largest gap between two vehicles of a platoon, pixels. Source: issue 9 (0-3 px gaps).
pub const PLATOON_MAX_GAP_PX: i32 = 3;
/// Scale of the top row in [`Condition::Distance`] (the plain scenes use
/// [`crate::SCALE_TOP`]). Roadwatch choice: a car is 8 to 11 px long at the top.
pub const DISTANCE_SCALE_TOP: f64 = 0.3;
/// Height of the counting line as a fraction of the frame height in [`Condition::Distance`].
/// Roadwatch choice: the scale there is about 0.55, a car 14 to 21 px long, 9 to 10 px wide.
pub const DISTANCE_LINE_FRACTION: f32 = 0.35;
/// Width of a cast shadow as a fraction of the vehicle's width. Roadwatch choice.
pub const SHADOW_WIDTH_FRACTION: f64 = 0.6;
/// Gain of the road under a cast shadow. Roadwatch choice: a clear shadow in sunshine.
pub const SHADOW_GAIN: f32 = 0.55;
/// Largest shift of the image in each axis in [`Condition::Jitter`], pixels. Source: issue 9.
pub const JITTER_PX: i32 = 2;
/// How far the image slides in x over the clip in [`Condition::Drift`], pixels. Source: the
/// brief's real pole-mounted camera, whose 640x360 view slides ~100 px in 24 s (0.14 px a frame);
/// here 40 px over the 360 frames of a scene (0.11 px a frame) at 320x240.
pub const DRIFT_X_PX: i32 = 40;
/// How far the image slides in y over the clip in [`Condition::Drift`], pixels. Roadwatch
/// choice: a slide is seldom along one axis only.
pub const DRIFT_Y_PX: i32 = 16;
/// Largest shake around the slide in each axis in [`Condition::Drift`], pixels. Roadwatch
/// choice: a camera that drifts on its mast also shakes.
pub const DRIFT_JITTER_PX: i32 = 1;
/// The jump of [`Condition::Knock`] in x and y, pixels (the seed picks the signs). Roadwatch
/// choice: three times the registration's search radius, a camera knocked by a lorry's draught
/// or a bird.
pub const KNOCK_PX: (i32, i32) = (12, 8);
/// The frame at which the camera of [`Condition::Knock`] jumps. Roadwatch choice: half-way
/// through the clip, with vehicles on the road.
pub const KNOCK_FRAME: u32 = 180;
/// Amplitude of the sideways oscillation of the swaying texture, pixels. Roadwatch choice.
pub const SWAY_AMPLITUDE_PX: f32 = 3.0;
/// Period of the oscillation of the swaying texture, frames. Roadwatch choice: about 1.3 s.
pub const SWAY_PERIOD_FRAMES: f32 = 40.0;
/// JPEG quality of [`Condition::Jpeg`]. Source: issue 9 (quality about 30 to 50).
pub const JPEG_QUALITY: u8 = 40;

/// Everything that defines a synthetic scene; the same config always gives the same scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SceneConfig {
    /// Seed of every random choice.
    pub seed: u64,
    /// Frame width in pixels.
    pub width: u32,
    /// Frame height in pixels.
    pub height: u32,
    /// Number of frames.
    pub frames: u32,
    /// Number of lanes; the left `ceil(lanes / 2)` carry traffic towards the camera (down the
    /// image), the others away from it (up the image).
    pub lanes: u32,
    /// Number of vehicles to plan; the planner drops those it cannot fit.
    pub vehicles: u32,
    /// Whether vehicles may touch (overtakes).
    pub mode: SceneMode,
    /// Standard deviation of the Gaussian sensor noise, grey levels.
    pub noise_sigma: f32,
    /// Relative amplitude of the smooth global gain change over the sequence.
    pub illumination_drift: f32,
    /// Frame rate, frames per second (vehicle speeds are in pixels per second).
    pub fps: f32,
    /// The stress condition ([`Condition::Plain`] by default; not written when plain, so that
    /// the plain scenes' `scene.json` stays as it was).
    #[serde(skip_serializing_if = "Condition::is_plain")]
    pub condition: Condition,
}

impl Default for SceneConfig {
    fn default() -> Self {
        Self {
            seed: DEFAULT_SEED,
            width: DEFAULT_WIDTH_PX,
            height: DEFAULT_HEIGHT_PX,
            frames: DEFAULT_FRAMES,
            lanes: DEFAULT_LANES,
            vehicles: DEFAULT_VEHICLES,
            mode: SceneMode::Separated,
            noise_sigma: DEFAULT_NOISE_SIGMA,
            illumination_drift: DEFAULT_ILLUMINATION_DRIFT,
            fps: DEFAULT_FPS,
            condition: Condition::Plain,
        }
    }
}

impl SceneConfig {
    /// The default scene with another seed.
    pub fn with_seed(seed: u64) -> Self {
        Self {
            seed,
            ..Self::default()
        }
    }

    /// The default scene of a stress condition with a seed (and the frames it needs).
    pub fn with_condition(condition: Condition, seed: u64) -> Self {
        Self {
            seed,
            condition,
            frames: condition.frames(),
            ..Self::default()
        }
    }

    /// Checks every field, and that the lanes fit across the frame.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_range("width", self.width, MIN_WIDTH_PX, MAX_SIDE_PX)?;
        check_range("height", self.height, MIN_HEIGHT_PX, MAX_SIDE_PX)?;
        check_range("frames", self.frames, MIN_FRAMES, MAX_FRAMES)?;
        check_range("vehicles", self.vehicles, 1, MAX_VEHICLES)?;
        check_range("noise_sigma", self.noise_sigma, 0.0, 50.0)?;
        check_range("illumination_drift", self.illumination_drift, 0.0, 0.5)?;
        check_range("fps", self.fps, 1.0, 240.0)?;
        let max_lanes = crate::geometry::max_lanes(self.width, self.height);
        if self.lanes < MIN_LANES || self.lanes > max_lanes {
            return Err(ConfigError::invalid(
                "lanes",
                format!(
                    "{} is outside {MIN_LANES}..={max_lanes} (lanes that fit a {}x{} frame)",
                    self.lanes, self.width, self.height
                ),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_valid_and_round_trips() {
        let c = SceneConfig::default();
        assert_eq!(c.validate(), Ok(()));
        let s = serde_json::to_string(&c).unwrap();
        assert!(s.contains("\"mode\":\"separated\""));
        let back: SceneConfig = serde_json::from_str(&s).unwrap();
        assert_eq!(back, c);
        let partial: SceneConfig =
            serde_json::from_str(r#"{"seed": 7, "mode": "overtaking"}"#).unwrap();
        assert_eq!(partial.seed, 7);
        assert_eq!(partial.mode, SceneMode::Overtaking);
        assert_eq!(partial.width, DEFAULT_WIDTH_PX);
        assert!(serde_json::from_str::<SceneConfig>(r#"{"sead": 7}"#).is_err());
    }

    #[test]
    fn validate_rejects_bad_values() {
        let bad = |f: fn(&mut SceneConfig)| {
            let mut c = SceneConfig::default();
            f(&mut c);
            c.validate().is_err()
        };
        assert!(bad(|c| c.lanes = 2));
        assert!(bad(|c| c.lanes = 9));
        assert!(bad(|c| c.frames = 10));
        assert!(bad(|c| c.vehicles = 0));
        assert!(bad(|c| c.width = 100));
        assert!(bad(|c| c.noise_sigma = f32::NAN));
        assert!(bad(|c| c.illumination_drift = -0.1));
        assert!(bad(|c| c.fps = 0.0));
        assert!(!bad(|c| c.lanes = 6));
        assert!(!bad(|c| c.lanes = 3));
    }
}
