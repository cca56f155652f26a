//! Signed evidence: an Ed25519 signature of a bundle's `manifest.json` in minisign's
//! format (`manifest.json.minisig`), so that the standard `minisign -Vm manifest.json -p
//! KEY.pub` verifies it, as `clearsight verify --pubkey` does. The manifest holds every
//! output's SHA-256, so the signature covers every file: anyone can edit a figure and
//! re-hash, but not re-sign without the team's secret key.
//!
//! The signer's name and the signing time go in the signed ("trusted") comment.
//! Keys are minisign keys without a password (the secret key file is written readable
//! by its owner only): a signing key that must be typed in cannot sign in a batch.

use std::io::Cursor;
use std::path::{Path, PathBuf};

use minisign::{KeyPair, PublicKey, PublicKeyBox, SecretKey, SecretKeyBox, SignatureBox};

use crate::error::{Error, Result};
use crate::io::atomic::{stage, PendingFile};

/// The signature's file name beside the manifest.
pub const SIGNATURE_NAME: &str = "manifest.json.minisig";

fn kerr(path: &Path, message: impl std::fmt::Display) -> Error {
    Error::Signature {
        path: path.to_path_buf(),
        message: message.to_string(),
    }
}

/// Where a bundle's manifest is: `target` itself, or `target/manifest.json`, or in a
/// BagIt bag `target/data/manifest.json`.
pub fn manifest_path(target: &Path) -> PathBuf {
    crate::io::evidence::manifest::manifest_path(target)
}

/// The signature file of a manifest.
pub fn signature_path(manifest: &Path) -> PathBuf {
    PathBuf::from(format!("{}.minisig", manifest.display()))
}

/// A new key pair, staged at `key` (secret) and `key.pub` (public).
///
/// # Errors
/// [`Error::Write`].
pub fn stage_keypair(key: &Path) -> Result<(PendingFile, PendingFile, String)> {
    let kp = KeyPair::generate_unencrypted_keypair().map_err(|e| kerr(key, e))?;
    let sk = kp
        .sk
        .to_box(Some("clearsight signing key"))
        .map_err(|e| kerr(key, e))?
        .into_string();
    let pk = kp.pk.to_box().map_err(|e| kerr(key, e))?.into_string();
    let id = key_id(&kp.pk);
    let secret = stage_private(key, sk.as_bytes())?;
    let public = stage(
        &PathBuf::from(format!("{}.pub", key.display())),
        pk.as_bytes(),
    )?;
    Ok((secret, public, id))
}

/// Stages `bytes` for `target` in a file readable by its owner only from the moment it
/// exists (mode 600 on Unix), for a secret key.
fn stage_private(target: &Path, bytes: &[u8]) -> Result<PendingFile> {
    use std::io::Write;
    let pending = PendingFile::new(target)?;
    let mut opts = std::fs::OpenOptions::new();
    opts.write(true).create_new(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        opts.mode(0o600);
    }
    let write = || -> std::io::Result<()> {
        let mut f = opts.open(pending.path())?;
        f.write_all(bytes)?;
        f.sync_all()
    };
    write().map_err(|e| Error::Write {
        path: target.to_path_buf(),
        message: e.to_string(),
    })?;
    Ok(pending)
}

/// A public key's id, as minisign prints it.
pub fn key_id(pk: &PublicKey) -> String {
    let b = pk.keynum();
    let mut v = [0u8; 8];
    v.copy_from_slice(&b[..8]);
    format!("{:016X}", u64::from_le_bytes(v))
}

fn read_text(path: &Path, what: &str) -> Result<String> {
    if !path.exists() {
        return Err(Error::Missing {
            path: path.to_path_buf(),
        });
    }
    std::fs::read_to_string(path).map_err(|e| kerr(path, format!("cannot read {what}: {e}")))
}

fn read_secret(key: &Path) -> Result<SecretKey> {
    let text = read_text(key, "the secret key")?;
    let sk_box = SecretKeyBox::from_string(&text).map_err(|e| {
        kerr(
            key,
            format!("not a minisign secret key ({e}); make one with `clearsight keygen -o KEY`"),
        )
    })?;
    sk_box.into_unencrypted_secret_key().map_err(|e| {
        kerr(key, format!("cannot use this secret key ({e}); a password-protected minisign key cannot sign unattended: make one with `clearsight keygen -o KEY`"))
    })
}

/// Checks that `key` is a usable secret key (before any work that would end in signing).
///
/// # Errors
/// A missing file, a public key given for the secret one, or a password-protected key.
pub fn check_secret(key: &Path) -> Result<()> {
    let text = read_text(key, "the secret key")?;
    if PublicKeyBox::from_string(&text)
        .and_then(PublicKeyBox::into_public_key)
        .is_ok()
    {
        return Err(kerr(
            key,
            "is a public key; sign with the secret key (the file without .pub)",
        ));
    }
    read_secret(key).map(|_| ())
}

/// Reads a public key file (`KEY.pub`, as `minisign -G` or `clearsight keygen` write).
///
/// # Errors
/// A missing or malformed file.
pub fn read_public(path: &Path) -> Result<PublicKey> {
    let text = read_text(path, "the public key")?;
    PublicKeyBox::from_string(&text)
        .and_then(PublicKeyBox::into_public_key)
        .map_err(|e| kerr(path, format!("not a minisign public key ({e}); give the KEY.pub written with the signing key")))
}

/// The one-line signed comment: who signed, when, with what.
pub fn trusted_comment(signer: &str, time: &str) -> String {
    let clean: String = signer.chars().filter(|c| !c.is_control()).collect();
    format!(
        "signer: {clean}; signed: {time}; clearsight {}",
        env!("CARGO_PKG_VERSION")
    )
}

/// Signs the manifest's current bytes (`manifest` must be final) and stages the
/// signature beside its final path `target_manifest`.
///
/// # Errors
/// A bad key; [`Error::Write`].
pub fn stage_signature(
    manifest_bytes: &[u8],
    target_manifest: &Path,
    key: &Path,
    signer: &str,
    time: &str,
) -> Result<PendingFile> {
    let sk = read_secret(key)?;
    let pk = PublicKey::from_secret_key(&sk).map_err(|e| kerr(key, e))?;
    let comment = trusted_comment(signer, time);
    let sig = minisign::sign(
        Some(&pk),
        &sk,
        Cursor::new(manifest_bytes),
        Some(&comment),
        Some(&format!("signature from clearsight key {}", key_id(&pk))),
    )
    .map_err(|e| kerr(key, e))?;
    stage(
        &signature_path(target_manifest),
        sig.into_string().as_bytes(),
    )
}

/// A signature that verified.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Signed {
    /// The signed comment (signer, time, tool).
    pub trusted_comment: String,
    /// The key's id.
    pub key_id: String,
}

/// Verifies `manifest`'s signature file against a public key.
///
/// # Errors
/// A missing or malformed signature, another key, or a manifest changed since it was
/// signed: each said plainly.
pub fn verify_signature(manifest: &Path, pubkey: &Path) -> Result<Signed> {
    let pk = read_public(pubkey)?;
    let sig_path = signature_path(manifest);
    let text = read_text(&sig_path, "the signature")?;
    let sig = SignatureBox::from_string(&text)
        .map_err(|e| kerr(&sig_path, format!("not a minisign signature: {e}")))?;
    let data = std::fs::read(manifest).map_err(|e| kerr(manifest, e))?;
    minisign::verify(&pk, &sig, Cursor::new(data), true, false, false).map_err(|e| {
        kerr(
            manifest,
            format!("the signature does not verify with {} (key {}): {e}; the manifest was changed after signing, or signed with another key", pubkey.display(), key_id(&pk)),
        )
    })?;
    Ok(Signed {
        trusted_comment: sig.trusted_comment().unwrap_or_default(),
        key_id: key_id(&pk),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sign_then_verify_and_a_changed_byte_fails() {
        let dir = tempfile::tempdir().unwrap();
        let key = dir.path().join("team.key");
        let (s, p, id) = stage_keypair(&key).unwrap();
        s.commit().unwrap();
        p.commit().unwrap();
        let manifest = dir.path().join("manifest.json");
        let body = b"{\"outputs\": []}\n".to_vec();
        std::fs::write(&manifest, &body).unwrap();
        stage_signature(&body, &manifest, &key, "QA lead", "2026-12-16T10:00:00Z")
            .unwrap()
            .commit()
            .unwrap();
        let pubkey = dir.path().join("team.key.pub");
        let ok = verify_signature(&manifest, &pubkey).unwrap();
        assert_eq!(ok.key_id, id);
        assert!(ok.trusted_comment.contains("signer: QA lead"));
        std::fs::write(&manifest, b"{\"outputs\": [1]}\n").unwrap();
        let e = verify_signature(&manifest, &pubkey)
            .unwrap_err()
            .to_string();
        assert!(e.contains("does not verify"), "{e}");
        // Another key.
        let other = dir.path().join("other.key");
        let (s, p, _) = stage_keypair(&other).unwrap();
        s.commit().unwrap();
        p.commit().unwrap();
        std::fs::write(&manifest, &body).unwrap();
        let e = verify_signature(&manifest, &dir.path().join("other.key.pub"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("another key") || e.contains("different"), "{e}");
        assert!(trusted_comment("a\nb", "t").starts_with("signer: ab;"));
    }
}
