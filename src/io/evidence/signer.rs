//! Who signs a bundle, with which key: the key checked before any work starts, a team's
//! new key pair, and the signature of a bundle that verifies (the work of `keygen`,
//! `sign` and `--sign KEY`; the minisign format itself is [`super::signing`]'s).

use std::path::{Path, PathBuf};

use crate::io::atomic::{commit_all, NewFolders, PendingFile};
use crate::io::evidence::manifest::{verify, Status};
use crate::io::evidence::provenance::timestamp;
use crate::io::evidence::signing::{
    check_secret, manifest_path, signature_path, stage_keypair, stage_signature,
};
use crate::io::targets::check_targets;
use crate::{Error, Result};

/// A secret key that was checked, and the name it signs with.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Signing {
    /// The minisign secret key.
    pub key: PathBuf,
    /// The signer's name in the signed comment.
    pub signer: String,
}

impl Signing {
    /// Signing with `key` (given as `--sign`) as `signer` (else the login name), after
    /// checking that the key can sign.
    ///
    /// # Errors
    /// A missing key file, a public key, a password-protected key.
    pub fn new(key: &Path, signer: Option<String>) -> Result<Self> {
        if !key.is_file() {
            return Err(Error::Refused(format!(
                "--sign {}: no such key file; make a key pair with `clearsight keygen -o {}`",
                key.display(),
                key.display()
            )));
        }
        check_secret(key)?;
        Ok(Signing {
            key: key.to_path_buf(),
            signer: signer_name(signer),
        })
    }

    /// Stages the signature of manifest bytes about to be committed at `manifest`.
    ///
    /// # Errors
    /// A bad key; the signature cannot be staged.
    pub fn stage(&self, manifest: &Path, bytes: &[u8]) -> Result<PendingFile> {
        stage_signature(bytes, manifest, &self.key, &self.signer, &timestamp())
    }
}

/// The signer's name: `given`, else the login name (`$USER`, `$LOGNAME`), else
/// "unnamed signer".
pub fn signer_name(given: Option<String>) -> String {
    given
        .or_else(|| std::env::var("USER").ok())
        .or_else(|| std::env::var("LOGNAME").ok())
        .filter(|s| !s.trim().is_empty())
        .unwrap_or_else(|| "unnamed signer".into())
}

/// A key pair written by [`keygen`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct KeyPair {
    /// The secret key.
    pub secret: PathBuf,
    /// The public key (`KEY.pub`).
    pub public: PathBuf,
    /// The key's id.
    pub id: String,
}

/// Writes a new Ed25519 key pair at `key` and `key.pub`, making the folder they go in
/// (and its parents) when missing; existing files are replaced only with `force`. A
/// failure leaves no key and no folder it made.
///
/// # Errors
/// Existing files (without `force`), I/O failures.
pub fn keygen(key: &Path, force: bool) -> Result<KeyPair> {
    let public = PathBuf::from(format!("{}.pub", key.display()));
    check_targets(&[], &[key, public.as_path()], force)?;
    let folders = match key.parent().filter(|p| !p.as_os_str().is_empty()) {
        Some(dir) => Some(NewFolders::create(dir)?),
        None => None,
    };
    let (s, p, id) = stage_keypair(key)?;
    commit_all(vec![s, p])?;
    if let Some(f) = folders {
        f.keep();
    }
    Ok(KeyPair {
        secret: key.to_path_buf(),
        public,
        id,
    })
}

/// Signs the manifest of the bundle at `target` (a folder holding manifest.json, or a
/// manifest file) once its files are checked against it (a signature must not vouch for
/// files that already differ); returns the signature's path.
///
/// # Errors
/// A BagIt bag, a bundle that does not verify, an existing signature (without
/// `force`), a bad key, I/O failures.
pub fn sign_bundle(target: &Path, key: &Path, signer: &str, force: bool) -> Result<PathBuf> {
    let manifest = manifest_path(target);
    if target.join("bagit.txt").is_file() {
        return Err(Error::Refused(format!(
            "{}: a BagIt bag, whose tag manifests would no longer cover a signature added now; sign when the bag is made (`report --bagit --sign KEY`)",
            target.display()
        )));
    }
    let v = verify(&manifest, false)?;
    let bad: Vec<&str> = v
        .checks
        .iter()
        .filter(|c| c.status != Status::Ok)
        .map(|c| c.entry.path.as_str())
        .collect();
    if !bad.is_empty() {
        return Err(Error::Refused(format!(
            "{}: {} files differ from the manifest or are missing ({}); run `clearsight verify {}` and sign only a bundle that verifies",
            manifest.display(),
            bad.len(),
            bad.join(", "),
            target.display()
        )));
    }
    let sig_path = signature_path(&manifest);
    check_targets(&[], &[sig_path.as_path()], force)?;
    let bytes = std::fs::read(&manifest).map_err(|source| Error::Io {
        path: manifest.clone(),
        source,
    })?;
    stage_signature(&bytes, &manifest, key, signer, &timestamp())?.commit()?;
    Ok(sig_path)
}
