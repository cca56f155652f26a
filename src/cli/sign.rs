//! `clearsight keygen` and `clearsight sign`: a team's Ed25519 key pair and the
//! minisign signature of a bundle's manifest (the work is
//! [`clearsight::io::evidence::signer`]'s); report commands sign their own bundle with
//! `--sign KEY` ([`SignArgs`]).

use std::path::{Path, PathBuf};

use clearsight::io::evidence::signer::{keygen as make_keys, sign_bundle, signer_name, Signing};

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
    /// The key, after checking it can be read (before any work starts).
    ///
    /// # Errors
    /// A missing key file.
    pub fn key(&self) -> anyhow::Result<Option<&Path>> {
        self.signing()?;
        Ok(self.sign.as_deref())
    }

    /// The signing these flags ask for, its key checked.
    ///
    /// # Errors
    /// A missing or unusable key file.
    pub fn signing(&self) -> anyhow::Result<Option<Signing>> {
        match &self.sign {
            Some(k) => Ok(Some(Signing::new(k, self.signer.clone())?)),
            None => Ok(None),
        }
    }
}

/// Arguments of `clearsight keygen`.
#[derive(Debug, clap::Args)]
pub struct KeygenArgs {
    /// The secret key to write; the public key goes to KEY.pub (missing folders are made).
    #[arg(help_heading = "Outputs", short, long, value_name = "KEY")]
    pub output: PathBuf,
}

/// Runs `clearsight keygen`.
///
/// # Errors
/// Existing files (without --force), I/O failures.
pub fn keygen(a: KeygenArgs, how: How) -> anyhow::Result<()> {
    let keys = make_keys(&a.output, how.force)?;
    if !how.quiet {
        eprintln!(
            "wrote {} (secret: keep it, readable by you only) and {} (public: give it to whoever checks the evidence); key id {}",
            keys.secret.display(),
            keys.public.display(),
            keys.id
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

/// Runs `clearsight sign`: checks the bundle's files against its manifest first, then
/// signs the manifest.
///
/// # Errors
/// A bundle that does not verify, a bad key, I/O failures.
pub fn sign(a: SignCmdArgs, how: How) -> anyhow::Result<()> {
    let signer = signer_name(a.signer);
    let sig_path = sign_bundle(&a.target, &a.key, &signer, how.force)?;
    if !how.quiet {
        eprintln!("wrote {} (signed by {signer})", sig_path.display());
    }
    Ok(())
}
