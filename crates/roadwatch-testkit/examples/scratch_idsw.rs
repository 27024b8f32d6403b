use roadwatch::FrameMeta;
use roadwatch::count::ReferencePoint;
use roadwatch::pipeline::{Pipeline, PipelineConfig};
use roadwatch_testkit::{Scene, SceneConfig, SceneMode};
use std::collections::HashMap;
fn main() {
    let seed: u64 = std::env::args().nth(1).unwrap().parse().unwrap();
    let w: f32 = std::env::args().nth(2).map(|s| s.parse().unwrap()).unwrap_or(0.0);
    let scene = Scene::new(SceneConfig { seed, mode: SceneMode::Separated, ..SceneConfig::default() }).unwrap();
    let mut config = PipelineConfig::default();
    config.counting.lines = scene.counting_lines();
    config.counting.reference_point = ReferencePoint::Centroid;
    let _ = w;
    let mut p = Pipeline::new(config).unwrap();
    let mut lastmap: HashMap<u64, u64> = HashMap::new();
    let mut sw = 0;
    for i in 0..scene.config().frames {
        let f = scene.render(i);
        let prevs: Vec<(u64, (f32,f32), u64, u32)> = p.tracker_level().iter().map(|t| (t.id, t.predicted_centroid(i as u64), t.last_frame, t.observations)).collect();
        let r = p.process(FrameMeta { index: i as u64, pts_seconds: i as f64 / 30.0 }, &f).unwrap();
        if (160..180).contains(&i) { for o in &r.objects { if o.bbox.x > 110 && o.bbox.x < 150 { let m = r.matches.iter().find(|m| m.object_index == o.index); println!("  f{i} obj {} track {} bbox {:?} area {} m {:?}", o.index, o.track_id, o.bbox, o.area_px, m.map(|m| (m.dissimilarity, m.previous_frame))); } } }
        if i == 165 { dump(&scene, i, p.mask().unwrap()); }
        for g in scene.boxes_in(i) {
            let best = r.objects.iter().map(|o| (o, o.bbox.iou(&g.bbox))).filter(|x| x.1 >= 0.5).max_by(|a, b| a.1.partial_cmp(&b.1).unwrap());
            if let Some((o, iou)) = best {
                if let Some(&prev) = lastmap.get(&g.id) {
                    if prev != o.track_id {
                        sw += 1;
                        let m = r.matches.iter().find(|m| m.object_index == o.index);
                        if m.is_none() { for t in &prevs { let d = ((t.1.0 - o.centroid.0).powi(2) + (t.1.1 - o.centroid.1).powi(2)).sqrt(); if d < 60.0 { println!("   cand track {} pred {:?} last {} obs {} dist {d:.1}", t.0, t.1, t.2, t.3); } } }
                        println!("frame {i}: gt {} {:?} pred {prev} -> {} iou {iou:.2} area {} match {:?}", g.id, g.bbox, o.track_id, o.area_px, m.map(|m| (m.dissimilarity, m.previous_frame, m.displacement)));
                    }
                }
                lastmap.insert(g.id, o.track_id);
            }
        }
    }
    println!("switches {sw}");
}
#[allow(dead_code)]
fn dump(scene: &Scene, i: u32, mask: &roadwatch::Mask) {
    let f = scene.render(i);
    let (w, h) = f.size();
    let mut img = image::RgbImage::new(w * 2, h);
    for y in 0..h { for x in 0..w { img.put_pixel(x, y, image::Rgb(f.pixel(x, y))); let m = mask.get(x, y) * 255; img.put_pixel(w + x, y, image::Rgb([m, m, m])); } }
    img.save(format!("/tmp/dump{i}.png")).unwrap();
}
