use super::*;
use crate::calibration::CalibrationConfig;
use crate::frame::FrameMeta;
use crate::measures::MeasuresConfig;
use crate::object::BBox;
use crate::records::{FrameReport, ObjectRecord, SizeClass, TrackSummary};

fn square(x0: f64, y0: f64, side: f64) -> Vec<[f64; 2]> {
    vec![
        [x0, y0],
        [x0 + side, y0],
        [x0 + side, y0 + side],
        [x0, y0 + side],
    ]
}

fn zone(name: &str, points: Vec<[f64; 2]>) -> ZoneConfig {
    ZoneConfig {
        name: name.into(),
        points,
    }
}

#[test]
fn containment_follows_the_even_odd_rule() {
    let p = Polygon::new(square(10.0, 10.0, 10.0));
    assert!(p.contains([15.0, 15.0]));
    assert!(!p.contains([25.0, 15.0]));
    assert!(!p.contains([15.0, 5.0]));
    // A concave L: its notch is outside.
    let l = Polygon::new(vec![
        [0.0, 0.0],
        [10.0, 0.0],
        [10.0, 4.0],
        [4.0, 4.0],
        [4.0, 10.0],
        [0.0, 10.0],
    ]);
    assert!(l.contains([2.0, 8.0]) && l.contains([8.0, 2.0]));
    assert!(!l.contains([8.0, 8.0]));
    assert_eq!(l.area(), 10.0 * 4.0 + 4.0 * 6.0);
    // A point on an edge shared by two polygons belongs to one of them.
    let left = Polygon::new(square(0.0, 0.0, 10.0));
    let right = Polygon::new(square(10.0, 0.0, 10.0));
    assert!(left.contains([10.0, 5.0]) != right.contains([10.0, 5.0]));
}

#[test]
fn simplicity_rejects_crossed_folded_repeated_and_flat_polygons() {
    assert!(Polygon::new(square(0.0, 0.0, 5.0)).is_simple());
    let bowtie = vec![[0.0, 0.0], [10.0, 10.0], [10.0, 0.0], [0.0, 10.0]];
    assert!(!Polygon::new(bowtie).is_simple());
    let repeated = vec![[0.0, 0.0], [10.0, 0.0], [10.0, 0.0], [0.0, 10.0]];
    assert!(!Polygon::new(repeated).is_simple());
    let flat = vec![[0.0, 0.0], [5.0, 0.0], [10.0, 0.0]];
    assert!(!Polygon::new(flat).is_simple());
    // An edge folding back along the previous one (a spike) touches it.
    let spike = vec![
        [0.0, 0.0],
        [10.0, 0.0],
        [10.0, 10.0],
        [10.0, 5.0],
        [0.0, 10.0],
    ];
    assert!(!Polygon::new(spike).is_simple());
    // A vertex touching a non-adjacent edge.
    let touching = vec![
        [0.0, 0.0],
        [10.0, 0.0],
        [5.0, 0.0 + 5.0],
        [10.0, 10.0],
        [5.0, 0.0],
    ];
    assert!(!Polygon::new(touching).is_simple());
}

#[test]
fn validation_names_the_key_and_the_problem() {
    let err = |zones: &[ZoneConfig]| validate_zones(zones).unwrap_err().to_string();
    assert!(validate_zones(&[zone("a", square(0.0, 0.0, 5.0))]).is_ok());
    let e = err(&[zone("a", vec![[0.0, 0.0], [1.0, 1.0]])]);
    assert!(
        e.contains("`zones[0].points`") && e.contains("has 2 points"),
        "{e}"
    );
    let e = err(&[
        zone("a", square(0.0, 0.0, 5.0)),
        zone("a", square(9.0, 0.0, 5.0)),
    ]);
    assert!(
        e.contains("`zones[1].name`") && e.contains("used twice"),
        "{e}"
    );
    let e = err(&[zone(" ", square(0.0, 0.0, 5.0))]);
    assert!(e.contains("`zones[0].name`"), "{e}");
    let e = err(&[zone(
        "x",
        vec![[0.0, 0.0], [10.0, 10.0], [10.0, 0.0], [0.0, 10.0]],
    )]);
    assert!(
        e.contains("`zones[0].points`") && e.contains("not a simple polygon"),
        "{e}"
    );
    let mut nan = square(0.0, 0.0, 5.0);
    nan[1][0] = f64::NAN;
    assert!(err(&[zone("n", nan)]).contains("not finite"));
    let many: Vec<ZoneConfig> = (0..=MAX_ZONES)
        .map(|i| zone(&format!("z{i}"), square(0.0, 0.0, 5.0)))
        .collect();
    assert!(err(&many).contains("at most 256"));
    let e = validate_zones_in_frame(&[zone("far", square(300.0, 10.0, 30.0))], 320, 240)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("`zones[0].points[1]`") && e.contains("outside the 320x240 frame"),
        "{e}"
    );
}

fn samples(points: &[(f64, f64)]) -> Vec<ZoneSample> {
    points
        .iter()
        .enumerate()
        .map(|(i, &(x, y))| ZoneSample {
            frame: i as u64,
            pts_seconds: i as f64,
            point: [x, y],
        })
        .collect()
}

fn zones(cfg: &[ZoneConfig]) -> Vec<Zone> {
    cfg.iter()
        .map(|z| Zone {
            name: z.name.clone(),
            polygon: Polygon::new(z.points.clone()),
        })
        .collect()
}

#[test]
fn visits_interpolate_the_boundary_crossings() {
    // Moving 4 px per second to the right through [10, 30] x [0, 10]: inside from t = 2.5 to 7.5.
    let z = zones(&[zone(
        "a",
        vec![[10.0, 0.0], [30.0, 0.0], [30.0, 10.0], [10.0, 10.0]],
    )]);
    let s = samples(&(0..12).map(|i| (i as f64 * 4.0, 5.0)).collect::<Vec<_>>());
    let v = track_visits(&z, 7, &s);
    assert_eq!(v.len(), 1);
    assert_eq!((v[0].enter_frame, v[0].leave_frame), (3, 7));
    assert!((v[0].enter_s - 2.5).abs() < 1e-9 && (v[0].leave_s - 7.5).abs() < 1e-9);
    assert!((v[0].dwell_s - 5.0).abs() < 1e-9);
    assert_eq!(v[0].track_id, 7);
    // Starting inside: the first observation is the entry.
    let v = track_visits(&z, 7, &s[4..]);
    assert_eq!(v[0].enter_s, 4.0);
}

#[test]
fn a_trip_runs_from_the_first_zone_to_the_last_other_one() {
    let cfg = [
        zone("a", square(0.0, 0.0, 10.0)),
        zone("b", square(20.0, 0.0, 10.0)),
        zone("c", square(40.0, 0.0, 10.0)),
    ];
    let z = zones(&cfg);
    let path = |xs: &[f64]| samples(&xs.iter().map(|&x| (x, 5.0)).collect::<Vec<_>>());
    // a, b, c: origin a, destination c.
    let v = track_visits(&z, 1, &path(&[5.0, 15.0, 25.0, 35.0, 45.0]));
    let t = trip(&v, None).unwrap();
    assert_eq!((t.origin.as_str(), t.destination.as_str()), ("a", "c"));
    assert_eq!(t.class, UNCLASSIFIED);
    // a, b, a: the last zone other than a is b.
    let v = track_visits(&z, 1, &path(&[5.0, 25.0, 5.0]));
    let t = trip(&v, Some("short")).unwrap();
    assert_eq!((t.destination.as_str(), t.class.as_str()), ("b", "short"));
    // One zone only, twice: no movement.
    let v = track_visits(&z, 1, &path(&[5.0, 15.0, 5.0]));
    assert_eq!(v.len(), 2);
    assert!(trip(&v, None).is_none());
}

#[test]
fn the_matrix_counts_trips_per_interval_origin_destination_and_class() {
    let t = |start_s: f64, o: &str, d: &str, c: &str| Trip {
        track_id: 0,
        origin: o.into(),
        destination: d.into(),
        start_s,
        class: c.into(),
    };
    let m = od_matrix(
        &[
            t(1.0, "n", "s", "short"),
            t(9.0, "n", "s", "short"),
            t(11.0, "n", "s", "short"),
            t(2.0, "n", "e", "long"),
            t(3.0, "n", "s", "long"),
        ],
        10.0,
    );
    let cells: Vec<(f64, &str, &str, &str, u64)> = m
        .iter()
        .map(|c| {
            (
                c.start_s,
                c.origin.as_str(),
                c.destination.as_str(),
                c.class.as_str(),
                c.count,
            )
        })
        .collect();
    assert_eq!(
        cells,
        [
            (0.0, "n", "e", "long", 1),
            (0.0, "n", "s", "long", 1),
            (0.0, "n", "s", "short", 2),
            (10.0, "n", "s", "short", 1)
        ]
    );
    assert_eq!(m[3].end_s, 20.0);
}

fn report(index: u64, objects: &[(u64, BBox)], ended: &[u64]) -> FrameReport {
    FrameReport {
        meta: FrameMeta {
            index,
            pts_seconds: index as f64,
        },
        objects: objects
            .iter()
            .enumerate()
            .map(|(i, &(track_id, bbox))| ObjectRecord {
                index: i as u32,
                track_id,
                bbox,
                centroid: (0.0, 0.0),
                area_px: bbox.width * bbox.height,
                mean_rgb: [0.0; 3],
            })
            .collect(),
        ended_tracks: ended
            .iter()
            .map(|&id| TrackSummary {
                id,
                first_frame: 0,
                last_frame: index,
                first_pts: 0.0,
                last_pts: index as f64,
                observations: 1,
                path_length_px: 0.0,
                mean_area_px: 0.0,
                size_class: SizeClass::Small,
                confirmed: true,
            })
            .collect(),
        ..FrameReport::default()
    }
}

#[test]
fn the_collector_uses_the_measures_reference_point_and_fills_every_interval() {
    let measures = MeasuresConfig {
        interval_s: 5.0,
        ..MeasuresConfig::default()
    };
    let mctx =
        MeasureContext::new(&CalibrationConfig::default(), &[], &measures, (100, 50)).unwrap();
    let cfg = [
        zone(
            "west",
            vec![[10.0, 20.0], [40.0, 20.0], [40.0, 40.0], [10.0, 40.0]],
        ),
        zone(
            "east",
            vec![[60.0, 20.0], [90.0, 20.0], [90.0, 40.0], [60.0, 40.0]],
        ),
    ];
    let mut c = ZoneCollector::new(ZoneContext::new(&cfg, mctx).unwrap());
    // A 9 x 5 box moving 10 px a frame: reference point (x + 4, y + 4.5) = (x + 4, 29.5), its
    // top centre at y - 0.5 = 24.5 (inside both zones' rows too: only the bottom counts).
    for i in 0..10u64 {
        let b = BBox {
            x: 1 + 10 * i as u32,
            y: 25,
            width: 9,
            height: 5,
        };
        let p = crate::measures::TrackPoint {
            pts_seconds: i as f64,
            bbox: b,
        };
        assert_eq!(p.reference(), [b.x as f64 + 4.0, 29.5]);
        let ended: &[u64] = if i == 9 { &[3] } else { &[] };
        c.frame(&report(i, &[(3, b)], ended));
    }
    let r = c.finish();
    assert_eq!(r.zones, ["west", "east"]);
    let trips: Vec<(&str, &str)> = r
        .trips
        .iter()
        .map(|t| (t.origin.as_str(), t.destination.as_str()))
        .collect();
    assert_eq!(trips, [("west", "east")]);
    assert_eq!(r.movements.len(), 1);
    assert_eq!((r.movements[0].count, r.movements[0].start_s), (1, 0.0));
    // Reference x = 5 + 10 i: inside west (10..40) at i = 1..3, entered at x = 10 (t = 0.5),
    // left at x = 40 (t = 3.5).
    let west = &r.visits[0];
    assert_eq!(
        (west.zone.as_str(), west.enter_frame, west.leave_frame),
        ("west", 1, 3)
    );
    assert!((west.enter_s - 0.5).abs() < 1e-9 && (west.dwell_s - 3.0).abs() < 1e-9);
    // Intervals [0, 5) and [5, 10) for each zone; the box at i = 9 touches the right border
    // and is left out.
    assert_eq!(r.intervals.len(), 4);
    let w0 = &r.intervals[0];
    assert!((w0.occupancy_pct - 60.0).abs() < 1e-9, "{w0:?}");
    assert_eq!((w0.queue_max, w0.queue_mean), (1, 3.0 / 5.0));
    assert_eq!(w0.queue_max_m, None);
    let e1 = &r.intervals[3];
    assert_eq!((e1.zone.as_str(), e1.start_s), ("east", 5.0));
    // East (60..90): x = 65, 75, 85 at i = 6, 7, 8, entered at t = 5.5; i = 9 is cut.
    assert_eq!(e1.queue_max, 1);
    assert!((e1.queue_mean - 3.0 / 5.0).abs() < 1e-9);
}

#[test]
fn a_calibrated_queue_is_the_ground_extent_of_the_outlines_in_the_zone() {
    use crate::calibration::CalibrationPoint;
    // 10 px per metre, no perspective.
    let points = [[0.0, 0.0], [100.0, 0.0], [100.0, 50.0], [0.0, 50.0]]
        .iter()
        .map(|&p: &[f64; 2]| CalibrationPoint {
            image: p,
            ground: [p[0] / 10.0, p[1] / 10.0],
        })
        .collect();
    let cal = CalibrationConfig {
        points,
        ..CalibrationConfig::default()
    };
    let mctx = MeasureContext::new(&cal, &[], &MeasuresConfig::default(), (100, 50)).unwrap();
    let cfg = [zone(
        "all",
        vec![[5.0, 5.0], [95.0, 5.0], [95.0, 45.0], [5.0, 45.0]],
    )];
    let mut c = ZoneCollector::new(ZoneContext::new(&cfg, mctx).unwrap());
    let b = |x: u32| BBox {
        x,
        y: 20,
        width: 9,
        height: 5,
    };
    // One box: its bottom corners are 9 px (0.9 m) apart, more than either to the top centre.
    c.frame(&report(0, &[(1, b(20))], &[]));
    // Two boxes 30 px apart: from the first's bottom-left corner (19.5) to the second's
    // bottom-right (58.5), 3.9 m.
    c.frame(&report(1, &[(1, b(20)), (2, b(50))], &[1, 2]));
    let r = c.finish();
    let row = &r.intervals[0];
    assert_eq!(row.queue_max, 2);
    assert!((row.queue_mean - 1.5).abs() < 1e-9);
    let m = row.queue_max_m.unwrap();
    assert!((m - 3.9).abs() < 1e-6, "{m}");
    // No movement: one zone only.
    assert!(r.trips.is_empty() && r.movements.is_empty());
    assert_eq!(r.visits.len(), 2);
}

/// The occupancy of the collect-everything code the streaming collector replaced: per zone the
/// union of all its visits, summed over each interval.
fn reference_occupancy(
    names: &[String],
    visits: &[ZoneVisit],
    (first, last): (f64, f64),
    iv: f64,
) -> Vec<f64> {
    let (k0, k1) = ((first / iv).floor() as i64, (last / iv).floor() as i64);
    let mut out = Vec::new();
    for name in names {
        let mut spans: Vec<(f64, f64)> = visits
            .iter()
            .filter(|v| &v.zone == name)
            .map(|v| (v.enter_s, v.leave_s))
            .collect();
        spans.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut stays: Vec<(f64, f64)> = Vec::new();
        for (a, b) in spans {
            match stays.last_mut() {
                Some(l) if a <= l.1 => l.1 = l.1.max(b),
                _ => stays.push((a, b)),
            }
        }
        for k in k0..=k1 {
            let (t0, t1) = (k as f64 * iv, (k + 1) as f64 * iv);
            let covered: f64 = stays
                .iter()
                .map(|&(a, b)| (b.min(t1) - a.max(t0)).max(0.0))
                .sum();
            out.push(100.0 * covered / iv);
        }
    }
    out
}

#[test]
fn streaming_gives_the_collect_everything_output_and_holds_little() {
    let measures = MeasuresConfig {
        interval_s: 7.0,
        ..MeasuresConfig::default()
    };
    let mctx =
        MeasureContext::new(&CalibrationConfig::default(), &[], &measures, (200, 50)).unwrap();
    let band = |name: &str, x0: f64, x1: f64| {
        zone(name, vec![[x0, 20.0], [x1, 20.0], [x1, 40.0], [x0, 40.0]])
    };
    let cfg = [
        band("a", 10.0, 60.0),
        band("b", 80.0, 130.0),
        band("c", 150.0, 190.0),
        // Never visited: its rows have the empty sum's occupancy.
        zone(
            "never",
            vec![[10.0, 1.0], [190.0, 1.0], [190.0, 10.0], [10.0, 10.0]],
        ),
    ];
    let ctx = ZoneContext::new(&cfg, mctx).unwrap();
    // Vehicles born every few frames, each with its own speed and a stop of up to 40 s in one
    // of the zones; 1,500 frames of one second.
    let mut seed = 12345u64;
    let mut next = |n: u64| {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 33) % n
    };
    struct Car {
        id: u64,
        x: f64,
        speed: f64,
        stop_at: f64,
        stop_left: u64,
    }
    let mut cars: Vec<Car> = Vec::new();
    let mut reports = Vec::new();
    let mut id = 0;
    for i in 0..1_500u64 {
        if next(4) == 0 {
            id += 1;
            cars.push(Car {
                id,
                x: 1.0,
                speed: 2.0 + next(10) as f64,
                stop_at: [35.0, 105.0, 170.0][next(3) as usize],
                stop_left: if next(3) == 0 { next(40) } else { 0 },
            });
        }
        let mut objects = Vec::new();
        let mut ended = Vec::new();
        for c in &mut cars {
            if c.stop_left > 0 && c.x >= c.stop_at {
                c.stop_left -= 1;
            } else {
                c.x += c.speed;
            }
            if c.x + 9.0 >= 200.0 {
                ended.push(c.id);
            } else {
                let b = BBox {
                    x: c.x as u32,
                    y: 25,
                    width: 9,
                    height: 5,
                };
                objects.push((c.id, b));
            }
        }
        cars.retain(|c| !ended.contains(&c.id));
        reports.push(report(i, &objects, &ended));
    }
    // Kept to the end (nothing drained): everything comes from `finish`.
    let mut whole = ZoneCollector::new(ctx.clone());
    // Drained after every frame.
    let mut streamed = ZoneCollector::new(ctx);
    let (mut visits, mut trips, mut most_held) = (Vec::new(), Vec::new(), 0);
    for r in &reports {
        whole.frame(r);
        streamed.frame(r);
        visits.extend(streamed.drain_visits());
        trips.extend(streamed.drain_trips());
        most_held = most_held.max(streamed.held());
    }
    assert_eq!(streamed.late(), 0);
    let drained = (visits.len(), trips.len());
    let rest = streamed.finish();
    visits.extend(rest.visits);
    trips.extend(rest.trips);
    let whole = whole.finish();
    assert!(drained.0 > 1_000 && drained.1 > 300, "{drained:?}");
    assert_eq!(visits, whole.visits);
    assert_eq!(trips, whole.trips);
    assert_eq!(rest.movements, whole.movements);
    assert_eq!(rest.intervals, whole.intervals);
    // Against the collect-everything computations: sorted visits and trips, the OD matrix of all
    // trips, the occupancy of the union of all visits (bit for bit, the sign of zero included).
    let mut sorted = visits.clone();
    let order = |z: &str| cfg.iter().position(|c| c.name == z);
    sorted.sort_by(|a, b| {
        a.enter_s
            .total_cmp(&b.enter_s)
            .then(a.track_id.cmp(&b.track_id))
            .then(order(&a.zone).cmp(&order(&b.zone)))
    });
    assert_eq!(visits, sorted);
    assert!(trips.windows(2).all(|w| w[0].start_s <= w[1].start_s));
    assert_eq!(whole.movements, od_matrix(&trips, 7.0));
    let occupancy: Vec<u64> = whole
        .intervals
        .iter()
        .map(|r| r.occupancy_pct.to_bits())
        .collect();
    let reference: Vec<u64> = reference_occupancy(&whole.zones, &visits, (0.0, 1_499.0), 7.0)
        .iter()
        .map(|v| v.to_bits())
        .collect();
    assert_eq!(occupancy, reference);
    assert!(whole.intervals.iter().any(|r| r.occupancy_pct > 50.0));
    // Memory: the open tracks and about two minutes of visits, not the run's 1,500 s.
    assert!(most_held < 400, "held {most_held}");
}
