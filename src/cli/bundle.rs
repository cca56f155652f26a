//! The commands' bundle: [`clearsight::io::evidence::bundle::Bundle`], signed with the
//! `--sign KEY` flags ([`SignArgs`]).

use std::path::{Path, PathBuf};

use clearsight::io::atomic::PendingFile;
use clearsight::io::evidence::provenance::Prehash;

use super::sign::SignArgs;

/// Staged outputs and the manifest that will describe them (the library's bundle).
pub struct Bundle(clearsight::io::evidence::bundle::Bundle);

impl Bundle {
    /// A bundle whose manifest will be written at `manifest_path`.
    pub fn new(manifest_path: PathBuf, parameters: serde_json::Value) -> Self {
        Bundle(clearsight::io::evidence::bundle::Bundle::new(
            manifest_path,
            parameters,
        ))
    }

    /// Records an input and the files GDAL reads with it.
    ///
    /// # Errors
    /// When it cannot be read.
    pub fn input(&mut self, role: &str, path: &Path) -> anyhow::Result<()> {
        Ok(self.0.input(role, path)?)
    }

    /// Records an input, its SHA-256 taken from (or computed in) `hashes`.
    ///
    /// # Errors
    /// When the file cannot be read.
    pub fn input_from(
        &mut self,
        role: &str,
        path: &Path,
        hashes: &mut Prehash,
    ) -> anyhow::Result<()> {
        Ok(self.0.input_from(role, path, hashes)?)
    }

    /// Adds a staged output.
    ///
    /// # Errors
    /// When the staged file cannot be read.
    pub fn output(&mut self, role: &str, file: PendingFile) -> anyhow::Result<()> {
        Ok(self.0.output(role, file)?)
    }

    /// Stages the manifest and commits every file.
    ///
    /// # Errors
    /// When a file cannot be written or renamed.
    pub fn commit(self) -> anyhow::Result<()> {
        Ok(self.0.commit()?)
    }

    /// As [`Bundle::commit`], with the manifest signed when `sign` names a key.
    ///
    /// # Errors
    /// As [`Bundle::commit`]; a bad key.
    pub fn commit_signed(self, sign: Option<&SignArgs>) -> anyhow::Result<()> {
        let signing = sign.map(SignArgs::signing).transpose()?.flatten();
        Ok(self.0.commit_signed(signing.as_ref())?)
    }

    /// What a library call staged, recorded and committed in one step: the manifest at
    /// `manifest_path` with `parameters`, each of `inputs` hashed, each of `files` moved
    /// into place, signed when `sign` names a key.
    ///
    /// # Errors
    /// As [`Bundle::input`], [`Bundle::output`] and [`Bundle::commit_signed`].
    pub fn commit_staged(
        manifest_path: PathBuf,
        parameters: &impl serde::Serialize,
        inputs: &[(&str, PathBuf)],
        files: Vec<(&'static str, PendingFile)>,
        sign: &SignArgs,
    ) -> anyhow::Result<()> {
        let mut bundle = Bundle::new(manifest_path, serde_json::to_value(parameters)?);
        for (role, p) in inputs {
            bundle.input(role, p)?;
        }
        for (role, file) in files {
            bundle.output(role, file)?;
        }
        bundle.commit_signed(Some(sign))
    }
}
