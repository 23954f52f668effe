//! # bridge: the MAVLink ground-station bridge of the UAV-USV formation
//!
//! Subcommands:
//!
//! * `simulate`: the offline experiment (the paper's scenario against the built-in plant),
//!   writing metrics, a time series and plots; see [`simulate`].
//!
//! The service (MAVLink links, control loop, HTTP API) will be the default when no subcommand
//! is given; until it lands, running without a subcommand prints the help and exits with
//! status 2.

use std::process::ExitCode;

use clap::{CommandFactory, Parser, Subcommand};

use bridge::simulate;

#[derive(Debug, Parser)]
#[command(
    name = "bridge",
    version,
    about = "MAVLink ground-station bridge of the UAV-USV formation"
)]
struct Cli {
    /// Without a subcommand the service will run (not yet available).
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run the offline experiment: the formation controller against the simulated plant.
    Simulate(simulate::SimulateArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Some(Command::Simulate(args)) => match simulate::main(&args) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("error: {e:#}");
                ExitCode::FAILURE
            }
        },
        None => {
            eprintln!("{}", Cli::command().render_help());
            eprintln!("error: the service is not available yet; give a subcommand");
            ExitCode::from(2)
        }
    }
}
