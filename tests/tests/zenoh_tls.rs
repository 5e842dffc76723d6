//! Zenoh with TLS, mutual TLS and user/password (docs/zenoh.md, "TLS and authentication"):
//! across two network namespaces joined by a veth pair, a server listening on its pair
//! address (not loopback, no `--insecure`) takes the agent with a certificate from the CA it
//! trusts and gives the in-process digest, and refuses an agent with no certificate or one
//! from another CA; user/password lets the right password in and keeps a wrong one out.
//! Certificates are made here, per test, with `rcgen`: no key is ever committed.

use rcgen::{BasicConstraints, CertificateParams, DnType, IsCa, Issuer, KeyPair, KeyUsagePurpose};
use rendezvous_lab::netns::{NetnsPair, SERVER_IP};
use rendezvous_tests::{Procs, Scratch, bin, scenario_path};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};

const SCENARIO: &str = "fig6-modified-single";

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A CA and the certificates it signed, written as PEM files into a scratch folder.
struct Pki {
    dir: Scratch,
}

/// A CA's certificate file and the issuer that signs with its key.
struct Ca {
    issuer: Issuer<'static, KeyPair>,
}

impl Ca {
    fn new(name: &str, pki: &Pki) -> Self {
        let mut p = CertificateParams::new(Vec::<String>::new()).unwrap();
        p.is_ca = IsCa::Ca(BasicConstraints::Unconstrained);
        p.distinguished_name.push(DnType::CommonName, name);
        p.key_usages = vec![
            KeyUsagePurpose::KeyCertSign,
            KeyUsagePurpose::DigitalSignature,
        ];
        let key = KeyPair::generate().unwrap();
        let cert = p.self_signed(&key).unwrap();
        std::fs::write(pki.file(&format!("{name}.pem")), cert.pem()).unwrap();
        Self {
            issuer: Issuer::new(p, key),
        }
    }

    /// `<name>.pem` and `<name>.key`, for `names` (IP addresses or DNS names).
    fn sign(&self, pki: &Pki, name: &str, names: &[&str]) {
        let mut p = CertificateParams::new(names.iter().map(|n| n.to_string()).collect::<Vec<_>>())
            .unwrap();
        p.distinguished_name.push(DnType::CommonName, name);
        let key = KeyPair::generate().unwrap();
        let cert = p.signed_by(&key, &self.issuer).unwrap();
        std::fs::write(pki.file(&format!("{name}.pem")), cert.pem()).unwrap();
        std::fs::write(pki.file(&format!("{name}.key")), key.serialize_pem()).unwrap();
    }
}

impl Pki {
    /// `ca.pem`; `server.pem/.key` for the pair's server address and loopback, signed by it;
    /// `agent.pem/.key` signed by it; `rogue.pem/.key` signed by another CA (`other-ca.pem`).
    fn new(tag: &str) -> Self {
        let pki = Self {
            dir: Scratch::new(tag),
        };
        let ca = Ca::new("ca", &pki);
        ca.sign(&pki, "server", &[SERVER_IP, "127.0.0.1", "localhost"]);
        ca.sign(&pki, "agent", &["robot-agent"]);
        let other = Ca::new("other-ca", &pki);
        other.sign(&pki, "rogue", &["robot-agent"]);
        pki
    }

    fn file(&self, name: &str) -> PathBuf {
        self.dir.path(name)
    }

    fn arg(&self, name: &str) -> String {
        self.file(name).display().to_string()
    }

    /// The server's flags for mutual TLS.
    fn server_flags(&self) -> Vec<String> {
        let mut v = Vec::new();
        for (flag, f) in [
            ("--tls-cert", "server.pem"),
            ("--tls-key", "server.key"),
            ("--tls-client-ca", "ca.pem"),
        ] {
            v.push(flag.to_string());
            v.push(self.arg(f));
        }
        v
    }

    /// An agent's flags: the CA always, a certificate (`agent` or `rogue`) if given.
    fn agent_flags(&self, cert: Option<&str>) -> Vec<String> {
        let mut v = vec!["--tls-ca".to_string(), self.arg("ca.pem")];
        if let Some(c) = cert {
            v.extend([
                "--tls-cert".to_string(),
                self.arg(&format!("{c}.pem")),
                "--tls-key".to_string(),
                self.arg(&format!("{c}.key")),
            ]);
        }
        v
    }
}

fn netns_pair() -> NetnsPair {
    NetnsPair::create().unwrap_or_else(|e| {
        panic!("this test needs network namespaces (`ip netns`, as root) and they are unavailable here: {e}")
    })
}

/// `cmd` inside namespace `ns` (or here, for `None`).
fn command(ns: Option<&str>, program: PathBuf) -> Command {
    match ns {
        Some(ns) => {
            let ex = NetnsPair::exec(ns);
            let mut c = Command::new(&ex[0]);
            c.args(&ex[1..]).arg(program);
            c
        }
        None => Command::new(program),
    }
}

/// A server of `SCENARIO` for 20 s waiting for its one external agent on `listen`, in
/// namespace `ns`; its stderr is captured.
fn server(
    ns: Option<&str>,
    runs: &Scratch,
    run_id: &str,
    listen: &str,
    join_timeout: &str,
    extra: &[String],
) -> (Child, PathBuf) {
    let out = runs.path(&format!("{run_id}.json"));
    let child = command(ns, bin("world-server"))
        .args(["run", s(&scenario_path(SCENARIO)), "--duration", "20"])
        .args(["--no-record", "--quiet", "--transport", "zenoh"])
        .args([
            "--agents", "external", "--listen", listen, "--run-id", run_id,
        ])
        .args(["--join-timeout-s", join_timeout, "--summary", s(&out)])
        .args(extra)
        .env(shared_types::services::RUNS_DIR_ENV, runs.path("runs"))
        .stdin(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("world-server starts");
    (child, out)
}

/// `robot-agent --connect ENDPOINT --run RUN --id 0` plus `extra`, in namespace `ns`.
fn agent(ns: Option<&str>, endpoint: &str, run: &str, extra: &[String]) -> Command {
    let mut c = command(ns, bin("robot-agent"));
    c.args(["--connect", endpoint, "--run", run, "--id", "0"])
        .args(["--join-timeout", "3"])
        .args(extra)
        .stdin(Stdio::null());
    c
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The in-process digest of `SCENARIO` over 20 s.
fn in_process_digest(runs: &Scratch) -> Value {
    let out = runs.path("inproc.json");
    let o = Command::new(bin("world-server"))
        .args(["run", s(&scenario_path(SCENARIO)), "--duration", "20"])
        .args(["--no-record", "--quiet", "--agents", "in-process"])
        .args(["--summary", s(&out)])
        .output()
        .unwrap();
    assert!(o.status.success(), "in-process: {}", stderr(&o));
    summary(&out)["trajectory_digest"].clone()
}

fn summary(p: &Path) -> Value {
    let text = std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    serde_json::from_str(&text).expect("summary is JSON")
}

/// Waits for the server and returns its exit code and stderr.
fn finish(child: Child) -> (Option<i32>, String) {
    let o = child.wait_with_output().unwrap();
    (o.status.code(), stderr(&o))
}

/// An agent that must be refused: it exits non-zero saying it reached no server.
fn assert_refused(o: &Output, what: &str, endpoint: &str) {
    let err = stderr(o);
    assert!(!o.status.success(), "{what} was let in: {err}");
    assert!(
        err.contains(&format!("cannot reach a server at {endpoint}")),
        "{what}: {err}"
    );
}

#[test]
fn over_mutual_tls_only_an_agent_with_a_certificate_of_the_trusted_ca_joins() {
    let net = netns_pair();
    let pki = Pki::new("tls-pki");
    let runs = Scratch::new("tls-runs");
    let pid = std::process::id();
    let digest = in_process_digest(&runs);
    let listen = format!("tls/{SERVER_IP}:7447");
    let ns_a = Some(net.server.as_str());
    let ns_b = Some(net.agents.as_str());

    // 1. No certificate, and a certificate of another CA: refused; then the right one
    // joins, with no --insecure although the server listens on its pair address.
    let run1 = format!("tl{pid}-1");
    let mut procs = Procs::default();
    let (srv, out) = server(ns_a, &runs, &run1, &listen, "60", &pki.server_flags());
    procs.0.push(srv);
    let none = agent(ns_b, &listen, &run1, &pki.agent_flags(None))
        .output()
        .unwrap();
    assert_refused(&none, "an agent without a certificate", &listen);
    assert!(
        stderr(&none).contains("mutual TLS"),
        "the agent says what to check"
    );
    let rogue = agent(ns_b, &listen, &run1, &pki.agent_flags(Some("rogue")))
        .output()
        .unwrap();
    assert_refused(&rogue, "an agent with another CA's certificate", &listen);
    let good = agent(ns_b, &listen, &run1, &pki.agent_flags(Some("agent")))
        .spawn()
        .unwrap();
    procs.0.push(good);
    let (code, err) = finish(procs.0.remove(0));
    assert_eq!(code, Some(0), "server over mTLS: {err}");
    let sm = summary(&out);
    assert_eq!(sm["trajectory_digest"], digest, "mTLS digest");
    assert_eq!(sm["agents"], "external");
    assert_eq!(sm["missed_commands"], 0);
    assert!(!err.contains("warning"), "mTLS is not warned about: {err}");
    drop(procs);

    // 2. Only refused agents come: the server names the robot that had no agent (Zenoh
    // refuses the TLS handshake below the API, so the server cannot see the peer itself).
    let run2 = format!("tl{pid}-2");
    let mut procs = Procs::default();
    let (srv, _) = server(ns_a, &runs, &run2, &listen, "8", &pki.server_flags());
    procs.0.push(srv);
    for cert in [None, Some("rogue")] {
        let o = agent(ns_b, &listen, &run2, &pki.agent_flags(cert))
            .output()
            .unwrap();
        assert_refused(&o, &format!("agent {cert:?}"), &listen);
    }
    let (code, err) = finish(procs.0.remove(0));
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.contains("robots 0 had no agent join over zenoh"),
        "{err}"
    );
}

#[test]
fn user_and_password_let_the_right_password_in_and_keep_a_wrong_one_out() {
    let net = netns_pair();
    let dir = Scratch::new("usrpwd");
    let runs = Scratch::new("usrpwd-runs");
    let digest = in_process_digest(&runs);
    std::fs::write(dir.path("users.txt"), "robot:s3cret-word\nother:xyz\n").unwrap();
    std::fs::write(dir.path("right.txt"), "s3cret-word\n").unwrap();
    std::fs::write(dir.path("wrong.txt"), "guess\n").unwrap();
    let listen = format!("tcp/{SERVER_IP}:7447");
    let run = format!("up{}", std::process::id());
    let users = vec![
        "--zenoh-users".to_string(),
        s(&dir.path("users.txt")).into(),
    ];
    let mut procs = Procs::default();
    let (srv, out) = server(Some(&net.server), &runs, &run, &listen, "60", &users);
    procs.0.push(srv);
    let as_user = |user: &str, pw: &str| {
        vec![
            "--zenoh-user".to_string(),
            user.to_string(),
            "--zenoh-password-file".to_string(),
            s(&dir.path(pw)).to_string(),
        ]
    };
    let ns_b = Some(net.agents.as_str());
    let wrong = agent(ns_b, &listen, &run, &as_user("robot", "wrong.txt"))
        .output()
        .unwrap();
    assert_refused(&wrong, "a wrong password", &listen);
    let stranger = agent(ns_b, &listen, &run, &as_user("nobody", "right.txt"))
        .output()
        .unwrap();
    assert_refused(&stranger, "an unknown user", &listen);
    let anonymous = agent(ns_b, &listen, &run, &[]).output().unwrap();
    assert_refused(&anonymous, "no credentials", &listen);
    // The right one, its password from the environment this time.
    let mut right = agent(
        ns_b,
        &listen,
        &run,
        &["--zenoh-user".into(), "robot".into()],
    );
    right.env("RENDEZVOUS_ZENOH_PASSWORD", "s3cret-word");
    procs.0.push(right.spawn().unwrap());
    let (code, err) = finish(procs.0.remove(0));
    assert_eq!(code, Some(0), "server with user/password: {err}");
    assert!(
        err.contains("plain TCP"),
        "tcp with a password is warned about: {err}"
    );
    assert!(
        !err.contains("s3cret"),
        "the password is never printed: {err}"
    );
    let sm = summary(&out);
    assert_eq!(sm["trajectory_digest"], digest, "usrpwd digest");
    assert_eq!(sm["missed_commands"], 0);
}

#[test]
fn spawned_agents_join_over_mutual_tls_with_their_zenoh_config() {
    let pki = Pki::new("tls-spawn");
    let runs = Scratch::new("tls-spawn-runs");
    let digest = in_process_digest(&runs);
    let agent_cfg = pki.file("agent.json5");
    std::fs::write(
        &agent_cfg,
        format!(
            "{{ transport: {{ link: {{ tls: {{ root_ca_certificate: {:?}, \
             connect_certificate: {:?}, connect_private_key: {:?}, enable_mtls: true }} }} }} }}",
            pki.arg("ca.pem"),
            pki.arg("agent.pem"),
            pki.arg("agent.key")
        ),
    )
    .unwrap();
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let listen = format!("tls/127.0.0.1:{port}");
    let out = runs.path("spawned.json");
    let o = Command::new(bin("world-server"))
        .args(["run", s(&scenario_path(SCENARIO)), "--duration", "20"])
        .args(["--no-record", "--quiet", "--transport", "zenoh"])
        .args(["--listen", &listen, "--summary", s(&out)])
        .args(pki.server_flags())
        .args(["--agent-zenoh-config", s(&agent_cfg)])
        .env(shared_types::services::RUNS_DIR_ENV, runs.path("runs"))
        .output()
        .unwrap();
    assert!(o.status.success(), "spawned over mTLS: {}", stderr(&o));
    let sm = summary(&out);
    assert_eq!(sm["trajectory_digest"], digest);
    assert_eq!(sm["agents"], "process");
}

#[test]
fn tls_and_authentication_flags_are_checked_before_a_run() {
    let pki = Pki::new("tls-flags");
    let sc = scenario_path(SCENARIO);
    let peer = pki.file("peer.json5");
    std::fs::write(&peer, "{ mode: \"peer\" }").unwrap();
    let missing = pki.arg("absent.pem");
    let (cert, key, ca) = (
        pki.arg("server.pem"),
        pki.arg("server.key"),
        pki.arg("ca.pem"),
    );
    let ext = ["--transport", "zenoh", "--agents", "external"];
    let cases: Vec<(Vec<&str>, String)> = vec![
        (
            [
                &ext[..],
                &[
                    "--listen",
                    "tls/10.77.0.1:7447",
                    "--tls-cert",
                    &missing,
                    "--tls-key",
                    &key,
                ],
            ]
            .concat(),
            format!("--tls-cert {missing}: "),
        ),
        (
            [
                &ext[..],
                &[
                    "--listen",
                    "tls/10.77.0.1:7447",
                    "--tls-cert",
                    &cert,
                    "--tls-key",
                    &cert,
                ],
            ]
            .concat(),
            "no PEM private key".into(),
        ),
        (
            [
                &ext[..],
                &[
                    "--listen",
                    "tcp/127.0.0.1:7447",
                    "--tls-cert",
                    &cert,
                    "--tls-key",
                    &key,
                ],
            ]
            .concat(),
            "--tls-cert needs a TLS endpoint".into(),
        ),
        (
            [&ext[..], &["--listen", "tls/10.77.0.1:7447"]].concat(),
            "needs the server's certificate and key".into(),
        ),
        (
            [&ext[..], &["--listen", "tcp/10.77.0.1:7447"]].concat(),
            "refusing to listen on tcp/10.77.0.1:7447".into(),
        ),
        (
            [
                &ext[..],
                &["--listen", "tcp/127.0.0.1:7447", "--zenoh-config", s(&peer)],
            ]
            .concat(),
            "it sets mode to \"peer\"".into(),
        ),
        (
            vec!["--tls-client-ca", &ca],
            "--tls-client-ca needs --transport zenoh".into(),
        ),
        (
            vec![
                "--transport",
                "zenoh",
                "--listen",
                "tls/127.0.0.1:7447",
                "--tls-cert",
                &cert,
                "--tls-key",
                &key,
            ],
            "--agent-zenoh-config FILE".into(),
        ),
    ];
    for (args, says) in cases {
        let o = Command::new(bin("world-server"))
            .args(["run", s(&sc), "--no-record", "--quiet"])
            .args(&args)
            .output()
            .unwrap();
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(&says), "{args:?}: wanted {says:?}: {err}");
    }
    let agent_cases: Vec<(Vec<String>, &str)> = vec![
        (
            vec![
                "--connect".into(),
                "tcp/127.0.0.1:1".into(),
                "--tls-ca".into(),
                ca.clone(),
            ],
            "--tls-ca needs a TLS endpoint",
        ),
        (
            vec![
                "--connect".into(),
                "tls/127.0.0.1:1".into(),
                "--tls-cert".into(),
                cert.clone(),
            ],
            "--tls-cert needs --tls-key",
        ),
        (
            vec![
                "--connect".into(),
                "tls/127.0.0.1:1".into(),
                "--tls-ca".into(),
                missing.clone(),
            ],
            "absent.pem",
        ),
        (
            vec![
                "--connect".into(),
                "tcp/127.0.0.1:1".into(),
                "--zenoh-user".into(),
                "u".into(),
            ],
            "--zenoh-user needs a password",
        ),
    ];
    for (args, says) in agent_cases {
        let o = Command::new(bin("robot-agent"))
            .args(["--run", "tlsflags", "--id", "0"])
            .args(&args)
            .env_remove("RENDEZVOUS_ZENOH_PASSWORD")
            .output()
            .unwrap();
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: wanted {says:?}: {err}");
    }
}
