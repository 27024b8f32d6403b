//! A throw-away PostgreSQL server for the store's tests: Debian's `postgresql` binaries
//! (`/usr/lib/postgresql/*/bin`), a fresh cluster in a temporary folder, reachable only through a
//! Unix socket in that folder (`listen_addresses=''`), stopped and removed when dropped.
//!
//! Run as root (CI), the cluster is made and run as the `postgres` system user (initdb refuses
//! root) through `runuser`. A test asks for one with [`require`]: without PostgreSQL installed it
//! is skipped with a message; under `CI=true` (CI installs it) the absence fails the test.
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
    match PgServer::start(bin) {
        Ok(s) => Some(s),
        Err(e) => panic!("{test}: cannot start a PostgreSQL test server: {e}"),
    }
}

impl PgServer {
    fn start(bin: PathBuf) -> Result<Self, String> {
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
        let server = PgServer {
            bin,
            dir,
            as_postgres,
        };
        if as_postgres {
            server.run("chown", &["postgres:", &server.path("")], false)?;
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

    /// The folder holding the socket.
    pub fn socket_dir(&self) -> &Path {
        &self.dir
    }

    /// Creates database `name` and returns its URL
    /// (`postgresql:///NAME?host=SOCKET_DIR&port=5432&user=roadwatch`).
    pub fn create_db(&self, name: &str) -> String {
        let dir = self.path("");
        let port = PORT.to_string();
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
            "postgresql:///{name}?host={}&port={PORT}&user={USER}",
            self.dir.display()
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
        let opts = format!(
            "-k {} -p {PORT} -c listen_addresses='' -c fsync=off -c full_page_writes=off \
              -c max_connections=60",
            self.path("")
        );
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
