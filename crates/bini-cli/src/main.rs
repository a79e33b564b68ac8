//! `bini`: integrate normal maps into depth maps and meshes (bilateral normal
//! integration), and benchmark it. All algorithms live in the library crates;
//! this binary parses arguments, reads and writes files, and shows progress.

mod bench;
mod compare;
mod integrate;
mod outputs;
mod report;
mod sample;

use clap::{Parser, Subcommand};

/// Surfaces from normal maps: bilateral normal integration (Cao et al., ECCV 2022).
#[derive(Parser)]
#[command(name = "bini", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Integrate a normal map into a depth map and a mesh.
    Integrate(integrate::IntegrateArgs),
    /// Run every object of a BiNI-layout data folder in both solver modes and print a table.
    Bench(bench::BenchArgs),
    /// Run every integration method on every object of a folder and print one table.
    Compare(compare::CompareArgs),
    /// Write the small synthetic sample that the README runs (normal map, mask, K.txt, GT depth).
    Sample(sample::SampleArgs),
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Integrate(a) => a.run(),
        Command::Bench(a) => a.run(),
        Command::Sample(a) => a.run(),
        Command::Compare(a) => a.run(),
    };
    if let Err(e) = result {
        eprintln!("bini: error: {e:#}");
        std::process::exit(1);
    }
}
