//! `sonarmatch`: learn whether two forward-looking sonar patches show the same kind of
//! object, and measure it against the classic methods.

mod commands;
mod scorers;

use clap::Parser;

fn main() {
    let cli = commands::Cli::parse();
    if let Err(err) = commands::run(cli) {
        eprintln!("error: {err}");
        for cause in err.chain().skip(1) {
            eprintln!("  caused by: {cause}");
        }
        std::process::exit(1);
    }
}
