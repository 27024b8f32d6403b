//! Storing a run's zones: the tables `zone_visits`, `od_movements` and `zone_intervals` of
//! [`MEASURES_SQL`](super::schema::MEASURES_SQL).

use roadwatch::zones::{ZoneReport, ZoneVisit};
use rusqlite::{Connection, params};

/// Inserts `z` for run `run_id` (inside the caller's transaction): its visits (those not stored
/// with a batch before), OD cells and zone intervals.
pub(crate) fn insert_zones(conn: &Connection, run_id: i64, z: &ZoneReport) -> rusqlite::Result<()> {
    insert_visits(conn, run_id, &z.visits)?;
    let mut od = conn.prepare_cached(
        "INSERT INTO od_movements (run_id, start_s, end_s, origin, destination, class, count)
         VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7)",
    )?;
    for m in &z.movements {
        od.execute(params![
            run_id,
            m.start_s,
            m.end_s,
            m.origin,
            m.destination,
            m.class,
            m.count
        ])?;
    }
    let mut row = conn.prepare_cached(
        "INSERT INTO zone_intervals (run_id, zone, start_s, end_s, occupancy_pct, queue_max,
                                     queue_mean, queue_max_m)
         VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8)",
    )?;
    for r in &z.intervals {
        row.execute(params![
            run_id,
            r.zone,
            r.start_s,
            r.end_s,
            r.occupancy_pct,
            r.queue_max,
            r.queue_mean,
            r.queue_max_m
        ])?;
    }
    Ok(())
}

/// Inserts zone visits for run `run_id` (inside the caller's transaction).
pub(crate) fn insert_visits(
    conn: &Connection,
    run_id: i64,
    visits: &[ZoneVisit],
) -> rusqlite::Result<()> {
    let mut visit = conn.prepare_cached(
        "INSERT INTO zone_visits (run_id, track_id, zone, enter_frame, leave_frame, enter_s,
                                  leave_s, dwell_s) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8)",
    )?;
    for v in visits {
        visit.execute(params![
            run_id,
            v.track_id,
            v.zone,
            v.enter_frame,
            v.leave_frame,
            v.enter_s,
            v.leave_s,
            v.dwell_s
        ])?;
    }
    Ok(())
}
