//! The inputs kept in `fuzz/regressions/TARGET/` (seeds, any input that once
//! broke the target, and the corpus of a 10-minute run minimised to its edge
//! coverage, `corpus-<sha1>`), for the stable regression tests.

use std::path::Path;

/// The kept inputs of `target`, in name order; there must be some.
pub fn inputs(fuzz_dir: &Path, target: &str) -> Vec<Vec<u8>> {
    let dir = fuzz_dir.join("regressions").join(target);
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    assert!(!files.is_empty(), "{} holds no input", dir.display());
    files.iter().map(|f| std::fs::read(f).unwrap()).collect()
}
