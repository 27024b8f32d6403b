use super::*;
use crate::calibration::{CalibrationPoint, GroundCalibration, Homography};
use crate::count::default_directions;
use crate::object::BBox;
use crate::records::Crossing;

/// A camera looking down a road: ground `(X, Y)` metres (Y along the road, away from the camera)
/// to image pixels.
fn camera() -> Homography {
    Homography::from_matrix([[400.0, 160.0, 0.0], [0.0, 40.0, 2400.0], [0.0, 1.0, 0.0]])
}

fn ctx(calibrated: bool) -> MeasureContext {
    let h = camera();
    let points: Vec<CalibrationPoint> = [[-3.5, 10.0], [3.5, 10.0], [-3.5, 40.0], [3.5, 40.0]]
        .iter()
        .map(|&g| CalibrationPoint {
            image: h.apply(g).unwrap(),
            ground: g,
        })
        .collect();
    let y = h.apply([0.0, 20.0]).unwrap()[1] as f32;
    MeasureContext {
        calibration: calibrated
            .then(|| Calibration::Ground(GroundCalibration::fit(&points).unwrap())),
        lines: vec![CountingLine {
            name: "main".into(),
            start: [0.0, y],
            end: [320.0, y],
            lanes: vec![],
            directions: default_directions(),
        }],
        config: MeasuresConfig::default(),
        frame_size: (320, 240),
    }
}

/// A flat vehicle `len` metres long whose rear is at `y0 + v t` (driving away), sampled at 25 fps.
fn drive(y0: f64, v: f64, len: f64, frames: u32, t0: f64) -> Vec<TrackPoint> {
    let h = camera();
    (0..frames)
        .map(|f| {
            let t = t0 + f as f64 / 25.0;
            let rear = h.apply([0.0, y0 + v * t]).unwrap();
            let front = h.apply([0.0, y0 + v * t + len]).unwrap();
            // Pixel rows whose centres lie inside the footprint.
            let top = (front[1] + 0.5).ceil() as u32;
            let bottom = (rear[1] - 0.5).floor() as u32;
            TrackPoint {
                pts_seconds: t,
                bbox: BBox {
                    x: 150,
                    y: top,
                    width: 21,
                    height: bottom + 1 - top,
                },
            }
        })
        .collect()
}

fn crossing(pts: f64) -> Crossing {
    Crossing {
        track_id: 1,
        line: "main".into(),
        lane: 0,
        direction: "up".into(),
        frame: 0,
        pts_seconds: pts,
    }
}

#[test]
fn a_vehicle_at_constant_speed_is_measured() {
    let c = ctx(true);
    // Rear at 12 m at t = 0, 20 m/s, 4.5 m long: the rear passes Y = 20 m at t = 0.4 s.
    let pts = drive(12.0, 20.0, 4.5, 40, 0.0);
    let m = measure_vehicle(&c, 1, &pts, &[crossing(0.44)]);
    let v = m.mean_speed_mps.unwrap();
    assert!((v - 20.0).abs() < 0.3, "{v}");
    let l = m.length_m.unwrap();
    assert!((l - 4.5).abs() < 0.4, "{l}");
    assert_eq!(m.class.as_deref(), Some("short"));
    let s = &m.spots[0];
    assert!((s.time_s - 0.4).abs() < 0.02, "{}", s.time_s);
    assert!((s.speed_mps.unwrap() - 20.0).abs() < 0.5);
    // The zone (2 m) is covered for (2 + 4.5) / 20 s.
    let (on, off) = s.zone_s.unwrap();
    assert!((off - on - 6.5 / 20.0).abs() < 0.03, "{on} {off}");
}

#[test]
fn without_calibration_nothing_metric_is_guessed() {
    let c = ctx(false);
    let m = measure_vehicle(&c, 1, &drive(12.0, 20.0, 4.5, 40, 0.0), &[crossing(0.44)]);
    assert_eq!(
        (m.mean_speed_mps, m.length_m, m.class.clone()),
        (None, None, None)
    );
    assert!(m.ground_track.is_empty());
    assert_eq!(m.spots[0].speed_mps, None);
    // The crossing time is still interpolated (in the image).
    assert!(
        (m.spots[0].time_s - 0.4).abs() < 0.03,
        "{}",
        m.spots[0].time_s
    );
    let r = aggregate(&c, &[m], (0.0, 1.0));
    let lane = r
        .rows
        .iter()
        .find(|r| r.lane == Some(0) && r.direction == "up")
        .unwrap();
    assert_eq!(
        (lane.volume, lane.mean_speed_kmh, lane.occupancy_pct),
        (1, None, None)
    );
}

#[test]
fn intervals_hold_volumes_speeds_headways_and_occupancy() {
    let mut c = ctx(true);
    c.config.interval_s = 60.0;
    // Three vehicles 2 s apart, a fourth in the next minute.
    let starts = [0.0, 2.0, 4.0, 61.0];
    let vehicles: Vec<VehicleMeasure> = starts
        .iter()
        .map(|&t0| {
            let pts = drive(12.0 - 20.0 * t0, 20.0, 4.5, 40, t0);
            measure_vehicle(&c, 1, &pts, &[crossing(t0 + 0.44)])
        })
        .collect();
    let r = aggregate(&c, &vehicles, (0.0, 100.0));
    let rows: Vec<&IntervalRow> = r
        .rows
        .iter()
        .filter(|r| r.lane == Some(0) && r.direction == "up")
        .collect();
    assert_eq!(rows.len(), 2);
    assert_eq!((rows[0].volume, rows[1].volume), (3, 1));
    assert_eq!(rows[0].flow_vph, 180.0);
    let h = rows[0].headway_mean_s.unwrap();
    assert!((h - 2.0).abs() < 0.03, "{h}");
    let g = rows[0].gap_min_s.unwrap();
    assert!((g - (2.0 - 4.5 / 20.0)).abs() < 0.05, "{g}");
    let v85 = rows[0].v85_kmh.unwrap();
    assert!((v85 - 72.0).abs() < 2.0, "{v85}");
    assert_eq!(rows[0].speed_bins.iter().sum::<u64>(), 3);
    assert_eq!(rows[0].classes[1], 3, "short");
    let occ = rows[0].occupancy_pct.unwrap();
    assert!((occ - 100.0 * 3.0 * 6.5 / 20.0 / 60.0).abs() < 0.2, "{occ}");
    // The other direction is there, empty.
    assert!(
        r.rows
            .iter()
            .any(|r| r.direction == "down" && r.volume == 0)
    );
}

#[test]
fn the_peak_hour_and_its_factor() {
    let mut c = ctx(false);
    c.config.interval_s = 900.0;
    // Volumes per quarter hour: 2, 4, 6, 8, 1 -> the peak hour is the first four... no: 2+4+6+8.
    let mut vehicles = Vec::new();
    for (q, n) in [2, 4, 6, 8, 1].iter().enumerate() {
        for k in 0..*n {
            let t = q as f64 * 900.0 + 10.0 + k as f64 * 30.0;
            vehicles.push(measure_vehicle(&c, 1, &[], &[crossing(t)]));
        }
    }
    let r = aggregate(&c, &vehicles, (0.0, 4499.0));
    let p = r.peaks.iter().find(|p| p.direction == "up").unwrap();
    assert_eq!((p.start_s, p.volume), (0.0, 20));
    assert!((p.phf - 20.0 / 32.0).abs() < 1e-9);
}

#[test]
fn config_checks_and_bins() {
    let c = MeasuresConfig::default();
    c.validate().unwrap();
    assert_eq!(c.class_of(4.5), Some("short"));
    assert_eq!(c.class_of(20.0), Some("long"));
    assert_eq!(c.speed_bin(55.0), Some(2));
    assert_eq!(c.speed_bin(150.0), Some(7));
    assert_eq!(c.speed_bin_names()[7], "130+");
    let mut bad = c.clone();
    bad.length_classes[1].max_m = None;
    assert!(bad.validate().is_err());
    let mut bad = c;
    bad.speed_bins_kmh = vec![10.0, 5.0];
    assert!(
        bad.validate()
            .unwrap_err()
            .to_string()
            .contains("speed_bins_kmh")
    );
}

#[test]
fn theil_sen_ignores_outliers() {
    let mut p: Vec<(f64, f64)> = (0..20).map(|i| (i as f64, 3.0 * i as f64 + 1.0)).collect();
    p[5].1 = 100.0;
    p[12].1 = -50.0;
    let (s, i) = theil_sen(&p).unwrap();
    assert!((s - 3.0).abs() < 1e-9 && (i - 1.0).abs() < 1e-9);
    assert_eq!(percentile(&[1.0, 2.0, 3.0, 4.0, 5.0], 85.0), Some(4.4));
}

/// A vehicle `len` metres long and `height` tall driving away (rear at `y0 + v t`) under
/// [`camera`] (a level camera 6 m above the ground at `Y = 0`, focal length 400 px): the box's
/// bottom is its rear at the road, its top the top of its front.
fn drive_tall(y0: f64, v: f64, len: f64, height: f64, frames: u32) -> Vec<TrackPoint> {
    (0..frames)
        .map(|f| {
            let t = f as f64 / 25.0;
            let rear = y0 + v * t;
            let bottom = 40.0 + 2400.0 / rear;
            let top = 40.0 + 400.0 * (6.0 - height) / (rear + len);
            let (top, bottom) = ((top + 0.5).ceil() as u32, (bottom - 0.5).floor() as u32);
            TrackPoint {
                pts_seconds: t,
                bbox: BBox {
                    x: 150,
                    y: top,
                    width: 21,
                    height: bottom + 1 - top,
                },
            }
        })
        .collect()
}

#[test]
fn a_tall_vehicle_is_measured_by_its_footprint_not_its_box() {
    let c = ctx(true);
    let mut got = Vec::new();
    for (len, height) in [(4.5, 1.5), (12.0, 3.5), (17.0, 4.0)] {
        let pts = drive_tall(14.0, 15.0, len, height, 40);
        let m = measure_vehicle(&c, 1, &pts, &[]);
        got.push((len, height, m.length_m.unwrap(), m.mean_speed_mps.unwrap()));
    }
    for (len, height, l, v) in got.iter().copied() {
        // The box's top lies beyond the vehicle on the ground by a third to twice its distance
        // from the camera (6 / (6 - h)): taken flat, the 4.5 m car would measure over 10 m. This
        // camera's rows are coarse (a row at the top spans up to 1 m of the vehicle, and boxes
        // are whole rows), hence the half metre.
        assert!(
            (l - len).abs() < 0.1 * len + 0.5,
            "{len} m long, {height} m tall: {l} m ({got:?})"
        );
        assert!((v - 15.0).abs() < 0.3, "{v}");
    }
}

/// A flat vehicle `len` by `width` metres whose centre drives through `(0, y)` at `v` m/s along
/// `heading` degrees from ground `X` under [`camera`], sampled at 25 fps for 1.2 s: its box is
/// the pixels whose centres lie inside its projected footprint.
fn drive_heading(y: f64, heading: f64, v: f64, len: f64, width: f64) -> Vec<TrackPoint> {
    let h = camera();
    let (s, c) = heading.to_radians().sin_cos();
    let (d, n) = ([c, s], [-s, c]);
    (0..30)
        .map(|f| {
            let t = f as f64 / 25.0;
            let along = v * (t - 0.6);
            let centre = [along * d[0], y + along * d[1]];
            let mut b = [f64::MAX, f64::MAX, f64::MIN, f64::MIN];
            for (sl, sw) in [(1.0, 1.0), (1.0, -1.0), (-1.0, -1.0), (-1.0, 1.0)] {
                let g = [
                    centre[0] + sl * len / 2.0 * d[0] + sw * width / 2.0 * n[0],
                    centre[1] + sl * len / 2.0 * d[1] + sw * width / 2.0 * n[1],
                ];
                let p = h.apply(g).unwrap();
                b = [
                    b[0].min(p[0]),
                    b[1].min(p[1]),
                    b[2].max(p[0]),
                    b[3].max(p[1]),
                ];
            }
            let (x0, y0) = (b[0].ceil() as u32, b[1].ceil() as u32);
            let (x1, y1) = (b[2].floor() as u32, b[3].floor() as u32);
            TrackPoint {
                pts_seconds: t,
                bbox: BBox {
                    x: x0,
                    y: y0,
                    width: x1 + 1 - x0,
                    height: y1 + 1 - y0,
                },
            }
        })
        .collect()
}

#[test]
fn a_vehicle_is_measured_along_its_heading_whichever_way_it_drives() {
    let c = ctx(true);
    let mut got = Vec::new();
    // Not near 45 degrees (in the image's metric): there the box of a rectangle gives its length
    // plus its width, not each (the fit's limit, documented at `length`).
    for heading in [0.0, 15.0, 30.0, 60.0, 75.0, 90.0, 120.0, 150.0, 180.0] {
        for (len, width) in [(4.5, 1.8), (9.0, 2.4)] {
            let pts = drive_heading(22.0, heading, 8.0, len, width);
            let m = measure_vehicle(&c, 1, &pts, &[]);
            got.push((
                heading,
                len,
                m.length_m.unwrap_or(f64::NAN),
                m.class.clone(),
            ));
        }
    }
    println!("{got:?}");
    for (heading, len, l, class) in &got {
        // Boxes are whole pixels: a row here spans up to a quarter of a metre.
        assert!(
            (l - len).abs() < 0.3,
            "heading {heading} degrees, {len} m: measured {l} m ({got:?})"
        );
        let want = if *len < 6.55 { "short" } else { "medium" };
        assert_eq!(class.as_deref(), Some(want), "heading {heading}, {len} m");
    }
}
