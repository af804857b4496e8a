//! Any fitted method back as a [`Scorer`]: the one loader the command line, reproductions
//! and library users call.
//!
//! A run directory's `config.json` says in its `"scorer_kind"` which family wrote it
//! ([`Family::scorer_kind`]); keypoint matchers also go by name without fitting (`sift`,
//! `NAME:THRESHOLD`, `opencv-sift` in a build with the `opencv` feature).

use std::path::Path;

use sonarmatch_core::baselines::keypoints::{
    self, KeypointBackend, KeypointMatcher, KeypointMethod, KeypointParams, MeanDescriptor,
};
use sonarmatch_core::baselines::learned;
use sonarmatch_core::descriptors::{Describer, MirroredDescriber};
use sonarmatch_core::{io, Family, Scorer, TestViews};
use sonarmatch_nets::{mc_dropout, DeviceKind, Matcher, McDropout};

use crate::{Error, Result};

/// The family whose run directory `dir` is, from its `config.json`.
///
/// # Errors
/// When `dir` is no folder, has no readable `config.json`, or records no known kind.
pub fn family_of(dir: &Path) -> Result<Family> {
    let config_path = dir.join("config.json");
    if !dir.is_dir() {
        return Err(Error::run_dir(dir, "not a run directory (no such folder)"));
    }
    let bytes = io::read_bytes(&config_path)?;
    let config: serde_json::Value = serde_json::from_slice(&bytes)
        .map_err(|e| Error::run_dir(&config_path, format!("not valid JSON: {e}")))?;
    match config.get("scorer_kind").and_then(|k| k.as_str()) {
        Some(kind) => Family::from_scorer_kind(kind)
            .ok_or_else(|| Error::run_dir(&config_path, format!("unknown scorer_kind {kind:?}"))),
        None => Err(Error::run_dir(
            &config_path,
            "no \"scorer_kind\" field; not a sonarmatch run directory",
        )),
    }
}

/// The scorer fitted into `run_dir`, whatever its family (networks on the CPU).
pub fn load(run_dir: &Path) -> Result<Box<dyn Scorer>> {
    load_on(run_dir, DeviceKind::Cpu)
}

/// [`load`], with a network put on `device` (other families ignore it).
pub fn load_on(run_dir: &Path, device: DeviceKind) -> Result<Box<dyn Scorer>> {
    Ok(match family_of(run_dir)? {
        Family::Network => network_scorer(Matcher::load_on(run_dir, device)?),
        Family::Learned => Box::new(learned::load(run_dir)?),
        Family::Keypoint => Box::new(keypoints::fit::load(run_dir)?),
    })
}

/// A network as the scorer its run directory asks for: mirrored as well where its
/// `config.json` records `"test_views": "mirrored"`, and in both orders too where it
/// records `"mirrored-both-orders"`.
fn network_scorer(net: Matcher) -> Box<dyn Scorer> {
    let views = net.test_views();
    with_views(Box::new(net), views)
}

/// `scorer` over the views a network's run records.
fn with_views(scorer: Box<dyn Scorer>, views: TestViews) -> Box<dyn Scorer> {
    match views {
        TestViews::Plain => scorer,
        TestViews::Mirrored => Box::new(sonarmatch_core::Mirrored::new(scorer)),
        TestViews::MirroredBothOrders => Box::new(sonarmatch_core::Mirrored::new(
            sonarmatch_core::BothOrders::new(scorer),
        )),
    }
}

/// `mc-dropout:RUN`: the network in `run` with its dropout on at test time,
/// [`mc_dropout::DEFAULT_SAMPLES`] passes a pair, over the views its run records.
///
/// # Errors
/// When `run` is not a network's run directory, or the network has no dropout.
fn mc_dropout_scorer(spec: &str, run: &str) -> Result<Box<dyn Scorer>> {
    if [
        MIRRORED_PREFIX,
        BOTH_ORDERS_PREFIX,
        ENSEMBLE_PREFIX,
        MC_DROPOUT_PREFIX,
    ]
    .iter()
    .any(|p| run.starts_with(p))
    {
        return Err(Error::Core(sonarmatch_core::Error::Config(format!(
            "{spec:?}: `{MC_DROPOUT_PREFIX}` takes one network's run directory after it: \
             put `mirrored:` or `both-orders:` before it; an ensemble's members cannot be \
             scored so"
        ))));
    }
    if run.trim().is_empty() {
        return Err(Error::Core(sonarmatch_core::Error::Config(format!(
            "{spec:?}: `{MC_DROPOUT_PREFIX}` needs a network's run directory after it, as in \
             `{MC_DROPOUT_PREFIX}runs/two-chan-class`"
        ))));
    }
    let dir = Path::new(run);
    if !dir.is_dir() {
        return Err(Error::run_dir(
            dir,
            format!("no such folder: `{MC_DROPOUT_PREFIX}` takes a network's run directory"),
        ));
    }
    match family_of(dir)? {
        Family::Network => {}
        other => {
            return Err(Error::run_dir(
                dir,
                format!(
                    "is a {} run; Monte Carlo dropout needs a network's",
                    other.scorer_kind()
                ),
            ))
        }
    }
    let net = Matcher::load(dir)?;
    let views = net.test_views();
    let mc = McDropout::new(net, mc_dropout::DEFAULT_SAMPLES, mc_dropout::DEFAULT_SEED)?;
    Ok(with_views(Box::new(mc), views))
}

/// A network as the describer its run directory asks for (each patch with its mirror
/// image where it records `"test_views": "mirrored"`); `None` for a two-channel network,
/// which has no descriptor of one patch.
pub(crate) fn network_describer(net: Matcher) -> Option<Box<dyn Describer>> {
    net.descriptor_dim()?;
    // One patch has no order: a run scored in both orders describes mirrored.
    Some(if net.test_views().mirrors() {
        Box::new(MirroredDescriber::new(net))
    } else {
        Box::new(net)
    })
}

/// Refuses `mirrored:` (or, with `both_orders`, `both-orders:`) before a run directory
/// that already scores so (the `best` preset's, a `--test-views` run's): the same scores
/// at twice the work, and a sign of a recipe misread.
fn refuse_views_twice(spec: &str, inner: &str, both_orders: bool) -> Result<()> {
    let inner = inner
        .strip_prefix(BOTH_ORDERS_PREFIX)
        .or_else(|| inner.strip_prefix(MIRRORED_PREFIX))
        .unwrap_or(inner);
    let dir = Path::new(inner.strip_prefix(MC_DROPOUT_PREFIX).unwrap_or(inner));
    if !dir.is_dir() || !matches!(family_of(dir), Ok(Family::Network)) {
        return Ok(());
    }
    let config = sonarmatch_nets::run_dir::read_config_json(dir)?;
    let views = sonarmatch_nets::run_dir::test_views_of(&config, dir)?;
    // One patch has no order: a siamese run describes mirrored, never in both orders.
    let (twice, prefix, what) = if both_orders {
        (
            views.both_orders(),
            BOTH_ORDERS_PREFIX,
            "scores in both orders",
        )
    } else {
        (
            views.mirrors(),
            MIRRORED_PREFIX,
            "scores (and a siamese run describes) mirrored",
        )
    };
    if twice {
        // Without the prefix refused, another the run records may still be before it.
        let advice = if views.both_orders() {
            "name the run alone".to_string()
        } else {
            format!("name the run without `{prefix}`")
        };
        return Err(Error::run_dir(
            dir,
            format!(
                "already {what}: its config.json records \"test_views\": \"{}\"; \
                 {spec:?} would do it twice: {advice}",
                views.name()
            ),
        ));
    }
    Ok(())
}

pub use sonarmatch_core::scorer::{
    BOTH_ORDERS_PREFIX, ENSEMBLE_PREFIX, MC_DROPOUT_PREFIX, MIRRORED_PREFIX,
};
/// Forward passes a pair of `mc-dropout:RUN`.
pub const MC_DROPOUT_SAMPLES: usize = mc_dropout::DEFAULT_SAMPLES;

/// What follows `prefix` (`mirrored:`, `both-orders:`) in `spec` (`None` without it), which
/// must be one `what` (named with where it goes, e.g. "scorer spec after it (...)"): the
/// same view twice would score each pair four times for the same mean.
fn prefixed_inner<'a>(spec: &'a str, prefix: &str, what: &str) -> Result<Option<&'a str>> {
    let Some(inner) = spec.strip_prefix(prefix) else {
        return Ok(None);
    };
    // The view may come back further in, after the other one (`mirrored:both-orders:mirrored:`).
    let mut rest = inner;
    loop {
        if rest.is_empty() || rest.starts_with(prefix) {
            return Err(Error::Core(sonarmatch_core::Error::Config(format!(
                "{spec:?}: `{prefix}` takes one {what}, once"
            ))));
        }
        match rest
            .strip_prefix(MIRRORED_PREFIX)
            .or_else(|| rest.strip_prefix(BOTH_ORDERS_PREFIX))
        {
            Some(further) => rest = further,
            None => break,
        }
    }
    Ok(Some(inner))
}

fn mirrored_inner<'a>(spec: &'a str, what: &str) -> Result<Option<&'a str>> {
    prefixed_inner(spec, MIRRORED_PREFIX, what)
}

/// The scorer `spec` names: a built-in keypoint matcher (`sift`, `akaze:0.0001` with its
/// detector threshold, `opencv-orb`), a run directory, or `ensemble:RUN,RUN,...`, the
/// mean score of several networks' and learned baselines' run directories (so a run
/// directory whose path contains a comma, or starts with `ensemble:`, `mirrored:`,
/// `both-orders:` or `mc-dropout:`, cannot be named here; rename it), or
/// `mc-dropout:RUN`, a network scored with its dropout on ([`McDropout`]); any of these
/// after `mirrored:` is averaged with its score of the mirrored pair
/// ([`sonarmatch_core::Mirrored`]), after `both-orders:` with its score of the pair swapped
/// ([`sonarmatch_core::BothOrders`]).
pub fn scorer(spec: &str) -> Result<Box<dyn Scorer>> {
    if let Some(inner) = mirrored_inner(
        spec,
        "scorer spec after it (a run directory, a matcher name or an ensemble)",
    )? {
        refuse_views_twice(spec, inner, false)?;
        return Ok(Box::new(sonarmatch_core::Mirrored::new(scorer(inner)?)));
    }
    if let Some(inner) = prefixed_inner(
        spec,
        BOTH_ORDERS_PREFIX,
        "scorer spec after it (a run directory, a matcher name, an ensemble, or mirrored:...)",
    )? {
        refuse_views_twice(spec, inner, true)?;
        return Ok(Box::new(sonarmatch_core::BothOrders::new(scorer(inner)?)));
    }
    if let Some(run) = spec.strip_prefix(MC_DROPOUT_PREFIX) {
        return mc_dropout_scorer(spec, run);
    }
    if let Some(list) = spec.strip_prefix(ENSEMBLE_PREFIX) {
        let dirs: Vec<String> = list.split(',').map(str::to_string).collect();
        if dirs.iter().any(|d| d.is_empty()) {
            return Err(Error::Core(sonarmatch_core::Error::Config(format!(
                "{spec:?}: an ensemble is `{ENSEMBLE_PREFIX}RUN,RUN[,...]`, run directories \
                 separated by single commas"
            ))));
        }
        let members = dirs
            .iter()
            .map(|d| {
                let dir = Path::new(d);
                if dir.is_dir() {
                    load(dir)
                } else {
                    Err(Error::run_dir(
                        dir,
                        "an ensemble member must be a run directory",
                    ))
                }
            })
            .collect::<Result<Vec<_>>>()?;
        return Ok(Box::new(sonarmatch_core::Ensemble::new(members, &dirs)?));
    }
    if let Some(matcher) = builtin(spec)? {
        return Ok(Box::new(matcher));
    }
    let dir = Path::new(spec);
    if !dir.is_dir() {
        let names: Vec<String> = KeypointMethod::ALL
            .iter()
            .flat_map(|&m| {
                let mut names = vec![m.name().to_string()];
                // OpenCV's SURF is in the non-free xfeatures2d, absent from Debian's build.
                if m != KeypointMethod::Surf {
                    names.push(KeypointBackend::OpenCv.scorer_name(m));
                }
                names
            })
            .collect();
        return Err(Error::run_dir(
            dir,
            format!(
                "neither a built-in matcher ({}) nor a run directory",
                names.join(", ")
            ),
        ));
    }
    load(dir)
}

/// The descriptor model `spec` names: a siamese network's run directory (its branch), or
/// a keypoint matcher's mean descriptor, `sift-mean` (with `:THRESHOLD` as for the
/// matcher) or a tuned keypoint run directory; any of these after `mirrored:` describes
/// each patch with its mirror image ([`MirroredDescriber`]).
///
/// # Errors
/// For a two-channel network or a learned baseline (neither describes one patch), and
/// everything [`scorer`] refuses.
pub fn describer(spec: &str) -> Result<Box<dyn Describer>> {
    if spec.starts_with(MC_DROPOUT_PREFIX) {
        return Err(Error::Core(sonarmatch_core::Error::Config(format!(
            "{spec:?}: `{MC_DROPOUT_PREFIX}` averages a network's match scores over dropout \
             masks; descriptors are computed without dropout: name the run alone"
        ))));
    }
    if spec.starts_with(BOTH_ORDERS_PREFIX) {
        return Err(Error::Core(sonarmatch_core::Error::Config(format!(
            "{spec:?}: `{BOTH_ORDERS_PREFIX}` averages a pair scorer over the pair's two \
             orders; a descriptor describes one patch and has no order"
        ))));
    }
    if let Some(inner) = mirrored_inner(
        spec,
        "descriptor model after it (a run directory or NAME-mean)",
    )? {
        refuse_views_twice(spec, inner, false)?;
        return Ok(Box::new(MirroredDescriber::new(describer(inner)?)));
    }
    let (name, threshold) = match spec.split_once(':') {
        Some((name, t)) => (name, Some(t)),
        None => (spec, None),
    };
    if let Some(matcher_name) = name.strip_suffix(MeanDescriptor::SUFFIX) {
        let matcher_spec = match threshold {
            Some(t) => format!("{matcher_name}:{t}"),
            None => matcher_name.to_string(),
        };
        if let Some(matcher) = builtin(&matcher_spec)? {
            return Ok(Box::new(MeanDescriptor::new(matcher)?));
        }
    }
    let dir = Path::new(spec);
    if !dir.is_dir() {
        return Err(Error::run_dir(
            dir,
            "neither a run directory nor a keypoint mean descriptor (sift-mean, surf-mean, \
             orb-mean, akaze-mean, with :THRESHOLD if wanted)",
        ));
    }
    match family_of(dir)? {
        Family::Network => {
            let net = Matcher::load(dir)?;
            let architecture = net.architecture();
            network_describer(net).ok_or_else(|| {
                Error::run_dir(
                    dir,
                    format!(
                        "is a {architecture} network, which sees both patches at once and has \
                         no descriptor of one; descriptors come from siamese-class, \
                         siamese-score or siamese-descriptor runs, or from sift-mean"
                    ),
                )
            })
        }
        Family::Keypoint => Ok(Box::new(MeanDescriptor::new(keypoints::fit::load(dir)?)?)),
        Family::Learned => Err(Error::run_dir(
            dir,
            "is a learned baseline (forest or SVM on a pair's pixels), which has no \
             descriptor of one patch",
        )),
    }
}

/// Keypoint matchers by name; `None` when `spec` names none.
///
/// The defaults are the libraries' (OpenCV's thresholds, ratio 0.75); `NAME:THRESHOLD`
/// sets the detector threshold, since the defaults find few keypoints on 96x96 patches.
fn builtin(spec: &str) -> Result<Option<KeypointMatcher>> {
    let (name, threshold) = match spec.split_once(':') {
        Some((name, t)) => (name, Some(t)),
        None => (spec, None),
    };
    let Some((method, backend)) = KeypointBackend::parse_scorer_name(name) else {
        return Ok(None);
    };
    let mut params = KeypointParams::default_for(method);
    if let Some(t) = threshold {
        params.detector_threshold = t.parse().map_err(|_| {
            sonarmatch_core::Error::Config(format!(
                "{spec:?}: {t:?} is not a number (the {})",
                method.threshold_meaning()
            ))
        })?;
    }
    let matcher = KeypointMatcher::with_backend(method, params, backend)
        .map_err(|e| sonarmatch_core::Error::Config(format!("{spec:?}: {e}")))?;
    Ok(Some(matcher))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mirrored_needs_one_spec_after_it_once() {
        for spec in ["mirrored:", "mirrored:mirrored:sift"] {
            let e = scorer(spec)
                .err()
                .map(|e| e.to_string())
                .unwrap_or_default();
            assert!(e.contains("takes one scorer spec after it"), "{spec}: {e}");
        }
        let m = scorer("mirrored:sift")
            .map(|s| s.name())
            .unwrap_or_default();
        assert_eq!(m, "mirrored(sift)");
    }

    #[test]
    fn mc_dropout_takes_one_network_run_and_no_descriptors() {
        let refusal = |spec: &str| {
            scorer(spec)
                .err()
                .map(|e| e.to_string())
                .unwrap_or_default()
        };
        // A matcher's name or a missing folder is no run directory; a view prefix or an
        // ensemble after it is refused with where the prefixes go.
        for (spec, says) in [
            ("mc-dropout:sift", "sift: no such folder"),
            ("mc-dropout:no/such/run", "no/such/run: no such folder"),
            ("mc-dropout:", "needs a network's run directory after it"),
            ("mc-dropout: ", "needs a network's run directory after it"),
            (
                "mc-dropout:mirrored:runs/a",
                "put `mirrored:` or `both-orders:` before it",
            ),
            (
                "mc-dropout:ensemble:a,b",
                "an ensemble's members cannot be scored so",
            ),
        ] {
            let e = refusal(spec);
            assert!(e.contains(says), "{spec}: {e}");
        }
        // Another family's run is named with its kind; a broken config.json by its error.
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(
            dir.path().join("config.json"),
            r#"{"scorer_kind": "learned-baseline"}"#,
        )
        .unwrap();
        let spec = format!("mc-dropout:{}", dir.path().display());
        let e = refusal(&spec);
        assert!(
            e.contains("is a learned-baseline run; Monte Carlo dropout needs a network's"),
            "{e}"
        );
        std::fs::write(dir.path().join("config.json"), "{").unwrap();
        let e = refusal(&spec);
        assert!(e.contains("config.json: not valid JSON"), "{e}");
        let e = describer("mc-dropout:runs/a")
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(
            e.contains("descriptors are computed without dropout"),
            "{e}"
        );
    }

    #[test]
    fn names_and_thresholds_give_matchers() {
        let s = scorer("orb").unwrap();
        assert_eq!(s.name(), sonarmatch_core::Method::Orb.name());
        assert!(scorer("akaze:0.0001").is_ok());
        let err = scorer("akaze:lots").err().unwrap().to_string();
        assert!(err.contains("\"lots\" is not a number"), "{err}");
    }

    #[test]
    fn a_missing_dir_lists_the_builtin_names() {
        let err = scorer("no/such/run").err().unwrap().to_string();
        assert!(
            err.contains("no/such/run: neither a built-in matcher (sift, opencv-sift, surf, orb"),
            "{err}"
        );
    }

    #[test]
    fn a_folder_without_kind_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("config.json"), "{}").unwrap();
        let err = load(dir.path()).err().unwrap().to_string();
        assert!(err.contains("no \"scorer_kind\" field"), "{err}");
        std::fs::write(
            dir.path().join("config.json"),
            r#"{"scorer_kind": "magic"}"#,
        )
        .unwrap();
        let err = load(dir.path()).err().unwrap().to_string();
        assert!(err.contains("unknown scorer_kind \"magic\""), "{err}");
    }
}
