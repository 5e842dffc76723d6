//! How the server's Zenoh router is guarded against the hosts that reach its endpoint: TLS
//! (`--tls-cert`, `--tls-key`), mutual TLS (`--tls-client-ca`: agents must show a
//! certificate that CA signed), user/password authentication (`--zenoh-users`, Zenoh's
//! dictionary file) and Zenoh's own configuration file (`--zenoh-config`); and whether a
//! listen endpoint may face other hosts without `--insecure`.
//!
//! Everything here runs before a run starts (bad flags and unreadable files exit 2); the
//! router itself is configured from [`ServerSecurity::router_entries`] in `session.rs`.

use robot_agent::zenoh_config::{self, Entry, Pem, TlsEnd};
use std::path::PathBuf;

/// The server's Zenoh security flags; all empty: plain TCP, anyone who reaches the port
/// may join.
#[derive(Debug, Clone, Default)]
pub struct ServerSecurity {
    /// The router's certificate chain (PEM) for a `tls/` listen endpoint.
    pub tls_cert: Option<PathBuf>,
    /// Its private key (PEM).
    pub tls_key: Option<PathBuf>,
    /// Mutual TLS: the CA (PEM) agents' certificates must chain to; an agent without one
    /// is refused during the TLS handshake.
    pub tls_client_ca: Option<PathBuf>,
    /// User/password authentication: Zenoh's dictionary file, one `user:password` a line.
    pub users: Option<PathBuf>,
    /// Zenoh's own JSON5 configuration, merged under our keys.
    pub config: Option<PathBuf>,
}

/// What guards a listen endpoint, as the router will be configured.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Guard {
    /// The endpoint is `tls/`: the link is encrypted and the server proves who it is.
    pub tls: bool,
    /// Agents must show a certificate from the trusted CA.
    pub mtls: bool,
    /// Agents must know a user and its password.
    pub usrpwd: bool,
}

const TLS_KEYS: &str = "transport/link/tls";

impl ServerSecurity {
    /// Refuses flags that do not fit `listen` or each other, and files that cannot be read
    /// or hold the wrong thing, naming the flag and the path.
    pub fn check(&self, listen: &str) -> Result<(), String> {
        let pems = [
            ("--tls-cert", self.tls_cert.as_deref(), Pem::Certificate),
            ("--tls-key", self.tls_key.as_deref(), Pem::PrivateKey),
            (
                "--tls-client-ca",
                self.tls_client_ca.as_deref(),
                Pem::Certificate,
            ),
        ];
        zenoh_config::refuse_tls_flags_without_tls(&pems, "--listen", listen)?;
        zenoh_config::check_cert_and_key(self.tls_cert.as_deref(), self.tls_key.as_deref())?;
        if zenoh_config::is_tls(listen) && self.tls_cert.is_none() && self.config.is_none() {
            return Err(format!(
                "--listen {listen} needs the server's certificate and key: --tls-cert \
                 FILE --tls-key FILE (or a --zenoh-config setting {TLS_KEYS}/\
                 listen_certificate and listen_private_key)"
            ));
        }
        zenoh_config::check_pems(&pems)?;
        if let Some(u) = &self.users {
            zenoh_config::check_users("--zenoh-users", u)?;
        }
        zenoh_config::check_config_file("--zenoh-config", self.config.as_deref())
    }

    /// Every key the server sets on its router for `listen`: a router that listens there
    /// only (no scouting, no gossip, no outgoing connections, so it meets exactly the agents
    /// that connect to it), and the keys of the TLS and user/password flags.
    pub fn router_entries(&self, listen: &str) -> Vec<Entry> {
        const WHY: &str = "the server is a router that meets only the agents connecting to it";
        let mut out = vec![
            Entry::new("mode", "\"router\"", WHY),
            Entry::new(
                "listen/endpoints",
                format!("[{}]", zenoh_config::json_string(listen)),
                "--listen",
            ),
            Entry::new("connect/endpoints", "[]", WHY),
        ];
        out.extend(zenoh_config::scouting_off());
        out.extend(self.entries());
        out
    }

    /// The router's keys the TLS and user/password flags set.
    pub fn entries(&self) -> Vec<Entry> {
        let mut out = Vec::new();
        if let (Some(cert), Some(key)) = (&self.tls_cert, &self.tls_key) {
            out.extend(zenoh_config::own_certificate(TlsEnd::Listen, cert, key));
        }
        if let Some(ca) = &self.tls_client_ca {
            out.push(zenoh_config::trusted_ca(ca, "--tls-client-ca"));
            out.push(zenoh_config::mutual_tls("--tls-client-ca (mutual TLS)"));
        }
        if let Some(u) = &self.users {
            out.push(Entry::path(
                "transport/auth/usrpwd/dictionary_file",
                u,
                "--zenoh-users",
            ));
        }
        out
    }

    /// What will guard `listen`: the flags, and what a `--zenoh-config` file switches on
    /// (its TLS certificate, mutual TLS, a user dictionary). A build without Zenoh cannot
    /// read that file and counts the flags only (its run is refused anyway).
    pub fn guard(&self, listen: &str) -> Result<Guard, String> {
        let mut g = Guard {
            tls: zenoh_config::is_tls(listen),
            mtls: self.tls_client_ca.is_some(),
            usrpwd: self.users.is_some(),
        };
        #[cfg(feature = "zenoh")]
        if let Some(file) = &self.config {
            let c = zenoh_config::merged(Some(file), &self.router_entries(listen))?;
            let set = |k: &str| c.get_json(k).is_ok_and(|v| v != "null");
            if g.tls && !set("transport/link/tls/listen_certificate") {
                return Err(format!(
                    "--listen {listen} needs the server's certificate: neither --tls-cert nor \
                     --zenoh-config {} sets {TLS_KEYS}/listen_certificate",
                    file.display()
                ));
            }
            g.mtls |= c
                .get_json("transport/link/tls/enable_mtls")
                .is_ok_and(|v| v == "true");
            g.usrpwd |= set("transport/auth/usrpwd/dictionary_file");
        }
        g.mtls &= g.tls;
        Ok(g)
    }
}

/// A server told to listen where other hosts reach it refuses unless the link is TLS or
/// its agents authenticate (mutual TLS, user/password), or `insecure`: else anyone who
/// reaches the port could drive the robots. Allowed but weaker setups come back as a
/// warning to print: TLS without client authentication (anyone may still join), and
/// user/password over plain TCP (the wire is readable).
pub fn check_exposure(
    listen: &str,
    guard: Guard,
    insecure: bool,
) -> Result<Option<String>, String> {
    if insecure || super::is_loopback(listen) {
        return Ok(None);
    }
    match guard {
        Guard {
            tls: true,
            mtls: false,
            usrpwd: false,
        } => Ok(Some(format!(
            "warning: {listen} is TLS without client authentication: the link is encrypted, \
             but any host that reaches it can still join as any robot; add --tls-client-ca \
             (mutual TLS) or --zenoh-users"
        ))),
        Guard {
            tls: false,
            usrpwd: true,
            ..
        } => Ok(Some(format!(
            "warning: {listen} authenticates agents by user/password but is plain TCP: \
             everything on the wire (sensing, commands) is readable and a host on the path can \
             take over a joined connection; use tls/ for a network you do not trust"
        ))),
        Guard {
            tls: false,
            usrpwd: false,
            ..
        } => Err(format!(
            "refusing to listen on {listen}: a tcp/ endpoint without authentication lets any \
             host that reaches this port join as any robot, read every robot's sensing and send \
             commands. Listen on tls/HOST:PORT with --tls-cert, --tls-key and --tls-client-ca \
             (mutual TLS) or --zenoh-users, or on loopback (tcp/127.0.0.1:PORT, e.g. behind an \
             SSH tunnel or a VPN), or pass --insecure on a network you trust (docs/zenoh.md, \
             \"Threat model\")"
        )),
        _ => Ok(None),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const OPEN: Guard = Guard {
        tls: false,
        mtls: false,
        usrpwd: false,
    };

    #[test]
    fn only_loopback_listens_on_plain_tcp_without_insecure() {
        for l in [
            "tcp/127.0.0.1:7447",
            "tcp/127.8.0.1:1",
            "tcp/[::1]:7447",
            "tcp/localhost:9",
        ] {
            assert!(super::super::is_loopback(l), "{l}");
            assert_eq!(check_exposure(l, OPEN, false), Ok(None), "{l}");
        }
        for l in [
            "tcp/0.0.0.0:7447",
            "tcp/[::]:7447",
            "tcp/10.77.0.1:9",
            "tcp/example.org:1",
        ] {
            assert!(!super::super::is_loopback(l), "{l}");
            let e = check_exposure(l, OPEN, false).unwrap_err();
            assert!(e.contains("--insecure") && e.contains(l), "{e}");
            assert_eq!(check_exposure(l, OPEN, true), Ok(None), "{l}");
        }
    }

    #[test]
    fn tls_or_authentication_listens_beyond_loopback() {
        let l = "tls/10.77.0.1:7447";
        let mtls = Guard {
            tls: true,
            mtls: true,
            usrpwd: false,
        };
        assert_eq!(check_exposure(l, mtls, false), Ok(None));
        let tls_pw = Guard {
            usrpwd: true,
            ..mtls
        };
        assert_eq!(check_exposure(l, tls_pw, false), Ok(None));
        let tls_only = Guard { tls: true, ..OPEN };
        let w = check_exposure(l, tls_only, false).unwrap().unwrap();
        assert!(
            w.contains("any host") && w.contains("--tls-client-ca"),
            "{w}"
        );
        let tcp_pw = Guard {
            usrpwd: true,
            ..OPEN
        };
        let w = check_exposure("tcp/0.0.0.0:1", tcp_pw, false)
            .unwrap()
            .unwrap();
        assert!(w.contains("readable"), "{w}");
    }

    #[test]
    fn tls_flags_need_a_tls_endpoint_and_each_other() {
        let cert = Some(PathBuf::from("/nonexistent/c.pem"));
        let s = ServerSecurity {
            tls_cert: cert.clone(),
            ..Default::default()
        };
        let e = s.check("tcp/127.0.0.1:1").unwrap_err();
        assert!(
            e.contains("--tls-cert") && e.contains("tls/HOST:PORT"),
            "{e}"
        );
        let e = s.check("tls/127.0.0.1:1").unwrap_err();
        assert!(e.contains("--tls-key"), "{e}");
        let e = ServerSecurity::default()
            .check("tls/127.0.0.1:1")
            .unwrap_err();
        assert!(e.contains("--tls-cert FILE --tls-key FILE"), "{e}");
        let both = ServerSecurity {
            tls_cert: cert,
            tls_key: Some(PathBuf::from("/nonexistent/k.pem")),
            ..Default::default()
        };
        let e = both.check("tls/127.0.0.1:1").unwrap_err();
        assert!(e.starts_with("--tls-cert /nonexistent/c.pem"), "{e}");
        assert!(ServerSecurity::default().check("tcp/0.0.0.0:1").is_ok());
    }

    #[test]
    fn the_guard_follows_the_flags() {
        let s = ServerSecurity {
            tls_client_ca: Some("ca.pem".into()),
            users: Some("u.txt".into()),
            ..Default::default()
        };
        let g = s.guard("tls/0.0.0.0:1").unwrap();
        assert!(g.tls && g.mtls && g.usrpwd, "{g:?}");
        let keys: Vec<&str> = s.entries().iter().map(|e| e.key).collect();
        assert!(keys.contains(&"transport/link/tls/enable_mtls"), "{keys:?}");
        assert!(
            keys.contains(&"transport/auth/usrpwd/dictionary_file"),
            "{keys:?}"
        );
        assert_eq!(
            ServerSecurity::default().guard("tcp/0.0.0.0:1"),
            Ok(Guard::default())
        );
    }
}
