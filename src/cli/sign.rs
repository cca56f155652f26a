//! `clearsight keygen` and `clearsight sign`: a team's Ed25519 key pair and the
//! minisign signature of a bundle's manifest (see [`clearsight::io::evidence::signing`]); report
//! commands sign their own bundle with `--sign KEY` ([`SignArgs`]).

use std::path::{Path, PathBuf};

use anyhow::Context;
use clearsight::io::atomic::commit_all;
use clearsight::io::evidence::provenance::timestamp;
use clearsight::io::evidence::signing::{manifest_path, stage_keypair, stage_signature};
use clearsight::io::targets::check_targets;

use super::how::How;

/// Signing options of the commands that write a bundle.
#[derive(Debug, Clone, clap::Args)]
pub struct SignArgs {
    /// Sign the bundle's manifest with this minisign secret key (`clearsight keygen`):
    /// writes manifest.json.minisig beside it.
    #[arg(long, value_name = "KEY")]
    pub sign: Option<PathBuf>,
    /// The signer's name in the signed comment (default: $USER).
    #[arg(long, requires = "sign")]
    pub signer: Option<String>,
}

impl SignArgs {
    /// The signer's name: `--signer`, else the login name.
    pub fn signer(&self) -> String {
        self.signer
            .clone()
            .or_else(|| std::env::var("USER").ok())
            .or_else(|| std::env::var("LOGNAME").ok())
            .filter(|s| !s.trim().is_empty())
            .unwrap_or_else(|| "unnamed signer".into())
    }

    /// The key, after checking it can be read (before any work starts).
    ///
    /// # Errors
    /// A missing key file.
    pub fn key(&self) -> anyhow::Result<Option<&Path>> {
        match &self.sign {
            Some(k) if !k.is_file() => anyhow::bail!(
                "--sign {}: no such key file; make a key pair with `clearsight keygen -o {}`",
                k.display(),
                k.display()
            ),
            Some(k) => {
                clearsight::io::evidence::signing::check_secret(k)?;
                Ok(Some(k.as_path()))
            }
            None => Ok(None),
        }
    }
}

/// Arguments of `clearsight keygen`.
#[derive(Debug, clap::Args)]
pub struct KeygenArgs {
    /// The secret key to write; the public key goes to KEY.pub.
    #[arg(short, long, value_name = "KEY")]
    pub output: PathBuf,
}

/// Runs `clearsight keygen`.
///
/// # Errors
/// Existing files (without --force), I/O failures.
pub fn keygen(a: KeygenArgs, how: How) -> anyhow::Result<()> {
    let public = PathBuf::from(format!("{}.pub", a.output.display()));
    check_targets(&[], &[a.output.as_path(), public.as_path()], how.force)?;
    let (s, p, id) = stage_keypair(&a.output)?;
    commit_all(vec![s, p])?;
    if !how.quiet {
        eprintln!(
            "wrote {} (secret: keep it, readable by you only) and {} (public: give it to whoever checks the evidence); key id {id}",
            a.output.display(),
            public.display()
        );
    }
    Ok(())
}

/// Arguments of `clearsight sign`.
#[derive(Debug, clap::Args)]
pub struct SignCmdArgs {
    /// An output folder holding manifest.json, or a manifest file.
    pub target: PathBuf,
    /// The minisign secret key.
    #[arg(long, value_name = "KEY")]
    pub key: PathBuf,
    /// The signer's name in the signed comment (default: $USER).
    #[arg(long)]
    pub signer: Option<String>,
}

/// Runs `clearsight sign`: checks the bundle's files against its manifest first (a
/// signature must not vouch for files that already differ), then signs the manifest.
///
/// # Errors
/// A bundle that does not verify, a bad key, I/O failures.
pub fn sign(a: SignCmdArgs, how: How) -> anyhow::Result<()> {
    let manifest = manifest_path(&a.target);
    if a.target.join("bagit.txt").is_file() {
        anyhow::bail!(
            "{}: a BagIt bag, whose tag manifests would no longer cover a signature added now; sign when the bag is made (`report --bagit --sign KEY`)",
            a.target.display()
        );
    }
    let v = clearsight::io::evidence::manifest::verify(&manifest, false)?;
    let bad: Vec<&str> = v
        .checks
        .iter()
        .filter(|c| c.status != clearsight::io::evidence::manifest::Status::Ok)
        .map(|c| c.entry.path.as_str())
        .collect();
    if !bad.is_empty() {
        anyhow::bail!(
            "{}: {} files differ from the manifest or are missing ({}); run `clearsight verify {}` and sign only a bundle that verifies",
            manifest.display(),
            bad.len(),
            bad.join(", "),
            a.target.display()
        );
    }
    let sig_path = clearsight::io::evidence::signing::signature_path(&manifest);
    check_targets(&[], &[sig_path.as_path()], how.force)?;
    let bytes =
        std::fs::read(&manifest).with_context(|| format!("reading {}", manifest.display()))?;
    let signer = SignArgs {
        sign: None,
        signer: a.signer,
    }
    .signer();
    stage_signature(&bytes, &manifest, &a.key, &signer, &timestamp())?.commit()?;
    if !how.quiet {
        eprintln!("wrote {} (signed by {signer})", sig_path.display());
    }
    Ok(())
}

/// Stages the signature of manifest bytes about to be committed at `manifest`.
///
/// # Errors
/// A bad key.
pub fn stage_bundle_signature(
    args: &SignArgs,
    manifest: &Path,
    bytes: &[u8],
) -> anyhow::Result<Option<clearsight::io::atomic::PendingFile>> {
    match args.key()? {
        Some(k) => Ok(Some(stage_signature(
            bytes,
            manifest,
            k,
            &args.signer(),
            &timestamp(),
        )?)),
        None => Ok(None),
    }
}
