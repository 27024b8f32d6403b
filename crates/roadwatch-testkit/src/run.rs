//! A scene through the whole pipeline: what the tests that score a scene's counts and tracks
//! against its truth share.

use crate::Scene;
use roadwatch::count::ReferencePoint;
use roadwatch::eval::mot::MotBox;
use roadwatch::pipeline::{Pipeline, PipelineConfig};
use roadwatch::records::{Crossing, FrameReport};

/// What one run of the pipeline over a scene produced.
#[derive(Debug, Clone, Default)]
pub struct SceneRun {
    /// Every crossing counted, in frame order.
    pub crossings: Vec<Crossing>,
    /// Every detected object as a MOTChallenge box (frame, track id, box).
    pub boxes: Vec<MotBox>,
}

/// Runs `config` with the scene's counting lines over every frame of `scene` and collects the
/// crossings and boxes. The reference point is the centroid: the scene's true crossings are those
/// of the box centres.
pub fn run_scene(scene: &Scene, mut config: PipelineConfig) -> SceneRun {
    config.counting.lines = scene.counting_lines();
    config.counting.reference_point = ReferencePoint::Centroid;
    let mut pipeline = Pipeline::new(config).expect("a valid pipeline config");
    let mut out = SceneRun::default();
    let mut frame = scene.render(0);
    for i in 0..scene.frames() {
        scene
            .render_into(i, &mut frame)
            .expect("a frame of the scene's size");
        let report = pipeline
            .process(scene.frame_meta(i), &frame)
            .expect("a frame of the scene's size");
        out.add(report);
    }
    if let Some(report) = pipeline.replay_held() {
        out.add(report);
    }
    pipeline.finish();
    out
}

impl SceneRun {
    /// Adds the crossings and boxes of every frame `report` delivers (the bootstrap replay's
    /// held frames come with its last one, each under its own frame index).
    fn add(&mut self, report: FrameReport) {
        for r in report.into_frames() {
            let frame = r.meta.index;
            self.boxes
                .extend(r.objects.iter().map(|o| MotBox::from_record(frame, o)));
            self.crossings.extend(r.crossings);
        }
    }
}
