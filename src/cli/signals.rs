//! SIGINT and SIGTERM: a thread receives them (through `signal-hook`'s iterator, so that no
//! handler code of ours runs in signal context) and asks the library to stop
//! ([`symbench::interrupt::request`]); the work polls the request and returns what it has. The
//! exit code is the shell's 128 + signal: 130 for SIGINT, 143 for SIGTERM.
//!
//! A second signal abandons the recording of an interrupted run while it is being written (its
//! temporary file is removed); a third exits at once with the same code, without cleaning up.

use std::process::ExitCode;
use std::sync::atomic::{AtomicI32, Ordering};

/// SIGINT's number (POSIX), the exit code's base when no signal was seen.
const SIGINT: i32 = 2;
/// SIGTERM's number (POSIX).
const SIGTERM: i32 = 15;

/// The last signal received (0: none).
static LAST: AtomicI32 = AtomicI32::new(0);

/// Starts the thread that turns SIGINT and SIGTERM into stop requests. Without it (or if the
/// handlers cannot be registered) the signals keep their default action: the process ends.
#[cfg(unix)]
pub fn install() {
    let Ok(mut signals) = signal_hook::iterator::Signals::new([SIGINT, SIGTERM]) else {
        return;
    };
    let spawned = std::thread::Builder::new().name("signals".into()).spawn(move || {
        for signal in signals.forever() {
            LAST.store(signal, Ordering::Relaxed);
            if symbench::interrupt::request() >= 3 {
                std::process::exit(128 + signal);
            }
        }
    });
    // The closure (and with it the registration) is dropped if the thread cannot start.
    if spawned.is_err() {
        eprintln!("warning: cannot start the thread that watches for SIGINT and SIGTERM");
    }
}

/// Signals are not handled on this platform: they keep their default action.
#[cfg(not(unix))]
pub fn install() {}

/// The name of the signal that asked to stop, for messages.
pub fn name() -> &'static str {
    match LAST.load(Ordering::Relaxed) {
        SIGTERM => "SIGTERM",
        SIGINT => "SIGINT",
        _ => "a stop request",
    }
}

/// The exit code of an interrupted command: 128 + the signal (130 for SIGINT, 143 for SIGTERM).
pub fn exit_code() -> ExitCode {
    let signal = match LAST.load(Ordering::Relaxed) {
        0 => SIGINT,
        s => s,
    };
    ExitCode::from(u8::try_from(128 + signal).unwrap_or(130))
}
