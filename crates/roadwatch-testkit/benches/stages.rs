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
        let mut det = Detector::new(PipelineConfig::default().detection).expect("config");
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

/// Each detection stage alone on a settled background, as `Detector::detect` runs them (default
/// configuration), at 320x240 and 1920x1080.
fn stages(c: &mut Criterion) {
    use roadwatch::difference::difference;
    use roadwatch::filter::FilterScratch;
    use roadwatch::morphology::clean;
    use roadwatch::segment::Segmenter;
    use roadwatch::smooth::smooth;
    use roadwatch::threshold::{HysteresisScratch, apply_hysteresis};
    use roadwatch::{DiffImage, Mask};
    let cfg = PipelineConfig::default().detection;
    let mut g = c.benchmark_group("stages");
    for (w, h) in [SIZES[0], SIZES[2]] {
        let frames = frames(w, h);
        let mut det = Detector::new(cfg.clone()).expect("config");
        for f in &frames {
            det.detect(f).expect("detect");
        }
        let mut bg = det.background().expect("background").clone();
        let f = &frames[frames.len() / 2];
        let (mut diff, mut smoothed) = (DiffImage::new(w, h), DiffImage::new(w, h));
        let (mut raw, mut mask) = (Mask::new(w, h), Mask::new(w, h));
        let mut scratch = FilterScratch::new();
        let mut hyst = HysteresisScratch::new();
        let mut seg = Segmenter::new();
        let t = cfg.threshold.fixed_value;
        let low = cfg.threshold.hysteresis_low;
        difference(f, &bg, &mut diff).expect("size");
        smooth(&diff, &mut smoothed, &cfg.filter, &mut scratch).expect("size");
        apply_hysteresis(&smoothed, t, low, &mut raw, &mut hyst).expect("size");
        clean(&raw, &mut mask, &cfg.cleaning, &mut scratch).expect("size");
        let size = format!("{w}x{h}");
        g.throughput(Throughput::Elements(1));
        g.bench_function(BenchmarkId::new("difference", &size), |b| {
            b.iter(|| difference(f, &bg, &mut diff).expect("size"))
        });
        g.bench_function(BenchmarkId::new("smooth", &size), |b| {
            b.iter(|| smooth(&diff, &mut smoothed, &cfg.filter, &mut scratch).expect("size"))
        });
        g.bench_function(BenchmarkId::new("hysteresis", &size), |b| {
            b.iter(|| apply_hysteresis(&smoothed, t, low, &mut raw, &mut hyst).expect("size"))
        });
        g.bench_function(BenchmarkId::new("clean", &size), |b| {
            b.iter(|| clean(&raw, &mut mask, &cfg.cleaning, &mut scratch).expect("size"))
        });
        g.bench_function(BenchmarkId::new("segment", &size), |b| {
            b.iter(|| {
                seg.segment(&mask, f, &cfg.segmentation)
                    .expect("size")
                    .len()
            })
        });
        g.bench_function(BenchmarkId::new("update", &size), |b| {
            b.iter(|| bg.update(f, &mask, &cfg.background).expect("size"))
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
    targets = detection, stages, pipeline
}
criterion_main!(benches);
