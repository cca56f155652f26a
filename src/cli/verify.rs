//! `clearsight verify`: re-hash an evidence bundle against its manifest.

use std::path::PathBuf;

use clearsight::io::evidence::manifest::{verify, Status};

use super::how::How;

/// Arguments of `clearsight verify`.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "verify writes nothing: --force, which lets the other commands replace their outputs, is refused here."
)]
pub struct Args {
    /// An output folder holding manifest.json, or a manifest file (e.g. det.tif.manifest.json).
    pub target: PathBuf,
    /// Also re-hash the inputs, at the paths the manifest gives (relative to the current folder).
    #[arg(help_heading = "Evidence", long)]
    pub inputs: bool,
    /// Also check manifest.json.minisig against this minisign public key (KEY.pub).
    #[arg(help_heading = "Evidence", long, value_name = "KEY.pub")]
    pub pubkey: Option<PathBuf>,
}

/// Runs `clearsight verify`: one line per file on stdout; fails when any differs.
///
/// # Errors
/// An unreadable manifest, or any file missing or changed.
pub fn run(a: Args, how: How) -> anyhow::Result<()> {
    let signed = match &a.pubkey {
        Some(pk) => {
            let manifest = clearsight::io::evidence::signing::manifest_path(&a.target);
            let s = clearsight::io::evidence::signing::verify_signature(&manifest, pk)?;
            outln!(
                "ok       signature of {} by key {} ({})",
                manifest.display(),
                s.key_id,
                s.trusted_comment
            );
            Some(s)
        }
        None => None,
    };
    let v = verify(&a.target, a.inputs)?;
    let mut bad = 0;
    for c in &v.checks {
        let kind = if c.input { "input" } else { "output" };
        let line = match &c.status {
            Status::Ok => format!("ok       {kind} {}", c.entry.path),
            Status::Missing => format!(
                "MISSING  {kind} {} (looked at {})",
                c.entry.path,
                c.location.display()
            ),
            Status::Differs { bytes, sha256 } => format!(
                "DIFFERS  {kind} {}: sha256 {sha256} ({bytes} bytes), manifest says {} ({} bytes)",
                c.entry.path, c.entry.sha256, c.entry.bytes
            ),
            Status::Unreadable(e) => format!("UNREADABLE {kind} {}: {e}", c.entry.path),
        };
        bad += usize::from(c.status != Status::Ok);
        outln!("{line}");
    }
    if !how.quiet {
        for n in &v.unlisted {
            eprintln!("note: {n} is in the folder but not in the manifest");
        }
    }
    if bad > 0 {
        anyhow::bail!(
            "{}: {bad} of {} files differ from the manifest or are missing",
            v.path.display(),
            v.checks.len()
        );
    }
    if !how.quiet {
        eprintln!(
            "{}: all {} files match (written by clearsight {} on {})",
            v.path.display(),
            v.checks.len(),
            v.manifest.version,
            v.manifest.created
        );
        if let Some(s) = &signed {
            eprintln!(
                "signature verified: key {}, {}",
                s.key_id, s.trusted_comment
            );
        }
    }
    Ok(())
}
