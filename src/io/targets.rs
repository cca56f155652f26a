//! Checks before anything is written: an output never replaces an input, and replaces an
//! earlier output only when the user says so (`--force`).

use std::path::Path;

use crate::error::{Error, Result};

/// The identity of an existing file or folder (device and inode), whatever path names
/// it; `None` when it does not exist.
pub fn file_id(p: &Path) -> Option<(u64, u64)> {
    use std::os::unix::fs::MetadataExt;
    std::fs::metadata(p).ok().map(|m| (m.dev(), m.ino()))
}

/// Whether two paths name the same existing file (same device and inode: symbolic and
/// hard links count).
pub fn same_file(a: &Path, b: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (std::fs::metadata(a), std::fs::metadata(b)) {
        (Ok(x), Ok(y)) => x.dev() == y.dev() && x.ino() == y.ino(),
        _ => false,
    }
}

/// Checks every output against every input and against what already exists.
///
/// `inputs` pairs each input file with the option that names it (for the message).
///
/// # Errors
/// [`Error::OverInput`] when an output is an input (even with `force`),
/// [`Error::OutputExists`] when an output exists and `force` is false,
/// [`Error::Write`] when an output is a folder.
pub fn check_targets(inputs: &[(&str, &Path)], outputs: &[&Path], force: bool) -> Result<()> {
    for out in outputs {
        if let Some((role, input)) = inputs.iter().find(|(_, i)| same_file(out, i)) {
            return Err(Error::OverInput {
                output: out.to_path_buf(),
                input: input.to_path_buf(),
                role: role.to_string(),
            });
        }
        if out.is_dir() {
            return Err(Error::Write {
                path: out.to_path_buf(),
                message: "is a folder; give a file name".into(),
            });
        }
        if !force && out.exists() {
            return Err(Error::OutputExists {
                path: out.to_path_buf(),
            });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inputs_are_never_overwritten_and_outputs_only_with_force() {
        let dir = tempfile::tempdir().unwrap();
        let input = dir.path().join("dsm.tif");
        let link = dir.path().join("link.tif");
        let old = dir.path().join("old.tif");
        let new = dir.path().join("new.tif");
        std::fs::write(&input, "x").unwrap();
        std::fs::write(&old, "y").unwrap();
        std::fs::hard_link(&input, &link).unwrap();
        let ins = [("DSM", input.as_path())];
        for force in [false, true] {
            let e = check_targets(&ins, &[&link], force).unwrap_err();
            assert!(e.to_string().contains("DSM"), "{e}");
        }
        let e = check_targets(&ins, &[&old], false).unwrap_err();
        assert!(e.to_string().contains("--force"), "{e}");
        check_targets(&ins, &[&old, &new], true).unwrap();
        check_targets(&ins, &[&new], false).unwrap();
        assert!(check_targets(&ins, &[dir.path()], true).is_err());
    }
}
