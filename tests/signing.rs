//! Signed evidence: `keygen`, `report --sign`, `sign`, and `verify --pubkey`, with the
//! standard `minisign` tool (Debian's package, an independent implementation) verifying
//! what clearsight signed; an edited-and-rehashed manifest, another key and an edited
//! file are each caught and named.

mod common;

use std::path::Path;
use std::process::Command;

use common::*;

fn minisign_verify(dir: &Path, pubkey: &Path) -> (bool, String) {
    let out = Command::new("minisign")
        .args(["-V", "-m"])
        .arg(dir.join("manifest.json"))
        .arg("-p")
        .arg(pubkey)
        .output()
        .expect("minisign (Debian package minisign; .ci/setup installs it)");
    let text =
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    (out.status.success(), text)
}

#[test]
fn minisign_verifies_what_clearsight_signs_and_tampering_is_caught() {
    let tmp = tempfile::tempdir().unwrap();
    let key = tmp.path().join("team.key");
    let pubkey = tmp.path().join("team.key.pub");
    ok(&["keygen", "-o", key.to_str().unwrap(), "-q"]);
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let mode = std::fs::metadata(&key).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o600, "the secret key is readable by its owner only");
    }
    let site = small_site(tmp.path(), 4, 10, "0.02");
    let out = tmp.path().join("rep");
    let k = key.to_str().unwrap();
    report_site(&site, &out, &["--sign", k, "--signer", "QA lead Amina"]);
    assert!(out.join("manifest.json.minisig").is_file());
    let (good, text) = minisign_verify(&out, &pubkey);
    assert!(good, "{text}");
    assert!(
        text.contains("QA lead Amina"),
        "the signer is in the signed comment: {text}"
    );
    let v = ok(&[
        "verify",
        out.to_str().unwrap(),
        "--pubkey",
        pubkey.to_str().unwrap(),
    ]);
    assert!(String::from_utf8_lossy(&v.stdout).contains("ok       signature"));

    // Another team's key: both verifiers refuse.
    let other = tmp.path().join("other.key");
    ok(&["keygen", "-o", other.to_str().unwrap(), "-q"]);
    let other_pub = tmp.path().join("other.key.pub");
    assert!(!minisign_verify(&out, &other_pub).0);
    let e = fails(&[
        "verify",
        out.to_str().unwrap(),
        "--pubkey",
        other_pub.to_str().unwrap(),
    ]);
    assert!(e.contains("does not verify"), "{e}");

    // A figure edited and re-hashed into the manifest: the hashes agree, the signature
    // does not.
    let summary = out.join("summary.json");
    let text = std::fs::read_to_string(&summary).unwrap();
    let edited = text.replacen("\"n_found\": ", "\"n_found\": 1", 1);
    assert_ne!(edited, text);
    std::fs::write(&summary, &edited).unwrap();
    let digest = {
        use sha2::Digest;
        format!("{:x}", sha2::Sha256::digest(edited.as_bytes()))
    };
    let mpath = out.join("manifest.json");
    let mut m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&mpath).unwrap()).unwrap();
    for o in m["outputs"].as_array_mut().unwrap() {
        if o["path"] == "summary.json" {
            o["sha256"] = serde_json::json!(digest);
            o["bytes"] = serde_json::json!(edited.len());
        }
    }
    std::fs::write(&mpath, serde_json::to_string_pretty(&m).unwrap()).unwrap();
    ok(&["verify", out.to_str().unwrap()]); // the hashes alone are fooled
    assert!(!minisign_verify(&out, &pubkey).0);
    let e = fails(&[
        "verify",
        out.to_str().unwrap(),
        "--pubkey",
        pubkey.to_str().unwrap(),
    ]);
    assert!(
        e.contains("manifest.json") && e.contains("changed after signing"),
        "{e}"
    );
}

#[test]
fn sign_refuses_a_bundle_that_does_not_verify_and_a_missing_key() {
    let tmp = tempfile::tempdir().unwrap();
    let key = tmp.path().join("k");
    ok(&["keygen", "-o", key.to_str().unwrap(), "-q"]);
    let site = small_site(tmp.path(), 2, 6, "0.02");
    // A simulate bundle verifies: sign it, minisign agrees.
    ok(&[
        "sign",
        site.to_str().unwrap(),
        "--key",
        key.to_str().unwrap(),
        "--signer",
        "field team",
        "-q",
    ]);
    let (good, text) = minisign_verify(&site, &tmp.path().join("k.pub"));
    assert!(good && text.contains("field team"), "{text}");
    // An edited file: sign refuses, naming it; no signature is written over the old one.
    std::fs::write(site.join("zones.geojson"), "{}").unwrap();
    let before = std::fs::read(site.join("manifest.json.minisig")).unwrap();
    let e = fails(&[
        "sign",
        site.to_str().unwrap(),
        "--key",
        key.to_str().unwrap(),
        "--force",
    ]);
    assert!(e.contains("zones.geojson"), "{e}");
    assert_eq!(
        std::fs::read(site.join("manifest.json.minisig")).unwrap(),
        before
    );
    // A missing key is named before any work.
    let e = fails(&[
        "report",
        "--detections",
        site.join("detections.geojson").to_str().unwrap(),
        "--dsm",
        site.join("dsm.tif").to_str().unwrap(),
        "--sign",
        "/nonexistent/key",
        "-o",
        tmp.path().join("r").to_str().unwrap(),
    ]);
    assert!(e.contains("keygen"), "{e}");
    assert!(!tmp.path().join("r").exists());
    // A public key given to --sign is named before any work.
    let e = fails(&[
        "report",
        "--detections",
        site.join("detections.geojson").to_str().unwrap(),
        "--dsm",
        site.join("dsm.tif").to_str().unwrap(),
        "--sign",
        tmp.path().join("k.pub").to_str().unwrap(),
        "-o",
        tmp.path().join("r2").to_str().unwrap(),
    ]);
    assert!(e.contains("public key"), "{e}");
    assert!(!tmp.path().join("r2").exists());
    // keygen does not overwrite a key.
    let e = fails(&["keygen", "-o", key.to_str().unwrap()]);
    assert!(e.contains("exists") || e.contains("--force"), "{e}");
}
