//! `a1-double`: a stand-in Unitree A1 on loopback, for running the hardware stack without
//! the robot.

use std::net::SocketAddr;
use std::process::ExitCode;
use std::time::Duration;

use a1_double::{DoubleConfig, RobotDouble};
use clap::Parser;

/// Answers like a Unitree A1's low-level UDP interface: LowCmd in (size and CRC checked),
/// simple joint dynamics, LowState out at 500 Hz. Point hardware-a1 at it with
/// SEEING_EYE_A1_ROBOT_ADDR=127.0.0.1:8007.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Cli {
    /// Where the double listens (the robot's address on loopback).
    #[arg(long, default_value = "127.0.0.1:8007")]
    listen: SocketAddr,
    /// Where to send states before the first command arrives (default: to the first sender).
    #[arg(long)]
    bridge: Option<SocketAddr>,
    /// Corrupt every n-th state packet (0: never).
    #[arg(long, default_value_t = 0)]
    corrupt_every: u64,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let config = DoubleConfig {
        corrupt_every: cli.corrupt_every,
        ..Default::default()
    };
    let double = match RobotDouble::bind(cli.listen, cli.bridge, config) {
        Ok(d) => d,
        Err(e) => {
            eprintln!("a1-double: cannot listen on {}: {e}", cli.listen);
            return ExitCode::FAILURE;
        }
    };
    eprintln!("a1-double: listening on {}", double.local_addr());
    let handle = double.spawn();
    loop {
        std::thread::sleep(Duration::from_secs(5));
        let o = handle.snapshot();
        eprintln!(
            "a1-double: {} commands ({} bad, {} non-finite), {} states sent, motor modes {:?}",
            o.commands,
            o.bad_commands,
            o.non_finite_commands,
            o.states_sent,
            o.last.map(|c| c.motors[0].mode)
        );
    }
}
