//! Wall time per CPU op, for finding where a training step goes (`examples/profile_step`).
//! Off unless [`enable`]d; then each op of this module adds its time under its name.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;
use std::time::Instant;

static ON: AtomicBool = AtomicBool::new(false);
static TIMES: Mutex<Vec<(&'static str, f64, u64)>> = Mutex::new(Vec::new());

/// Starts (or stops) recording.
pub fn enable(on: bool) {
    ON.store(on, Ordering::Relaxed);
}

/// The recorded (op, total ms, calls), largest first; clears them.
pub fn take() -> Vec<(&'static str, f64, u64)> {
    let mut t = std::mem::take(&mut *TIMES.lock().unwrap());
    t.sort_by(|a, b| b.1.total_cmp(&a.1));
    t
}

/// Runs `f`, adding its wall time under `name` when recording.
pub(crate) fn timed<R>(name: &'static str, f: impl FnOnce() -> R) -> R {
    if !ON.load(Ordering::Relaxed) {
        return f();
    }
    let t = Instant::now();
    let r = f();
    let ms = t.elapsed().as_secs_f64() * 1e3;
    let mut times = TIMES.lock().unwrap();
    match times.iter_mut().find(|e| e.0 == name) {
        Some(e) => {
            e.1 += ms;
            e.2 += 1;
        }
        None => times.push((name, ms, 1)),
    }
    r
}
