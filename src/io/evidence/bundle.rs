//! A run's outputs, staged at temporary paths, recorded in a manifest and committed
//! together (all or none), signed and laid out as a BagIt bag when asked.

use std::path::{Path, PathBuf};

use crate::io::atomic::{commit_all, stage, PendingFile};
use crate::io::evidence::manifest::Manifest;
use crate::io::evidence::signer::Signing;
use crate::io::raster::companions::companion_files;
use crate::{Error, Result};

/// Staged outputs and the manifest that will describe them.
pub struct Bundle {
    manifest: Manifest,
    path: PathBuf,
    files: Vec<PendingFile>,
    bag: Option<(PathBuf, crate::io::evidence::bagit::BagInfo)>,
    /// Every input recorded, canonical, so that a companion file is recorded once.
    recorded: Vec<PathBuf>,
    /// Files GDAL reads with an input (a VRT's sources), recorded at commit unless they
    /// were recorded as inputs of their own: role, path and SHA-256 when known.
    companions: Vec<(String, PathBuf, Option<String>)>,
}

impl Bundle {
    /// A bundle whose manifest will be written at `manifest_path`.
    pub fn new(manifest_path: PathBuf, parameters: serde_json::Value) -> Self {
        Bundle {
            manifest: Manifest::new(parameters),
            path: manifest_path,
            files: vec![],
            bag: None,
            recorded: vec![],
            companions: vec![],
        }
    }

    /// Makes the bundle a BagIt bag rooted at `root` (its files under `root/data/`): the
    /// tag files are staged and committed with the outputs.
    pub fn as_bag(&mut self, root: PathBuf, info: crate::io::evidence::bagit::BagInfo) {
        self.bag = Some((root, info));
    }

    /// Records an input; the files GDAL reads with it (a VRT's sources) are recorded
    /// as companions (`ROLE data file`) at commit, those not recorded as inputs of their own.
    ///
    /// # Errors
    /// When it cannot be read.
    pub fn input(&mut self, role: &str, path: &Path) -> Result<()> {
        let sha = crate::io::evidence::provenance::sha256_file(path)?;
        self.input_hashed(role, path, sha)
    }

    /// As [`Bundle::input`], for an input whose SHA-256 the caller computed already.
    ///
    /// # Errors
    /// When its size cannot be read.
    pub fn input_hashed(&mut self, role: &str, path: &Path, sha256: String) -> Result<()> {
        self.manifest.add_input_hashed(role, path, sha256)?;
        self.recorded.extend(path.canonicalize().ok());
        for file in companion_files(path) {
            self.companions.push((companion_role(role), file, None));
        }
        Ok(())
    }

    /// Adds an input file, its SHA-256 taken from (or computed in) `hashes`, and the
    /// files GDAL reads with it as [`Bundle::input`] does.
    ///
    /// # Errors
    /// When the file cannot be read.
    pub fn input_from(
        &mut self,
        role: &str,
        path: &Path,
        hashes: &mut crate::io::evidence::provenance::Prehash,
    ) -> Result<()> {
        let sha = hashes.sha256(path)?;
        self.manifest.add_input_hashed(role, path, sha)?;
        self.recorded.extend(path.canonicalize().ok());
        for file in hashes.companions(path) {
            let sha = hashes.sha256(&file)?;
            self.companions
                .push((companion_role(role), file, Some(sha)));
        }
        Ok(())
    }

    /// Adds a staged output, named relative to the manifest's folder when it is inside
    /// it, else by its absolute path.
    ///
    /// # Errors
    /// When the staged file cannot be read.
    pub fn output(&mut self, role: &str, file: PendingFile) -> Result<()> {
        let name = relative_name(&self.path, file.target());
        self.manifest.add_output(role, &name, file.path())?;
        self.files.push(file);
        Ok(())
    }

    /// Stages the manifest and commits every file.
    ///
    /// # Errors
    /// When a file cannot be written or renamed; then no output has changed, except in
    /// the unlikely case of a rename failing midway.
    pub fn commit(self) -> Result<()> {
        self.commit_signed(None)
    }

    /// As [`Bundle::commit`], with the manifest signed (`--sign KEY`): the signature is
    /// staged with the other files and committed with them.
    ///
    /// # Errors
    /// As [`Bundle::commit`]; a bad key.
    pub fn commit_signed(mut self, sign: Option<&Signing>) -> Result<()> {
        for (role, file, sha) in std::mem::take(&mut self.companions) {
            let Ok(canonical) = file.canonicalize() else {
                continue;
            };
            if self.recorded.contains(&canonical) {
                continue;
            }
            self.recorded.push(canonical);
            match sha {
                Some(sha) => self.manifest.add_input_hashed(&role, &file, sha)?,
                None => self.manifest.add_input(&role, &file)?,
            }
        }
        let json = self.manifest.to_json();
        let mut signed = false;
        if let Some(s) = sign {
            self.files.push(s.stage(&self.path, json.as_bytes())?);
            signed = true;
        }
        let m = stage(&self.path, json.as_bytes())?;
        self.files.push(m);
        if let Some((root, info)) = &self.bag {
            let data = root.join("data");
            let payload: Vec<(String, PathBuf)> = self
                .files
                .iter()
                .map(|f| (relative_to(&data, f.target()), f.path().to_path_buf()))
                .collect();
            let tags = crate::io::evidence::bagit::stage_bag_tags(root, &payload, info)?;
            self.files.extend(tags);
        }
        commit_all(self.files)?;
        if !signed {
            remove_old_signature(&self.path)?;
        }
        Ok(())
    }
}

/// Removes the signature an earlier run left beside `manifest`: it signs the manifest
/// this run has just replaced, so `verify --pubkey` would report the new one as
/// tampered with.
fn remove_old_signature(manifest: &Path) -> Result<()> {
    let mut name = manifest.as_os_str().to_owned();
    name.push(".minisig");
    let sig = PathBuf::from(name);
    match std::fs::remove_file(&sig) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(Error::Refused(format!(
            "{}: cannot remove the earlier run's signature of the manifest this run replaced ({e}); remove it, or `verify --pubkey` reports the new manifest as tampered with",
            sig.display()
        ))),
        _ => Ok(()),
    }
}

/// `target` named relative to the manifest's folder (see [`relative_to`]).
fn relative_name(manifest: &Path, target: &Path) -> String {
    relative_to(manifest.parent().unwrap_or(Path::new("")), target)
}

/// `target` relative to `dir` when it lies in it or below, else its absolute path.
fn relative_to(dir: &Path, target: &Path) -> String {
    let tdir = target.parent().unwrap_or(Path::new(""));
    let name = target.file_name().map(|n| n.to_string_lossy().into_owned());
    let canon = |p: &Path| p.canonicalize().ok();
    // A file inside the manifest's folder (or a sub-folder of it) is named relative to it.
    if let (Some(n), Some(d), Some(t)) = (&name, canon(dir), canon(tdir)) {
        if let Ok(sub) = t.strip_prefix(&d) {
            let rel = sub.join(n);
            return rel.to_string_lossy().replace('\\', "/");
        }
    }
    match name {
        Some(n) if tdir == dir => n,
        _ => std::path::absolute(target)
            .unwrap_or_else(|_| target.to_path_buf())
            .display()
            .to_string(),
    }
}

/// The role of a file GDAL reads with an input of `role` (a VRT's source tile).
fn companion_role(role: &str) -> String {
    format!("{role} data file")
}
