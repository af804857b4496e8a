//! Turns a `--scorer`/`--model` argument (a run directory or a built-in matcher name) into
//! a scorer, so that every command accepts every kind of scorer.
