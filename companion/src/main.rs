//! `neuronav-companion`: the companion-computer daemon. Thin: CLI, config, logging, then
//! hand over to the library.

use std::path::PathBuf;

use anyhow::Context;
use clap::Parser;
use neuronav_companion::CompanionConfig;
use neuronav_companion::daemon::Daemon;
use tracing::info;

/// neuronav companion: the companion-computer daemon. It keeps the MAVLink link to the
/// autopilot (its HEARTBEAT, link-loss detection); gate detection and planning build on it.
#[derive(Debug, Parser)]
#[command(version)]
struct Cli {
    /// TOML configuration file (defaults are documented in deploy/neuronav-companion.toml).
    #[arg(short, long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Override the MAVLink listen address, e.g. 0.0.0.0:14540.
    #[arg(long, value_name = "ADDR")]
    mavlink_listen: Option<std::net::SocketAddr>,
    /// Parse and validate the configuration, print it (to stdout, whatever the log level),
    /// and exit.
    #[arg(long)]
    check_config: bool,
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .init();

    let mut cfg = match &cli.config {
        Some(path) => CompanionConfig::load(path).with_context(|| format!("loading {}", path.display()))?,
        None => CompanionConfig::default(),
    };
    if let Some(addr) = cli.mavlink_listen {
        cfg.mavlink.listen = addr;
    }
    cfg.validate().context("validating configuration")?;
    if cli.check_config {
        use std::io::Write as _;
        writeln!(std::io::stdout(), "{cfg:#?}\nconfiguration is valid").context("writing to stdout")?;
        return Ok(());
    }

    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .context("starting the tokio runtime")?;
    runtime.block_on(async move {
        let shutdown = shutdown_signal()?;
        let daemon = Daemon::bind(cfg.clone()).await?;
        info!(vehicle = %cfg.vehicle_id, mavlink = %daemon.local_addr()?, "companion listening");
        // Tell systemd (Type=notify) we are up; a no-op outside systemd.
        let _ = sd_notify::notify(false, &[sd_notify::NotifyState::Ready]);
        let summary = daemon.run(shutdown).await?;
        info!(?summary, "bye");
        anyhow::Ok(())
    })
}

/// A future that resolves on Ctrl-C (SIGINT) or SIGTERM. The handlers are installed here,
/// before the socket is bound, so that a signal from then on stops cleanly (`ctrl_c()` would
/// install its handler only once the daemon first polls it).
#[cfg(unix)]
fn shutdown_signal() -> anyhow::Result<impl std::future::Future<Output = ()>> {
    use tokio::signal::unix::{SignalKind, signal};
    let mut int = signal(SignalKind::interrupt()).context("installing the SIGINT handler")?;
    let mut term = signal(SignalKind::terminate()).context("installing the SIGTERM handler")?;
    Ok(async move {
        tokio::select! {
            _ = int.recv() => {},
            _ = term.recv() => {},
        }
        info!("shutdown requested");
    })
}

/// A future that resolves on Ctrl-C.
#[cfg(not(unix))]
fn shutdown_signal() -> anyhow::Result<impl std::future::Future<Output = ()>> {
    Ok(async {
        let _ = tokio::signal::ctrl_c().await;
        info!("shutdown requested");
    })
}
