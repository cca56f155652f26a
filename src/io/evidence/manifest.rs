//! `manifest.json`: what a run read and wrote, with SHA-256 digests, so that an archived
//! evidence bundle can be checked years later (`clearsight verify`).
//!
//! Format (version 1):
//! ```json
//! {
//!   "manifest_version": 1,
//!   "tool": "clearsight", "version": "0.1.0",
//!   "command": "clearsight report ...", "created": "2024-01-01T00:00:00Z",
//!   "parameters": { ... },
//!   "inputs":  [{"role": "detections", "path": "site/detections.geojson", "bytes": 1234, "sha256": "..."}],
//!   "outputs": [{"role": "report", "path": "report.html", "bytes": 5678, "sha256": "..."}]
//! }
//! ```
//! Output paths are relative to the manifest's folder, so the bundle can be moved; input
//! paths are as given on the command line.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::io::evidence::provenance::{command_line, sha256_file, timestamp};

/// The manifest format's version.
pub const MANIFEST_VERSION: u32 = 1;

/// One file and its digest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FileEntry {
    /// What the file is (`detections`, `report`, …).
    pub role: String,
    /// Inputs: as given; outputs: relative to the manifest's folder.
    pub path: String,
    /// Size in bytes.
    pub bytes: u64,
    /// SHA-256, lowercase hex.
    pub sha256: String,
}

/// A run's record of inputs, parameters and outputs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// [`MANIFEST_VERSION`].
    pub manifest_version: u32,
    /// `clearsight`.
    pub tool: String,
    /// The tool's version.
    pub version: String,
    /// The command line.
    pub command: String,
    /// When (RFC 3339 UTC; `SOURCE_DATE_EPOCH` fixes it).
    pub created: String,
    /// The run's parameters.
    pub parameters: serde_json::Value,
    /// Files read.
    pub inputs: Vec<FileEntry>,
    /// Files written.
    pub outputs: Vec<FileEntry>,
}

fn entry(role: &str, recorded: String, file: &Path) -> Result<FileEntry> {
    entry_hashed(role, recorded, file, sha256_file(file)?)
}

fn entry_hashed(role: &str, recorded: String, file: &Path, sha256: String) -> Result<FileEntry> {
    let bytes = std::fs::metadata(file)
        .map_err(|source| Error::Io {
            path: file.to_path_buf(),
            source,
        })?
        .len();
    Ok(FileEntry {
        role: role.to_string(),
        path: recorded,
        bytes,
        sha256,
    })
}

impl Manifest {
    /// A manifest for this process's run with these parameters.
    pub fn new(parameters: serde_json::Value) -> Self {
        Manifest {
            manifest_version: MANIFEST_VERSION,
            tool: "clearsight".into(),
            version: env!("CARGO_PKG_VERSION").into(),
            command: command_line(),
            created: timestamp(),
            parameters,
            inputs: vec![],
            outputs: vec![],
        }
    }

    /// Records an input file.
    ///
    /// # Errors
    /// [`Error::Io`] when it cannot be read.
    pub fn add_input(&mut self, role: &str, path: &Path) -> Result<()> {
        let e = entry(role, path.display().to_string(), path)?;
        self.inputs.push(e);
        Ok(())
    }

    /// Records an input file whose SHA-256 was computed already (see
    /// [`crate::io::evidence::provenance::Prehash`]).
    ///
    /// # Errors
    /// [`Error::Io`] when its size cannot be read.
    pub fn add_input_hashed(&mut self, role: &str, path: &Path, sha256: String) -> Result<()> {
        let e = entry_hashed(role, path.display().to_string(), path, sha256)?;
        self.inputs.push(e);
        Ok(())
    }

    /// Records an output by the name it will have (relative to the manifest's folder),
    /// hashing `content`, where it is now (e.g. its temporary file).
    ///
    /// # Errors
    /// [`Error::Io`] when `content` cannot be read.
    pub fn add_output(&mut self, role: &str, name: &str, content: &Path) -> Result<()> {
        let e = entry(role, name.to_string(), content)?;
        self.outputs.push(e);
        Ok(())
    }

    /// The manifest as pretty JSON with a final newline.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default() + "\n"
    }

    /// Reads a manifest.
    ///
    /// # Errors
    /// [`Error::Manifest`] when the file is missing, not JSON or not a version-1 manifest.
    pub fn read(path: &Path) -> Result<Self> {
        let merr = |message: String| Error::Manifest {
            path: path.to_path_buf(),
            message,
        };
        let text = std::fs::read_to_string(path)
            .map_err(|e| merr(format!("cannot read the manifest: {e}")))?;
        let m: Manifest = serde_json::from_str(&text)
            .map_err(|e| merr(format!("not a clearsight manifest ({e})")))?;
        if m.manifest_version != MANIFEST_VERSION {
            return Err(merr(format!(
                "manifest version {} is not {MANIFEST_VERSION}; verify it with the clearsight version that wrote it ({})",
                m.manifest_version, m.version
            )));
        }
        Ok(m)
    }
}

/// What [`verify`] found for one file.
#[derive(Debug, Clone, PartialEq)]
pub enum Status {
    /// Same size and digest.
    Ok,
    /// The file is not there.
    Missing,
    /// Present with another digest.
    Differs {
        /// Size now.
        bytes: u64,
        /// Digest now.
        sha256: String,
    },
    /// Present but unreadable.
    Unreadable(String),
}

/// One file checked by [`verify`].
#[derive(Debug, Clone, PartialEq)]
pub struct Check {
    /// The manifest's entry.
    pub entry: FileEntry,
    /// Whether it is an input (else an output).
    pub input: bool,
    /// Where it was looked for.
    pub location: PathBuf,
    /// The outcome.
    pub status: Status,
}

/// The result of [`verify`].
#[derive(Debug, Clone)]
pub struct Verification {
    /// The manifest read.
    pub manifest: Manifest,
    /// Its path.
    pub path: PathBuf,
    /// One check per file, outputs first.
    pub checks: Vec<Check>,
    /// Files in the manifest's folder that it does not list (besides itself).
    pub unlisted: Vec<String>,
}

impl Verification {
    /// Whether every checked file matches.
    pub fn is_intact(&self) -> bool {
        self.checks.iter().all(|c| c.status == Status::Ok)
    }
}

fn check(entry: &FileEntry, location: PathBuf, input: bool) -> Check {
    let status = if !location.is_file() {
        Status::Missing
    } else {
        match (sha256_file(&location), std::fs::metadata(&location)) {
            (Ok(h), Ok(m)) if h == entry.sha256 && m.len() == entry.bytes => Status::Ok,
            (Ok(h), Ok(m)) => Status::Differs {
                bytes: m.len(),
                sha256: h,
            },
            (Err(e), _) => Status::Unreadable(e.to_string()),
            (_, Err(e)) => Status::Unreadable(e.to_string()),
        }
    };
    Check {
        entry: entry.clone(),
        input,
        location,
        status,
    }
}

/// Where a bundle's manifest is: `target` itself, or `target/manifest.json`, or in a
/// BagIt bag (`--bagit`) `target/data/manifest.json`.
pub fn manifest_path(target: &Path) -> PathBuf {
    if !target.is_dir() {
        return target.to_path_buf();
    }
    let direct = target.join("manifest.json");
    let bagged = target.join("data/manifest.json");
    if !direct.exists() && bagged.exists() && target.join("bagit.txt").exists() {
        bagged
    } else {
        direct
    }
}

/// Re-hashes the outputs a manifest lists (and its inputs, when `inputs` is true; their
/// paths are taken as given, relative to the current folder).
///
/// `target` is a manifest file or a folder holding `manifest.json`.
///
/// # Errors
/// As [`Manifest::read`].
pub fn verify(target: &Path, inputs: bool) -> Result<Verification> {
    verify_inputs_at(target, inputs.then_some(Path::new("")))
}

/// As [`verify`], the inputs (when `inputs_base` is given) looked for relative to
/// `inputs_base`: the folder the run that wrote the manifest worked in.
///
/// # Errors
/// As [`Manifest::read`].
pub fn verify_inputs_at(target: &Path, inputs_base: Option<&Path>) -> Result<Verification> {
    let path = manifest_path(target);
    let manifest = Manifest::read(&path)?;
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let mut checks: Vec<Check> = manifest
        .outputs
        .iter()
        .map(|e| check(e, dir.join(&e.path), false))
        .collect();
    if let Some(base) = inputs_base {
        checks.extend(
            manifest
                .inputs
                .iter()
                .map(|e| check(e, base.join(&e.path), true)),
        );
    }
    let own = path.file_name().map(|n| n.to_string_lossy().into_owned());
    let mut unlisted: Vec<String> = std::fs::read_dir(&dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter(|e| e.path().is_file())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| Some(n) != own.as_ref() && !manifest.outputs.iter().any(|o| &o.path == n))
        .filter(|n| !n.ends_with(".manifest.json") && !n.ends_with(".minisig"))
        .collect();
    unlisted.sort();
    Ok(Verification {
        manifest,
        path,
        checks,
        unlisted,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_tamper_detection() {
        let dir = tempfile::tempdir().unwrap();
        let a = dir.path().join("a.txt");
        std::fs::write(&a, "alpha").unwrap();
        let mut m = Manifest::new(serde_json::json!({"k": 1}));
        m.add_output("text", "a.txt", &a).unwrap();
        m.add_output("text", "b.txt", &a).unwrap();
        std::fs::write(dir.path().join("manifest.json"), m.to_json()).unwrap();
        std::fs::write(dir.path().join("b.txt"), "alpha").unwrap();
        let v = verify(dir.path(), false).unwrap();
        assert!(v.is_intact(), "{:?}", v.checks);
        assert_eq!(v.manifest, m);
        std::fs::write(dir.path().join("b.txt"), "alphA").unwrap();
        std::fs::remove_file(&a).unwrap();
        std::fs::write(dir.path().join("extra"), "").unwrap();
        let v = verify(&dir.path().join("manifest.json"), false).unwrap();
        assert_eq!(v.checks[0].status, Status::Missing);
        assert!(matches!(
            v.checks[1].status,
            Status::Differs { bytes: 5, .. }
        ));
        assert_eq!(v.unlisted, vec!["extra".to_string()]);
        std::fs::write(dir.path().join("manifest.json"), "{\"tool\": 1}").unwrap();
        assert!(verify(dir.path(), false).is_err());
    }
}
