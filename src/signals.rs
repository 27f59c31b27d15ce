//! Signals: the first Ctrl-C (SIGINT), SIGTERM or SIGHUP during a
//! simulation stops it at its next step, and the results so far are
//! written (exit 128 + the signal: 130, 143, 129); any other catchable
//! signal that ends a process, a second one of those, or one outside a
//! simulation removes the temporary files of the writes in progress and
//! exits at once with that status.

use std::sync::atomic::{AtomicI32, Ordering};
use std::sync::Mutex;

use bg_runtime::CancelFlag;

use crate::EXIT_INTERRUPTED;

/// The signal that stopped the simulation (0: none).
static RECEIVED: AtomicI32 = AtomicI32::new(0);

/// The flag of the simulation in progress, if any.
static WATCHED: Mutex<Option<CancelFlag>> = Mutex::new(None);

/// SIGINT, SIGTERM and SIGHUP: the signals a simulation stops for, its
/// results written.
#[cfg(unix)]
const GRACEFUL: [i32; 3] = [
    signal_hook::consts::SIGINT,
    signal_hook::consts::SIGTERM,
    signal_hook::consts::SIGHUP,
];

/// Install the handler, once, first thing in `main`.
#[cfg(unix)]
pub fn install() {
    use signal_hook::consts::*;
    // every signal whose default ends the process and that can be caught,
    // but SIGPIPE (ignored: a closed pipe is a write error) and the faults
    let caught = [
        SIGINT, SIGTERM, SIGHUP, SIGQUIT, SIGUSR1, SIGUSR2, SIGALRM, SIGVTALRM, SIGPROF, SIGXCPU,
        SIGXFSZ,
    ];
    let Ok(mut signals) = signal_hook::iterator::Signals::new(caught) else {
        return;
    };
    let _ = std::thread::Builder::new()
        .name("signals".into())
        .spawn(move || {
            for sig in signals.forever() {
                on_signal(sig, GRACEFUL.contains(&sig));
            }
        });
}

/// Install the handler, once, first thing in `main` (Ctrl-C only).
#[cfg(not(unix))]
pub fn install() {
    let _ = ctrlc::set_handler(|| on_signal(2, true));
}

fn on_signal(sig: i32, graceful: bool) {
    if graceful && RECEIVED.load(Ordering::SeqCst) == 0 {
        let watched = WATCHED.lock().ok().and_then(|w| w.clone());
        if let Some(flag) = watched {
            RECEIVED.store(sig, Ordering::SeqCst);
            flag.cancel();
            return;
        }
    }
    bg_runtime::write::remove_temp_files();
    std::process::exit(128 + sig);
}

/// A flag the first SIGINT, SIGTERM or SIGHUP sets, for the simulation
/// about to start (`bgc run`, `bgc sweep`).
pub fn cancel_flag() -> CancelFlag {
    let flag = CancelFlag::new();
    if let Ok(mut w) = WATCHED.lock() {
        *w = Some(flag.clone());
    }
    flag
}

/// The signal that stopped the simulation, if one did: its exit status
/// (128 + its number) and its name.
pub fn received() -> Option<(u8, &'static str)> {
    match RECEIVED.load(Ordering::SeqCst) {
        0 => None,
        2 => Some((EXIT_INTERRUPTED, "Ctrl-C")),
        15 => Some((143, "SIGTERM")),
        1 => Some((129, "SIGHUP")),
        s => Some((128u8.saturating_add(s as u8), "a signal")),
    }
}
