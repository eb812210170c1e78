//! Command-line interface: one file per subcommand, each with its clap `Args` and a
//! `run` function returning [`crate::error::Result`].

use clap::{Parser, Subcommand};
use std::process::ExitCode;

pub mod analyze;
pub mod bench;
pub mod calibrate;
pub mod compare;
pub mod export;
pub mod run;
pub mod scene;
pub mod segregation;
pub mod slm;
pub mod tradeoff;
pub mod verify;
pub mod view;

/// heapseg: do my DEM results hold, and would another code give the same answer?
#[derive(Debug, Parser)]
#[command(name = "heapseg", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Check, show and list scene files.
    #[command(subcommand)]
    Scene(scene::SceneCmd),
    /// Run a scene on one engine (native DEM, LIGGGHTS, YADE).
    Run(run::RunArgs),
    /// Write the input deck of an external code (LIGGGHTS deck or YADE script) for a scene.
    Export(export::ExportArgs),
    /// Analyse a frame from any engine: angle of repose, sampling boxes, segregation index.
    Analyze(analyze::AnalyzeArgs),
    /// Calibrate the DEM against the report (angle of repose vs rolling friction, Table 3).
    #[command(subcommand)]
    Calibrate(calibrate::CalibrateCmd),
    /// The report's DEM segregation runs (Table 1): profiles and segregation index.
    Segregation(segregation::SegregationArgs),
    /// Run scenes on every engine and say, with numbers, whether they agree.
    Verify(verify::VerifyArgs),
    /// Compare two ensembles of runs (any codes, your own runs): verdicts per metric.
    Compare(compare::CompareArgs),
    /// Stored references of the external engines.
    #[command(subcommand)]
    Reference(verify::ReferenceCmd),
    /// Screening layer model (SLM): solve, parameter studies, benchmark.
    Slm(slm::SlmArgs),
    /// Speed against accuracy: DEM shortcuts (modulus, time step, ...) or SLM grid/tolerance.
    Tradeoff(tradeoff::TradeoffArgs),
    /// Benchmarks: `bench dem` (native DEM throughput on settled beds).
    Bench(bench::BenchArgs),
    /// A picture of a run's final heap coloured by species (PNG through ParaView, else SVG).
    View(view::ViewArgs),
}

/// SIGINT and SIGTERM set the process's stop flag ([`crate::engines::stop_flag`]) to
/// their number, which stops native runs at the end of a step with a checkpoint,
/// terminates external codes and keeps ensembles from starting further runs; a second
/// signal exits at once (code 130). For the commands that run simulations.
pub(crate) fn stop_on_signals()
-> crate::error::Result<std::sync::Arc<std::sync::atomic::AtomicUsize>> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, AtomicUsize};
    if let Some(f) = crate::engines::stop_flag() {
        return Ok(f);
    }
    let flag = Arc::new(AtomicUsize::new(0));
    let armed = Arc::new(AtomicBool::new(false));
    let err = |e: std::io::Error| {
        crate::error::Error::Run(format!("cannot install the signal handlers: {e}"))
    };
    for sig in [SIGINT, SIGTERM] {
        // The shutdown first: it fires only once the flag below is armed.
        signal_hook::flag::register_conditional_shutdown(sig, 130, Arc::clone(&armed))
            .map_err(err)?;
        signal_hook::flag::register(sig, Arc::clone(&armed)).map_err(err)?;
        signal_hook::flag::register_usize(sig, Arc::clone(&flag), sig as usize).map_err(err)?;
    }
    Ok(crate::engines::install_stop_flag(flag))
}

/// The Rust runtime ignores SIGPIPE, so a `println!` into a closed pipe (`heapseg scene
/// list | head -3`) panics with "failed printing to stdout". Restore the default: the
/// command then ends quietly, as other command-line tools do. Output files are never
/// half-written (temporary files renamed into place), and a killed run's temporaries
/// are removed by the next run in that directory.
fn restore_sigpipe() {
    #[cfg(unix)]
    // SAFETY: setting a signal disposition to its default at the start of `main`,
    // before any thread is started.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

/// Parse the command line and run it; map errors to exit codes.
pub fn main() -> ExitCode {
    restore_sigpipe();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Scene(cmd) => scene::run(cmd),
        Command::Run(args) => run::run(args),
        Command::Export(args) => export::run(args),
        Command::Analyze(args) => analyze::run(args),
        Command::Calibrate(cmd) => calibrate::run(cmd),
        Command::Segregation(args) => segregation::run(args),
        Command::Verify(args) => verify::run(args),
        Command::Compare(args) => compare::run(args),
        Command::Reference(cmd) => verify::regenerate(cmd),
        Command::Slm(args) => slm::run(args),
        Command::Tradeoff(args) => tradeoff::run(args),
        Command::Bench(args) => bench::run(args),
        Command::View(args) => view::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            let mut source = std::error::Error::source(&e);
            while let Some(s) = source {
                eprintln!("  caused by: {s}");
                source = s.source();
            }
            ExitCode::from(e.exit_code())
        }
    }
}
