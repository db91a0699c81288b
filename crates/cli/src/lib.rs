//! `rlscape`: train actor–critic controllers, record them, and explain them with loss landscapes.
//! The command line as a library: the arguments (`args`), one function per command (`commands`,
//! `surface`), and the exit code of what they return, all in [`main_with`]. Two front ends call
//! it: the `rlscape` binary (`main.rs`) and the Python package's `rlscape` console script
//! (`rlscape._rlscape.cli`, crates/py), so a wheel carries the whole command line. The work is
//! the library crates'.

mod args;
mod commands;
#[cfg(test)]
mod reference;
mod surface;

use anyhow::Result;
use args::{Cli, Command};
use clap::Parser;
use std::ffi::OsString;
use sweep::{Interrupted, UsageError};

/// The command line run on `args` (the program's name first, as `std::env::args_os` gives it),
/// returning the process's exit code: 0 on success, 2 for bad input (one line on stderr), 1 for
/// failures that are not the input's, 130 after Ctrl-C or SIGTERM (the run stays analysable).
/// It installs its own Ctrl-C handler when it trains or sweeps, and sets the process-wide rayon pool on
/// `--threads`: it is meant to be called once per process.
pub fn main_with(args: impl IntoIterator<Item = OsString>) -> u8 {
    let cli = match Cli::try_parse_from(args) {
        Ok(cli) => cli,
        // --help and --version
        Err(e) if !e.use_stderr() => {
            let _ = e.print();
            return 0;
        }
        // bad input is one line, as every other error: clap's lines joined, its pointer to
        // --help left out
        Err(e) => {
            let text = e.render().to_string();
            let parts: Vec<&str> = text
                .lines()
                .map(str::trim)
                .filter(|l| !l.is_empty() && !l.starts_with("For more information"))
                .collect();
            eprintln!("{}", parts.join(" ").replace(" Usage: ", "; usage: "));
            return 2;
        }
    };
    if let Some(t) = cli.threads {
        // more threads than a few per core only cost: 5000 took 51 s to start
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let max = 4 * cores;
        if t == 0 || t > max {
            eprintln!(
                "error: --threads {t}: use 1 to {max} (4 per core on this machine's {cores})"
            );
            return 2;
        }
        let _ = rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build_global();
    }
    // the products' kernels are chosen once, on first use: a bad choice is refused up front
    if let Err(e) = nn::gemm_packed_from_env() {
        eprintln!("error: {e}");
        return 2;
    }
    match run(cli.command) {
        // Ctrl-C or SIGTERM: the run is marked interrupted and analysable; the exit says it
        // did not finish, as shells expect
        Ok(()) if sweep::train::STOP.load(std::sync::atomic::Ordering::Relaxed) => {
            eprintln!("interrupted: the run is marked `interrupted` and stays analysable");
            130
        }
        Ok(()) => 0,
        Err(e) if e.downcast_ref::<Interrupted>().is_some() => {
            eprintln!("{e}");
            130
        }
        Err(e) => {
            let line = format!("{e:#}").replace('\n', " ");
            eprintln!("error: {line}");
            if e.downcast_ref::<UsageError>().is_some() {
                2
            } else {
                1
            }
        }
    }
}

fn run(cmd: Command) -> Result<()> {
    match cmd {
        Command::Train(a) => commands::train(a),
        Command::Simulate(a) => commands::simulate(a),
        Command::Hessian(a) => commands::hessian(a),
        Command::Geometry(a) => commands::geometry(a),
        Command::Stability(a) => commands::stability(a),
        Command::Robustness(a) => commands::robustness(a),
        Command::Surface(a) => surface::run(a),
        Command::Landscape(a) => commands::landscape(a),
        Command::Report(a) => commands::report(a),
        Command::Views(a) => commands::views(a),
        Command::Sweep(a) => commands::sweep(a),
        Command::Reproduce(a) => commands::reproduce(a),
    }
}
