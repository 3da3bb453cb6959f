//! The `ipva` command line: parse, run, exit code.

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    // Rust ignores SIGPIPE, so a closed pipe (`ipva point | head`) makes println! panic.
    // Restore the default: the process ends quietly, as other command-line tools do.
    #[cfg(unix)]
    // SAFETY: called first thing in main, before any thread exists; SIG_DFL is always valid.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    // A file size limit (`ulimit -f`) would kill the process with SIGXFSZ, silently and with
    // the temporary file left behind; ignored, the write fails with EFBIG and the error names
    // the file and the limit.
    #[cfg(unix)]
    // SAFETY: as above; SIG_IGN is always valid.
    unsafe {
        libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
    }
    let cli = ipva::cli::Cli::parse();
    match ipva::commands::run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            if let Some(exit) = err.downcast_ref::<ipva::commands::Exit>() {
                return ExitCode::from(exit.0);
            }
            eprintln!("Error: {err:#}");
            // Stopped by a signal: exit as a shell reports a signal (128 + n), so that SLURM and
            // scripts see the task did not finish.
            match err.downcast_ref::<ipva::execute::Interrupted>() {
                Some(stop) => ExitCode::from(u8::try_from(128 + stop.signal).unwrap_or(1)),
                None => ExitCode::FAILURE,
            }
        }
    }
}
