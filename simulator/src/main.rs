//! `neuronav-sim`: the bundled quadrotor simulator as a PX4-compatible MAVLink autopilot.
//!
//! `neuronav-sim run --scenario FILE` loads a scenario, binds the GCS and API MAVLink links
//! (PX4 SITL ports unless configured otherwise) and flies until Ctrl-C or SIGTERM, then
//! logs a summary. Logging goes to stderr, filtered by `RUST_LOG` (default `info`).

use std::net::SocketAddr;
use std::path::PathBuf;

use anyhow::Context;
use clap::{Args, Parser, Subcommand};
use tracing::info;

use neuronav_sim::clock::ClockMode;
use neuronav_sim::config::RunConfig;
use neuronav_sim::runner::{self, StepObserver};
use neuronav_sim::scenario::Scenario;
use neuronav_sim::sim::Sim;

#[derive(Debug, Parser)]
#[command(
    name = "neuronav-sim",
    version,
    about = "Quadrotor simulator that speaks MAVLink like a PX4 autopilot"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run a scenario with the MAVLink endpoint until Ctrl-C.
    Run(RunArgs),
    /// Compare the event statistics of a real DAVIS346 recording with the DVS emulator's.
    DvsStats(neuronav_sim::dvs_stats::DvsStatsArgs),
}

#[derive(Debug, Args)]
struct RunArgs {
    /// Scenario TOML (e.g. simulator/scenarios/default.toml).
    #[arg(long, value_name = "FILE")]
    scenario: PathBuf,
    /// Run config TOML (see deploy/neuronav-sim.toml); built-in defaults when omitted.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Clock: realtime, accelerated:N or afap (overrides the config).
    #[arg(long, value_name = "MODE")]
    clock: Option<ClockMode>,
    /// Local UDP port of the GCS link (default 18570; 0 = any free port).
    #[arg(long, value_name = "PORT")]
    gcs_port: Option<u16>,
    /// Where the GCS link sends first (default 127.0.0.1:14550).
    #[arg(long, value_name = "ADDR")]
    gcs_remote: Option<SocketAddr>,
    /// Local UDP port of the API link (default 14580; 0 = any free port).
    #[arg(long, value_name = "PORT")]
    api_port: Option<u16>,
    /// Where the API link sends first (default 127.0.0.1:14540).
    #[arg(long, value_name = "ADDR")]
    api_remote: Option<SocketAddr>,
    /// Publish the cameras (events, depth), ground truth and health on Zenoh, with the
    /// config's `[zenoh]` section or, without one, the defaults (peer, tcp/127.0.0.1:7447).
    #[arg(long)]
    zenoh: bool,
    /// Zenoh endpoint to listen on, e.g. tcp/127.0.0.1:7447 (implies --zenoh).
    #[arg(long, value_name = "ENDPOINT")]
    zenoh_listen: Option<String>,
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .init();
    match cli.command {
        Command::Run(args) => run(args),
        Command::DvsStats(args) => neuronav_sim::dvs_stats::cli::run(&args),
    }
}

fn load_config(args: &RunArgs) -> anyhow::Result<RunConfig> {
    let mut cfg = match &args.config {
        Some(path) => RunConfig::load(path)?,
        None => RunConfig::default(),
    };
    if let Some(mode) = args.clock {
        cfg.clock.mode = mode;
    }
    if let Some(p) = args.gcs_port {
        cfg.mavlink.gcs.bind.set_port(p);
    }
    if let Some(a) = args.gcs_remote {
        cfg.mavlink.gcs.remote = a;
    }
    if let Some(p) = args.api_port {
        cfg.mavlink.api.bind.set_port(p);
    }
    if let Some(a) = args.api_remote {
        cfg.mavlink.api.remote = a;
    }
    if args.zenoh || args.zenoh_listen.is_some() {
        let z = cfg.zenoh.get_or_insert_with(Default::default);
        if let Some(endpoint) = &args.zenoh_listen {
            if z.mode == neuronav_sim::zenoh_pub::ZenohMode::Client {
                anyhow::bail!(
                    "--zenoh-listen {endpoint}: the config's [zenoh] mode is \"client\", which does not \
                     listen (it talks through the router in zenoh.connect); use mode = \"peer\""
                );
            }
            z.listen = vec![endpoint.clone()];
        }
    }
    cfg.validate()?;
    Ok(cfg)
}

fn run(args: RunArgs) -> anyhow::Result<()> {
    let cfg = load_config(&args)?;
    let scenario = Scenario::load(&args.scenario)
        .with_context(|| format!("loading scenario {}", args.scenario.display()))?;
    let sim = Sim::new(&scenario).context("building the simulation")?;
    info!(scenario = %scenario.name, seed = scenario.seed, path = %args.scenario.display(), "scenario loaded");

    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .context("starting the tokio runtime")?;
    let summary = rt.block_on(async {
        let shutdown = shutdown_signal()?;
        let mut observers: Vec<Box<dyn StepObserver>> = Vec::new();
        let zenoh = match &cfg.zenoh {
            Some(z) => {
                let (publisher, observer) = neuronav_sim::zenoh_pub::start(&scenario, z)
                    .await
                    .context("starting the Zenoh sensor publisher")?;
                info!(mode = z.mode.as_str(), listen = ?z.listen_endpoints(), connect = ?z.connect, vehicle = %z.vehicle_id, "publishing sensors on Zenoh");
                observers.push(Box::new(observer));
                Some(publisher)
            }
            None => {
                info!("Zenoh off (no --zenoh, no [zenoh] in the run config): sensors are not published");
                None
            }
        };
        let runner = runner::Runner::bind(sim, &cfg, observers).await?;
        info!(gcs = %runner.gcs_addr(), api = %runner.api_addr(), "listening; Ctrl-C to stop");
        let summary = runner.run(shutdown).await;
        if let Some(z) = zenoh {
            // The run's summary matters more than a slow close: report, don't fail. A stalled
            // subscriber holds a blocking stream for Zenoh's 5 s wait_before_close at most.
            if let Err(e) = z.close(std::time::Duration::from_secs(6)).await {
                tracing::warn!(error = %e, "closing the Zenoh session");
            }
        }
        summary
    })?;
    info!(
        steps = summary.steps,
        sim_time_s = summary.sim_time_s,
        wall_time_s = summary.wall_time_s,
        realtime_factor = summary.realtime_factor,
        clock_slips = summary.clock_slips,
        energy_j = summary.energy_j,
        gcs_frames_in = summary.gcs.decode.frames_ok,
        api_frames_in = summary.api.decode.frames_ok,
        messages_out = summary.gcs.messages_sent + summary.api.messages_sent,
        rejected_in = summary.gcs.decode.rejected() + summary.api.decode.rejected(),
        garbage_bytes = summary.gcs.decode.garbage_bytes + summary.api.decode.garbage_bytes,
        commands = summary.handler.commands,
        setpoints = summary.handler.setpoints_accepted,
        "stopped"
    );
    Ok(())
}

/// A future that resolves on Ctrl-C (SIGINT) or SIGTERM. The handlers are installed here,
/// before the links are bound, so that a signal arriving at any point stops cleanly.
#[cfg(unix)]
fn shutdown_signal() -> anyhow::Result<impl std::future::Future<Output = ()>> {
    use tokio::signal::unix::{SignalKind, signal};
    let mut int = signal(SignalKind::interrupt()).context("installing the SIGINT handler")?;
    let mut term = signal(SignalKind::terminate()).context("installing the SIGTERM handler")?;
    Ok(async move {
        tokio::select! {
            _ = int.recv() => info!("SIGINT: shutting down"),
            _ = term.recv() => info!("SIGTERM: shutting down"),
        }
    })
}

/// A future that resolves on Ctrl-C.
#[cfg(not(unix))]
fn shutdown_signal() -> anyhow::Result<impl std::future::Future<Output = ()>> {
    Ok(async {
        let _ = tokio::signal::ctrl_c().await;
        info!("Ctrl-C: shutting down");
    })
}
