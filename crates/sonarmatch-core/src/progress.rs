//! How long work tells its caller how far it has got, and what it noticed, without
//! printing: the library calls a [`Reporter`]; the command line implements one with
//! progress bars, a Python binding or a test can stay [`Silent`].

/// One running unit of work, counted in steps; it ends when dropped.
pub trait Progress: Send + Sync {
    /// `n` more steps are done.
    fn inc(&self, n: u64);
    /// A short live status (loss so far, pairs a second), shown beside the count.
    fn set_status(&self, _status: &str) {}
}

/// What a message is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Level {
    /// Something started, finished or was measured.
    Info,
    /// Something the person should look at: a dropped box, a changed input.
    Warning,
}

/// Receives progress and messages from long library calls.
pub trait Reporter: Send + Sync {
    /// Work of `len` steps called `label` begins.
    fn progress(&self, label: &str, len: u64) -> Box<dyn Progress + '_>;
    /// A message for the person running the work.
    fn message(&self, level: Level, text: &str);

    /// Shorthand for an [`Level::Info`] message.
    fn info(&self, text: &str) {
        self.message(Level::Info, text);
    }
    /// Shorthand for a [`Level::Warning`] message.
    fn warn(&self, text: &str) {
        self.message(Level::Warning, text);
    }
}

/// A reporter that shows nothing.
#[derive(Debug, Clone, Copy, Default)]
pub struct Silent;

struct NoProgress;

impl Progress for NoProgress {
    fn inc(&self, _n: u64) {}
}

impl Reporter for Silent {
    fn progress(&self, _label: &str, _len: u64) -> Box<dyn Progress + '_> {
        Box::new(NoProgress)
    }
    fn message(&self, _level: Level, _text: &str) {}
}

/// A reporter that keeps every message, for tests that check what was said.
#[derive(Debug, Default)]
pub struct Recorder {
    messages: std::sync::Mutex<Vec<(Level, String)>>,
}

impl Recorder {
    /// Every message so far, in order.
    pub fn messages(&self) -> Vec<(Level, String)> {
        self.messages
            .lock()
            .map(|m| m.clone())
            .unwrap_or_else(|poisoned| poisoned.into_inner().clone())
    }
}

impl Reporter for Recorder {
    fn progress(&self, _label: &str, _len: u64) -> Box<dyn Progress + '_> {
        Box::new(NoProgress)
    }
    fn message(&self, level: Level, text: &str) {
        let mut m = self
            .messages
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner());
        m.push((level, text.to_string()));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recorder_keeps_messages_in_order() {
        let r = Recorder::default();
        r.info("one");
        r.warn("two");
        r.progress("x", 3).inc(1);
        assert_eq!(
            r.messages(),
            vec![(Level::Info, "one".into()), (Level::Warning, "two".into())]
        );
    }
}
