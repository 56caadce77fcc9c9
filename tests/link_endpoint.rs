//! MAVLink connection strings (issue 14 item 1): every kind pymavlink and MAVProxy write parses to the right link, bad strings are one clear line naming the flag or key, and `--mavlink` / `[mavlink] listen` take several links, `--forward` / `forward` GCS links.
use clap::Parser;
use uavbeam_station::config::{Config, GsArgs, HostPort};
use uavbeam_station::link::endpoint::DEFAULT_BAUD;
use uavbeam_station::link::Endpoint;

#[derive(Parser, Debug)]
struct Cli {
    #[command(flatten)]
    gs: GsArgs,
}

fn args(argv: &[&str]) -> GsArgs {
    Cli::try_parse_from(std::iter::once("uavbeam-gs").chain(argv.iter().copied())).expect("flags parse").gs
}

fn hp(h: &str, p: u16) -> HostPort {
    HostPort { host: h.into(), port: p }
}

#[test]
fn every_kind_parses_as_pymavlink_reads_it() {
    let cases: [(&str, Endpoint, &str, &str); 9] = [
        ("udpin:0.0.0.0:14550", Endpoint::UdpIn(hp("0.0.0.0", 14550)), "udpin", "udpin:0.0.0.0:14550"),
        // pymavlink: `udp:` listens, like udpin.
        ("udp:127.0.0.1:14550", Endpoint::UdpIn(hp("127.0.0.1", 14550)), "udpin", "udpin:127.0.0.1:14550"),
        ("udpout:10.0.0.5:14550", Endpoint::UdpOut(hp("10.0.0.5", 14550)), "udpout", "udpout:10.0.0.5:14550"),
        ("tcp:localhost:5760", Endpoint::TcpClient(hp("localhost", 5760)), "tcp", "tcp:localhost:5760"),
        ("tcpin:0.0.0.0:5760", Endpoint::TcpServer(hp("0.0.0.0", 5760)), "tcpin", "tcpin:0.0.0.0:5760"),
        ("tcpin:[::1]:5760", Endpoint::TcpServer(hp("::1", 5760)), "tcpin", "tcpin:[::1]:5760"),
        ("/dev/ttyUSB0,57600", Endpoint::Serial { path: "/dev/ttyUSB0".into(), baud: 57600 }, "serial", "/dev/ttyUSB0,57600"),
        ("serial:/dev/ttyAMA0:115200", Endpoint::Serial { path: "/dev/ttyAMA0".into(), baud: 115200 }, "serial", "/dev/ttyAMA0,115200"),
        ("/dev/serial/by-id/usb-SiK:radio", Endpoint::Serial { path: "/dev/serial/by-id/usb-SiK:radio".into(), baud: DEFAULT_BAUD }, "serial", "/dev/serial/by-id/usb-SiK:radio,57600"),
    ];
    for (s, want, kind, name) in cases {
        let e = Endpoint::parse(s).unwrap_or_else(|why| panic!("{s}: {why}"));
        assert_eq!(e, want, "{s}");
        assert_eq!(e.kind(), kind, "{s}");
        assert_eq!(e.to_string(), name, "{s}");
        // The canonical name parses back to the same link.
        assert_eq!(Endpoint::parse(name).expect("name parses"), want, "{name}");
    }
}

#[test]
fn bad_strings_say_what_was_expected() {
    let cases: [(&str, &str); 8] = [
        ("udpinn:0.0.0.0:14550", "udpin:HOST:PORT"),
        ("14550", "tcpin:HOST:PORT"),
        ("tcp:localhost", "\"tcp:HOST:PORT\" with"),
        ("tcpin:0.0.0.0:99999", "port number"),
        ("udpout::14550", "host name"),
        ("/dev/ttyUSB0,fast", "baud rate"),
        ("serial:/dev/ttyUSB0:0", "baud rate"),
        ("/dev/tty USB0,57600", "serial device path"),
    ];
    for (s, want) in cases {
        let why = Endpoint::parse(s).expect_err(s);
        assert!(why.contains(want), "{s}: {why}");
        assert!(!why.contains('\n'), "one line: {why}");
    }
    // Through the flags and the file, the error names the flag or key.
    let e = Config::build(&args(&["--mavlink", "udpin:0.0.0.0:14550", "--mavlink", "tcp:nohost"])).expect_err("bad");
    let msg = e.to_string();
    assert!(msg.contains("--mavlink") && msg.contains("tcp:nohost"), "{msg}");
    let e = Config::build(&args(&["--forward", "udpout:1.2.3.4"])).expect_err("bad");
    assert!(e.to_string().contains("--forward"), "{e}");
    let e = Config::from_sources(Some(("t.toml", "[mavlink]\nlisten = [\"udpin:0.0.0.0:14550\", \"bogus\"]\n"))).expect_err("bad");
    assert!(e.to_string().contains("mavlink.listen[1]"), "{e}");
    let e = Config::from_sources(Some(("t.toml", "[mavlink]\nforward = [\"udpout:x\"]\n"))).expect_err("bad");
    assert!(e.to_string().contains("mavlink.forward[0]"), "{e}");
    let e = Config::from_sources(Some(("t.toml", "[mavlink]\nlisten = []\n"))).expect_err("bad");
    assert!(e.to_string().contains("mavlink.listen"), "{e}");
}

#[test]
fn several_links_from_flags_and_file() {
    let c = Config::build(&args(&[
        "--mavlink",
        "tcpin:0.0.0.0:5760",
        "--mavlink",
        "udp:0.0.0.0:14555",
        "--mavlink",
        "/dev/ttyUSB0,57600",
        "--forward",
        "udpout:127.0.0.1:14551",
    ]))
    .expect("valid");
    let kinds: Vec<&str> = c.mavlink.links.iter().map(Endpoint::kind).collect();
    assert_eq!(kinds, ["tcpin", "udpin", "serial"]);
    // The socket the caller binds is the first udpin link's.
    assert_eq!(c.mavlink.listen, hp("0.0.0.0", 14555));
    assert_eq!(c.mavlink.forward, vec![Endpoint::UdpOut(hp("127.0.0.1", 14551))]);

    let c = Config::from_sources(Some(("t.toml", "[mavlink]\nlisten = [\"tcp:10.0.0.2:5760\", \"udpin:0.0.0.0:14550\"]\nforward = [\"tcpin:0.0.0.0:5770\"]\n"))).expect("valid");
    assert_eq!(c.mavlink.links, vec![Endpoint::TcpClient(hp("10.0.0.2", 5760)), Endpoint::UdpIn(hp("0.0.0.0", 14550))]);
    assert_eq!(c.mavlink.forward, vec![Endpoint::TcpServer(hp("0.0.0.0", 5770))]);
    // One string is a one-link list (the old form).
    let c = Config::default();
    assert_eq!(c.mavlink.links, vec![Endpoint::UdpIn(hp("0.0.0.0", 14550))]);
    assert!(c.mavlink.forward.is_empty());
    // No udpin link: nothing to bind for it.
    let c = Config::build(&args(&["--mavlink", "tcp:127.0.0.1:5760"])).expect("valid");
    assert_eq!(c.mavlink.listen.port, 0);
}
