//! `roadwatch calibrate CONFIG INPUT`: the config's calibration drawn over the input's first frame
//! (ground grid and points), written as a PNG, with the reprojection error per point.

use crate::args::CalibrateArgs;
use crate::config_file;
use crate::exit::{Exit, WithExit};
use anyhow::{Result, bail};
use roadwatch::calibration::GroundCalibration;
use roadwatch_io::source::{SourceOptions, open_source_with};

pub fn command(args: &CalibrateArgs) -> Result<Exit> {
    let config = config_file::load(Some(&args.config))?;
    let points = &config.calibration.points;
    if points.is_empty() {
        return Err(anyhow::anyhow!(
            "config file {}: `calibration.points` is empty (calibrate draws a point calibration)",
            args.config.display()
        ))
        .exit(Exit::Usage);
    }
    let cal = GroundCalibration::fit(points)
        .map_err(|e| anyhow::anyhow!("config file {}: {e}", args.config.display()))
        .exit(Exit::Usage)?;
    let mut source = open_source_with(&args.input, &SourceOptions::default())
        .map_err(anyhow::Error::new)
        .exit(Exit::Input)?;
    let Some(frame) = source
        .next_frame()
        .map_err(anyhow::Error::new)
        .exit(Exit::Input)?
    else {
        bail!("{}: no frame", args.input);
    };
    draw(args, &frame.image, &cal, points)?;
    outln!(
        "{} points, condition number {:.1}; reprojection error mean {:.2} px, max {:.2} px",
        points.len(),
        cal.condition,
        cal.mean_error_px,
        cal.max_error_px
    );
    for (i, p) in points.iter().enumerate() {
        let back = cal.image(p.ground).unwrap_or([f64::NAN, f64::NAN]);
        let e = ((back[0] - p.image[0]).powi(2) + (back[1] - p.image[1]).powi(2)).sqrt();
        outln!(
            "  point {i}: image [{:.1}, {:.1}] ground [{:.2}, {:.2}] m -> [{:.1}, {:.1}], error {:.2} px",
            p.image[0],
            p.image[1],
            p.ground[0],
            p.ground[1],
            back[0],
            back[1],
            e
        );
    }
    outln!("wrote {}", args.out.display());
    Ok(Exit::Success)
}

#[cfg(feature = "render")]
fn draw(
    args: &CalibrateArgs,
    frame: &roadwatch::RgbFrame,
    cal: &GroundCalibration,
    points: &[roadwatch::calibration::CalibrationPoint],
) -> Result<()> {
    roadwatch_io::render::calibration::write_calibration_png(
        &args.out, frame, cal, points, args.grid,
    )
    .map_err(anyhow::Error::new)
    .exit(Exit::Output)
}

#[cfg(not(feature = "render"))]
fn draw(
    _args: &CalibrateArgs,
    _frame: &roadwatch::RgbFrame,
    _cal: &GroundCalibration,
    _points: &[roadwatch::calibration::CalibrationPoint],
) -> Result<()> {
    Err(anyhow::anyhow!(
        "this roadwatch was built without rendering support (calibrate); rebuild with --features render"
    ))
    .exit(Exit::Usage)
}
