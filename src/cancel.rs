//! Cooperative cancellation on SIGTERM and SIGINT (SLURM's time limit, preemption, `scancel`,
//! or Ctrl-C): the signal only sets a flag; the shard runner checks it between points and the
//! ensemble between chunks, so a stop leaves every checkpoint whole and never gives the point in
//! progress a final name. A second SIGINT or SIGTERM while the first is being handled exits at
//! once (exit code 128 + signal).
//!
//! Built on `signal-hook` (flag registration only, no default features): the handler is an
//! atomic store, which is async-signal-safe, and we write no `unsafe` code of our own.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, LazyLock};

use signal_hook::consts::{SIGINT, SIGTERM};

static STOP: LazyLock<Arc<AtomicBool>> = LazyLock::new(|| Arc::new(AtomicBool::new(false)));
static SIGNAL: LazyLock<Arc<AtomicUsize>> = LazyLock::new(|| Arc::new(AtomicUsize::new(0)));

/// Install the handlers (idempotent in effect; call once at the start of a long command).
pub fn install() -> std::io::Result<()> {
    for signal in [SIGTERM, SIGINT] {
        // Order matters: the conditional exit is checked before the flag is set, so the first
        // signal only sets the flag and a second one exits.
        signal_hook::flag::register_conditional_shutdown(signal, 128 + signal, Arc::clone(&STOP))?;
        signal_hook::flag::register_usize(signal, Arc::clone(&SIGNAL), signal as usize)?;
        signal_hook::flag::register(signal, Arc::clone(&STOP))?;
    }
    Ok(())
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
