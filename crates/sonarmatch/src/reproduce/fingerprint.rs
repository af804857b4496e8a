//! Content fingerprints: what a reproduction step records of its inputs, so that a step is
//! kept only when it was made from the very same data.

use std::path::Path;

use sha2::{Digest, Sha256};
use sonarmatch_core::io;

use crate::{Error, Result};

/// A SHA-256 over every regular file under `root` (recursively, in sorted path order),
/// each file's path relative to `root` and its length and bytes: renaming, editing,
/// adding or removing a file changes it. Symbolic links are refused, since following them
/// could count a file twice or loop.
pub fn of_tree(root: &Path) -> Result<String> {
    let mut files = Vec::new();
    collect(root, Path::new(""), &mut files)?;
    files.sort();
    let mut hash = Sha256::new();
    for rel in &files {
        let bytes = io::read_bytes(&root.join(rel))?;
        let name = rel.to_string_lossy();
        hash.update((name.len() as u64).to_le_bytes());
        hash.update(name.as_bytes());
        hash.update((bytes.len() as u64).to_le_bytes());
        hash.update(&bytes);
    }
    Ok(hex(&hash.finalize()))
}

/// A SHA-256 of the files `paths` (lengths and bytes, in the order given).
pub fn of_files(paths: &[&Path]) -> Result<String> {
    let mut hash = Sha256::new();
    for path in paths {
        let bytes = io::read_bytes(path)?;
        hash.update((bytes.len() as u64).to_le_bytes());
        hash.update(&bytes);
    }
    Ok(hex(&hash.finalize()))
}

fn collect(root: &Path, rel: &Path, out: &mut Vec<std::path::PathBuf>) -> Result<()> {
    let dir = root.join(rel);
    let entries = std::fs::read_dir(&dir).map_err(|e| sonarmatch_core::Error::io(&dir, e))?;
    for entry in entries {
        let entry = entry.map_err(|e| sonarmatch_core::Error::io(&dir, e))?;
        let path = entry.path();
        let kind = entry
            .file_type()
            .map_err(|e| sonarmatch_core::Error::io(&path, e))?;
        let rel_child = rel.join(entry.file_name());
        if kind.is_symlink() {
            return Err(Error::Reproduce(format!(
                "{}: a symbolic link in the data set; fingerprinting follows none (copy the file instead)",
                path.display()
            )));
        } else if kind.is_dir() {
            collect(root, &rel_child, out)?;
        } else if kind.is_file() {
            out.push(rel_child);
        }
    }
    Ok(())
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tree_fingerprint_changes_with_content_and_names_only() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir(dir.path().join("a")).unwrap();
        std::fs::write(dir.path().join("a/x.txt"), b"one").unwrap();
        let first = of_tree(dir.path()).unwrap();
        assert_eq!(first.len(), 64);
        assert_eq!(of_tree(dir.path()).unwrap(), first);
        std::fs::write(dir.path().join("a/x.txt"), b"two").unwrap();
        let edited = of_tree(dir.path()).unwrap();
        assert_ne!(edited, first);
        std::fs::rename(dir.path().join("a/x.txt"), dir.path().join("a/y.txt")).unwrap();
        assert_ne!(of_tree(dir.path()).unwrap(), edited);
    }

    #[test]
    fn sha256_of_a_known_input() {
        // SHA-256 of 8 zero bytes (the length prefix of an empty file): a published vector.
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("empty");
        std::fs::write(&path, b"").unwrap();
        assert_eq!(
            of_files(&[&path]).unwrap(),
            "af5570f5a1810b7af78caf4bc70a660f0df51e42baf91d4de5b2328de0e83dfc"
        );
    }
}
