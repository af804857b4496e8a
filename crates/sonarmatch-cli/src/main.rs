//! `sonarmatch`: learn whether two forward-looking sonar patches show the same kind of
//! object, and measure it against the classic methods.

// The one unsafe call is the SIGPIPE reset below; everything else is safe code.
#![deny(unsafe_code)]

mod commands;
mod reporter;
mod values;

use clap::Parser;

fn main() {
    restore_default_sigpipe();
    let cli = commands::Cli::parse();
    if let Err(err) = commands::run(cli) {
        eprintln!("error: {err}");
        for cause in err.chain().skip(1) {
            eprintln!("  caused by: {cause}");
        }
        std::process::exit(1);
    }
}

/// Rust ignores SIGPIPE, so `sonarmatch pairs info x.pairs | head` would panic on the closed
/// pipe; the default action ends the process quietly, as every Unix tool does.
#[allow(unsafe_code)]
fn restore_default_sigpipe() {
    #[cfg(unix)]
    // SAFETY: called first thing in `main`, before any thread exists; only resets the
    // disposition of one signal to its default.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}
