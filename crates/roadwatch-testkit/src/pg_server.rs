//! A throw-away PostgreSQL server for the store's tests: Debian's `postgresql` binaries
//! (`/usr/lib/postgresql/*/bin`), a fresh cluster in a temporary folder, reachable only through a
//! Unix socket in that folder (`listen_addresses=''`), stopped and removed when dropped.
//!
//! Run as root (CI), the cluster is made and run as the `postgres` system user (initdb refuses
//! root) through `runuser`. A test asks for one with [`require`]: without PostgreSQL installed it
//! is skipped with a message; under `CI=true` (CI installs it) the absence fails the test.
//!
//! [`require_tls`] starts one that also listens on 127.0.0.1 with TLS on: a certificate for
//! `localhost` signed by a test CA of its own ([`PgServer::ca_file`]), made with the `openssl`
//! command.
//!
//! ```no_run
//! let Some(server) = roadwatch_testkit::pg_server::require("my_test") else { return };
//! let url = server.create_db("t1");
//! assert!(url.starts_with("postgresql://"));
//! ```

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};

/// The superuser of the test clusters (trust authentication over the socket).
pub const USER: &str = "roadwatch";

/// The socket's port number (it only names the socket file: each cluster has its own folder).
const PORT: u16 = 5432;

/// A running test server (stopped and deleted on drop).
#[derive(Debug)]
pub struct PgServer {
    bin: PathBuf,
    dir: PathBuf,
    as_postgres: bool,
    /// The TCP port on 127.0.0.1 of a server with TLS on ([`require_tls`]).
    tls_port: Option<u16>,
}

/// The newest installed PostgreSQL's binary folder, if any.
pub fn binaries() -> Option<PathBuf> {
    let mut found: Vec<(u32, PathBuf)> = std::fs::read_dir("/usr/lib/postgresql")
        .ok()?
        .filter_map(|e| e.ok())
        .filter_map(|e| {
            let version = e.file_name().to_str()?.parse::<u32>().ok()?;
            let bin = e.path().join("bin");
            bin.join("initdb").is_file().then_some((version, bin))
        })
        .collect();
    found.sort();
    found.pop().map(|(_, b)| b)
}

fn is_root() -> bool {
    Command::new("id")
        .arg("-u")
        .output()
        .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "0")
}

/// Starts a server, or skips (`None`, with a message naming `test`) when PostgreSQL is not
/// installed; under `CI=true` a missing PostgreSQL or a server that does not start panics.
pub fn require(test: &str) -> Option<PgServer> {
    start_for(test, false)
}

/// As [`require`], for a server that also accepts TLS connections on 127.0.0.1
/// ([`PgServer::tls_url`]); needs the `openssl` command.
pub fn require_tls(test: &str) -> Option<PgServer> {
    start_for(test, true)
}

fn start_for(test: &str, tls: bool) -> Option<PgServer> {
    let ci = std::env::var("CI").is_ok_and(|v| v == "true");
    let Some(bin) = binaries() else {
        if ci {
            panic!("{test}: PostgreSQL is not installed (/usr/lib/postgresql/*/bin), and CI=true");
        }
        let _ = writeln!(
            std::io::stderr().lock(),
            "skipped {test}: PostgreSQL is not installed (apt-get install postgresql)"
        );
        return None;
    };
    match PgServer::start(bin, tls) {
        Ok(s) => Some(s),
        Err(e) => panic!("{test}: cannot start a PostgreSQL test server: {e}"),
    }
}

impl PgServer {
    fn start(bin: PathBuf, tls: bool) -> Result<Self, String> {
        static N: AtomicU32 = AtomicU32::new(0);
        let as_postgres = is_root();
        // As root the cluster belongs to `postgres`, who may not reach a private TMPDIR.
        let tmp = if as_postgres {
            PathBuf::from("/tmp")
        } else {
            std::env::temp_dir()
        };
        let dir = tmp.join(format!(
            "roadwatch-pg-{}-{}",
            std::process::id(),
            N.fetch_add(1, Ordering::SeqCst)
        ));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        let tls_port = if tls {
            let port = std::net::TcpListener::bind("127.0.0.1:0")
                .and_then(|l| l.local_addr())
                .map_err(|e| format!("no free port: {e}"))?
                .port();
            Some(port)
        } else {
            None
        };
        let server = PgServer {
            bin,
            dir,
            as_postgres,
            tls_port,
        };
        if tls {
            server.make_certificates()?;
        }
        if as_postgres {
            server.run("chown", &["-R", "postgres:", &server.path("")], false)?;
        }
        let data = server.path("data");
        server.run(
            "initdb",
            &[
                "-D",
                &data,
                "-U",
                USER,
                "--auth=trust",
                "-E",
                "UTF8",
                "--no-sync",
            ],
            true,
        )?;
        server.pg_ctl_start()?;
        Ok(server)
    }

    fn path(&self, name: &str) -> String {
        self.dir.join(name).to_string_lossy().into_owned()
    }

    /// Runs a PostgreSQL binary (`pg`) or a system command, as `postgres` when root.
    fn run(&self, program: &str, args: &[&str], pg: bool) -> Result<(), String> {
        let exe = if pg {
            self.bin.join(program)
        } else {
            PathBuf::from(program)
        };
        let mut cmd = if self.as_postgres && pg {
            let mut c = Command::new("runuser");
            c.args(["-u", "postgres", "--"]).arg(&exe);
            c
        } else {
            Command::new(&exe)
        };
        let out = cmd
            .args(args)
            .current_dir(&self.dir)
            .stdin(Stdio::null())
            .output()
            .map_err(|e| format!("{}: {e}", exe.display()))?;
        if out.status.success() {
            Ok(())
        } else {
            Err(format!(
                "{} {}: {}{}",
                exe.display(),
                args.join(" "),
                String::from_utf8_lossy(&out.stderr),
                String::from_utf8_lossy(&out.stdout)
            ))
        }
    }

    /// A test CA (`ca.crt`) and the server's key and certificate for `localhost` signed by it.
    fn make_certificates(&self) -> Result<(), String> {
        let days = "2";
        self.run(
            "openssl",
            &[
                "req",
                "-x509",
                "-newkey",
                "rsa:2048",
                "-nodes",
                "-days",
                days,
                "-subj",
                "/CN=roadwatch test CA",
                "-keyout",
                "ca.key",
                "-out",
                "ca.crt",
            ],
            false,
        )?;
        self.run(
            "openssl",
            &[
                "req",
                "-newkey",
                "rsa:2048",
                "-nodes",
                "-subj",
                "/CN=localhost",
                "-keyout",
                "server.key",
                "-out",
                "server.csr",
            ],
            false,
        )?;
        std::fs::write(self.dir.join("san.ext"), "subjectAltName=DNS:localhost\n")
            .map_err(|e| format!("san.ext: {e}"))?;
        self.run(
            "openssl",
            &[
                "x509",
                "-req",
                "-in",
                "server.csr",
                "-CA",
                "ca.crt",
                "-CAkey",
                "ca.key",
                "-CAcreateserial",
                "-days",
                days,
                "-extfile",
                "san.ext",
                "-out",
                "server.crt",
            ],
            false,
        )?;
        self.run("chmod", &["600", "server.key"], false)
    }

    /// The test CA's certificate (PEM) of a [`require_tls`] server.
    pub fn ca_file(&self) -> PathBuf {
        self.dir.join("ca.crt")
    }

    /// The URL of database `name` over TCP with TLS on: `postgresql://roadwatch@HOST:PORT/NAME`
    /// and `query` (for example `sslmode=verify-full&sslrootcert=...`). `host` is `localhost`
    /// (the certificate's name) or `127.0.0.1` (not in it). Panics for a server without TLS.
    pub fn tls_url(&self, name: &str, host: &str, query: &str) -> String {
        let port = self
            .tls_port
            .expect("tls_url: the server was not started with require_tls");
        format!("postgresql://{USER}@{host}:{port}/{name}?{query}")
    }

    /// The folder holding the socket.
    pub fn socket_dir(&self) -> &Path {
        &self.dir
    }

    /// Creates database `name` and returns its URL
    /// (`postgresql:///NAME?host=SOCKET_DIR&port=5432&user=roadwatch`).
    pub fn create_db(&self, name: &str) -> String {
        let dir = self.path("");
        let port = self.tls_port.unwrap_or(PORT).to_string();
        if let Err(e) = self.run(
            "createdb",
            &["-h", &dir, "-p", &port, "-U", USER, name],
            true,
        ) {
            panic!("cannot create test database {name}: {e}");
        }
        self.url(name)
    }

    /// The URL of database `name`.
    pub fn url(&self, name: &str) -> String {
        format!(
            "postgresql:///{name}?host={}&port={}&user={USER}",
            self.dir.display(),
            self.tls_port.unwrap_or(PORT)
        )
    }

    /// Stops the server at once (`pg_ctl stop -m immediate`), as a crash would; [`PgServer::restart`]
    /// starts it again on the same data.
    pub fn stop(&self) {
        let _ = self.run(
            "pg_ctl",
            &["-D", &self.path("data"), "-m", "immediate", "-w", "stop"],
            true,
        );
    }

    /// Starts the server again after [`PgServer::stop`].
    pub fn restart(&self) {
        if let Err(e) = self.pg_ctl_start() {
            panic!("cannot restart the PostgreSQL test server: {e}");
        }
    }

    /// `pg_ctl start`, waiting until the server accepts connections. `fsync` and
    /// `full_page_writes` are off (a test server: the machine does not crash), but
    /// `synchronous_commit` stays on, so a commit survives [`PgServer::stop`] as it would a
    /// server crash.
    fn pg_ctl_start(&self) -> Result<(), String> {
        let dir = self.dir.display();
        // The port also names the socket file, in this cluster's own folder.
        let listen = match self.tls_port {
            None => format!("-p {PORT} -c listen_addresses=''"),
            Some(port) => format!(
                "-p {port} -c listen_addresses=127.0.0.1 -c ssl=on \
                 -c ssl_cert_file={dir}/server.crt -c ssl_key_file={dir}/server.key"
            ),
        };
        let opts =
            format!("-k {dir} {listen} -c fsync=off -c full_page_writes=off -c max_connections=60");
        self.run(
            "pg_ctl",
            &[
                "-D",
                &self.path("data"),
                "-o",
                &opts,
                "-l",
                &self.path("log"),
                "-w",
                "-t",
                "60",
                "start",
            ],
            true,
        )
    }
}

impl Drop for PgServer {
    fn drop(&mut self) {
        self.stop();
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}
