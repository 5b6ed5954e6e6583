//! The binaries behave as command-line tools: `--help`, `--version`, and a bad config is a
//! clear error with a non-zero exit, never a panic.

use std::io::{BufRead, BufReader, Write};
use std::sync::mpsc;
use std::time::Duration;

use neuronav_tests::{command, run_with_timeout};

const T: Duration = Duration::from_secs(20);

#[test]
fn both_binaries_print_help_and_version() {
    for bin in ["neuronav-companion", "neuronav-sim"] {
        let mut cmd = command(bin);
        cmd.arg("--help");
        let out = run_with_timeout(cmd, T);
        assert!(out.status.success(), "{bin} --help failed: {out:?}");
        let help = String::from_utf8_lossy(&out.stdout);
        assert!(help.contains("Usage"), "{bin} --help: {help}");

        let mut cmd = command(bin);
        cmd.arg("--version");
        let out = run_with_timeout(cmd, T);
        assert!(out.status.success());
        let version = String::from_utf8_lossy(&out.stdout);
        assert!(version.contains(env!("CARGO_PKG_VERSION")), "{bin} --version: {version}");
    }
}

#[test]
fn companion_checks_the_shipped_config() {
    let mut cmd = command("neuronav-companion");
    cmd.args([
        "--config",
        concat!(env!("CARGO_MANIFEST_DIR"), "/../deploy/neuronav-companion.toml"),
        "--check-config",
        "--mavlink-listen",
        "127.0.0.1:14999",
    ]);
    // The check prints the configuration it would run with, also when logging is off.
    cmd.env("RUST_LOG", "off");
    let out = run_with_timeout(cmd, T);
    assert!(out.status.success(), "{out:?}");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("configuration is valid"), "stdout: {stdout}");
    assert!(stdout.contains("\"drone1\""), "the shipped vehicle id: {stdout}");
    assert!(stdout.contains("127.0.0.1:14999"), "the override applied: {stdout}");
}

#[test]
fn companion_rejects_a_bad_config_clearly() {
    let mut file = tempfile::NamedTempFile::new().unwrap();
    writeln!(file, "[mavlink]\nheartbeat_timeout_ms = 1\n").unwrap();
    let mut cmd = command("neuronav-companion");
    cmd.args(["--check-config", "--config"]).arg(file.path());
    let out = run_with_timeout(cmd, T);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("mavlink.heartbeat_timeout_ms"), "stderr: {err}");
    assert!(!err.contains("panicked"), "stderr: {err}");

    let mut cmd = command("neuronav-companion");
    cmd.args(["--config", "/nonexistent/companion.toml"]);
    let out = run_with_timeout(cmd, T);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/companion.toml"));
}

#[test]
fn companion_stops_cleanly_on_ctrl_c() {
    let port = neuronav_tests::free_udp_port();
    let mut cmd = command("neuronav-companion");
    cmd.args(["--mavlink-listen", &format!("127.0.0.1:{port}")])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null());
    let mut child = neuronav_tests::ChildGuard::new(cmd.spawn().unwrap());
    // The log goes to stdout; read it on a thread so that every wait has a timeout.
    let stdout = child.child_mut().stdout.take().unwrap();
    let (tx, log) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    // Up and listening: the signal now tests the shutdown, not the startup.
    let listening = neuronav_tests::wait_for(T, || {
        log.try_recv().ok().filter(|l| l.contains("companion listening")).map(drop)
    });
    assert!(listening.is_some(), "no \"companion listening\" log line within {T:?}");
    let status = child.interrupt(Duration::from_secs(10)).expect("exits within 10 s of SIGINT");
    assert!(status.success(), "exit status {status:?}");
    let rest: Vec<String> = std::iter::from_fn(|| log.recv_timeout(T).ok()).collect();
    assert!(rest.iter().any(|l| l.contains("shutdown requested")), "log after SIGINT: {rest:?}");
}

#[test]
fn simulator_zenoh_flag_opens_the_endpoint() {
    let zenoh_port = neuronav_tests::free_tcp_port();
    let mut cmd = command("neuronav-sim");
    cmd.args([
        "run",
        "--scenario",
        concat!(env!("CARGO_MANIFEST_DIR"), "/../simulator/scenarios/default.toml"),
    ])
    .args([
        "--gcs-port",
        "0",
        "--api-port",
        "0",
        "--gcs-remote",
        "127.0.0.1:9",
        "--api-remote",
        "127.0.0.1:9",
    ])
    .args(["--zenoh-listen", &format!("tcp/127.0.0.1:{zenoh_port}")])
    .stdout(std::process::Stdio::null())
    .stderr(std::process::Stdio::null());
    let mut child = neuronav_tests::ChildGuard::new(cmd.spawn().unwrap());
    // Connect and hang up at once: a silent half-open link would hold Zenoh's accept for
    // its accept timeout (10 s) and delay the shutdown below.
    let connected = neuronav_tests::wait_for(Duration::from_secs(20), || {
        std::net::TcpStream::connect(("127.0.0.1", zenoh_port)).ok().map(drop)
    });
    assert!(connected.is_some(), "nothing listens on the --zenoh-listen endpoint");
    let status = child.interrupt(Duration::from_secs(10)).expect("exits within 10 s of SIGINT");
    assert!(status.success(), "exit status {status:?}");
}

#[test]
fn simulator_refuses_zenoh_listen_for_a_client_session() {
    // A client does not listen: the override would silently do nothing.
    let mut file = tempfile::NamedTempFile::new().unwrap();
    writeln!(file, "[zenoh]\nmode = \"client\"\nconnect = [\"tcp/127.0.0.1:7999\"]").unwrap();
    let mut cmd = command("neuronav-sim");
    cmd.args([
        "run",
        "--scenario",
        concat!(env!("CARGO_MANIFEST_DIR"), "/../simulator/scenarios/default.toml"),
    ])
    .arg("--config")
    .arg(file.path())
    .args(["--zenoh-listen", "tcp/127.0.0.1:7998"]);
    let out = run_with_timeout(cmd, T);
    assert!(!out.status.success(), "{out:?}");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--zenoh-listen") && err.contains("client"), "stderr: {err}");
    assert!(!err.contains("panicked"), "stderr: {err}");
}
