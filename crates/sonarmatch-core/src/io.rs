//! Writing files so that a crash never leaves a half-written one: write beside, then rename.
//!
//! - [`write_atomic`]: one file, through `NAME.tmpPID` and a rename. A temporary file left by
//!   a killed process (its PID no longer alive) is removed by the next write of the same path.
//! - [`OutputSet`]: several files that belong together (the pair files of a split, the frames
//!   and annotations of a synthetic set), staged in a folder beside the target and swapped in
//!   as a whole, under a lock file that refuses a second writer.
//! - [`refuse_output_over_input`] and [`check_run_dir_kind`]: an output must not replace one
//!   of the command's inputs, nor a run directory of another kind.

use std::collections::HashMap;
use std::ffi::{OsStr, OsString};
use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use crate::{Error, Result};

/// The suffix of a temporary file, before the PID of the process writing it.
const TEMP_SUFFIX: &str = ".tmp";

/// The temporary name a file is written under before it is renamed into place.
fn temp_path(path: &Path) -> PathBuf {
    let mut name = path
        .file_name()
        .map(|n| n.to_os_string())
        .unwrap_or_default();
    name.push(format!("{TEMP_SUFFIX}{}", std::process::id()));
    path.with_file_name(name)
}

/// True unless the process `pid` certainly no longer exists: a file it left is then safe to
/// remove. Where this cannot be asked (not Unix), every process counts as alive, so nothing
/// is ever removed that might still be in use.
pub fn pid_alive(pid: u32) -> bool {
    if pid == std::process::id() {
        return true;
    }
    #[cfg(unix)]
    {
        let Some(raw) = i32::try_from(pid)
            .ok()
            .and_then(rustix::process::Pid::from_raw)
        else {
            return true;
        };
        // Signal 0 sends nothing; it only checks that the process exists. Any answer but
        // "no such process" (EPERM: it exists, but is another user's) counts as alive.
        !matches!(
            rustix::process::test_kill_process(raw),
            Err(e) if e == rustix::io::Errno::SRCH
        )
    }
    #[cfg(not(unix))]
    {
        true
    }
}

/// The PID in `name` when it is `base` + `marker` + digits, e.g. `log.csv.tmp123`.
fn owner_pid(name: &OsStr, base: &OsStr, marker: &str) -> Option<u32> {
    let name = name.to_str()?;
    let rest = name.strip_prefix(base.to_str()?)?.strip_prefix(marker)?;
    if rest.is_empty() || !rest.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    rest.parse().ok()
}

/// Stale temporary files per directory, listed once per process: each write removes those
/// of its own file name. Listing the directory on every write would make writing N files
/// into one folder cost N^2 directory reads.
type StaleTemps = HashMap<PathBuf, HashMap<OsString, Vec<PathBuf>>>;
static STALE_TEMPS: Mutex<Option<StaleTemps>> = Mutex::new(None);

/// Removes the temporary files of `path` (`NAME.tmpPID`) that a killed process left behind.
/// Only names of exactly that pattern with a PID that is not alive are touched.
pub fn remove_stale_temps(path: &Path) -> Result<Vec<PathBuf>> {
    let (Some(dir), Some(name)) = (path.parent(), path.file_name()) else {
        return Ok(Vec::new());
    };
    let dir = if dir.as_os_str().is_empty() {
        Path::new(".")
    } else {
        dir
    };
    let stale = {
        let mut guard = STALE_TEMPS.lock().unwrap_or_else(|e| e.into_inner());
        let cache = guard.get_or_insert_with(HashMap::new);
        if !cache.contains_key(dir) {
            cache.insert(dir.to_path_buf(), list_stale_temps(dir)?);
        }
        cache
            .get_mut(dir)
            .and_then(|by_name| by_name.remove(name))
            .unwrap_or_default()
    };
    let mut removed = Vec::new();
    for temp in stale {
        match std::fs::remove_file(&temp) {
            Ok(()) => removed.push(temp),
            // Another process cleaned it up first.
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(Error::io(&temp, e)),
        }
    }
    Ok(removed)
}

/// The `BASE` of a temporary file name `BASE.tmpPID` whose writer (PID) is no longer
/// alive, `None` for any other name.
pub fn stale_temp_base(name: &str) -> Option<&str> {
    let at = name.rfind(TEMP_SUFFIX)?;
    let base = &name[..at];
    let pid = owner_pid(OsStr::new(name), OsStr::new(base), TEMP_SUFFIX)?;
    (!pid_alive(pid)).then_some(base)
}

/// Every `BASE.tmpPID` file of `dir` whose PID is dead, by `BASE`.
fn list_stale_temps(dir: &Path) -> Result<HashMap<OsString, Vec<PathBuf>>> {
    let mut out: HashMap<OsString, Vec<PathBuf>> = HashMap::new();
    let entries = match std::fs::read_dir(dir) {
        Ok(entries) => entries,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(out),
        Err(e) => return Err(Error::io(dir, e)),
    };
    for entry in entries {
        let entry = entry.map_err(|e| Error::io(dir, e))?;
        let name = entry.file_name();
        let Some(text) = name.to_str() else { continue };
        if let Some(base) = stale_temp_base(text) {
            out.entry(OsString::from(base))
                .or_default()
                .push(entry.path());
        }
    }
    Ok(out)
}

/// Writes `path` atomically: the bytes produced by `write` go to a temporary file in the
/// same directory, which is synced and renamed over `path` only once complete. Temporary
/// files of `path` left by killed processes are removed first.
pub fn write_atomic<F>(path: &Path, write: F) -> Result<()>
where
    F: FnOnce(&mut dyn Write) -> std::io::Result<()>,
{
    let tmp = stage(path, write)?;
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        Error::io(path, e)
    })
}

/// Writes several files as one output: every file is written and synced to its temporary
/// sibling first, and only when all are complete are they renamed into place, so a write
/// that fails (a full disk, a folder that cannot be created) replaces none of them.
pub fn write_files_atomic(files: &[(&Path, &[u8])]) -> Result<()> {
    let mut staged: Vec<(PathBuf, &Path)> = Vec::with_capacity(files.len());
    for (path, bytes) in files {
        match stage(path, |w| w.write_all(bytes)) {
            Ok(tmp) => staged.push((tmp, path)),
            Err(e) => {
                for (tmp, _) in &staged {
                    let _ = std::fs::remove_file(tmp);
                }
                return Err(e);
            }
        }
    }
    let mut staged = staged.into_iter();
    while let Some((tmp, path)) = staged.next() {
        if let Err(e) = std::fs::rename(&tmp, path) {
            let _ = std::fs::remove_file(&tmp);
            for (tmp, _) in staged {
                let _ = std::fs::remove_file(tmp);
            }
            return Err(Error::io(path, e));
        }
    }
    Ok(())
}

/// Writes the bytes produced by `write` to a synced temporary file beside `path` and
/// returns its path, for the caller to rename over `path`.
fn stage<F>(path: &Path, write: F) -> Result<PathBuf>
where
    F: FnOnce(&mut dyn Write) -> std::io::Result<()>,
{
    if let Some(dir) = path.parent() {
        if !dir.as_os_str().is_empty() {
            std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        }
    }
    // The rename after this would replace whatever `path` is: refuse anything but a
    // regular file (or a symbolic link, which is replaced, not followed), so that an output
    // named /dev/null or a FIFO is an error, not a device turned into a file.
    if let Ok(meta) = std::fs::symlink_metadata(path) {
        if !(meta.is_file() || meta.file_type().is_symlink()) {
            return Err(Error::format(
                path,
                "exists and is not a regular file (a directory, device, FIFO or socket); \
                 refusing to replace it",
            ));
        }
    }
    remove_stale_temps(path)?;
    let tmp = temp_path(path);
    let result = (|| {
        let file = std::fs::File::create(&tmp)?;
        let mut out = std::io::BufWriter::new(file);
        write(&mut out)?;
        let file = out.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(Error::io(path, e));
    }
    Ok(tmp)
}

/// The `format` field of a JSON header of one of our files, read before the rest so that
/// a file of another of our kinds is named as such rather than as a malformed header.
pub fn header_format(json: &str) -> Option<String> {
    serde_json::from_str::<serde_json::Value>(json)
        .ok()?
        .get("format")?
        .as_str()
        .map(str::to_string)
}

/// Writes a byte buffer atomically.
pub fn write_bytes_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic(path, |w| w.write_all(bytes))
}

/// Writes a value as pretty JSON, atomically.
pub fn write_json_atomic<T: serde::Serialize>(path: &Path, value: &T) -> Result<()> {
    let text = serde_json::to_string_pretty(value)
        .map_err(|e| Error::format(path, format!("cannot serialise JSON: {e}")))?;
    write_bytes_atomic(path, text.as_bytes())
}

/// Reads a whole file, naming it in the error.
pub fn read_bytes(path: &Path) -> Result<Vec<u8>> {
    std::fs::read(path).map_err(|e| Error::io(path, e))
}

/// Most bytes [`read_bytes_limited`] accepts by default for a small JSON file (config,
/// checkpoint state): far above any real one, far below what would exhaust memory.
pub const MAX_JSON_BYTES: u64 = 64 << 20;

/// Reads a whole file of at most `limit` bytes, refusing a larger one by name (a JSON
/// config of gigabytes is a mistake, and reading it would exhaust memory first).
pub fn read_bytes_limited(path: &Path, limit: u64) -> Result<Vec<u8>> {
    let len = std::fs::metadata(path)
        .map_err(|e| Error::io(path, e))?
        .len();
    if len > limit {
        return Err(Error::format(
            path,
            format!("is {len} bytes, more than the {limit} a file of this kind may have"),
        ));
    }
    read_bytes(path)
}

/// True when `a` and `b` are the same file or folder: the same inode where both exist (hard
/// links and symlinks included), else the same canonical path.
pub fn same_file(a: &Path, b: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        if let (Ok(ma), Ok(mb)) = (std::fs::metadata(a), std::fs::metadata(b)) {
            return ma.dev() == mb.dev() && ma.ino() == mb.ino();
        }
    }
    match (std::fs::canonicalize(a), std::fs::canonicalize(b)) {
        (Ok(ca), Ok(cb)) => ca == cb,
        _ => false,
    }
}

/// Refuses an output path that is one of `inputs` (compared canonically: `./x` and `x`, a
/// symlink or a hard link to it), or a folder that holds one of them, so that a command
/// never destroys what it reads: `score --pairs v.pairs --out v.pairs` would otherwise turn
/// the pair file into CSV.
pub fn refuse_output_over_input<P: AsRef<Path>>(out: &Path, inputs: &[P]) -> Result<()> {
    for input in inputs {
        let input = input.as_ref();
        if same_file(out, input) {
            return Err(Error::Config(format!(
                "the output {} is the input {}; choose another output path",
                out.display(),
                input.display()
            )));
        }
        if out.is_dir() {
            if let (Ok(o), Ok(i)) = (std::fs::canonicalize(out), std::fs::canonicalize(input)) {
                if i.starts_with(&o) {
                    return Err(Error::Config(format!(
                        "the output folder {} holds the input {}; choose another output path",
                        out.display(),
                        input.display()
                    )));
                }
            }
        }
    }
    Ok(())
}

/// Files a scorer loads from a run directory (networks: `config.json`, `model.bpk`; learned
/// baselines: `config.json`, `model.postcard`), so that an output path can be checked
/// against them too: `evaluate --json RUN/config.json` would otherwise destroy the run.
const RUN_DIR_INPUTS: &[&str] = &["config.json", "model.bpk", "model.postcard"];

/// The inputs of a command that reads `files` and scores with `specs` (a run directory, a
/// matcher name such as `sift`, an ensemble of runs, any of them mirrored or in both orders): the files, and
/// for each run directory a spec names, the folder and the files a scorer loads from it.
pub fn inputs_with_scorers<P: AsRef<Path>, S: AsRef<str>>(
    files: &[P],
    specs: &[S],
) -> Vec<PathBuf> {
    let mut inputs: Vec<PathBuf> = files.iter().map(|f| f.as_ref().to_path_buf()).collect();
    for spec in specs {
        for part in crate::scorer::spec_parts(spec.as_ref()) {
            let dir = Path::new(part);
            if dir.is_dir() {
                inputs.push(dir.to_path_buf());
                inputs.extend(RUN_DIR_INPUTS.iter().map(|f| dir.join(f)));
            }
        }
    }
    inputs
}

/// Refuses to write a run of kind `kind` (`"network"`, `"learned-baseline"`) into `dir` when
/// `dir` already holds a run of another kind (or a `config.json` that is no run's), which
/// the new run's `config.json` would replace.
pub fn check_run_dir_kind(dir: &Path, kind: &str) -> Result<()> {
    let config = dir.join("config.json");
    if !config.exists() {
        return Ok(());
    }
    let bytes = read_bytes_limited(&config, MAX_JSON_BYTES)?;
    let found = serde_json::from_slice::<serde_json::Value>(&bytes)
        .ok()
        .and_then(|v| v.get("scorer_kind")?.as_str().map(str::to_string));
    match found {
        Some(found) if found == kind => Ok(()),
        Some(found) => Err(Error::format(
            &config,
            format!(
                "{} holds a {found} run, and a {kind} run would replace its config.json; \
                 choose another directory",
                dir.display()
            ),
        )),
        None => Err(Error::format(
            &config,
            format!(
                "is not a sonarmatch run's config (no \"scorer_kind\"), and a {kind} run would \
                 replace it; choose another directory"
            ),
        )),
    }
}

/// An exclusive lock on writing one output, held from [`OutputLock::acquire`] until drop.
///
/// It is an OS file lock (`flock`) on `PARENT/.NAME.lock`, so a killed process releases it by
/// dying and leaves no stale lock that refuses later writers; the file is removed on drop.
#[derive(Debug)]
pub struct OutputLock {
    path: PathBuf,
    file: File,
}

impl OutputLock {
    /// The lock file of `target`.
    pub fn path_for(target: &Path) -> Result<PathBuf> {
        let (parent, name) = split_target(target)?;
        let mut lock = OsString::from(".");
        lock.push(name);
        lock.push(".lock");
        Ok(parent.join(lock))
    }

    /// Takes the lock of `target`, or refuses with a message naming the lock file when another
    /// process holds it.
    pub fn acquire(target: &Path) -> Result<OutputLock> {
        let path = Self::path_for(target)?;
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        }
        // A lock file can be removed by its holder between our open and our lock; then we
        // hold a lock on a deleted file, so check that the path still names what we locked.
        for _ in 0..8 {
            let file = std::fs::OpenOptions::new()
                .create(true)
                .truncate(false)
                .write(true)
                .open(&path)
                .map_err(|e| Error::io(&path, e))?;
            match file.try_lock() {
                Ok(()) => {}
                Err(std::fs::TryLockError::WouldBlock) => {
                    return Err(Error::Dataset(format!(
                        "{}: another sonarmatch is writing {} (it holds the lock file {}); \
                         wait for it to finish or choose another output",
                        target.display(),
                        target.display(),
                        path.display()
                    )))
                }
                Err(std::fs::TryLockError::Error(e)) => return Err(Error::io(&path, e)),
            }
            if still_names(&path, &file) {
                return Ok(OutputLock { path, file });
            }
        }
        Err(Error::Dataset(format!(
            "{}: the lock file keeps changing under us; is another sonarmatch writing {}?",
            path.display(),
            target.display()
        )))
    }
}

/// True when `path` still names the open `file` (the same inode).
fn still_names(path: &Path, file: &File) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        match (std::fs::metadata(path), file.metadata()) {
            (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
            _ => false,
        }
    }
    #[cfg(not(unix))]
    {
        let _ = (path, file);
        true
    }
}

impl Drop for OutputLock {
    fn drop(&mut self) {
        // Removed while still locked, so that no other process can lock this inode and then
        // see it vanish (it re-checks the path after locking).
        let _ = std::fs::remove_file(&self.path);
        let _ = self.file.unlock();
    }
}

/// The parent folder and final name of `target`, made absolute when it is relative, so
/// that `.` or `out/` get a real name to stage beside.
fn split_target(target: &Path) -> Result<(PathBuf, OsString)> {
    // A symbolic link to a folder: the set goes where it points, and the link stays (the
    // swap would otherwise replace the link by a folder and leave the old set behind it).
    let is_link = std::fs::symlink_metadata(target).is_ok_and(|m| m.file_type().is_symlink());
    if is_link {
        let resolved = std::fs::canonicalize(target).map_err(|e| Error::io(target, e))?;
        return match (resolved.parent(), resolved.file_name()) {
            (Some(parent), Some(name)) => Ok((parent.to_path_buf(), name.to_os_string())),
            _ => Err(Error::Config(format!(
                "{}: links to the root folder, which cannot hold a set of files",
                target.display()
            ))),
        };
    }
    let absolute = if target.is_absolute() {
        target.to_path_buf()
    } else {
        std::env::current_dir()
            .map_err(|e| Error::io(target, e))?
            .join(target)
    };
    // Resolve `.` and `..` by hand: canonicalize needs the target to exist.
    let mut clean = PathBuf::new();
    for part in absolute.components() {
        match part {
            std::path::Component::CurDir => {}
            std::path::Component::ParentDir => {
                clean.pop();
            }
            other => clean.push(other),
        }
    }
    match (clean.parent(), clean.file_name()) {
        (Some(parent), Some(name)) => Ok((parent.to_path_buf(), name.to_os_string())),
        _ => Err(Error::Config(format!(
            "{}: cannot write a set of files over the root folder",
            target.display()
        ))),
    }
}

/// A set of output files written as one unit: into a staging folder beside `target`
/// (`PARENT/.NAME.staging-PID`), then swapped in place of `target` by [`OutputSet::commit`]
/// so that readers see the whole old set or the whole new one, never a mix. Dropped without
/// a commit (an error, a panic), the staging folder is removed and `target` is untouched.
///
/// The lock ([`OutputLock`]) is held from [`OutputSet::begin`] until drop, so two commands
/// writing the same output at once fail fast instead of interleaving.
#[derive(Debug)]
pub struct OutputSet {
    target: PathBuf,
    staging: PathBuf,
    parent: PathBuf,
    name: OsString,
    committed: bool,
    _lock: OutputLock,
}

/// The marker of a staging folder's name, before the PID.
const STAGING_MARKER: &str = ".staging-";
/// The marker of the folder the old set is moved to while the new one replaces it.
const OLD_MARKER: &str = ".old-";

impl OutputSet {
    /// Locks `target` and creates an empty staging folder for it.
    ///
    /// `belongs(entry_name, is_dir)` says which entries of an existing `target` are part of
    /// a set of this kind: `target` is replaced whole, so one that holds anything else is
    /// refused (naming the entry) rather than deleted. Staging folders of killed writers
    /// are removed, and a set left half-swapped by a kill is restored first.
    pub fn begin(target: &Path, belongs: impl Fn(&str, bool) -> bool) -> Result<OutputSet> {
        let lock = OutputLock::acquire(target)?;
        let (parent, name) = split_target(target)?;
        let mut set = OutputSet {
            target: parent.join(&name),
            staging: PathBuf::new(),
            parent,
            name,
            committed: false,
            _lock: lock,
        };
        set.recover()?;
        if set.target.exists() && !set.target.is_dir() {
            return Err(Error::Config(format!(
                "{}: is a file, not a folder for a set of outputs",
                target.display()
            )));
        }
        if set.target.is_dir() {
            let entries = std::fs::read_dir(&set.target).map_err(|e| Error::io(target, e))?;
            for entry in entries {
                let entry = entry.map_err(|e| Error::io(target, e))?;
                let entry_name = entry.file_name().to_string_lossy().into_owned();
                let is_dir = entry.file_type().map(|t| t.is_dir()).unwrap_or(false);
                if !belongs(&entry_name, is_dir) {
                    return Err(Error::Dataset(format!(
                        "{}: holds {}, which is not part of the output set that replaces the \
                         folder's contents; write to an empty or new folder",
                        target.display(),
                        entry.path().display()
                    )));
                }
            }
        }
        set.staging = set.sibling(STAGING_MARKER, std::process::id());
        if set.staging.exists() {
            std::fs::remove_dir_all(&set.staging).map_err(|e| Error::io(&set.staging, e))?;
        }
        std::fs::create_dir_all(&set.staging).map_err(|e| Error::io(&set.staging, e))?;
        Ok(set)
    }

    /// The folder to write the new set into.
    pub fn path(&self) -> &Path {
        &self.staging
    }

    /// Where the set will be once committed.
    pub fn target(&self) -> &Path {
        &self.target
    }

    fn sibling(&self, marker: &str, pid: u32) -> PathBuf {
        let mut name = OsString::from(".");
        name.push(&self.name);
        name.push(format!("{marker}{pid}"));
        self.parent.join(name)
    }

    /// Under the lock: removes the staging and old folders of dead writers, and puts back the
    /// old set of a writer killed between its two renames (target gone, old folder present).
    fn recover(&self) -> Result<()> {
        let entries = match std::fs::read_dir(&self.parent) {
            Ok(entries) => entries,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
            Err(e) => return Err(Error::io(&self.parent, e)),
        };
        let mut base = OsString::from(".");
        base.push(&self.name);
        let mut stale = Vec::new();
        for entry in entries {
            let entry = entry.map_err(|e| Error::io(&self.parent, e))?;
            let name = entry.file_name();
            for marker in [STAGING_MARKER, OLD_MARKER] {
                if let Some(pid) = owner_pid(&name, &base, marker) {
                    if !pid_alive(pid) || pid == std::process::id() {
                        stale.push((marker, entry.path()));
                    }
                }
            }
        }
        for (marker, path) in stale {
            if marker == OLD_MARKER && !self.target.exists() {
                std::fs::rename(&path, &self.target).map_err(|e| Error::io(&path, e))?;
            } else {
                std::fs::remove_dir_all(&path).map_err(|e| Error::io(&path, e))?;
            }
        }
        Ok(())
    }

    /// Puts the staged set in place of `target`, replacing an older set whole.
    pub fn commit(mut self) -> Result<PathBuf> {
        sync_dir(&self.staging)?;
        if self.target.exists() {
            if !exchange(&self.staging, &self.target)? {
                // No atomic exchange here: move the old set aside first. A kill between the
                // two renames leaves it in the `.old-PID` folder, which the next writer puts
                // back (see `recover`).
                let old = self.sibling(OLD_MARKER, std::process::id());
                std::fs::rename(&self.target, &old).map_err(|e| Error::io(&self.target, e))?;
                std::fs::rename(&self.staging, &self.target)
                    .map_err(|e| Error::io(&self.target, e))?;
                std::fs::remove_dir_all(&old).map_err(|e| Error::io(&old, e))?;
            } else {
                // The staging path now holds the old set.
                std::fs::remove_dir_all(&self.staging).map_err(|e| Error::io(&self.staging, e))?;
            }
        } else {
            std::fs::rename(&self.staging, &self.target).map_err(|e| Error::io(&self.target, e))?;
        }
        sync_dir(&self.parent)?;
        self.committed = true;
        Ok(self.target.clone())
    }
}

impl Drop for OutputSet {
    fn drop(&mut self) {
        if !self.committed && !self.staging.as_os_str().is_empty() {
            let _ = std::fs::remove_dir_all(&self.staging);
        }
    }
}

/// Makes a folder's entries durable (on Unix: fsync of the folder); elsewhere a no-op.
fn sync_dir(dir: &Path) -> Result<()> {
    #[cfg(unix)]
    {
        File::open(dir)
            .and_then(|f| f.sync_all())
            .map_err(|e| Error::io(dir, e))?;
    }
    #[cfg(not(unix))]
    let _ = dir;
    Ok(())
}

/// Swaps two existing paths atomically (Linux `renameat2(RENAME_EXCHANGE)`). False where
/// the system or file system cannot, so the caller falls back to two renames.
fn exchange(a: &Path, b: &Path) -> Result<bool> {
    #[cfg(target_os = "linux")]
    {
        use rustix::fs::{renameat_with, RenameFlags, CWD};
        use rustix::io::Errno;
        match renameat_with(CWD, a, CWD, b, RenameFlags::EXCHANGE) {
            Ok(()) => Ok(true),
            Err(e) if e == Errno::INVAL || e == Errno::NOSYS || e == Errno::OPNOTSUPP => Ok(false),
            Err(e) => Err(Error::io(b, std::io::Error::from(e))),
        }
    }
    #[cfg(not(target_os = "linux"))]
    {
        let _ = (a, b);
        Ok(false)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atomic_writes_refuse_to_replace_what_is_not_a_regular_file() {
        let tmp = temp_dir("special");
        let dir = tmp.path();
        let sub = dir.join("sub");
        std::fs::create_dir_all(&sub).unwrap();
        let e = write_bytes_atomic(&sub, b"x").unwrap_err().to_string();
        assert!(e.contains("not a regular file"), "{e}");
        assert!(sub.is_dir());
        // A device: the rename would have turned it into a file.
        let e = write_bytes_atomic(Path::new("/dev/null"), b"x")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("/dev/null") && e.contains("not a regular file"),
            "{e}"
        );
        // A regular file is replaced as before.
        let f = dir.join("f");
        write_bytes_atomic(&f, b"a").unwrap();
        write_bytes_atomic(&f, b"b").unwrap();
        assert_eq!(std::fs::read(&f).unwrap(), b"b");
    }

    /// A fresh folder, removed when the test ends (pass or fail).
    fn temp_dir(tag: &str) -> tempfile::TempDir {
        tempfile::Builder::new()
            .prefix(&format!("sm-io-{tag}-"))
            .tempdir()
            .unwrap()
    }

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn several_files_are_replaced_together_or_not_at_all() {
        let tmp = temp_dir("several");
        let dir = tmp.path();
        let (a, b) = (dir.join("a.desc"), dir.join("a.csv"));
        write_files_atomic(&[(&a, b"old a"), (&b, b"old b")]).unwrap();
        // The second output cannot be written (a folder is in its way): the first keeps
        // its old bytes and no temporary file is left.
        let sub = dir.join("sub");
        std::fs::create_dir_all(&sub).unwrap();
        assert!(write_files_atomic(&[(&a, b"new a"), (&sub, b"x")]).is_err());
        assert_eq!(std::fs::read(&a).unwrap(), b"old a");
        assert_eq!(names(dir), ["a.csv", "a.desc", "sub"]);
        write_files_atomic(&[(&a, b"new a"), (&b, b"new b")]).unwrap();
        assert_eq!(std::fs::read(&a).unwrap(), b"new a");
        assert_eq!(std::fs::read(&b).unwrap(), b"new b");
    }

    /// A PID that is certainly not alive: above Linux's pid_max limit (2^22).
    const DEAD_PID: u32 = 4_194_400;

    #[test]
    fn atomic_write_replaces_and_leaves_no_temp() {
        let tmp = temp_dir("atomic");
        let dir = tmp.path();
        let path = dir.join("out.txt");
        write_bytes_atomic(&path, b"one").unwrap();
        write_bytes_atomic(&path, b"two").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"two");
        let failed = write_atomic(&path, |_| Err(std::io::Error::other("boom")));
        assert!(failed.is_err());
        assert_eq!(std::fs::read(&path).unwrap(), b"two");
        let leftovers = std::fs::read_dir(dir).unwrap().count();
        assert_eq!(leftovers, 1);
    }

    #[test]
    fn pid_liveness() {
        assert!(pid_alive(std::process::id()));
        #[cfg(unix)]
        assert!(!pid_alive(DEAD_PID));
        assert_eq!(
            owner_pid(OsStr::new("a.csv.tmp12"), OsStr::new("a.csv"), ".tmp"),
            Some(12)
        );
        assert_eq!(
            owner_pid(OsStr::new("a.csv.tmp"), OsStr::new("a.csv"), ".tmp"),
            None
        );
        assert_eq!(
            owner_pid(OsStr::new("a.csv.tmp1x"), OsStr::new("a.csv"), ".tmp"),
            None
        );
        #[cfg(unix)]
        assert_eq!(
            stale_temp_base(&format!("model-002.bpk.tmp{DEAD_PID}")),
            Some("model-002.bpk")
        );
        assert_eq!(
            stale_temp_base(&format!("model.bpk.tmp{}", std::process::id())),
            None
        );
    }

    #[cfg(unix)]
    #[test]
    fn a_write_removes_only_its_own_dead_temps() {
        let tmp = temp_dir("stale");
        let dir = tmp.path();
        let mine_dead = dir.join(format!("log.csv.tmp{DEAD_PID}"));
        let other = dir.join(format!("other.csv.tmp{DEAD_PID}"));
        let user = dir.join("log.csv.tmpfoo");
        for p in [&mine_dead, &other, &user] {
            std::fs::write(p, b"x").unwrap();
        }
        write_bytes_atomic(&dir.join("log.csv"), b"new").unwrap();
        // The dead writer's temp of log.csv is gone; another file's, and a user's file that
        // merely looks alike, are kept.
        assert!(!mine_dead.exists());
        assert!(other.exists() && user.exists());
        assert_eq!(
            names(dir),
            vec![
                "log.csv".to_string(),
                "log.csv.tmpfoo".to_string(),
                format!("other.csv.tmp{DEAD_PID}")
            ]
        );
    }

    #[test]
    fn output_over_input_is_refused_canonically() {
        let tmp = temp_dir("over");
        let dir = tmp.path();
        let input = dir.join("v.pairs");
        std::fs::write(&input, b"pairs").unwrap();
        let dotted = dir.join(".").join("v.pairs");
        let err = refuse_output_over_input(&dotted, &[&input])
            .unwrap_err()
            .to_string();
        assert!(err.contains("is the input"), "{err}");
        #[cfg(unix)]
        {
            let link = dir.join("link.pairs");
            std::os::unix::fs::symlink(&input, &link).unwrap();
            assert!(refuse_output_over_input(&link, &[&input]).is_err());
            let hard = dir.join("hard.pairs");
            std::fs::hard_link(&input, &hard).unwrap();
            assert!(refuse_output_over_input(&hard, &[&input]).is_err());
        }
        assert!(refuse_output_over_input(dir, &[&input]).is_err());
        assert!(refuse_output_over_input(&dir.join("scores.csv"), &[&input]).is_ok());
        // A run directory's own files count as inputs of the scorer that loads it.
        let run = dir.join("run");
        std::fs::create_dir_all(&run).unwrap();
        std::fs::write(run.join("config.json"), b"{}").unwrap();
        let inputs = inputs_with_scorers(&[&input], &[run.to_str().unwrap(), "sift"]);
        let err = refuse_output_over_input(&run.join("config.json"), &inputs)
            .unwrap_err()
            .to_string();
        assert!(err.contains("config.json"), "{err}");
        assert!(refuse_output_over_input(&run.join("eval.json"), &inputs).is_ok());
        // So do those of a run named inside a mirrored spec or an ensemble's list.
        let other = dir.join("other");
        std::fs::create_dir_all(&other).unwrap();
        for spec in [
            format!("mirrored:{}", run.display()),
            format!("mirrored:ensemble:{},{}", other.display(), run.display()),
        ] {
            let inputs = inputs_with_scorers(&[&input], &[spec.as_str()]);
            assert!(
                refuse_output_over_input(&run.join("config.json"), &inputs).is_err(),
                "{spec}"
            );
        }
    }

    #[test]
    fn run_dir_kinds_are_not_mixed() {
        let tmp = temp_dir("kind");
        let dir = tmp.path();
        assert!(check_run_dir_kind(dir, "network").is_ok());
        std::fs::write(
            dir.join("config.json"),
            r#"{"scorer_kind":"learned-baseline"}"#,
        )
        .unwrap();
        assert!(check_run_dir_kind(dir, "learned-baseline").is_ok());
        let err = check_run_dir_kind(dir, "network").unwrap_err().to_string();
        assert!(err.contains("holds a learned-baseline run"), "{err}");
        std::fs::write(dir.join("config.json"), "{}").unwrap();
        let err = check_run_dir_kind(dir, "network").unwrap_err().to_string();
        assert!(
            err.contains("config.json") && err.contains("scorer_kind"),
            "{err}"
        );
    }

    #[test]
    fn a_second_writer_is_refused_by_name() {
        let tmp = temp_dir("lock");
        let dir = tmp.path();
        let target = dir.join("d");
        let first = OutputLock::acquire(&target).unwrap();
        let err = OutputLock::acquire(&target).unwrap_err().to_string();
        assert!(
            err.contains(".d.lock") && err.contains("another sonarmatch"),
            "{err}"
        );
        drop(first);
        assert!(names(dir).is_empty(), "{:?}", names(dir));
        let again = OutputLock::acquire(&target).unwrap();
        drop(again);
    }

    #[test]
    fn a_set_replaces_the_old_one_whole_or_not_at_all() {
        let tmp = temp_dir("set");
        let dir = tmp.path();
        let target = dir.join("d");
        let pairs = |n: &str, _: bool| n.ends_with(".pairs");
        let set = OutputSet::begin(&target, pairs).unwrap();
        for f in ["train.pairs", "val.pairs", "test.pairs"] {
            std::fs::write(set.path().join(f), b"one").unwrap();
        }
        set.commit().unwrap();
        assert_eq!(names(&target), ["test.pairs", "train.pairs", "val.pairs"]);

        // A writer that fails half-way leaves the old set as it was.
        let set = OutputSet::begin(&target, pairs).unwrap();
        std::fs::write(set.path().join("train.pairs"), b"two").unwrap();
        drop(set);
        assert_eq!(std::fs::read(target.join("train.pairs")).unwrap(), b"one");

        // A committed set replaces the old one whole: no val.pairs or train.pairs of old.
        let set = OutputSet::begin(&target, pairs).unwrap();
        std::fs::write(set.path().join("test.pairs"), b"three").unwrap();
        set.commit().unwrap();
        assert_eq!(names(&target), ["test.pairs"]);
        assert_eq!(std::fs::read(target.join("test.pairs")).unwrap(), b"three");
        assert_eq!(names(dir), ["d"]);

        // A folder holding anything else is refused, naming it, not deleted.
        std::fs::write(target.join("notes.txt"), b"mine").unwrap();
        let err = OutputSet::begin(&target, pairs).unwrap_err().to_string();
        assert!(err.contains("notes.txt"), "{err}");
        assert!(target.join("notes.txt").exists());
    }

    #[cfg(unix)]
    #[test]
    fn a_set_behind_a_symbolic_link_is_replaced_where_it_points() {
        let tmp = temp_dir("link");
        let dir = tmp.path();
        let real = dir.join("real");
        std::fs::create_dir_all(&real).unwrap();
        std::fs::write(real.join("test.pairs"), b"old").unwrap();
        let link = dir.join("d");
        std::os::unix::fs::symlink(&real, &link).unwrap();
        let set = OutputSet::begin(&link, |n, _| n.ends_with(".pairs")).unwrap();
        std::fs::write(set.path().join("test.pairs"), b"new").unwrap();
        set.commit().unwrap();
        assert!(std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink());
        assert_eq!(std::fs::read(real.join("test.pairs")).unwrap(), b"new");
        assert_eq!(names(dir), ["d", "real"]);
    }

    #[test]
    fn a_kill_between_the_renames_is_recovered() {
        let tmp = temp_dir("recover");
        let dir = tmp.path();
        let target = dir.join("d");
        // What a writer killed between its two renames leaves: the old set aside, no target,
        // and its staging folder.
        let old = dir.join(format!(".d.old-{DEAD_PID}"));
        std::fs::create_dir_all(&old).unwrap();
        std::fs::write(old.join("test.pairs"), b"old").unwrap();
        let staging = dir.join(format!(".d.staging-{DEAD_PID}"));
        std::fs::create_dir_all(&staging).unwrap();
        let set = OutputSet::begin(&target, |n, _| n.ends_with(".pairs")).unwrap();
        #[cfg(unix)]
        {
            assert_eq!(std::fs::read(target.join("test.pairs")).unwrap(), b"old");
            assert!(!old.exists() && !staging.exists());
        }
        drop(set);
    }
}
