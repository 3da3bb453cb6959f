//! Cooperative cancellation on SIGTERM and SIGINT (SLURM's time limit, preemption, `scancel`,
//! or Ctrl-C): the signal only sets a flag; the shard runner checks it between points and the
//! ensemble before each chunk and every 4096 steps within one (so even a very long realization
//! stops within a fraction of a second), so a stop leaves every checkpoint whole and never
//! gives the point in progress a final name. A second SIGINT or SIGTERM while the first is
//! being handled exits at once (exit code 128 + signal), after writing the `.stopped` marker
//! of the shard in progress ([`on_second_signal`]).
//!
//! Built on `signal-hook` (flag registration and a self-pipe only, no default features): the
//! handlers are an atomic store and a one-byte write, which are async-signal-safe; a watcher
//! thread counts the bytes and does the rest in ordinary code. We write no `unsafe` code here.

use std::io::Read;
use std::os::unix::net::UnixStream;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, LazyLock, Mutex};

use signal_hook::consts::{SIGINT, SIGTERM};

static STOP: LazyLock<Arc<AtomicBool>> = LazyLock::new(|| Arc::new(AtomicBool::new(false)));
static SIGNAL: LazyLock<Arc<AtomicUsize>> = LazyLock::new(|| Arc::new(AtomicUsize::new(0)));
/// What to do if a second signal ends the process at once.
static LAST_WORDS: Mutex<Option<LastWords>> = Mutex::new(None);

/// The marker a second signal leaves for the shard in progress, and the files it removes.
#[derive(Debug, Clone)]
pub struct LastWords {
    /// The `.stopped` marker to write.
    pub marker: PathBuf,
    /// Files to remove (the shard's lock).
    pub remove: Vec<PathBuf>,
}

/// Install the handlers (call once at the start of a long command).
pub fn install() -> std::io::Result<()> {
    let (mut read, write) = UnixStream::pair()?;
    for signal in [SIGTERM, SIGINT] {
        signal_hook::flag::register_usize(signal, Arc::clone(&SIGNAL), signal as usize)?;
        signal_hook::flag::register(signal, Arc::clone(&STOP))?;
        signal_hook::low_level::pipe::register(signal, write.try_clone()?)?;
    }
    std::thread::Builder::new().name("ipva-signals".into()).spawn(move || {
        let (mut seen, mut buf) = (0usize, [0u8; 16]);
        while let Ok(n) = read.read(&mut buf) {
            if n == 0 {
                return;
            }
            seen += n;
            if seen >= 2 {
                let signal = signal().unwrap_or(SIGTERM);
                if let Some(last) = LAST_WORDS.lock().ok().and_then(|w| w.clone()) {
                    let text = format!(
                        "stopped by a second {} while stopping: exited at once, the point in progress abandoned; checkpointed points are kept\n",
                        signal_name(signal)
                    );
                    let _ = crate::io::atomic::write(&last.marker, text.as_bytes());
                    for path in &last.remove {
                        let _ = std::fs::remove_file(path);
                    }
                }
                eprintln!("[ipva] a second {}: exiting at once", signal_name(signal));
                std::process::exit(128 + signal);
            }
        }
    })?;
    Ok(())
}

/// While a shard runs: what a second signal leaves behind (`None` when no shard runs).
pub fn on_second_signal(last: Option<LastWords>) {
    if let Ok(mut w) = LAST_WORDS.lock() {
        *w = last;
    }
}

/// Whether a stop was requested.
pub fn requested() -> bool {
    STOP.load(Ordering::Relaxed)
}

/// The signal that requested the stop, if any.
pub fn signal() -> Option<i32> {
    match SIGNAL.load(Ordering::Relaxed) {
        0 => requested().then_some(SIGTERM),
        s => Some(s as i32),
    }
}

/// The signal's name for messages.
pub fn signal_name(signal: i32) -> &'static str {
    match signal {
        SIGTERM => "SIGTERM",
        SIGINT => "SIGINT",
        _ => "a signal",
    }
}

/// Request a stop as if a signal had arrived (for tests and embedding).
pub fn request() {
    STOP.store(true, Ordering::Relaxed);
}
