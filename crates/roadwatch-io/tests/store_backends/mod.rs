//! The store tests' backends: each test runs against a fresh SQLite file and, when PostgreSQL is
//! installed (feature `postgres`), a fresh database on a throw-away server
//! (`roadwatch_testkit::pg_server`: skipped with a message without PostgreSQL, a failure under
//! `CI=true`). Queries go through [`Watch`], which gives every row as text the same way for both.
#![allow(dead_code)]

use roadwatch::measures::MeasureContext;
use roadwatch::zones::ZoneContext;
use roadwatch_io::sink::{Sink, SqliteWriter};
use roadwatch_io::store::{Retention, SqliteReader};

/// A fresh, empty store of one backend.
pub struct Store {
    /// `sqlite` or `postgres`, for messages.
    pub name: &'static str,
    /// The file path or the URL.
    pub db: String,
    _dir: tempfile::TempDir,
    #[cfg(feature = "postgres")]
    _server: Option<roadwatch_testkit::pg_server::PgServer>,
}

/// A fresh store of every backend available: SQLite always, PostgreSQL when its server starts
/// (`test` names the test in the skip message).
pub fn stores(test: &str) -> Vec<Store> {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("store.db").to_string_lossy().into_owned();
    let mut out = vec![Store {
        name: "sqlite",
        db,
        _dir: dir,
        #[cfg(feature = "postgres")]
        _server: None,
    }];
    #[cfg(feature = "postgres")]
    if let Some(server) = roadwatch_testkit::pg_server::require(test) {
        let db = server.create_db("store");
        out.push(Store {
            name: "postgres",
            db,
            _dir: tempfile::tempdir().unwrap(),
            _server: Some(server),
        });
    }
    #[cfg(not(feature = "postgres"))]
    {
        use std::io::Write;
        let _ = writeln!(
            std::io::stderr().lock(),
            "skipped {test} on PostgreSQL: built without the postgres feature"
        );
    }
    out
}

impl Store {
    /// A writer of this store, with measures (and zones) when given, keeping per-frame rows for
    /// `retention`.
    pub fn writer(
        &self,
        measures: Option<MeasureContext>,
        zones: Option<ZoneContext>,
        retention: Retention,
    ) -> Box<dyn Sink> {
        #[cfg(feature = "postgres")]
        if self.name == "postgres" {
            let mut w = roadwatch_io::store::postgres::PgWriter::create(&self.db).unwrap();
            if let Some(m) = measures {
                w = w.with_measures(m).with_zones(zones);
            }
            return Box::new(w.with_retention(retention));
        }
        let mut w = SqliteWriter::create(&self.db).unwrap();
        if let Some(m) = measures {
            w = w.with_measures(m).with_zones(zones);
        }
        Box::new(w.with_retention(retention))
    }

    /// A second connection, to read the store (also while a writer writes it).
    pub fn watch(&self) -> Watch {
        #[cfg(feature = "postgres")]
        if self.name == "postgres" {
            return Watch::Postgres(
                roadwatch_io::store::postgres::PgReader::open(&self.db).unwrap(),
            );
        }
        Watch::Sqlite(SqliteReader::open(&self.db).unwrap())
    }
}

/// A reading connection to a [`Store`].
pub enum Watch {
    Sqlite(SqliteReader),
    #[cfg(feature = "postgres")]
    Postgres(roadwatch_io::store::postgres::PgReader),
}

impl Watch {
    /// The rows of `sql`, each as its cells joined by a space (`NULL` for a null; integers,
    /// floats as Rust prints an `i64`, an `f64`; text as is). Integers must be `BIGINT` in
    /// PostgreSQL (`CAST(SUM(x) AS BIGINT)`).
    pub fn rows(&mut self, sql: &str) -> Vec<String> {
        match self {
            Watch::Sqlite(r) => {
                use rusqlite::types::ValueRef;
                let mut stmt = r.connection().prepare(sql).unwrap();
                let n = stmt.column_count();
                stmt.query_map([], |row| {
                    Ok((0..n)
                        .map(|i| match row.get_ref(i).unwrap() {
                            ValueRef::Null => "NULL".to_string(),
                            ValueRef::Integer(v) => v.to_string(),
                            ValueRef::Real(v) => v.to_string(),
                            ValueRef::Text(t) => String::from_utf8_lossy(t).into_owned(),
                            ValueRef::Blob(_) => "BLOB".to_string(),
                        })
                        .collect::<Vec<_>>()
                        .join(" "))
                })
                .unwrap()
                .collect::<Result<_, _>>()
                .unwrap()
            }
            #[cfg(feature = "postgres")]
            Watch::Postgres(r) => {
                use postgres::types::Type;
                let rows = r.client().query(sql, &[]).unwrap();
                rows.iter()
                    .map(|row| {
                        (0..row.len())
                            .map(|i| {
                                let t = row.columns()[i].type_();
                                let cell = if *t == Type::INT8 {
                                    row.get::<_, Option<i64>>(i).map(|v| v.to_string())
                                } else if *t == Type::FLOAT8 {
                                    row.get::<_, Option<f64>>(i).map(|v| v.to_string())
                                } else if *t == Type::TEXT {
                                    row.get::<_, Option<String>>(i)
                                } else {
                                    panic!("{sql}: column {i} is {t}, not BIGINT/FLOAT8/TEXT")
                                };
                                cell.unwrap_or_else(|| "NULL".to_string())
                            })
                            .collect::<Vec<_>>()
                            .join(" ")
                    })
                    .collect()
            }
        }
    }

    /// The one integer `sql` gives.
    pub fn int(&mut self, sql: &str) -> i64 {
        let rows = self.rows(sql);
        assert_eq!(rows.len(), 1, "{sql}: {rows:?}");
        rows[0]
            .parse()
            .unwrap_or_else(|e| panic!("{sql}: {rows:?}: {e}"))
    }

    /// The one float `sql` gives.
    pub fn float(&mut self, sql: &str) -> f64 {
        let rows = self.rows(sql);
        assert_eq!(rows.len(), 1, "{sql}: {rows:?}");
        rows[0]
            .parse()
            .unwrap_or_else(|e| panic!("{sql}: {rows:?}: {e}"))
    }

    /// `COUNT(*)` of `table`.
    pub fn count(&mut self, table: &str) -> u64 {
        self.int(&format!("SELECT COUNT(*) FROM {table}")) as u64
    }

    /// The run's rows of the per-frame tables, then of the gaps, measures and zones (see
    /// `SqliteReader::run_rows`, `measure_rows`): the same text for both backends.
    pub fn run_rows(&mut self, run_id: i64) -> (Vec<String>, Vec<String>) {
        match self {
            Watch::Sqlite(r) => (r.run_rows(run_id).unwrap(), r.measure_rows(run_id).unwrap()),
            #[cfg(feature = "postgres")]
            Watch::Postgres(r) => (r.run_rows(run_id).unwrap(), r.measure_rows(run_id).unwrap()),
        }
    }
}
