use super::*;

/// A camera 8 m above the road looking down it: a known homography from ground to image.
fn truth() -> Homography {
    Homography::from_matrix([[400.0, 160.0, 0.0], [0.0, 120.0, 2400.0], [0.0, 1.0, 0.0]])
}

fn points(ground: &[[f64; 2]]) -> Vec<CalibrationPoint> {
    let h = truth();
    ground
        .iter()
        .map(|&g| CalibrationPoint {
            image: h.apply(g).unwrap(),
            ground: g,
        })
        .collect()
}

#[test]
fn four_exact_points_give_the_homography_back() {
    let pts = points(&[[-3.5, 10.0], [3.5, 10.0], [-3.5, 40.0], [3.5, 40.0]]);
    let cal = GroundCalibration::fit(&pts).unwrap();
    assert!(cal.max_error_px < 1e-6, "{}", cal.max_error_px);
    for g in [[0.0, 20.0], [1.0, 33.0], [-2.0, 15.5]] {
        let p = truth().apply(g).unwrap();
        let back = cal.ground(p).unwrap();
        assert!((back[0] - g[0]).abs() < 1e-6 && (back[1] - g[1]).abs() < 1e-6);
    }
}

#[test]
fn more_points_are_fitted_by_least_squares_and_the_error_reported() {
    let mut pts = points(&[
        [-3.5, 10.0],
        [3.5, 10.0],
        [-3.5, 40.0],
        [3.5, 40.0],
        [0.0, 25.0],
        [2.0, 15.0],
    ]);
    // Half a pixel of error on one point.
    pts[4].image[0] += 0.5;
    let cal = GroundCalibration::fit(&pts).unwrap();
    assert!(
        cal.max_error_px > 0.05 && cal.max_error_px < 0.5,
        "{}",
        cal.max_error_px
    );
    assert!(cal.mean_error_px < cal.max_error_px);
}

#[test]
fn degenerate_sets_are_rejected_with_a_reason() {
    let few = points(&[[-3.5, 10.0], [3.5, 10.0], [-3.5, 40.0]]);
    assert_eq!(
        GroundCalibration::fit(&few),
        Err(CalibrationError::TooFewPoints(3))
    );
    let collinear = points(&[[-3.5, 10.0], [0.0, 10.0], [3.5, 10.0], [3.5, 40.0]]);
    assert!(matches!(
        GroundCalibration::fit(&collinear),
        Err(CalibrationError::Collinear {
            points: [0, 1, 2],
            ..
        })
    ));
    let mut repeated = points(&[[-3.5, 10.0], [3.5, 10.0], [-3.5, 40.0], [3.5, 40.0]]);
    repeated[3].ground = repeated[1].ground;
    assert!(matches!(
        GroundCalibration::fit(&repeated),
        Err(CalibrationError::Repeated {
            which: "ground",
            i: 1,
            j: 3
        })
    ));
    // Five points, all on one line: no triple test with five, the conditioning catches it.
    let line = points(&[
        [0.0, 10.0],
        [0.0, 15.0],
        [0.0, 20.0],
        [0.0, 30.0],
        [0.0, 40.0],
    ]);
    let e = GroundCalibration::fit(&line).unwrap_err();
    assert!(matches!(e, CalibrationError::IllConditioned { .. }), "{e}");
    assert!(e.to_string().contains("ill-conditioned"));
    let mut nan = points(&[[-3.5, 10.0], [3.5, 10.0], [-3.5, 40.0], [3.5, 40.0]]);
    nan[2].image[1] = f64::NAN;
    assert_eq!(
        GroundCalibration::fit(&nan),
        Err(CalibrationError::NonFinite(2))
    );
}

#[test]
fn the_config_chooses_the_form() {
    let none = CalibrationConfig::default();
    assert_eq!(Calibration::from_config(&none, &["a"]).unwrap(), None);
    let lines = CalibrationConfig {
        lines_distance_m: Some(20.0),
        ..Default::default()
    };
    assert_eq!(
        Calibration::from_config(&lines, &["a", "b"]).unwrap(),
        Some(Calibration::Lines {
            from: "a".into(),
            to: "b".into(),
            distance_m: 20.0
        })
    );
    let e = Calibration::from_config(&lines, &["a"]).unwrap_err();
    assert!(e.to_string().contains("two counting lines"), "{e}");
    let both = CalibrationConfig {
        points: points(&[[-3.5, 10.0], [3.5, 10.0], [-3.5, 40.0], [3.5, 40.0]]),
        lines_distance_m: Some(20.0),
        ..Default::default()
    };
    assert!(Calibration::from_config(&both, &["a", "b"]).is_err());
    let toml_text = r#"points = [{ image = [1.0, 2.0], ground = [0.0, 0.0] }]"#;
    let parsed: CalibrationConfig = toml::from_str(toml_text).unwrap();
    assert_eq!(parsed.points.len(), 1);
    let e = Calibration::from_config(&parsed, &[]).unwrap_err();
    assert!(e.to_string().contains("at least 4"), "{e}");
}
