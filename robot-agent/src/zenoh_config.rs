//! A Zenoh session's configuration, shared by the agent's client and the server's router:
//! the keys rendezvous requires (its mode, its endpoints, no scouting, and the TLS files and
//! credentials its flags name) laid over Zenoh's own JSON5 file (`--zenoh-config`), so every
//! Zenoh option is reachable and none of ours is silently replaced.
//!
//! The file checks (PEM files, the user/password dictionary) need no Zenoh and run in every
//! build, before a run starts; the merge itself needs the cargo feature `zenoh`.

use std::path::Path;

/// One key rendezvous sets, and why, for the error when a `--zenoh-config` file sets it
/// otherwise.
#[derive(Debug, Clone)]
pub struct Entry {
    /// Zenoh's key path, e.g. `transport/link/tls/listen_certificate`.
    pub key: &'static str,
    /// Its value in JSON5.
    pub value: String,
    /// Where it comes from: the flag that gave it, or what the run needs it for.
    pub why: &'static str,
    /// Its value is never printed (a password).
    pub secret: bool,
}

impl Entry {
    pub fn new(key: &'static str, value: impl Into<String>, why: &'static str) -> Self {
        Self {
            key,
            value: value.into(),
            why,
            secret: false,
        }
    }

    /// A file's path, as the JSON string Zenoh reads it from.
    pub fn path(key: &'static str, path: &Path, why: &'static str) -> Self {
        Self::new(key, json_string(&path.to_string_lossy()), why)
    }

    /// A secret string (a password): set, but never shown in an error.
    pub fn secret(key: &'static str, value: &str, why: &'static str) -> Self {
        Self {
            secret: true,
            ..Self::new(key, json_string(value), why)
        }
    }
}

/// Which end of its TLS links a side is: Zenoh names the keys of its own certificate after it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TlsEnd {
    /// The server's router, listening.
    Listen,
    /// An agent, connecting.
    Connect,
}

/// The keys of a side's own certificate and key (`--tls-cert`, `--tls-key`), on its `end`.
pub fn own_certificate(end: TlsEnd, cert: &Path, key: &Path) -> [Entry; 2] {
    let (cert_key, key_key) = match end {
        TlsEnd::Listen => (
            "transport/link/tls/listen_certificate",
            "transport/link/tls/listen_private_key",
        ),
        TlsEnd::Connect => (
            "transport/link/tls/connect_certificate",
            "transport/link/tls/connect_private_key",
        ),
    };
    [
        Entry::path(cert_key, cert, "--tls-cert"),
        Entry::path(key_key, key, "--tls-key"),
    ]
}

/// The CA (given with `flag`) the other end's certificate must chain to.
pub fn trusted_ca(ca: &Path, flag: &'static str) -> Entry {
    Entry::path("transport/link/tls/root_ca_certificate", ca, flag)
}

/// Mutual TLS on: both ends show a certificate; `why` names the flag that asks for it.
pub fn mutual_tls(why: &'static str) -> Entry {
    Entry::new("transport/link/tls/enable_mtls", "true", why)
}

/// Multicast scouting and gossip off: server and agents meet only at the endpoints given.
pub fn scouting_off() -> [Entry; 2] {
    const WHY: &str = "server and agents meet only at the endpoints given, nothing discovered";
    [
        Entry::new("scouting/multicast/enabled", "false", WHY),
        Entry::new("scouting/gossip/enabled", "false", WHY),
    ]
}

/// `s` as a JSON string literal (JSON5 reads JSON).
pub fn json_string(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            c if (c as u32) < 0x20 => out.push_str(&format!("\\u{:04x}", c as u32)),
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

/// What a PEM file given on the command line must hold.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pem {
    /// One or more certificates (a chain, or the CA to trust).
    Certificate,
    /// A private key (PKCS#8, PKCS#1 RSA or SEC1 EC).
    PrivateKey,
}

impl Pem {
    fn holds(self, text: &str) -> bool {
        match self {
            Pem::Certificate => text.contains("-----BEGIN CERTIFICATE-----"),
            Pem::PrivateKey => text
                .lines()
                .any(|l| l.starts_with("-----BEGIN ") && l.ends_with("PRIVATE KEY-----")),
        }
    }

    fn name(self) -> &'static str {
        match self {
            Pem::Certificate => "certificate (-----BEGIN CERTIFICATE-----)",
            Pem::PrivateKey => "private key (-----BEGIN ... PRIVATE KEY-----)",
        }
    }
}

/// A PEM file or a dictionary is a few kilobytes; a bigger one is the wrong file.
const SMALL_FILE_MAX: u64 = 1 << 20;

/// The text of a small regular file given with `flag`; the error names flag and path.
fn read_small(flag: &str, path: &Path) -> Result<String, String> {
    let shown = path.display();
    let meta = std::fs::metadata(path).map_err(|e| format!("{flag} {shown}: {e}"))?;
    if !meta.is_file() {
        return Err(format!("{flag} {shown}: not a regular file"));
    }
    if meta.len() > SMALL_FILE_MAX {
        return Err(format!(
            "{flag} {shown}: {} bytes, more than the {SMALL_FILE_MAX} a PEM file or a \
             credentials file may have",
            meta.len()
        ));
    }
    std::fs::read_to_string(path).map_err(|e| format!("{flag} {shown}: cannot read it: {e}"))
}

/// Checks, before any session opens, that `path` (given with `flag`) is a readable file
/// holding a PEM `what`: Zenoh itself would say so only when the first link is made.
pub fn check_pem(flag: &str, path: &Path, what: Pem) -> Result<(), String> {
    let text = read_small(flag, path)?;
    if what.holds(&text) {
        Ok(())
    } else {
        Err(format!(
            "{flag} {}: no PEM {} in it",
            path.display(),
            what.name()
        ))
    }
}

/// Whether `endpoint` is a TLS one (`tls/HOST:PORT`), where the TLS flags belong.
pub fn is_tls(endpoint: &str) -> bool {
    endpoint.starts_with("tls/")
}

/// One PEM file flag of a side (the agent's `--tls-ca`, the server's `--tls-cert`, ...):
/// its name, its file if given, and what that file must hold.
pub type PemFlag<'a> = (&'static str, Option<&'a Path>, Pem);

/// Refuses the first TLS flag of `pems` given with an endpoint that is not `tls/`
/// (`endpoint_flag` gave `endpoint`).
pub fn refuse_tls_flags_without_tls(
    pems: &[PemFlag<'_>],
    endpoint_flag: &str,
    endpoint: &str,
) -> Result<(), String> {
    match pems.iter().find(|(_, path, _)| path.is_some()) {
        Some((flag, _, _)) if !is_tls(endpoint) => Err(format!(
            "{flag} needs a TLS endpoint: {endpoint_flag} tls/HOST:PORT, got {endpoint}"
        )),
        _ => Ok(()),
    }
}

/// `--tls-cert` and `--tls-key` come together or not at all.
pub fn check_cert_and_key(cert: Option<&Path>, key: Option<&Path>) -> Result<(), String> {
    match (cert, key) {
        (Some(_), None) => Err("--tls-cert needs --tls-key (its private key)".into()),
        (None, Some(_)) => Err("--tls-key needs --tls-cert (its certificate)".into()),
        _ => Ok(()),
    }
}

/// Checks every file of `pems` given ([`check_pem`]).
pub fn check_pems(pems: &[PemFlag<'_>]) -> Result<(), String> {
    for &(flag, path, what) in pems {
        if let Some(p) = path {
            check_pem(flag, p, what)?;
        }
    }
    Ok(())
}

/// Checks that a Zenoh configuration file given with `flag` (`--zenoh-config`,
/// `--agent-zenoh-config`) is a file, before Zenoh is given it to read.
pub fn check_config_file(flag: &str, file: Option<&Path>) -> Result<(), String> {
    match file {
        Some(f) if !f.is_file() => Err(format!("{flag} {}: not a readable file", f.display())),
        _ => Ok(()),
    }
}

/// Checks a user/password dictionary (Zenoh's `dictionary_file`): one `user:password` per
/// line, neither empty, blank lines allowed. The error names the line, never its text.
pub fn check_users(flag: &str, path: &Path) -> Result<(), String> {
    let text = read_small(flag, path)?;
    let mut users = 0;
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() {
            continue;
        }
        match line.split_once(':') {
            Some((u, p)) if !u.trim().is_empty() && !p.trim().is_empty() => users += 1,
            _ => {
                return Err(format!(
                    "{flag} {}:{}: expected user:password (neither empty)",
                    path.display(),
                    i + 1
                ));
            }
        }
    }
    if users == 0 {
        return Err(format!(
            "{flag} {}: no user:password line in it",
            path.display()
        ));
    }
    Ok(())
}

/// Zenoh's configuration: `file` (Zenoh's own JSON5, `--zenoh-config`) if given, else
/// Zenoh's defaults, with every entry of `ours` set over it. A file that sets one of our
/// keys to another value than ours is refused, naming the key, both values (a secret's
/// hidden) and why we set it; a key the file leaves at Zenoh's default counts as not set.
#[cfg(feature = "zenoh")]
pub fn merged(file: Option<&Path>, ours: &[Entry]) -> Result<zenoh::Config, String> {
    let mut c = match file {
        Some(f) => {
            let ext = f.extension().and_then(|x| x.to_str());
            if !matches!(ext, Some("json5" | "json" | "yaml" | "yml")) {
                return Err(format!(
                    "--zenoh-config {}: Zenoh reads .json5, .json or .yaml files",
                    f.display()
                ));
            }
            zenoh::Config::from_file(f)
                .map_err(|e| format!("--zenoh-config {}: {e}", f.display()))?
        }
        None => zenoh::Config::default(),
    };
    let defaults = zenoh::Config::default();
    for e in ours {
        if let Some(f) = file {
            refuse_conflict(f, &c, &defaults, e)?;
        }
        c.insert_json5(e.key, &e.value)
            .map_err(|z| format!("zenoh configuration {} = {}: {z}", e.key, shown(e)))?;
    }
    Ok(c)
}

#[cfg(feature = "zenoh")]
fn shown(e: &Entry) -> &str {
    if e.secret { "(hidden)" } else { &e.value }
}

/// The file's value of `e.key` differs from both Zenoh's default and ours: refused.
#[cfg(feature = "zenoh")]
fn refuse_conflict(
    file: &Path,
    theirs: &zenoh::Config,
    defaults: &zenoh::Config,
    e: &Entry,
) -> Result<(), String> {
    let (Ok(t), Ok(d)) = (theirs.get_json(e.key), defaults.get_json(e.key)) else {
        return Ok(());
    };
    let mut mine = zenoh::Config::default();
    let ours = mine
        .insert_json5(e.key, &e.value)
        .ok()
        .and_then(|_| mine.get_json(e.key).ok())
        .unwrap_or_else(|| e.value.clone());
    if t == d || t == ours {
        return Ok(());
    }
    let t = if e.secret { "(hidden)".into() } else { t };
    Err(format!(
        "--zenoh-config {}: it sets {} to {t}, but rendezvous sets it to {} ({}); remove it \
         from the file",
        file.display(),
        e.key,
        shown(e),
        e.why
    ))
}

/// The environment variable an agent reads its Zenoh password from when no
/// `--zenoh-password-file` is given (a password never goes on the command line, where
/// `ps` shows it to every user of the host).
pub const PASSWORD_ENV: &str = "RENDEZVOUS_ZENOH_PASSWORD";

/// How an agent's Zenoh client proves itself and checks the server: `robot-agent`'s
/// `--tls-ca`, `--tls-cert`/`--tls-key` (mutual TLS), `--zenoh-user` with its password, and
/// `--zenoh-config`. Empty: plain TCP, no authentication.
#[derive(Debug, Clone, Default)]
pub struct ClientSecurity {
    /// The CA that signed the server's certificate (`--tls-ca`).
    pub tls_ca: Option<std::path::PathBuf>,
    /// This agent's certificate and key for mutual TLS (`--tls-cert`, `--tls-key`).
    pub tls_cert: Option<std::path::PathBuf>,
    pub tls_key: Option<std::path::PathBuf>,
    /// User name and password for Zenoh's user/password authentication.
    pub user: Option<String>,
    pub password: Option<String>,
    /// Zenoh's own JSON5 configuration, merged under our keys (`--zenoh-config`).
    pub config: Option<std::path::PathBuf>,
}

impl ClientSecurity {
    /// The password of `--zenoh-user`: the first line of `file`, else `$RENDEZVOUS_ZENOH_PASSWORD`.
    pub fn password_from(file: Option<&Path>) -> Result<Option<String>, String> {
        if let Some(f) = file {
            let text = read_small("--zenoh-password-file", f)?;
            let pw = text.lines().next().unwrap_or("").trim_end_matches('\r');
            if pw.is_empty() {
                return Err(format!(
                    "--zenoh-password-file {}: its first line is empty",
                    f.display()
                ));
            }
            return Ok(Some(pw.to_string()));
        }
        Ok(std::env::var(PASSWORD_ENV).ok().filter(|p| !p.is_empty()))
    }

    /// Refuses flags that do not fit `connect` or each other, and files that cannot be
    /// read, before the agent tries to join (exit 2).
    pub fn check(&self, connect: &str) -> Result<(), String> {
        let pems = [
            ("--tls-ca", self.tls_ca.as_deref(), Pem::Certificate),
            ("--tls-cert", self.tls_cert.as_deref(), Pem::Certificate),
            ("--tls-key", self.tls_key.as_deref(), Pem::PrivateKey),
        ];
        refuse_tls_flags_without_tls(&pems, "--connect", connect)?;
        check_cert_and_key(self.tls_cert.as_deref(), self.tls_key.as_deref())?;
        if self.user.is_some() != self.password.is_some() {
            return Err(match self.user {
                Some(_) => format!(
                    "--zenoh-user needs a password: --zenoh-password-file FILE or \
                     ${PASSWORD_ENV}"
                ),
                None => "--zenoh-password-file needs --zenoh-user".into(),
            });
        }
        check_pems(&pems)?;
        check_config_file("--zenoh-config", self.config.as_deref())
    }

    /// The keys these flags set (after [`ClientSecurity::check`]).
    pub fn entries(&self) -> Vec<Entry> {
        let mut out = Vec::new();
        if let Some(ca) = &self.tls_ca {
            out.push(trusted_ca(ca, "--tls-ca"));
        }
        if let (Some(cert), Some(key)) = (&self.tls_cert, &self.tls_key) {
            out.extend(own_certificate(TlsEnd::Connect, cert, key));
            out.push(mutual_tls("--tls-cert (mutual TLS)"));
        }
        if let (Some(user), Some(pw)) = (&self.user, &self.password) {
            out.push(Entry::new(
                "transport/auth/usrpwd/user",
                json_string(user),
                "--zenoh-user",
            ));
            out.push(Entry::secret(
                "transport/auth/usrpwd/password",
                pw,
                "--zenoh-user's password",
            ));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str, text: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("rdv-zc-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn json_strings_are_escaped() {
        assert_eq!(json_string(r#"a"b\c"#), r#""a\"b\\c""#);
        assert_eq!(json_string("x\ny"), "\"x\\u000ay\"");
    }

    #[test]
    fn pem_files_are_checked_by_content_and_named() {
        let cert = scratch(
            "c.pem",
            "-----BEGIN CERTIFICATE-----\nAA\n-----END CERTIFICATE-----\n",
        );
        let key = scratch(
            "k.pem",
            "-----BEGIN PRIVATE KEY-----\nAA\n-----END PRIVATE KEY-----\n",
        );
        assert!(check_pem("--tls-cert", &cert, Pem::Certificate).is_ok());
        assert!(check_pem("--tls-key", &key, Pem::PrivateKey).is_ok());
        let e = check_pem("--tls-key", &cert, Pem::PrivateKey).unwrap_err();
        assert!(e.starts_with("--tls-key ") && e.contains("c.pem"), "{e}");
        let missing = cert.with_file_name("absent.pem");
        let e = check_pem("--tls-cert", &missing, Pem::Certificate).unwrap_err();
        assert!(e.contains("absent.pem") && e.contains("--tls-cert"), "{e}");
        let e = check_pem("--tls-ca", cert.parent().unwrap(), Pem::Certificate).unwrap_err();
        assert!(e.contains("not a regular file"), "{e}");
    }

    #[test]
    fn a_bad_dictionary_line_is_named_but_not_shown() {
        let good = scratch("u.txt", "alice:secret1\n\n bob : two \n");
        assert!(check_users("--zenoh-users", &good).is_ok());
        let bad = scratch("v.txt", "alice:secret1\nbobsecret\n");
        let e = check_users("--zenoh-users", &bad).unwrap_err();
        assert!(e.contains("v.txt:2") && !e.contains("bobsecret"), "{e}");
        let empty = scratch("w.txt", "\n");
        assert!(check_users("--zenoh-users", &empty).is_err());
    }

    #[test]
    fn client_flags_must_fit_the_endpoint_and_each_other() {
        let cert = scratch(
            "cc.pem",
            "-----BEGIN CERTIFICATE-----\nAA\n-----END CERTIFICATE-----\n",
        );
        let key = scratch(
            "ck.pem",
            "-----BEGIN EC PRIVATE KEY-----\nAA\n-----END EC PRIVATE KEY-----\n",
        );
        let mtls = ClientSecurity {
            tls_ca: Some(cert.clone()),
            tls_cert: Some(cert.clone()),
            tls_key: Some(key),
            ..Default::default()
        };
        assert!(mtls.check("tls/10.0.0.1:7447").is_ok());
        let e = mtls.check("tcp/10.0.0.1:7447").unwrap_err();
        assert!(e.starts_with("--tls-ca needs a TLS endpoint"), "{e}");
        let keys: Vec<&str> = mtls.entries().iter().map(|e| e.key).collect();
        assert!(keys.contains(&"transport/link/tls/enable_mtls"), "{keys:?}");
        let half = ClientSecurity {
            tls_cert: Some(cert),
            ..Default::default()
        };
        assert!(half.check("tls/h:1").unwrap_err().contains("--tls-key"));
        let no_pw = ClientSecurity {
            user: Some("u".into()),
            ..Default::default()
        };
        assert!(no_pw.check("tcp/h:1").unwrap_err().contains(PASSWORD_ENV));
        let pw = ClientSecurity {
            password: Some("p".into()),
            ..no_pw
        };
        assert!(pw.check("tcp/h:1").is_ok());
        assert!(pw.entries().iter().any(|e| e.secret));
        assert!(ClientSecurity::default().entries().is_empty());
        let no_file = ClientSecurity {
            config: Some(std::env::temp_dir().join("rdv-zc-absent.json5")),
            ..Default::default()
        };
        let e = no_file.check("tcp/h:1").unwrap_err();
        assert!(
            e.starts_with("--zenoh-config ") && e.ends_with("not a readable file"),
            "{e}"
        );
    }

    #[cfg(feature = "zenoh")]
    #[test]
    fn a_file_is_merged_under_our_keys_and_a_conflict_refused() {
        let ours = [Entry::new("mode", "\"client\"", "an agent is a client")];
        let f = scratch(
            "ok.json5",
            "{ transport: { unicast: { lowlatency: false, max_links: 3 } } }",
        );
        let c = merged(Some(&f), &ours).unwrap();
        assert_eq!(c.get_json("mode").unwrap(), "\"client\"");
        assert_eq!(c.get_json("transport/unicast/max_links").unwrap(), "3");
        let same = scratch("same.json5", "{ mode: \"client\" }");
        assert!(merged(Some(&same), &ours).is_ok());
        let clash = scratch("clash.json5", "{ mode: \"router\" }");
        let e = merged(Some(&clash), &ours).unwrap_err();
        assert!(
            e.contains("mode") && e.contains("router") && e.contains("clash.json5"),
            "{e}"
        );
        let pw = [Entry::secret(
            "transport/auth/usrpwd/password",
            "ours",
            "--zenoh-user",
        )];
        let other = scratch(
            "pw.json5",
            "{ transport: { auth: { usrpwd: { user: \"u\", password: \"theirs\" } } } }",
        );
        let e = merged(Some(&other), &pw).unwrap_err();
        assert!(!e.contains("theirs") && !e.contains("ours\""), "{e}");
        let bad = scratch("bad.json5", "{ mode: ");
        assert!(merged(Some(&bad), &ours).unwrap_err().contains("bad.json5"));
    }
}
