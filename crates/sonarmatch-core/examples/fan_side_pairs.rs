//! A pair file with every patch cut right of the fan's centre line mirrored left to right,
//! so that every patch looks as if it lay on the left half of the fan: the experiment of
//! docs/results/ablations.md ("Which side of the fan"). Only the boxes' positions are used,
//! never their classes.
//!
//! `cargo run --release -p sonarmatch-core --example fan_side_pairs -- IN.pairs OUT.pairs [CENTRE]`
//! CENTRE is the fan's centre column in the frames (160: the water-tank frames are 320
//! pixels wide, the fan symmetric about their middle).

use std::path::PathBuf;

use sonarmatch_core::pairs::format;

fn main() -> std::process::ExitCode {
    match run() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            // The error and its causes as sentences, not `main`'s Debug form.
            eprintln!("error: {e}");
            let mut source = e.source();
            while let Some(cause) = source {
                eprintln!("  caused by: {cause}");
                source = cause.source();
            }
            std::process::ExitCode::FAILURE
        }
    }
}

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let usage = "usage: fan_side_pairs IN.pairs OUT.pairs [CENTRE]";
    let input = PathBuf::from(args.next().ok_or(usage)?);
    let output = PathBuf::from(args.next().ok_or(usage)?);
    let centre: f32 = match args.next() {
        Some(c) => c
            .parse()
            .map_err(|_| format!("CENTRE {c:?} is not a number"))?,
        None => 160.0,
    };
    if input == output {
        return Err(format!("{}: the output would replace the input", output.display()).into());
    }
    let mut set = format::read(&input)?;
    let (mut mirrored, mut without_box) = (0usize, 0usize);
    for (patch, info) in set.patches.iter_mut().zip(&set.patch_info) {
        match info.bbox {
            Some(b) if b.x + b.w / 2.0 > centre => {
                *patch = patch.mirrored();
                mirrored += 1;
            }
            Some(_) => {}
            None => without_box += 1,
        }
    }
    if without_box > 0 {
        return Err(format!(
            "{}: {without_box} patches have no box, so their side of the fan is unknown",
            input.display()
        )
        .into());
    }
    set.meta["fan_side"] = serde_json::json!({
        "from": input.display().to_string(),
        "centre_column": centre,
        "mirrored_patches": mirrored,
    });
    format::write(&set, &output)?;
    println!(
        "{}: {mirrored} of {} patches mirrored (right of column {centre}), written to {}",
        input.display(),
        set.patches.len(),
        output.display()
    );
    Ok(())
}
