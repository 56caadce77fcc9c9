//! `/metrics` and `/healthz` of a live ground station (issue 29): two simulated vehicles' series scraped with sane values, `/healthz` 503 while the UDP front end is stopped and 200 once it is back, 503 when no vehicle is heard; the `[metrics]` config and flag; the example alert rules and Grafana dashboard name only metrics the GS exports, and docs/metrics.md lists them all.
mod support;

use serde_json::Value as Json;
use std::collections::{BTreeMap, BTreeSet};
use std::net::SocketAddr;
use std::time::{Duration, Instant};
use support::station::*;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use uavbeam_sim::{FrontendOptions, FrontendParams};
use uavbeam_station::config::{Config, GsArgs, HostPort};
use uavbeam_station::service::FrontEndSpec;

/// `GET path` over HTTP/1.0 (the server closes after the answer): status and body.
async fn get(addr: SocketAddr, path: &str) -> (u16, String) {
    let fetch = async {
        let mut s = tokio::net::TcpStream::connect(addr).await?;
        s.write_all(format!("GET {path} HTTP/1.0\r\nHost: {addr}\r\n\r\n").as_bytes()).await?;
        let mut raw = Vec::new();
        s.read_to_end(&mut raw).await?;
        std::io::Result::Ok(String::from_utf8_lossy(&raw).into_owned())
    };
    let text = tokio::time::timeout(Duration::from_secs(10), fetch).await.expect("HTTP answer within 10 s").expect("HTTP");
    let (head, body) = text.split_once("\r\n\r\n").unwrap_or((&text, ""));
    let code = head.split_whitespace().nth(1).and_then(|c| c.parse().ok()).unwrap_or(0);
    (code, body.to_string())
}

/// One sample of the OpenMetrics text: name, labels, value.
type Sample = (String, BTreeMap<String, String>, f64);

fn parse(text: &str) -> Vec<Sample> {
    let mut out = Vec::new();
    for line in text.lines().filter(|l| !l.starts_with('#') && !l.is_empty()) {
        let (series, value) = line.rsplit_once(' ').expect("a value after the series");
        let (name, labels) = match series.split_once('{') {
            Some((n, rest)) => (n, rest.strip_suffix('}').expect("closing brace")),
            None => (series, ""),
        };
        let labels = labels
            .split("\",")
            .filter(|p| !p.is_empty())
            .map(|p| {
                let (k, v) = p.split_once("=\"").expect("key=\"value\"");
                (k.to_string(), v.trim_end_matches('"').to_string())
            })
            .collect();
        out.push((name.to_string(), labels, value.parse().expect("a number")));
    }
    out
}

/// The value of `name` with every label of `want`, if exactly one series has them.
fn value(samples: &[Sample], name: &str, want: &[(&str, &str)]) -> Option<f64> {
    let hits: Vec<f64> = samples
        .iter()
        .filter(|(n, l, _)| n == name && want.iter().all(|(k, v)| l.get(*k).map(String::as_str) == Some(*v)))
        .map(|s| s.2)
        .collect();
    (hits.len() == 1).then(|| hits[0])
}

/// Poll `f` every 100 ms until it returns `Some`, for at most `limit`.
async fn poll<T, F: std::future::Future<Output = Option<T>>>(limit: Duration, what: &str, mut f: impl FnMut() -> F) -> T {
    let t0 = Instant::now();
    loop {
        if let Some(v) = f().await {
            return v;
        }
        assert!(t0.elapsed() < limit, "{what}: not within {limit:?}");
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

fn frontend_options(listen: HostPort, truth: HostPort, seed: u64) -> FrontendOptions {
    let mut params = FrontendParams::from_config(&Config::default());
    params.seed = seed;
    FrontendOptions::new(listen, truth, params)
}

/// Blocks of vehicle `v` by every estimate.
fn blocks_of(samples: &[Sample], v: &str) -> f64 {
    samples.iter().filter(|(n, l, _)| n == "uavbeam_vehicle_blocks_total" && l.get("vehicle").map(String::as_str) == Some(v)).map(|s| s.2).sum()
}

/// Both vehicles' block series, once each has an achieved gain and 20 blocks.
fn vehicle_series(samples: &[Sample]) -> Option<[(f64, f64, f64); 2]> {
    let one = |v: &str| {
        if blocks_of(samples, v) < 20.0 {
            return None;
        }
        let g = value(samples, "uavbeam_vehicle_gain", &[("vehicle", v), ("kind", "achieved")])?;
        let se = value(samples, "uavbeam_vehicle_se", &[("vehicle", v), ("kind", "achieved")])?;
        let eff = value(samples, "uavbeam_vehicle_se_effective", &[("vehicle", v), ("kind", "achieved")])?;
        Some((g, se, eff))
    };
    Some([one("1/1")?, one("2/1")?])
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_vehicles_are_scraped_and_healthz_follows_the_front_end() {
    let fe = uavbeam_sim::spawn_frontend(frontend_options(HostPort::parse("127.0.0.1:0").unwrap(), HostPort::parse("127.0.0.1:0").unwrap(), 29)).await.unwrap();
    let (fe_listen, fe_truth) = (fe.listen_addr, fe.truth_addr);
    let mut o = options();
    o.status_period = Duration::from_millis(200);
    o.frontend = FrontEndSpec::udp(fe_listen, Duration::from_millis(5));
    o.metrics_stale_after = Duration::from_secs(2);
    let (gs, http) = start_serving_metrics(o, Some(fe_truth)).await;
    let fleet = spawn(gs.vehicle_options(1, 2, 29)).await;

    let text = poll(Duration::from_secs(60), "both vehicles' gain on /metrics", || async move {
        let (code, body) = get(http, "/metrics").await;
        (code == 200 && vehicle_series(&parse(&body)).is_some()).then_some(body)
    })
    .await;
    let samples = parse(&text);
    let shown: Vec<&str> = text.lines().filter(|l| !l.starts_with('#')).filter(|l| l.contains("vehicle=\"1/1\"") || l.starts_with("uavbeam_link") || !l.contains('{')).collect();
    eprintln!("{}", shown.join("\n"));
    for (v, (gain, se, eff)) in ["1/1", "2/1"].iter().zip(vehicle_series(&samples).unwrap()) {
        assert!(gain > 0.0 && gain <= 1.0, "{v}: gain {gain}");
        assert!(se > 0.0 && eff > 0.0 && eff <= se + 1e-9, "{v}: SE {se}, effective {eff}");
        let pred = value(&samples, "uavbeam_vehicle_gain", &[("vehicle", v), ("kind", "predicted")]).expect("predicted gain");
        assert!(pred > 0.0 && pred <= 1.0, "{v}: predicted gain {pred}");
        let pilots = value(&samples, "uavbeam_vehicle_pilots_per_block", &[("vehicle", v)]).expect("pilots per block");
        assert!((0.0..=400.0).contains(&pilots), "{v}: {pilots} pilots per block");
        let age = value(&samples, "uavbeam_vehicle_gps_age_seconds", &[("vehicle", v)]).expect("gps age");
        assert!((0.0..2.0).contains(&age), "{v}: GPS age {age}");
        let states: Vec<&Sample> = samples.iter().filter(|(n, l, _)| n == "uavbeam_vehicle_beam_state" && l["vehicle"] == *v).collect();
        assert_eq!(states.len(), 10, "{v}: one series per state");
        assert_eq!(states.iter().filter(|s| s.2 == 1.0).count(), 1, "{v}: one current state");
        assert_eq!(value(&samples, "uavbeam_vehicle_link_up", &[("vehicle", v)]), Some(1.0), "{v}");
        // Two vehicles on one analog array: about half the frame each.
        let share = value(&samples, "uavbeam_vehicle_share", &[("vehicle", v)]).expect("share");
        let thr = value(&samples, "uavbeam_vehicle_throughput", &[("vehicle", v)]).expect("throughput");
        assert!(share > 0.3 && share <= 1.0 && thr > 0.0 && thr <= share * se * 1.1, "{v}: share {share}, throughput {thr}, SE {se}");
    }
    let air: f64 = ["pilots", "data", "idle"].iter().map(|u| value(&samples, "uavbeam_air_fraction", &[("use", u)]).expect("air fraction")).sum();
    assert!((air - 1.0).abs() < 1e-9, "air fractions sum to {air}");
    assert_eq!(value(&samples, "uavbeam_air_rf_chains", &[]), Some(1.0));
    assert!(value(&samples, "uavbeam_blocks_total", &[]).is_some_and(|b| b >= 40.0));
    assert_eq!(value(&samples, "uavbeam_vehicles", &[]), Some(2.0));
    assert!(samples.iter().any(|(n, l, _)| n == "uavbeam_link_frames_received_total" && l.get("link").is_some_and(|l| l.starts_with("udpin:"))));
    let (code, body) = poll(Duration::from_secs(30), "/healthz 200 while tracking", || async move { Some(get(http, "/healthz").await).filter(|(c, _)| *c == 200) }).await;
    eprintln!("/healthz {code}: {body}");
    assert_eq!(serde_json::from_str::<Json>(&body).expect("JSON")["status"], "ok", "{body}");

    // The front end stops: /healthz says so, and /metrics agrees.
    fe.stop().await.unwrap();
    let body = poll(Duration::from_secs(30), "/healthz 503 with the front end stopped", || async move {
        let (code, body) = get(http, "/healthz").await;
        (code == 503 && body.contains("front end failing")).then_some(body)
    })
    .await;
    eprintln!("/healthz 503: {body}");
    let down = parse(&get(http, "/metrics").await.1);
    assert_eq!(value(&down, "uavbeam_healthy", &[]), Some(0.0));
    assert!(value(&down, "uavbeam_frontend_requests_total", &[("outcome", "timeout")]).unwrap_or(0.0) + value(&down, "uavbeam_frontend_requests_total", &[("outcome", "io")]).unwrap_or(0.0) > 0.0);

    // It returns on the same ports: healthy again.
    let fe = uavbeam_sim::spawn_frontend(frontend_options(hp(fe_listen), hp(fe_truth), 30)).await.unwrap();
    let body = poll(Duration::from_secs(60), "/healthz 200 with the front end back", || async move {
        let (code, body) = get(http, "/healthz").await;
        (code == 200).then_some(body)
    })
    .await;
    eprintln!("/healthz 200 again: {body}");

    // No vehicle heard for stale_after: unhealthy.
    fleet.stop().await.unwrap();
    let body = poll(Duration::from_secs(30), "/healthz 503 with no vehicle heard", || async move {
        let (code, body) = get(http, "/healthz").await;
        (code == 503 && body.contains("no vehicle heard")).then_some(body)
    })
    .await;
    eprintln!("/healthz 503: {body}");
    gs.stop().await;
    fe.stop().await.unwrap();
    // The server stopped with the service.
    assert!(tokio::net::TcpStream::connect(http).await.is_err(), "the metrics server outlived the service");
}

/// With a bus: the lease state on `/metrics`, and `/healthz` 503 while the
/// site is cut off from the bus (its held lease goes unrenewed), 200 once back.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_bus_lease_is_on_metrics_and_a_lost_bus_fails_healthz() {
    let Some(nats) = support::sites::Nats::start("metrics") else { return };
    let proxy = support::sites::Proxy::start(nats.port);
    let cfg = Config::from_sources(Some(("bus.toml", &format!("[bus]\nurl = \"{}\"\nsite_id = \"m1\"\n", proxy.url())))).expect("bus config");
    let mut o = options();
    o.bus = uavbeam_station::bus::BusOptions::from_config(&cfg.bus);
    o.status_period = Duration::from_millis(200);
    let (gs, http) = start_serving_metrics(o, None).await;
    let fleet = spawn(gs.vehicle_options(5, 1, 31)).await;
    let samples = poll(Duration::from_secs(60), "the site serving its vehicle on the bus, healthy", || async move {
        let s = parse(&get(http, "/metrics").await.1);
        let serving = value(&s, "uavbeam_bus_connected", &[("site", "m1")]) == Some(1.0) && value(&s, "uavbeam_vehicle_serving", &[("vehicle", "5/1")]) == Some(1.0);
        (serving && value(&s, "uavbeam_healthy", &[]) == Some(1.0)).then_some(s)
    })
    .await;
    let age = value(&samples, "uavbeam_vehicle_lease_age_seconds", &[("vehicle", "5/1"), ("owner", "m1")]).expect("lease age");
    assert!((0.0..0.5).contains(&age), "lease age {age}");
    assert!(value(&samples, "uavbeam_bus_events_total", &[("event", "created")]) == Some(1.0), "one record created");

    proxy.cut();
    let body = poll(Duration::from_secs(30), "/healthz 503 with the bus cut", || async move {
        let (code, body) = get(http, "/healthz").await;
        (code == 503 && body.contains("bus: site m1")).then_some(body)
    })
    .await;
    eprintln!("/healthz 503, bus cut: {body}");
    proxy.restore();
    let body = poll(Duration::from_secs(60), "/healthz 200 with the bus back", || async move { Some(get(http, "/healthz").await).filter(|(c, _)| *c == 200).map(|(_, b)| b) }).await;
    eprintln!("/healthz 200, bus back: {body}");
    fleet.stop().await.unwrap();
    gs.stop().await;
}

/// Every name a scrape describes (`# TYPE`), as its samples are named.
fn described(text: &str) -> BTreeSet<String> {
    text.lines()
        .filter_map(|l| l.strip_prefix("# TYPE "))
        .map(|l| {
            let mut w = l.split_whitespace();
            let (name, kind) = (w.next().unwrap_or(""), w.next().unwrap_or(""));
            if kind == "counter" { format!("{name}_total") } else { name.to_string() }
        })
        .collect()
}

/// Every `uavbeam_…` token in the strings of a parsed document.
fn referenced(doc: &Json, out: &mut BTreeSet<String>) {
    match doc {
        Json::String(s) => {
            let mut rest = s.as_str();
            while let Some(i) = rest.find("uavbeam_") {
                let tail = &rest[i..];
                let end = tail.find(|c: char| !(c.is_ascii_alphanumeric() || c == '_' || c == ':')).unwrap_or(tail.len());
                out.insert(tail[..end].to_string());
                rest = &tail[end..];
            }
        }
        Json::Array(a) => a.iter().for_each(|v| referenced(v, out)),
        Json::Object(o) => o.values().for_each(|v| referenced(v, out)),
        _ => {}
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn deploy_alert_rules_and_dashboard_name_only_exported_metrics() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let (gs, http) = start_serving_metrics(options(), None).await;
    let (code, text) = get(http, "/metrics").await;
    gs.stop().await;
    assert_eq!(code, 200, "{text}");
    let exported = described(&text);
    let declared: BTreeSet<String> = uavbeam_station::metrics::sample_names().into_iter().collect();
    assert_eq!(exported, declared, "a live scrape describes every declared family");

    let rules_path = root.join("deploy/prometheus/uavbeam-alerts.yml");
    let yaml: serde_yaml::Value = serde_yaml::from_str(&std::fs::read_to_string(&rules_path).expect("rules file")).expect("rules parse as YAML");
    let rules: Json = serde_json::to_value(&yaml).expect("YAML as JSON");
    let mut alerts = BTreeSet::new();
    for group in rules["groups"].as_array().expect("groups") {
        for r in group["rules"].as_array().expect("rules") {
            let name = r["alert"].as_str().expect("an alert name");
            assert!(r["expr"].as_str().is_some_and(|e| !e.trim().is_empty()), "{name}: expr");
            assert!(r["labels"]["severity"].is_string() && r["annotations"]["summary"].is_string(), "{name}: severity and summary");
            alerts.insert(name.to_string());
        }
    }
    for want in ["UavbeamBeamLost", "UavbeamNoVehicle", "UavbeamDeadlineMisses", "UavbeamFrontEndErrors", "UavbeamUnhealthy"] {
        assert!(alerts.contains(want), "{want} missing from {alerts:?}");
    }
    // The rules' unit tests (for promtool) feed series the GS exports.
    let tests_path = root.join("deploy/prometheus/uavbeam-alerts.test.yml");
    let unit: serde_yaml::Value = serde_yaml::from_str(&std::fs::read_to_string(&tests_path).expect("rule tests")).expect("rule tests parse as YAML");
    let unit: Json = serde_json::to_value(&unit).expect("YAML as JSON");
    assert_eq!(unit["rule_files"][0], "uavbeam-alerts.yml");
    let tested: BTreeSet<&str> = unit["tests"].as_array().expect("tests").iter().flat_map(|t| t["alert_rule_test"].as_array().into_iter().flatten()).filter_map(|a| a["alertname"].as_str()).collect();
    assert!(tested.iter().all(|a| alerts.contains(*a)) && tested.len() >= 4, "{tested:?}");
    let dashboard: Json = serde_json::from_str(&std::fs::read_to_string(root.join("deploy/grafana/uavbeam.json")).expect("dashboard")).expect("dashboard JSON");
    let panels = dashboard["panels"].as_array().expect("panels");
    assert!(panels.len() >= 10 && panels.iter().all(|p| p["targets"].as_array().is_some_and(|t| !t.is_empty())));
    for (what, doc) in [("alert rules", &rules), ("rule tests", &unit), ("dashboard", &dashboard)] {
        let mut names = BTreeSet::new();
        referenced(doc, &mut names);
        assert!(names.len() >= 5, "{what}: {names:?}");
        let unknown: Vec<&String> = names.difference(&exported).collect();
        assert!(unknown.is_empty(), "{what} name metrics the GS does not export: {unknown:?}");
    }
    // docs/metrics.md lists every series.
    let doc = std::fs::read_to_string(root.join("docs/metrics.md")).expect("docs/metrics.md");
    let undocumented: Vec<&String> = exported.iter().filter(|n| !doc.contains(&format!("`{n}`"))).collect();
    assert!(undocumented.is_empty(), "docs/metrics.md does not list {undocumented:?}");
    // promtool (Debian's `prometheus` package, installed by .ci/run) checks
    // the rules and runs their unit tests; without it (and without
    // UAVBEAM_REQUIRE_ALL) the parser checks above stand alone.
    let Some(promtool) = support::prerequisites::binary("promtool", "prometheus", &["/usr/bin/promtool"]) else { return };
    for args in [["check", "rules"], ["test", "rules"]] {
        let file = if args[0] == "check" { &rules_path } else { &tests_path };
        let out = std::process::Command::new(&promtool).args(args).arg(file).output().expect("run promtool");
        assert!(out.status.success(), "promtool {args:?}: {}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    }
}

fn user(text: &str) -> Result<Config, uavbeam_station::config::ConfigError> {
    Config::from_sources(Some(("test.toml", text)))
}

#[test]
fn metrics_config_is_off_by_default_written_explicitly_and_round_trips() {
    let d = Config::default();
    assert_eq!((d.metrics.listen.clone(), d.metrics.stale_after), (None, Duration::from_secs(5)));
    assert!(uavbeam_station::config::DEFAULT_TOML.contains("--metrics-listen"), "default.toml's header names the flag");
    let c = user("[metrics]\nlisten = \"127.0.0.1:9184\"\nstale_after_s = 7\n").expect("valid");
    assert_eq!(c.metrics.listen, Some(HostPort::parse("127.0.0.1:9184").unwrap()));
    assert_eq!(c.metrics.stale_after, Duration::from_secs(7));
    // Any address written is served as written (a WARN names a non-loopback one).
    assert!(user("[metrics]\nlisten = \"0.0.0.0:9184\"\n").expect("valid").metrics.listen.is_some());
    for c in [d, c] {
        let text = c.to_toml().expect("printable");
        assert!(text.contains("[metrics]"), "{text}");
        assert_eq!(Config::from_sources(Some(("printed", &text))).expect("parses back"), c, "{text}");
    }
    let flag = Config::build(&GsArgs { metrics_listen: Some("[::1]:9185".into()), ..GsArgs::default() }).expect("flag");
    assert_eq!(flag.metrics.listen.map(|h| h.to_string()).as_deref(), Some("[::1]:9185"));
    for (text, want) in [
        ("[metrics]\nlisten = \"9184\"\n", "metrics.listen"),
        ("[metrics]\nlisten = \"127.0.0.1:0\"\n", "1..=65535"),
        ("[metrics]\nstale_after_s = 0\n", "metrics.stale_after_s"),
        ("[metrics]\nport = 1\n", "port"),
    ] {
        let e = user(text).expect_err(text).to_string();
        assert!(e.contains(want), "{text}: {e}");
    }
    let e = Config::build(&GsArgs { metrics_listen: Some("localhost".into()), ..GsArgs::default() }).expect_err("no port").to_string();
    assert!(e.contains("--metrics-listen") && e.contains("HOST:PORT"), "{e}");
}

/// `uavbeam gs --metrics-listen` serves /healthz from the binary (the config
/// wiring, `bind_sockets`), and stops with the service on SIGTERM.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_gs_binary_serves_metrics_from_its_flag() {
    // A free port: bound, read, released (the binary binds it next).
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let addr: SocketAddr = format!("127.0.0.1:{port}").parse().unwrap();
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_uavbeam"))
        .args(["gs", "-q", "--metrics-listen", &addr.to_string(), "--mavlink", "udpin:127.0.0.1:0", "--truth", "udpin:127.0.0.1:0", "--frontend", "sim"])
        .env_remove("UAVBEAM_CONFIG")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("uavbeam gs");
    // No vehicle yet, but inside stale_after (5 s) of the start: healthy
    // once the first status tick is in.
    let body = poll(Duration::from_secs(30), "the binary's /healthz 200", || async move {
        match tokio::net::TcpStream::connect(addr).await {
            Ok(_) => Some(get(addr, "/healthz").await).filter(|(c, _)| *c == 200).map(|(_, b)| b),
            Err(_) => None,
        }
    })
    .await;
    assert!(body.contains("\"status\":\"ok\""), "{body}");
    let (code, text) = get(addr, "/metrics").await;
    assert!(code == 200 && text.contains("# TYPE uavbeam_vehicle_gain gauge") && text.contains("uavbeam_healthy 1"), "{code} {text}");
    // SAFETY: a signal to the child this test started.
    unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    let status = child.wait().expect("exit");
    assert!(status.success(), "{status:?}");
}
