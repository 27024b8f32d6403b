//! TLS to PostgreSQL with libpq's `sslmode` meanings, against a real server with TLS on
//! (`roadwatch_testkit::pg_server::require_tls`: a certificate for `localhost` signed by a test
//! CA, served on 127.0.0.1). Each mode must encrypt or refuse exactly as documented in
//! `store/postgres/tls.rs`; a run written over TLS reads back whole.

#![cfg(feature = "postgres")]

mod sink_fixture;

use roadwatch_io::sink::{RunStatus, SqliteWriter};
use roadwatch_io::store::SqliteReader;
use roadwatch_io::store::postgres::{PgReader, PgWriter};
use roadwatch_testkit::pg_server;

/// Whether the reader's own connection is encrypted, from the server's side.
fn encrypted(reader: &mut PgReader) -> bool {
    reader
        .client()
        .query_one(
            "SELECT ssl FROM pg_stat_ssl WHERE pid = pg_backend_pid()",
            &[],
        )
        .unwrap()
        .get(0)
}

/// The error and its causes, as the CLI prints them.
fn chain(e: &dyn std::error::Error) -> String {
    let mut out = e.to_string();
    let mut next = e.source();
    while let Some(cause) = next {
        out = format!("{out}: {cause}");
        next = cause.source();
    }
    out
}

#[test]
fn each_sslmode_encrypts_or_refuses_as_libpq_does() {
    let Some(server) = pg_server::require_tls("store_postgres_tls") else {
        return;
    };
    server.create_db("tls");
    let ca = server.ca_file();
    let ca = ca.display();
    let open = |host: &str, query: &str| PgReader::open(&server.tls_url("tls", host, query));

    // Not asked: prefer (the default) takes TLS when the server offers it; disable never does.
    assert!(encrypted(&mut open("127.0.0.1", "").unwrap()));
    assert!(!encrypted(
        &mut open("127.0.0.1", "sslmode=disable").unwrap()
    ));
    // require encrypts and, without a root certificate, accepts the test CA's certificate.
    assert!(encrypted(
        &mut open("127.0.0.1", "sslmode=require").unwrap()
    ));

    // verify-ca: the chain must lead to the given root; the host name is not checked.
    let with_ca = format!("sslmode=verify-ca&sslrootcert={ca}");
    assert!(encrypted(&mut open("127.0.0.1", &with_ca).unwrap()));
    // Without it the system's roots do not know the test CA.
    let err = chain(&open("127.0.0.1", "sslmode=verify-ca").unwrap_err());
    assert!(
        err.contains("PostgreSQL store") && err.contains("certificate"),
        "{err}"
    );

    // verify-full: the host name must be the certificate's (localhost, not 127.0.0.1).
    let full = format!("sslmode=verify-full&sslrootcert={ca}");
    assert!(encrypted(&mut open("localhost", &full).unwrap()));
    let err = chain(&open("127.0.0.1", &full).unwrap_err());
    assert!(err.contains("certificate"), "{err}");
    // require with a root certificate checks the chain as verify-ca does.
    let strict = "sslmode=require&sslrootcert=/nonexistent/ca.pem";
    let err = chain(&open("127.0.0.1", strict).unwrap_err());
    assert!(err.contains("/nonexistent/ca.pem"), "{err}");
}

#[test]
fn a_run_written_over_verified_tls_has_the_rows_of_the_sqlite_store() {
    let Some(server) = pg_server::require_tls("store_postgres_tls") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("rw.db");
    let mut sqlite = SqliteWriter::create(&db).unwrap();
    sink_fixture::write_run(&mut sqlite, "a.y4m", RunStatus::Complete).unwrap();
    drop(sqlite);
    let sqlite = SqliteReader::open(&db).unwrap();
    let want = sqlite.run_rows(sqlite.runs().unwrap()[0].id).unwrap();

    server.create_db("tls_run");
    let url = server.tls_url(
        "tls_run",
        "localhost",
        &format!(
            "sslmode=verify-full&sslrootcert={}",
            server.ca_file().display()
        ),
    );
    let mut writer = PgWriter::create(&url).unwrap();
    sink_fixture::write_run(&mut writer, "a.y4m", RunStatus::Complete).unwrap();
    drop(writer);
    let mut reader = PgReader::open(&url).unwrap();
    assert!(encrypted(&mut reader));
    let runs = reader.runs().unwrap();
    assert_eq!(runs.len(), 1);
    assert_eq!(runs[0].status, RunStatus::Complete);
    assert_eq!(reader.run_rows(runs[0].id).unwrap(), want);
}
