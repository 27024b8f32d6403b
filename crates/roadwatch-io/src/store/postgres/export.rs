//! A run of a PostgreSQL store copied into an SQLite file of the same schema, so that whatever
//! reads SQLite stores (`roadwatch report`, `roadwatch serve --db`) reads a PostgreSQL run too.
//!
//! Every table of the SQLite schema is copied, column by column, from the rows of that run
//! (`runs` by `id`, the others by `run_id`). The two stores have the same tables and columns (the
//! test `postgres_has_every_table_view_and_column_of_sqlite` holds it), so the copy is whole;
//! PostgreSQL's types map back as the writer mapped them (`BIGINT`/`INTEGER` to integers,
//! `DOUBLE PRECISION` to reals, `BOOLEAN` to 0/1, `TEXT` as it is).

use std::path::Path;
use std::time::Duration;

use postgres::types::Type;
use rusqlite::types::Value;

use super::{PgReader, redact};
use crate::sink::SinkError;
use crate::store::schema::open_for_writing;

/// Copies run `run_id` (default: the newest) of the PostgreSQL store at `url` into a new SQLite
/// store at `path`; returns the run's id (the same in both).
///
/// # Errors
/// The PostgreSQL or SQLite error naming its store; [`SinkError::Usage`] when the store holds no
/// such run, or a column has a type the store never writes.
pub fn copy_run_to_sqlite(url: &str, run_id: Option<i64>, path: &Path) -> Result<i64, SinkError> {
    let shown = redact(url);
    let mut reader = PgReader::open(url)?;
    let runs = reader.runs()?;
    let usage = |message: String| SinkError::Usage {
        path: shown.clone().into(),
        message,
    };
    let id = match run_id {
        Some(id) if runs.iter().any(|r| r.id == id) => id,
        Some(id) => return Err(usage(format!("no run {id}"))),
        None => runs
            .last()
            .map(|r| r.id)
            .ok_or_else(|| usage("the database holds no run".into()))?,
    };
    let sqlite_err = |e: rusqlite::Error| SinkError::Sqlite {
        path: path.to_path_buf(),
        source: e,
    };
    let mut conn = open_for_writing(path, Duration::from_secs(5))?;
    let tables: Vec<String> = conn
        .prepare("SELECT name FROM sqlite_master WHERE type = 'table' ORDER BY rowid")
        .and_then(|mut s| s.query_map([], |r| r.get(0))?.collect())
        .map_err(sqlite_err)?;
    let tx = conn.transaction().map_err(sqlite_err)?;
    for table in &tables {
        let columns: Vec<String> = tx
            .prepare(&format!("SELECT name FROM pragma_table_info('{table}')"))
            .and_then(|mut s| s.query_map([], |r| r.get(0))?.collect())
            .map_err(sqlite_err)?;
        let key = if table == "runs" { "id" } else { "run_id" };
        if !columns.iter().any(|c| c == key) {
            continue;
        }
        let list = columns.join(", ");
        let rows = reader
            .client()
            .query(
                &format!("SELECT {list} FROM {table} WHERE {key} = $1"),
                &[&id],
            )
            .map_err(|source| SinkError::Postgres {
                url: shown.clone(),
                source,
            })?;
        let marks = vec!["?"; columns.len()].join(", ");
        let mut insert = tx
            .prepare(&format!("INSERT INTO {table} ({list}) VALUES ({marks})"))
            .map_err(sqlite_err)?;
        for row in &rows {
            let values = (0..columns.len())
                .map(|i| sqlite_value(row, i))
                .collect::<Result<Vec<Value>, String>>()
                .map_err(|m| usage(format!("{table}: {m}")))?;
            insert
                .execute(rusqlite::params_from_iter(values))
                .map_err(sqlite_err)?;
        }
    }
    tx.commit().map_err(sqlite_err)?;
    Ok(id)
}

/// Column `i` of a PostgreSQL row as the SQLite store holds it.
fn sqlite_value(row: &postgres::Row, i: usize) -> Result<Value, String> {
    let ty = row.columns()[i].type_();
    let value = if *ty == Type::INT8 {
        row.try_get::<_, Option<i64>>(i)
            .map(|v| v.map(Value::Integer))
    } else if *ty == Type::INT4 {
        row.try_get::<_, Option<i32>>(i)
            .map(|v| v.map(|v| Value::Integer(v.into())))
    } else if *ty == Type::INT2 {
        row.try_get::<_, Option<i16>>(i)
            .map(|v| v.map(|v| Value::Integer(v.into())))
    } else if *ty == Type::FLOAT8 {
        row.try_get::<_, Option<f64>>(i).map(|v| v.map(Value::Real))
    } else if *ty == Type::FLOAT4 {
        row.try_get::<_, Option<f32>>(i)
            .map(|v| v.map(|v| Value::Real(v.into())))
    } else if *ty == Type::BOOL {
        row.try_get::<_, Option<bool>>(i)
            .map(|v| v.map(|v| Value::Integer(v.into())))
    } else if *ty == Type::TEXT || *ty == Type::VARCHAR {
        row.try_get::<_, Option<String>>(i)
            .map(|v| v.map(Value::Text))
    } else if *ty == Type::BYTEA {
        row.try_get::<_, Option<Vec<u8>>>(i)
            .map(|v| v.map(Value::Blob))
    } else {
        return Err(format!(
            "column {} has type {ty}, which the store never writes",
            row.columns()[i].name()
        ));
    };
    value
        .map(|v| v.unwrap_or(Value::Null))
        .map_err(|e| format!("column {}: {e}", row.columns()[i].name()))
}
