//! Progress of the long verbs (`eval`, `train`, `build --check`) on stderr: an indicatif bar
//! or spinner when stderr is a terminal, nothing otherwise (indicatif draws nothing to a
//! stream that is not a terminal, so logs and CI output stay clean).

use std::time::Duration;

use indicatif::{ProgressBar, ProgressStyle};

/// A bar of `len` steps, labelled `message`.
pub fn bar(len: u64, message: &'static str) -> ProgressBar {
    let bar = ProgressBar::new(len).with_message(message);
    if let Ok(style) =
        ProgressStyle::with_template("{msg} {bar:40} {pos}/{len} [{elapsed_precise}, eta {eta}]")
    {
        bar.set_style(style.progress_chars("=> "));
    }
    bar
}

/// A spinner whose message is the current step (set with `set_message`).
pub fn spinner() -> ProgressBar {
    let bar = ProgressBar::new_spinner();
    if let Ok(style) = ProgressStyle::with_template("{spinner} [{elapsed_precise}] {msg}") {
        bar.set_style(style);
    }
    bar.enable_steady_tick(Duration::from_millis(200));
    bar
}
