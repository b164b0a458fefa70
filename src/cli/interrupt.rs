//! Interrupts of a render: the first ends it after the current pass, with its outputs written;
//! a second exits at once.

use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::sync::Arc;

/// Exit status of a render ended by SIGINT or SIGTERM (after writing the passes done, if any).
pub const EXIT_INTERRUPTED: i32 = 130;

/// What the interrupt handler and the render share.
pub struct Signals {
    /// Raised by the first interrupt: the render ends after its current pass.
    pub stop: Arc<AtomicBool>,
    /// Raised while the outputs are written: a second interrupt then waits for them.
    writing: Arc<AtomicBool>,
}

impl Signals {
    /// Installs the SIGINT/SIGTERM/SIGHUP handler of a render: the first signal raises `stop`
    /// (the render ends after its current pass and writes what it has); a second one exits at
    /// once, unless the outputs are being written (each is written to a temporary file and
    /// renamed, so an exit then could leave a temporary file behind; writing takes moments).
    pub fn install() -> Signals {
        let stop = Arc::new(AtomicBool::new(false));
        let writing = Arc::new(AtomicBool::new(false));
        let (stop_h, writing_h) = (stop.clone(), writing.clone());
        let signals = AtomicU32::new(0);
        let handler = move || match signals.fetch_add(1, Ordering::SeqCst) {
            0 => {
                stop_h.store(true, Ordering::SeqCst);
                eprintln!(
                    "\ninterrupted: finishing the current pass, then writing the passes done \
                     (interrupt again to exit without writing)"
                );
            }
            _ if !writing_h.load(Ordering::SeqCst) => {
                eprintln!("\ninterrupted again: exiting without writing anything");
                std::process::exit(EXIT_INTERRUPTED);
            }
            _ => {}
        };
        if let Err(e) = ctrlc::set_handler(handler) {
            eprintln!("warning: no interrupt handler ({e}): an interrupt ends the render at once");
        }
        Signals { stop, writing }
    }

    /// From now on the outputs are being written: a second interrupt no longer exits.
    pub fn writing(&self) {
        self.writing.store(true, Ordering::SeqCst);
    }
}
