//! Storing a run's zones and gaps in the PostgreSQL store: the tables `zone_visits`,
//! `od_movements`, `zone_intervals` of [`PG_MEASURES_SQL`](super::PG_MEASURES_SQL) and `gaps` of
//! [`PG_LIVE_SQL`](super::PG_LIVE_SQL), written so that a transaction sent again stores each row
//! once.

use super::big;
use crate::source::StreamGap;
use roadwatch::zones::{ZoneReport, ZoneVisit};

/// Stores the zone rows of run `run_id` at its end: the visits not stored with a batch
/// ([`insert_visits`]), and the OD cells and zone intervals (deleted first, inside the caller's
/// transaction), so a re-sent transaction stores them once.
pub(crate) fn replace_zones(
    tx: &mut postgres::Transaction<'_>,
    run_id: i64,
    z: &ZoneReport,
) -> Result<(), postgres::Error> {
    for table in ["od_movements", "zone_intervals"] {
        tx.execute(
            &format!("DELETE FROM {table} WHERE run_id = $1"),
            &[&run_id],
        )?;
    }
    insert_visits(tx, run_id, &z.visits)?;
    let od = tx.prepare(
        "INSERT INTO od_movements (run_id, start_s, end_s, origin, destination, class, count)
         VALUES ($1, $2, $3, $4, $5, $6, $7)",
    )?;
    for m in &z.movements {
        tx.execute(
            &od,
            &[
                &run_id,
                &m.start_s,
                &m.end_s,
                &m.origin,
                &m.destination,
                &m.class,
                &big(m.count),
            ],
        )?;
    }
    let row = tx.prepare(
        "INSERT INTO zone_intervals (run_id, zone, start_s, end_s, occupancy_pct, queue_max,
                                     queue_mean, queue_max_m)
         VALUES ($1, $2, $3, $4, $5, $6, $7, $8)",
    )?;
    for r in &z.intervals {
        tx.execute(
            &row,
            &[
                &run_id,
                &r.zone,
                &r.start_s,
                &r.end_s,
                &r.occupancy_pct,
                &i64::from(r.queue_max),
                &r.queue_mean,
                &r.queue_max_m,
            ],
        )?;
    }
    Ok(())
}

/// Inserts the gap, or replaces the row of a gap given before with the same start frame (the gap
/// open at the end of a run may be given again once closed; a re-sent transaction).
pub(crate) fn upsert_gap(
    tx: &mut postgres::Transaction<'_>,
    run_id: i64,
    gap: &StreamGap,
) -> Result<(), postgres::Error> {
    tx.execute(
        "INSERT INTO gaps (run_id, start_utc, end_utc, start_frame, frames_missing, reason,
                           attempts, duration_s)
         VALUES ($1, $2, $3, $4, $5, $6, $7, $8)
         ON CONFLICT (run_id, start_frame) DO UPDATE SET
             start_utc = EXCLUDED.start_utc, end_utc = EXCLUDED.end_utc,
             frames_missing = EXCLUDED.frames_missing, reason = EXCLUDED.reason,
             attempts = EXCLUDED.attempts, duration_s = EXCLUDED.duration_s",
        &[
            &run_id,
            &gap.start_utc,
            &gap.end_utc,
            &big(gap.start_frame),
            &gap.frames_missing.map(big),
            &gap.reason,
            &i64::from(gap.attempts),
            &gap.duration_s,
        ],
    )?;
    Ok(())
}

/// Inserts zone visits of run `run_id`, each unless already stored (a visit is one track's stay
/// in one zone from one frame: `(track_id, zone, enter_frame)`), so that a re-sent transaction
/// stores each once.
pub(crate) fn insert_visits(
    tx: &mut postgres::Transaction<'_>,
    run_id: i64,
    visits: &[ZoneVisit],
) -> Result<(), postgres::Error> {
    if visits.is_empty() {
        return Ok(());
    }
    let visit = tx.prepare(
        "INSERT INTO zone_visits (run_id, track_id, zone, enter_frame, leave_frame, enter_s,
                                  leave_s, dwell_s)
         SELECT $1::BIGINT, $2::BIGINT, $3::TEXT, $4::BIGINT, $5::BIGINT,
                $6::DOUBLE PRECISION, $7::DOUBLE PRECISION, $8::DOUBLE PRECISION
         WHERE NOT EXISTS (SELECT 1 FROM zone_visits
                           WHERE run_id = $1 AND track_id = $2 AND zone = $3
                             AND enter_frame = $4)",
    )?;
    for v in visits {
        tx.execute(
            &visit,
            &[
                &run_id,
                &big(v.track_id),
                &v.zone,
                &big(v.enter_frame),
                &big(v.leave_frame),
                &v.enter_s,
                &v.leave_s,
                &v.dwell_s,
            ],
        )?;
    }
    Ok(())
}
