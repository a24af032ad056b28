//! Progress bars: the libraries report where a run stands (a callback, a trait); these draw it
//! on the terminal.

use std::sync::Mutex;

use indicatif::{ProgressBar, ProgressStyle};

/// A bar of `total` steps named `what`, with its rate and time left.
pub fn bar(total: usize, what: &str) -> ProgressBar {
    let pb = ProgressBar::new(total as u64);
    pb.set_style(
        ProgressStyle::with_template(&format!(
            "{{spinner}} {what} [{{elapsed_precise}}] {{wide_bar}} {{pos}}/{{len}} {{per_sec}} ETA {{eta}}"
        ))
        .expect("valid template"),
    );
    pb
}

/// `fcn train`'s bar: one per epoch, with the running loss, and a line on stderr as each
/// epoch ends.
#[derive(Debug, Default)]
pub struct TrainBar {
    bar: Mutex<Option<ProgressBar>>,
}

impl fcn::train::Progress for TrainBar {
    fn epoch_started(&self, epoch: usize, epochs: usize, steps: usize) {
        let pb = ProgressBar::new(steps as u64);
        pb.set_style(
            ProgressStyle::with_template("{prefix} [{bar:30}] {pos}/{len} {msg} ETA {eta}")
                .expect("valid template")
                .progress_chars("=> "),
        );
        pb.set_prefix(format!("epoch {}/{}", epoch + 1, epochs));
        *self.bar.lock().unwrap_or_else(|e| e.into_inner()) = Some(pb);
    }

    fn stepped(&self, status: &str) {
        if let Some(pb) = &*self.bar.lock().unwrap_or_else(|e| e.into_inner()) {
            pb.set_message(status.to_string());
            pb.inc(1);
        }
    }

    fn steps_done(&self) {
        if let Some(pb) = self.bar.lock().unwrap_or_else(|e| e.into_inner()).take() {
            pb.finish_and_clear();
        }
    }

    fn epoch_ended(&self, summary: &str) {
        eprintln!("{summary}");
    }
}
