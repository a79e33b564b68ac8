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
    /// Run every object of a BiNI-layout data folder in every solver mode, print a table, and fail when a run leaves the recorded reference.
    Bench(bench::BenchArgs),
    /// Run every integration method on every object of a folder and print one table.
    Compare(compare::CompareArgs),
    /// Write the small synthetic sample that the README runs (normal map, mask, K.txt, GT depth).
    Sample(sample::SampleArgs),
}

fn main() {
    keep_freed_memory();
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

/// glibc's allocator hands every freed block above its mmap threshold (128 KiB
/// at first) straight back to the kernel, so each solver buffer allocated
/// again (multigrid levels, CG vectors, per-iteration systems) is
/// page-faulted in again. This process is short-lived: keep freed memory for
/// reuse instead. Measured on DiLiGenT's eight with `--method cc`, same run:
/// 4-5 % less time integrating (`GLIBC_TUNABLES` with the same values).
#[cfg(all(target_os = "linux", target_env = "gnu"))]
fn keep_freed_memory() {
    // SAFETY: mallopt only sets allocator parameters; it is called first
    // thing in main, before any other thread exists.
    unsafe {
        // 32 MiB: the largest mmap threshold glibc accepts on 64-bit.
        libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 1 << 30);
        libc::mallopt(libc::M_TOP_PAD, 64 << 20);
    }
}

#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
fn keep_freed_memory() {}
