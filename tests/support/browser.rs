//! Headless Chromium driven over W3C WebDriver (chromedriver, HTTP + JSON) and `uavbeam monitor --web` run as a process, for the dashboard test.
use super::prerequisites;
use base64::Engine;
use serde_json::{json, Value};
use std::io::{BufRead, BufReader};
use std::net::{SocketAddr, TcpListener};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// chromium and chromedriver, or `None` (skipped / failed under REQUIRE_ALL).
pub fn chromium() -> Option<(PathBuf, PathBuf)> {
    let chrome = prerequisites::binary("chromium", "chromium", &["/usr/bin/chromium"])?;
    let driver = prerequisites::binary("chromedriver", "chromium-driver", &["/usr/bin/chromedriver"])?;
    Some((chrome, driver))
}

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0").and_then(|l| l.local_addr()).map(|a| a.port()).expect("free port")
}

/// One chromedriver process with one headless Chromium session.
pub struct Browser {
    driver: Child,
    base: String,
    session: String,
    _profile: TempDir,
}

/// A directory removed on drop.
struct TempDir(PathBuf);
impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

impl Browser {
    pub fn start(chrome: &Path, driver: &Path, width: u32, height: u32) -> Browser {
        let port = free_port();
        let child = Command::new(driver).arg(format!("--port={port}")).stdout(Stdio::null()).stderr(Stdio::null()).spawn().expect("start chromedriver");
        let base = format!("http://127.0.0.1:{port}");
        let t0 = Instant::now();
        loop {
            let ready = ureq::get(&format!("{base}/status")).call().ok().and_then(|mut r| r.body_mut().read_json::<Value>().ok()).is_some_and(|v| v["value"]["ready"] == json!(true));
            if ready {
                break;
            }
            assert!(t0.elapsed() < Duration::from_secs(20), "chromedriver did not come up");
            std::thread::sleep(Duration::from_millis(100));
        }
        let profile = std::env::temp_dir().join(format!("uavbeam-chromium-{}-{port}", std::process::id()));
        let _ = std::fs::remove_dir_all(&profile);
        std::fs::create_dir_all(&profile).expect("profile dir");
        let args = [
            "--headless".to_string(),
            "--no-sandbox".into(),
            "--disable-gpu".into(),
            "--disable-quic".into(),
            "--no-first-run".into(),
            "--disable-background-networking".into(),
            "--disable-component-update".into(),
            "--disable-sync".into(),
            "--disable-dev-shm-usage".into(),
            format!("--window-size={width},{height}"),
            format!("--user-data-dir={}", profile.display()),
        ];
        let caps = json!({"capabilities": {"alwaysMatch": {"browserName": "chrome", "goog:chromeOptions": {"binary": chrome, "args": args}}}});
        let v: Value = ureq::post(&format!("{base}/session")).send_json(&caps).expect("new session").body_mut().read_json().expect("session json");
        let session = v["value"]["sessionId"].as_str().unwrap_or_else(|| panic!("no session: {v}")).to_string();
        Browser { driver: child, base, session, _profile: TempDir(profile) }
    }

    fn post(&self, path: &str, body: Value) -> Value {
        let url = format!("{}/session/{}/{path}", self.base, self.session);
        let v: Value = ureq::post(&url).send_json(&body).unwrap_or_else(|e| panic!("webdriver {path}: {e}")).body_mut().read_json().expect("webdriver json");
        v["value"].clone()
    }

    pub fn goto(&self, url: &str) {
        self.post("url", json!({ "url": url }));
    }

    /// Run `script` (a function body; `return` its value) in the page.
    pub fn eval(&self, script: &str) -> Value {
        self.post("execute/sync", json!({ "script": script, "args": [] }))
    }

    /// Poll `script` until it returns something truthy, or panic after `timeout`.
    pub fn wait_for(&self, what: &str, script: &str, timeout: Duration) -> Value {
        let t0 = Instant::now();
        loop {
            let v = self.eval(script);
            if !(v.is_null() || v == json!(false) || v == json!(0) || v == json!("") || v == json!([])) {
                return v;
            }
            assert!(t0.elapsed() < timeout, "timed out after {timeout:?} waiting for {what}");
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    pub fn screenshot(&self, path: &Path) {
        let url = format!("{}/session/{}/screenshot", self.base, self.session);
        let v: Value = ureq::get(&url).call().expect("screenshot").body_mut().read_json().expect("screenshot json");
        let png = base64::engine::general_purpose::STANDARD.decode(v["value"].as_str().expect("base64")).expect("png");
        std::fs::write(path, png).expect("write screenshot");
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        let _ = ureq::delete(&format!("{}/session/{}", self.base, self.session)).call();
        let _ = self.driver.kill();
        let _ = self.driver.wait();
    }
}

/// `uavbeam monitor --listen udpin:127.0.0.1:0 --web 127.0.0.1:0` with
/// the addresses it prints, and its stderr kept.
pub struct WebMonitor {
    child: Child,
    pub listen: SocketAddr,
    pub url: String,
    pub stderr: Arc<Mutex<Vec<String>>>,
}

impl WebMonitor {
    pub fn start(extra: &[&str]) -> WebMonitor {
        let mut child = Command::new(env!("CARGO_BIN_EXE_uavbeam"))
            .args(["monitor", "--listen", "udpin:127.0.0.1:0", "--web", "127.0.0.1:0"])
            .args(extra)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("start uavbeam monitor --web");
        let stderr = Arc::new(Mutex::new(Vec::new()));
        let (tx, rx) = std::sync::mpsc::channel();
        let mut lines = BufReader::new(child.stderr.take().expect("stderr")).lines();
        let keep = stderr.clone();
        std::thread::spawn(move || {
            for l in lines.by_ref().map_while(Result::ok) {
                let _ = tx.send(l.clone());
                keep.lock().expect("stderr lock").push(l);
            }
        });
        let (mut listen, mut url) = (None, None);
        let t0 = Instant::now();
        while listen.is_none() || url.is_none() {
            let l = rx.recv_timeout(Duration::from_secs(20).saturating_sub(t0.elapsed())).expect("monitor printed its addresses");
            if let Some(a) = l.split("listening on udpin:").nth(1) {
                listen = Some(a.trim().parse().expect("listen address"));
            }
            if let Some(u) = l.split("dashboard on ").nth(1) {
                url = Some(u.trim().to_string());
            }
        }
        WebMonitor { child, listen: listen.expect("listen"), url: url.expect("url"), stderr }
    }

    pub fn get_json(&self, path: &str) -> (u16, Value) {
        let r = ureq::get(&format!("{}{}", self.url.trim_end_matches('/'), path)).config().http_status_as_error(false).build().call().expect("GET");
        let status = r.status().as_u16();
        let mut r = r;
        (status, r.body_mut().read_json().unwrap_or(Value::Null))
    }
}

impl Drop for WebMonitor {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
