//! Writing a scene to disk in the CDnet 2014 layout (the only I/O of the crate).

use crate::Scene;
use image::{ExtendedColorType, ImageFormat};
use std::fs;
use std::io;
use std::path::Path;

fn image_error(e: image::ImageError) -> io::Error {
    io::Error::other(e)
}

/// Writes `scene` under `dir` (created if missing):
/// - `input/in000001.png` .. : the frames, 1-based as in CDnet;
/// - `groundtruth/gt000001.png` .. : the truth masks, 255 on vehicles and 0 elsewhere (CDnet values);
/// - `ROI.bmp`: all white, every pixel scored;
/// - `temporalROI.txt`: `1 N`, every frame scored;
/// - `gt/gt.txt`: the boxes as MOT text ([`Scene::mot_text`]);
/// - `crossings.json`: lines and true crossings ([`Scene::crossings_json`]);
/// - `scene.json`: the [`crate::SceneConfig`].
pub fn write_scene(scene: &Scene, dir: &Path) -> io::Result<()> {
    let input = dir.join("input");
    let groundtruth = dir.join("groundtruth");
    let gt = dir.join("gt");
    for d in [&input, &groundtruth, &gt] {
        fs::create_dir_all(d)?;
    }
    let (w, h) = scene.size();
    let mut frame = scene.render(0);
    let mut mask_bytes = vec![0u8; w as usize * h as usize];
    for i in 0..scene.frames() {
        scene.render_into(i, &mut frame).map_err(io::Error::other)?;
        image::save_buffer_with_format(
            input.join(format!("in{:06}.png", i + 1)),
            frame.as_raw(),
            w,
            h,
            ExtendedColorType::Rgb8,
            ImageFormat::Png,
        )
        .map_err(image_error)?;
        let mask = scene.truth_mask(i);
        for (o, &m) in mask_bytes.iter_mut().zip(mask.as_raw()) {
            *o = if m != 0 { 255 } else { 0 };
        }
        image::save_buffer_with_format(
            groundtruth.join(format!("gt{:06}.png", i + 1)),
            &mask_bytes,
            w,
            h,
            ExtendedColorType::L8,
            ImageFormat::Png,
        )
        .map_err(image_error)?;
    }
    image::save_buffer_with_format(
        dir.join("ROI.bmp"),
        &vec![255u8; w as usize * h as usize],
        w,
        h,
        ExtendedColorType::L8,
        ImageFormat::Bmp,
    )
    .map_err(image_error)?;
    fs::write(
        dir.join("temporalROI.txt"),
        format!("1 {}\n", scene.frames()),
    )?;
    fs::write(gt.join("gt.txt"), scene.mot_text())?;
    fs::write(dir.join("crossings.json"), scene.crossings_json())?;
    let config = serde_json::to_string_pretty(scene.config()).map_err(io::Error::other)?;
    fs::write(dir.join("scene.json"), config)?;
    Ok(())
}
