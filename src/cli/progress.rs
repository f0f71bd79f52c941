//! Progress on the terminal: indicatif bars on stderr (hidden when stderr is
//! not a terminal) and the Ctrl-C handler of the long commands.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// A progress bar on stderr counting steps, hidden when stderr is not a terminal.
pub fn steps_bar(len: usize, what: &str) -> ProgressBar {
    let bar = ProgressBar::with_draw_target(Some(len as u64), ProgressDrawTarget::stderr());
    if let Ok(style) = ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} steps ({eta})") {
        bar.set_style(style.progress_chars("=> "));
    }
    bar.set_message(what.to_string());
    bar
}

/// A progress bar on stderr with its own template (`{bar}`, `{pos}`, `{len}`, …).
pub fn bar(len: usize, template: &str) -> ProgressBar {
    let bar = ProgressBar::with_draw_target(Some(len as u64), ProgressDrawTarget::stderr());
    if let Ok(style) = ProgressStyle::with_template(template) {
        bar.set_style(style.progress_chars("=> "));
    }
    bar
}

/// The stop flag of a long command: the first Ctrl-C sets it (running cases
/// finish, `message` is printed), a second quits at once with status 130.
pub fn stop_on_ctrl_c(message: &'static str) -> Arc<AtomicBool> {
    let stop = Arc::new(AtomicBool::new(false));
    let flag = Arc::clone(&stop);
    let _ = ctrlc::set_handler(move || {
        if flag.swap(true, Ordering::SeqCst) {
            std::process::exit(130);
        }
        eprintln!("\n{message}");
    });
    stop
}

/// A run's progress on the bar (messages above it).
pub struct BarProgress<'a>(pub &'a ProgressBar);

impl emsbench::suite::Progress for BarProgress<'_> {
    fn case(&self, label: &str, case: &emsbench::run::Case) {
        self.0.inc(1);
        self.0
            .set_message(format!("{label}{} {}", case.row.cycle, case.row.strategy));
    }
    fn estimate(&self, label: &str, e: &emsbench::run::EstimatePoint) {
        self.0.set_message(format!(
            "{label}{} ecms-blended, estimate {:+.0} %",
            e.cycle, e.error_pct
        ));
    }
    fn stage(&self, label: &str, what: &str) {
        self.0.set_message(format!("{label}{what}"));
    }
    fn warning(&self, label: &str, text: &str) {
        self.0.suspend(|| eprintln!("warning: {label}{text}"));
    }
}
