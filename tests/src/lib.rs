//! Helpers shared by neuronav's end-to-end tests: locating the built binaries and
//! running them as real child processes that are always killed, with a timeout on every wait.
//!
//! The binaries are the release builds in `target/release` (override with
//! `NEURONAV_BIN_DIR`); `scripts/test.sh` builds them before running the tests.

use std::io::Read;
use std::net::{TcpListener, UdpSocket};
use std::path::PathBuf;
use std::process::{Child, Command, ExitStatus, Output, Stdio};
use std::time::{Duration, Instant};

/// Path of a workspace binary (`neuronav-sim`, `neuronav-companion`).
///
/// Panics with instructions when it has not been built: a test cannot run without it.
pub fn bin_path(name: &str) -> PathBuf {
    let dir = std::env::var_os("NEURONAV_BIN_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../target/release"));
    let path = dir.join(name);
    assert!(
        path.is_file(),
        "{} not found: build it first with `cargo build --release --workspace`",
        path.display()
    );
    path
}

/// A command for a workspace binary with logging at `info`.
pub fn command(name: &str) -> Command {
    let mut cmd = Command::new(bin_path(name));
    cmd.env("RUST_LOG", std::env::var("RUST_LOG").unwrap_or_else(|_| "info".into()));
    cmd
}

/// Run a short-lived command to completion, killing it after `timeout`. Its output is read
/// while it runs (on threads), so a chatty command cannot fill a pipe and block.
pub fn run_with_timeout(mut cmd: Command, timeout: Duration) -> Output {
    let child = cmd.stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().expect("spawn");
    let mut guard = ChildGuard::new(child);
    let drain = |mut pipe: Box<dyn Read + Send>| {
        std::thread::spawn(move || {
            let mut buf = Vec::new();
            let _ = pipe.read_to_end(&mut buf);
            buf
        })
    };
    let stdout = drain(Box::new(guard.child_mut().stdout.take().expect("piped stdout")));
    let stderr = drain(Box::new(guard.child_mut().stderr.take().expect("piped stderr")));
    let deadline = Instant::now() + timeout;
    let status = loop {
        if let Some(status) = guard.child_mut().try_wait().expect("try_wait") {
            break status;
        }
        assert!(Instant::now() < deadline, "command did not finish within {timeout:?}");
        std::thread::sleep(Duration::from_millis(20));
    };
    drop(guard.into_inner());
    Output {
        status,
        stdout: stdout.join().expect("stdout reader"),
        stderr: stderr.join().expect("stderr reader"),
    }
}

/// A child process that is killed when dropped, so no test leaves processes behind.
#[derive(Debug)]
pub struct ChildGuard {
    child: Option<Child>,
}

impl ChildGuard {
    pub fn new(child: Child) -> Self {
        Self { child: Some(child) }
    }

    pub fn child_mut(&mut self) -> &mut Child {
        self.child.as_mut().expect("child present until dropped")
    }

    /// Send SIGINT (as Ctrl-C would) and wait up to `timeout` for a clean exit.
    pub fn interrupt(&mut self, timeout: Duration) -> Option<ExitStatus> {
        let child = self.child_mut();
        let pid = child.id().to_string();
        let sent = Command::new("kill").args(["-INT", &pid]).status().expect("run kill -INT (procps)");
        assert!(sent.success(), "kill -INT {pid}: {sent}");
        let deadline = Instant::now() + timeout;
        while Instant::now() < deadline {
            if let Ok(Some(status)) = child.try_wait() {
                return Some(status);
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        None
    }

    /// Give up ownership (the caller now waits for the child).
    pub fn into_inner(mut self) -> Child {
        self.child.take().expect("child present until dropped")
    }
}

impl Drop for ChildGuard {
    fn drop(&mut self) {
        if let Some(mut child) = self.child.take() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

/// A UDP port that was free a moment ago on 127.0.0.1.
pub fn free_udp_port() -> u16 {
    UdpSocket::bind("127.0.0.1:0").and_then(|s| s.local_addr()).expect("bind udp").port()
}

/// A TCP port that was free a moment ago on 127.0.0.1.
pub fn free_tcp_port() -> u16 {
    TcpListener::bind("127.0.0.1:0").and_then(|s| s.local_addr()).expect("bind tcp").port()
}

/// Poll `f` every 20 ms until it returns `Some`, or give up after `timeout`.
pub fn wait_for<T>(timeout: Duration, mut f: impl FnMut() -> Option<T>) -> Option<T> {
    let deadline = Instant::now() + timeout;
    loop {
        if let Some(v) = f() {
            return Some(v);
        }
        if Instant::now() >= deadline {
            return None;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}
