//! Criterion benches: each detection stage and the whole pipeline at 320x240, 1280x720 and 1920x1080
//! on synthetic traffic frames already in memory.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use roadwatch::FrameMeta;
use roadwatch::detect::Detector;
use roadwatch::pipeline::{Pipeline, PipelineConfig};
use roadwatch_testkit::{Scene, SceneConfig};

const SIZES: [(u32, u32); 3] = [(320, 240), (1280, 720), (1920, 1080)];

fn frames(width: u32, height: u32) -> Vec<roadwatch::RgbFrame> {
    let scene = Scene::new(SceneConfig {
        width,
        height,
        seed: 3,
        ..SceneConfig::default()
    })
    .expect("scene");
    (100..130).map(|i| scene.render(i)).collect()
}

fn detection(c: &mut Criterion) {
    let mut g = c.benchmark_group("detection");
    for (w, h) in SIZES {
        let frames = frames(w, h);
        let mut det = Detector::new(PipelineConfig::default().detection()).expect("config");
        det.detect(&frames[0]).expect("first frame");
        g.throughput(Throughput::Elements(1));
        let mut i = 0;
        g.bench_function(BenchmarkId::from_parameter(format!("{w}x{h}")), |b| {
            b.iter(|| {
                i = (i + 1) % frames.len();
                det.detect(&frames[i]).expect("detect").objects.len()
            })
        });
    }
    g.finish();
}

fn pipeline(c: &mut Criterion) {
    let mut g = c.benchmark_group("pipeline");
    for (w, h) in SIZES {
        let frames = frames(w, h);
        let mut p = Pipeline::new(PipelineConfig::default()).expect("config");
        let mut index = 0u64;
        g.throughput(Throughput::Elements(1));
        g.bench_function(BenchmarkId::from_parameter(format!("{w}x{h}")), |b| {
            b.iter(|| {
                let f = &frames[index as usize % frames.len()];
                index += 1;
                p.process(
                    FrameMeta {
                        index,
                        pts_seconds: index as f64 / 30.0,
                    },
                    f,
                )
                .expect("process")
                .objects
                .len()
            })
        });
    }
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).measurement_time(std::time::Duration::from_secs(3));
    targets = detection, pipeline
}
criterion_main!(benches);
