//! An output folder as a BagIt bag (RFC 8493), the packaging archives validate: the
//! outputs under `data/`, `bagit.txt`, `bag-info.txt` (site, tool, version, dates, the
//! payload's size), `manifest-sha256.txt` (every payload file) and
//! `tagmanifest-sha256.txt` (the tag files). The tag files are staged with the outputs
//! and committed with them, so a bag is never half-written.

use std::path::{Path, PathBuf};

use crate::error::Result;
use crate::io::atomic::{stage, PendingFile};
use crate::io::evidence::provenance::sha256_file;

/// What `bag-info.txt` says besides the payload's size.
#[derive(Debug, Clone)]
pub struct BagInfo {
    /// The site (External-Identifier).
    pub site: String,
    /// When the outputs were made (RFC 3339); Bagging-Date is its date.
    pub created: String,
    /// What the bag holds (External-Description).
    pub description: String,
}

/// Stages the tag files of a bag rooted at `root`, whose payload files are `payload`:
/// (path relative to `root/data`, where its content is now).
///
/// # Errors
/// A payload file that cannot be read; [`crate::Error::Write`].
pub fn stage_bag_tags(
    root: &Path,
    payload: &[(String, PathBuf)],
    info: &BagInfo,
) -> Result<Vec<PendingFile>> {
    let mut lines = Vec::new();
    let mut bytes = 0u64;
    for (rel, content) in payload {
        bytes += std::fs::metadata(content).map(|m| m.len()).unwrap_or(0);
        lines.push(format!("{}  data/{}\n", sha256_file(content)?, rel));
    }
    lines.sort_by(|a, b| a[66..].cmp(&b[66..]));
    let manifest: String = lines.concat();
    let bagit = "BagIt-Version: 1.0\nTag-File-Character-Encoding: UTF-8\n".to_string();
    let one_line = |s: &str| s.replace(['\r', '\n'], " ");
    let date = info.created.get(..10).unwrap_or(&info.created).to_string();
    let bag_info = format!(
        "Bag-Software-Agent: clearsight {}\nBagging-Date: {date}\nExternal-Identifier: {}\nExternal-Description: {}\nPayload-Oxum: {bytes}.{}\n",
        env!("CARGO_PKG_VERSION"),
        one_line(&info.site),
        one_line(&info.description),
        payload.len()
    );
    let mut staged = Vec::new();
    let mut tags = Vec::new();
    for (name, text) in [
        ("bagit.txt", bagit),
        ("bag-info.txt", bag_info),
        ("manifest-sha256.txt", manifest),
    ] {
        let f = stage(&root.join(name), text.as_bytes())?;
        tags.push(format!("{}  {name}\n", sha256_file(f.path())?));
        staged.push(f);
    }
    staged.push(stage(
        &root.join("tagmanifest-sha256.txt"),
        tags.concat().as_bytes(),
    )?);
    Ok(staged)
}

/// The tag files a bag adds at its root.
pub const TAG_FILES: [&str; 4] = [
    "bagit.txt",
    "bag-info.txt",
    "manifest-sha256.txt",
    "tagmanifest-sha256.txt",
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tag_files_hash_the_payload_and_themselves() {
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path();
        std::fs::create_dir(root.join("data")).unwrap();
        let a = root.join("data/a.txt");
        std::fs::write(&a, b"abc").unwrap();
        let info = BagInfo {
            site: "Site\n7".into(),
            created: "2026-12-16T10:00:00Z".into(),
            description: "evidence".into(),
        };
        for f in stage_bag_tags(root, &[("a.txt".into(), a)], &info).unwrap() {
            f.commit().unwrap();
        }
        let m = std::fs::read_to_string(root.join("manifest-sha256.txt")).unwrap();
        assert_eq!(
            m,
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad  data/a.txt\n"
        );
        let i = std::fs::read_to_string(root.join("bag-info.txt")).unwrap();
        assert!(i.contains("Payload-Oxum: 3.1\n") && i.contains("Bagging-Date: 2026-12-16\n"));
        assert!(i.contains("External-Identifier: Site 7\n"));
        let t = std::fs::read_to_string(root.join("tagmanifest-sha256.txt")).unwrap();
        assert_eq!(t.lines().count(), 3);
        assert!(t.contains("  manifest-sha256.txt"));
    }
}
