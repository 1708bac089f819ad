//! The operations the command line and the Python binding share, as library functions taking
//! plain option structs ([`options`]): build an evaluator ([`backends`]), tune
//! ([`tune`](mod@tune)), a study with its folder's lock, fingerprint and resume
//! ([`study`](mod@study)), the controllers compared ([`compare`](mod@compare)) and the paper's
//! tables ([`paper`](mod@paper)). Each returns what it computed; the caller prints it
//! ([`crate::report`]) or hands it to Python. Nothing here parses flags.

pub mod backends;
pub mod bench;
pub mod compare;
pub mod evaluate;
pub mod export;
pub mod options;
pub mod paper;
pub mod robust;
pub mod setup;
pub mod simulate;
pub mod study;
pub mod tune;

pub use backends::{make_evaluator, Backends};
pub use options::{Backend, BackendOptions, Notify, PsoOptions, ScenarioOptions};
pub use setup::{Setup, Which};

/// A progress bar on stderr, or a hidden one with --quiet or when stderr is not a terminal.
pub fn progress(quiet: bool, len: u64, what: &str) -> indicatif::ProgressBar {
    use std::io::IsTerminal;
    if quiet || !std::io::stderr().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(len);
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "{msg} [{bar:40}] {pos}/{len} {elapsed_precise} (eta {eta})",
    ) {
        bar.set_style(style.progress_chars("=> "));
    }
    bar.set_message(what.to_string());
    bar
}
