//! TLS to the PostgreSQL server, with libpq's `sslmode` meanings.
//!
//! The `postgres` crate parses `sslmode=disable|prefer|require` and needs a TLS connector to use
//! it; it does not know libpq's `verify-ca`, `verify-full` or `sslrootcert`. [`PgTarget::parse`]
//! takes those out of the URL (or `key=value` string) first, and builds the connector
//! (`native-tls`: the system's OpenSSL on Linux) to match:
//!
//! | `sslmode` | TLS | server certificate |
//! |---|---|---|
//! | `disable` | never | - |
//! | `prefer` (default) | when the server offers it | not checked |
//! | `require` | always | not checked (checked as `verify-ca` when `sslrootcert` is given) |
//! | `verify-ca` | always | signed by `sslrootcert` (else the system's roots) |
//! | `verify-full` | always | as `verify-ca`, and issued for the host connected to |
//!
//! `prefer` and `require` without a root certificate encrypt but do not authenticate the
//! server, as in libpq: use `verify-full` across networks you do not control.

use std::path::PathBuf;

/// What the URL asked for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Check {
    /// Encrypt if asked, accept any certificate.
    None,
    /// The certificate's chain must lead to a trusted root.
    Chain,
    /// The chain, and the host name.
    ChainAndHost,
}

/// Why a connection string was refused.
#[derive(Debug)]
pub(crate) enum TargetError {
    /// The `postgres` crate's parse error.
    Parse(postgres::Error),
    /// The root certificate or the TLS library.
    Tls(String),
}

impl std::fmt::Display for TargetError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TargetError::Parse(e) => write!(f, "{e}"),
            TargetError::Tls(m) => f.write_str(m),
        }
    }
}

impl TargetError {
    /// As the store's error for the URL `shown` (its password left out).
    pub(crate) fn into_sink_error(self, shown: &str) -> crate::sink::SinkError {
        match self {
            TargetError::Parse(source) => crate::sink::SinkError::Postgres {
                url: shown.to_string(),
                source,
            },
            TargetError::Tls(message) => crate::sink::SinkError::Usage {
                path: shown.into(),
                message,
            },
        }
    }
}

/// A parsed connection target: the client configuration and the TLS connector it uses.
#[derive(Clone)]
pub(crate) struct PgTarget {
    pub(crate) config: postgres::Config,
    connector: postgres_native_tls::MakeTlsConnector,
}

impl PgTarget {
    /// Parses a `postgres://` URL or a `key=value` connection string, with libpq's
    /// `sslmode=verify-ca|verify-full` and `sslrootcert=FILE` (see the module documentation).
    ///
    /// # Errors
    /// [`TargetError::Parse`] from the `postgres` crate; [`TargetError::Tls`] naming an
    /// unreadable or invalid root certificate, or the TLS library's problem.
    pub(crate) fn parse(url: &str) -> Result<Self, TargetError> {
        let (rest, mode, rootcert) = take_tls_params(url);
        let mut config: postgres::Config = rest.parse().map_err(TargetError::Parse)?;
        let check = match mode.as_deref() {
            Some("verify-full") => Check::ChainAndHost,
            Some("verify-ca") => Check::Chain,
            _ if rootcert.is_some()
                && config.get_ssl_mode() == postgres::config::SslMode::Require =>
            {
                Check::Chain
            }
            _ => Check::None,
        };
        if check != Check::None {
            config.ssl_mode(postgres::config::SslMode::Require);
        }
        let mut builder = native_tls::TlsConnector::builder();
        builder
            .danger_accept_invalid_certs(check == Check::None)
            .danger_accept_invalid_hostnames(check != Check::ChainAndHost);
        if let Some(path) = rootcert {
            let pem = std::fs::read(&path)
                .map_err(|e| TargetError::Tls(format!("sslrootcert {}: {e}", path.display())))?;
            let cert = native_tls::Certificate::from_pem(&pem).map_err(|e| {
                TargetError::Tls(format!(
                    "sslrootcert {}: not a PEM certificate: {e}",
                    path.display()
                ))
            })?;
            builder.add_root_certificate(cert);
        }
        let tls = builder
            .build()
            .map_err(|e| TargetError::Tls(format!("TLS: {e}")))?;
        Ok(PgTarget {
            config,
            connector: postgres_native_tls::MakeTlsConnector::new(tls),
        })
    }

    /// Opens a connection.
    pub(crate) fn connect(&self) -> Result<postgres::Client, postgres::Error> {
        self.config.connect(self.connector.clone())
    }
}

/// Splits `sslmode` (only when it is `verify-ca` or `verify-full`, which the `postgres` crate
/// refuses) and `sslrootcert` off a URL's query or a `key=value` string. Returns the rest, the
/// mode taken and the root certificate's path.
fn take_tls_params(url: &str) -> (String, Option<String>, Option<PathBuf>) {
    let mut mode = None;
    let mut rootcert = None;
    let mut take = |key: &str, value: &str| match key {
        "sslmode" if matches!(value, "verify-ca" | "verify-full") => {
            mode = Some(value.to_string());
            true
        }
        "sslrootcert" => {
            rootcert = Some(PathBuf::from(value));
            true
        }
        _ => false,
    };
    if url.starts_with("postgres://") || url.starts_with("postgresql://") {
        let Some((base, query)) = url.split_once('?') else {
            return (url.to_string(), None, None);
        };
        let kept: Vec<&str> = query
            .split('&')
            .filter(|pair| {
                let (k, v) = pair.split_once('=').unwrap_or((pair, ""));
                !take(k, &percent_decode(v))
            })
            .collect();
        let rest = if kept.is_empty() {
            base.to_string()
        } else {
            format!("{base}?{}", kept.join("&"))
        };
        (rest, mode, rootcert)
    } else {
        let kept: Vec<&str> = url
            .split_whitespace()
            .filter(|pair| {
                let (k, v) = pair.split_once('=').unwrap_or((pair, ""));
                !take(k.trim(), v.trim_matches('\''))
            })
            .collect();
        (kept.join(" "), mode, rootcert)
    }
}

/// `%XX` escapes of a URL query value (others left as they are).
fn percent_decode(s: &str) -> String {
    let bytes = s.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        let hex = bytes
            .get(i + 1..i + 3)
            .and_then(|h| std::str::from_utf8(h).ok())
            .and_then(|h| u8::from_str_radix(h, 16).ok());
        match (bytes[i], hex) {
            (b'%', Some(b)) => {
                out.push(b);
                i += 3;
            }
            (c, _) => {
                out.push(c);
                i += 1;
            }
        }
    }
    String::from_utf8_lossy(&out).into_owned()
}

#[cfg(test)]
mod tests {
    use super::*;
    use postgres::config::SslMode;

    #[test]
    fn libpq_modes_the_crate_refuses_are_taken_out_of_urls_and_key_value_strings() {
        let (rest, mode, cert) = take_tls_params(
            "postgres://u@db.example:5432/rw?application_name=x&sslmode=verify-full&sslrootcert=%2Fetc%2Fca.pem",
        );
        assert_eq!(rest, "postgres://u@db.example:5432/rw?application_name=x");
        assert_eq!(mode.as_deref(), Some("verify-full"));
        assert_eq!(cert, Some(PathBuf::from("/etc/ca.pem")));

        let (rest, mode, cert) = take_tls_params("host=db dbname=rw sslmode=verify-ca");
        assert_eq!(
            (rest.as_str(), mode.as_deref(), cert),
            ("host=db dbname=rw", Some("verify-ca"), None)
        );

        // What the crate knows stays for it to parse.
        let (rest, mode, _) = take_tls_params("postgres://db/rw?sslmode=require");
        assert_eq!(
            (rest.as_str(), mode),
            ("postgres://db/rw?sslmode=require", None)
        );
        let (rest, _, _) = take_tls_params("postgres://db/rw?sslrootcert=ca.pem");
        assert_eq!(rest, "postgres://db/rw");
    }

    #[test]
    fn verifying_modes_require_tls_and_the_others_keep_the_urls_mode() {
        let target = PgTarget::parse("postgres://db/rw?sslmode=verify-full").unwrap();
        assert_eq!(target.config.get_ssl_mode(), SslMode::Require);
        let target = PgTarget::parse("postgres://db/rw").unwrap();
        assert_eq!(target.config.get_ssl_mode(), SslMode::Prefer);
        let target = PgTarget::parse("postgres://db/rw?sslmode=disable").unwrap();
        assert_eq!(target.config.get_ssl_mode(), SslMode::Disable);
    }

    #[test]
    fn a_missing_or_invalid_root_certificate_is_an_error_naming_the_file() {
        let err =
            PgTarget::parse("postgres://db/rw?sslmode=verify-ca&sslrootcert=/nonexistent/ca.pem")
                .err()
                .unwrap()
                .to_string();
        assert!(err.contains("/nonexistent/ca.pem"), "{err}");
        let dir = tempfile::tempdir().unwrap();
        let bad = dir.path().join("ca.pem");
        std::fs::write(&bad, "not a certificate").unwrap();
        let url = format!(
            "postgres://db/rw?sslmode=verify-ca&sslrootcert={}",
            bad.display()
        );
        let err = PgTarget::parse(&url).err().unwrap().to_string();
        assert!(err.contains("not a PEM certificate"), "{err}");
        assert!(PgTarget::parse("postgres://db/rw?sslmode=sometimes").is_err());
    }
}
