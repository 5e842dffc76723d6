//! The real-app harness shared by the Lichtblick tests: the Lichtblick 1.10.8 web build (the
//! open-source Foxglove fork) in headless Chromium driven by `tests/outside/lichtblick.mjs`,
//! its set-up in `target/lichtblick`, and the checks a view must pass.
//!
//! Needs the vendored bundle `<repo>/../shared/vendor/lichtblick-web-1.10.8.tar.gz` (or
//! `RDV_LICHTBLICK_BUNDLE`), Debian's `chromium` and npm; [`app_or_skip`] says what is
//! missing and skips, except in CI (`CI=true`) or with `RDV_REQUIRE_APP=1`, where it fails.

use crate::{Scratch, root};
use serde_json::{Value, json};
use shared_types::Mode;
use std::path::{Path, PathBuf};
use std::process::Command;

const BUNDLE: &str = "lichtblick-web-1.10.8.tar.gz";
const PUPPETEER: &str = "24.8.2";

pub const HOW_TO_BUILD: &str = "to run it, build the Lichtblick web app (git clone the public \
lichtblick-suite/lichtblick repository at v1.10.8, `yarn install && yarn web:build:prod`, \
then tar the web/.webpack folder as lichtblick-web/ into lichtblick-web-1.10.8.tar.gz), \
put the archive in ../shared/vendor/ beside the repository or point RDV_LICHTBLICK_BUNDLE \
at it, and `apt-get install chromium nodejs npm`";

/// What the test needs from outside the repository, or why it cannot run here.
pub struct App {
    pub web: PathBuf,
    pub node_dir: PathBuf,
    pub chromium: PathBuf,
}

pub fn target_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable");
    exe.ancestors().nth(3).expect("target dir").to_path_buf()
}

fn find_chromium() -> Option<PathBuf> {
    ["chromium", "chromium-browser"].iter().find_map(|name| {
        let out = Command::new("which").arg(name).output().ok()?;
        let p = String::from_utf8_lossy(&out.stdout).trim().to_string();
        (out.status.success() && !p.is_empty()).then(|| PathBuf::from(p))
    })
}

fn run_ok(cmd: &mut Command, what: &str) {
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("{what}: cannot start: {e}"));
    assert!(
        out.status.success(),
        "{what} failed:\n{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Extracts the bundle and installs puppeteer-core (no browser download) into `target/`.
pub fn prepare() -> Result<App, String> {
    let bundle = std::env::var_os("RDV_LICHTBLICK_BUNDLE")
        .map(PathBuf::from)
        .unwrap_or_else(|| root().join("../shared/vendor").join(BUNDLE));
    if !bundle.is_file() {
        return Err(format!("no Lichtblick bundle at {}", bundle.display()));
    }
    let chromium = find_chromium().ok_or("no chromium on PATH")?;
    let base = target_dir().join("lichtblick");
    let web = base.join("lichtblick-web");
    let stamp = base.join(format!("{BUNDLE}.ok"));
    std::fs::create_dir_all(&base).map_err(|e| e.to_string())?;
    if !stamp.exists() {
        let _ = std::fs::remove_dir_all(&web);
        run_ok(
            Command::new("tar")
                .arg("-xzf")
                .arg(&bundle)
                .arg("-C")
                .arg(&base),
            "extracting the Lichtblick bundle",
        );
        std::fs::write(&stamp, "").unwrap();
    }
    let node_dir = base.join("node");
    std::fs::create_dir_all(&node_dir).unwrap();
    let package = json!({"private": true, "type": "module",
        "dependencies": {"puppeteer-core": PUPPETEER}});
    std::fs::write(node_dir.join("package.json"), package.to_string()).unwrap();
    std::fs::copy(
        root().join("tests/outside/lichtblick.mjs"),
        node_dir.join("lichtblick.mjs"),
    )
    .unwrap();
    if !node_dir.join(format!("puppeteer-{PUPPETEER}.ok")).exists() {
        run_ok(
            Command::new("npm")
                .args(["install", "--silent", "--no-audit", "--no-fund"])
                .env("PUPPETEER_SKIP_DOWNLOAD", "1")
                .current_dir(&node_dir),
            "npm install puppeteer-core",
        );
        std::fs::write(node_dir.join(format!("puppeteer-{PUPPETEER}.ok")), "").unwrap();
    }
    Ok(App {
        web,
        node_dir,
        chromium,
    })
}

/// Set (to anything but empty or `0`) to make a missing app fail the real-app tests
/// instead of skipping them, outside CI too: a skip passes silently under `cargo test`.
pub const REQUIRE_APP_ENV: &str = "RDV_REQUIRE_APP";

/// Whether a missing app fails the test: in CI (`CI=true`) or when [`REQUIRE_APP_ENV`] asks.
pub fn must_run(ci: Option<&str>, require: Option<&str>) -> bool {
    ci == Some("true") || require.is_some_and(|v| !v.is_empty() && v != "0")
}

/// The app, or `None` (with the reason on stderr) when it cannot run here and neither CI
/// nor [`REQUIRE_APP_ENV`] requires it.
pub fn app_or_skip(what: &str) -> Option<App> {
    let ci = std::env::var("CI").ok();
    let require = std::env::var(REQUIRE_APP_ENV).ok();
    match prepare() {
        Ok(app) => Some(app),
        Err(why) if !must_run(ci.as_deref(), require.as_deref()) => {
            eprintln!(
                "SKIPPED {what}: {why}; {HOW_TO_BUILD} (set {REQUIRE_APP_ENV}=1 to fail instead)"
            );
            None
        }
        Err(why) => {
            panic!("{what} must run here (CI or {REQUIRE_APP_ENV}), but {why}; {HOW_TO_BUILD}")
        }
    }
}

/// Mode colours as the 3D panel draws robot bodies, 0-255: the modes whose colour nothing
/// else in the scene comes near (avoid-obstacle-robot's purple is close to the rendezvous
/// marker's).
pub fn mode_colours() -> Value {
    let modes = [
        Mode::GoToGoal,
        Mode::AvoidObstacle,
        Mode::AvoidRobot,
        Mode::FollowWall,
        Mode::FollowWallAvoidRobot,
    ];
    let map: serde_json::Map<String, Value> = modes
        .iter()
        .map(|&m| {
            let c = recorder::scene::mode_color(m);
            let px = |v: f64| (v * 255.0).round() as u8;
            (m.name().to_string(), json!([px(c.r), px(c.g), px(c.b)]))
        })
        .collect();
    Value::Object(map)
}

/// Opens every job in one browser; one report per job.
pub fn open_in_app(app: &App, jobs: Vec<Value>, dir: &Scratch) -> Vec<Value> {
    let config = json!({
        "app": app.web,
        "chromium": app.chromium,
        "colours": mode_colours(),
        "min_pixels": 30,
        "jobs": jobs,
    });
    let cfg = dir.path("lichtblick.json");
    std::fs::write(&cfg, config.to_string()).unwrap();
    let out = Command::new("node")
        .arg("lichtblick.mjs")
        .arg(&cfg)
        .current_dir(&app.node_dir)
        .output()
        .expect("node runs");
    eprintln!("{}", String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "the browser harness failed");
    serde_json::from_slice(&out.stdout).expect("the harness prints JSON")
}

pub fn assert_plays(r: &Value) {
    let name = r["name"].as_str().unwrap();
    assert!(r.get("failed").is_none(), "{name}: {}", r["failed"]);
    assert_eq!(r["layout_applied"], true, "{name}: layout not applied");
    let problems = r["problems"].as_str().unwrap_or_default();
    assert!(
        problems.contains("No problems found"),
        "{name}: Problems tab says {problems:?}"
    );
    assert_eq!(
        r["console_errors_about_data"],
        json!([]),
        "{name}: console errors about the data"
    );
    assert_eq!(r["three_d_errors"], json!([]), "{name}: 3D panel errors");
    let coloured: u64 = r["colours"]
        .as_object()
        .unwrap()
        .values()
        .map(|v| v.as_u64().unwrap())
        .sum();
    assert!(
        coloured >= 30,
        "{name}: the 3D panel shows no robot in a mode colour: {}",
        r["colours"]
    );
    let shot = Path::new(r["screenshot"].as_str().unwrap());
    assert_eq!(&std::fs::read(shot).unwrap()[..4], b"\x89PNG", "{name}");
    eprintln!(
        "{name}: Problems tab {problems:?}, mode pixels {}, screenshot {}",
        r["colours"],
        shot.display()
    );
}

#[cfg(test)]
mod tests {
    use super::must_run;

    #[test]
    fn a_missing_app_fails_in_ci_or_when_required_and_skips_otherwise() {
        assert!(must_run(Some("true"), None));
        assert!(must_run(None, Some("1")));
        assert!(must_run(Some("false"), Some("yes")));
        assert!(!must_run(None, None));
        assert!(!must_run(None, Some("0")));
        assert!(!must_run(None, Some("")));
        assert!(!must_run(Some("false"), None));
    }
}
