//! Cooperative cancellation. The binary's Ctrl-C handler calls [`request`]; every simulation
//! checks [`requested`] before it starts and returns [`crate::ModelError::Cancelled`], so long
//! computations built from many simulations (optimisation, maps, calibration) wind down within
//! one simulation's time and write nothing.

use std::sync::atomic::{AtomicBool, Ordering};

static CANCELLED: AtomicBool = AtomicBool::new(false);

/// Ask every running and future computation to stop.
pub fn request() {
    CANCELLED.store(true, Ordering::SeqCst);
}

/// Whether a stop was asked for.
pub fn requested() -> bool {
    CANCELLED.load(Ordering::Relaxed)
}
