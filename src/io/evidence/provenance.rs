//! Provenance: SHA-256 of files, the command line, and the time (fixed by
//! `SOURCE_DATE_EPOCH` for reproducible builds of a report).

use std::io::Read;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use ring::digest::{digest, Context, SHA256};

use crate::error::{Error, Result};

/// SHA-256 of a file, as lowercase hex, read in 1 MiB blocks. (ring's SHA-256 is
/// assembly chosen for the CPU at run time: 1.5 times the `sha2` crate's speed here,
/// which matters for the gigabytes of a hectare's DSM.)
///
/// # Errors
/// [`Error::Io`].
pub fn sha256_file(path: &Path) -> Result<String> {
    sha256_file_unless(path, &AtomicBool::new(false))
}

/// [`sha256_file`], given up (with an [`Error::Io`] of kind `Interrupted`) between two
/// blocks once `stop` is set.
fn sha256_file_unless(path: &Path, stop: &AtomicBool) -> Result<String> {
    crate::timings::time(crate::timings::Stage::Hash, || sha256_file_now(path, stop))
}

fn sha256_file_now(path: &Path, stop: &AtomicBool) -> Result<String> {
    let io = |source| Error::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut f = std::fs::File::open(path).map_err(io)?;
    let mut h = Context::new(&SHA256);
    // 128 KiB reads: the kernel's copy then stays in the core's L2 cache for SHA-256
    // to read (with 1 MiB reads the hash of a 31 MB DSM took 0.048 s of its thread's
    // CPU, with 64–256 KiB 0.028–0.030). No bigger than the file: a manifest of many
    // small files would otherwise zero the buffer for each.
    let len = f.metadata().map_or(1 << 20, |m| m.len() + 1);
    let mut buf = vec![0u8; len.clamp(4096, 1 << 17) as usize];
    loop {
        if stop.load(Ordering::Relaxed) {
            return Err(io(std::io::ErrorKind::Interrupted.into()));
        }
        let n = f.read(&mut buf).map_err(io)?;
        if n == 0 {
            break;
        }
        h.update(&buf[..n]);
    }
    Ok(hex(h.finish().as_ref()))
}

/// SHA-256 of input files and of the files GDAL reads with them (a VRT's sources,
/// [`crate::io::raster::companions`]), computed on a thread of its own while the run reads and
/// computes (hashing a DSM of gigabytes takes many seconds on one core).
///
/// Dropping it stops the hashing and waits for the thread: a run that fails must not
/// return from `main` while the thread is inside GDAL, whose static destructors then
/// run under it and crash the process (it died of SIGSEGV instead of exiting with 1,
/// about one run in ten, on a refused DSM).
pub struct Prehash {
    thread: Option<std::thread::JoinHandle<Found>>,
    stop: Arc<AtomicBool>,
    done: Found,
}

/// A file and its SHA-256.
type Hashed = (PathBuf, Result<String>);

/// What the thread found: the hashes, and each started path's companion files.
type Found = (Vec<Hashed>, Vec<(PathBuf, Vec<PathBuf>)>);

impl Prehash {
    /// Starts hashing `paths` and their companion files.
    pub fn start(paths: Vec<PathBuf>) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let stopped = Arc::clone(&stop);
        let thread = std::thread::spawn(move || {
            let companions: Vec<(PathBuf, Vec<PathBuf>)> = paths
                .into_iter()
                .map(|p| {
                    let c = crate::io::raster::companions::companion_files(&p);
                    (p, c)
                })
                .collect();
            let hashed = companions
                .iter()
                .flat_map(|(p, c)| std::iter::once(p).chain(c))
                .map(|p| (p.clone(), sha256_file_unless(p, &stopped)))
                .collect();
            (hashed, companions)
        });
        Prehash {
            thread: Some(thread),
            stop,
            done: (vec![], vec![]),
        }
    }

    /// What the thread found, once it has ended.
    fn found(&mut self) -> &mut Found {
        if let Some(thread) = self.thread.take() {
            self.done = thread.join().unwrap_or_default();
        }
        &mut self.done
    }

    /// The SHA-256 of `path`: the one computed in the background when `path` was among
    /// those started (or their companions), else computed now.
    ///
    /// # Errors
    /// [`Error::Io`].
    pub fn sha256(&mut self, path: &Path) -> Result<String> {
        let hashed = &mut self.found().0;
        match hashed.iter().position(|(p, _)| p == path) {
            Some(i) => hashed.swap_remove(i).1,
            None => sha256_file(path),
        }
    }

    /// The files GDAL reads with `path` ([`crate::io::raster::companions::companion_files`]): the
    /// ones found in the background when `path` was among those started, else found now.
    pub fn companions(&mut self, path: &Path) -> Vec<PathBuf> {
        let found = &mut self.found().1;
        match found.iter().position(|(p, _)| p == path) {
            Some(i) => found.swap_remove(i).1,
            None => crate::io::raster::companions::companion_files(path),
        }
    }
}

impl Drop for Prehash {
    fn drop(&mut self) {
        if let Some(thread) = self.thread.take() {
            self.stop.store(true, Ordering::Relaxed);
            let _ = thread.join();
        }
    }
}

/// SHA-256 of bytes, as lowercase hex.
pub fn sha256_bytes(bytes: &[u8]) -> String {
    hex(digest(&SHA256, bytes).as_ref())
}

/// Bytes as lowercase hexadecimal digits, two per byte.
pub fn hex(bytes: &[u8]) -> String {
    const DIGITS: &[u8; 16] = b"0123456789abcdef";
    let mut out = Vec::with_capacity(2 * bytes.len());
    for &b in bytes {
        out.extend_from_slice(&[DIGITS[usize::from(b >> 4)], DIGITS[usize::from(b & 15)]]);
    }
    String::from_utf8(out).expect("hexadecimal digits are ASCII")
}

/// The time to record: `SOURCE_DATE_EPOCH` (seconds) when set, else now; RFC 3339, UTC.
pub fn timestamp() -> String {
    let t = std::env::var("SOURCE_DATE_EPOCH")
        .ok()
        .and_then(|s| s.trim().parse::<u64>().ok())
        .map(|s| UNIX_EPOCH + Duration::from_secs(s))
        .unwrap_or_else(SystemTime::now);
    humantime::format_rfc3339_seconds(t).to_string()
}

/// The command line as typed, arguments with spaces or quotes shell-quoted.
pub fn command_line() -> String {
    std::env::args()
        .map(|a| {
            if !a.is_empty()
                && a.chars()
                    .all(|c| c.is_ascii_alphanumeric() || "-_./=:,+@%".contains(c))
            {
                a
            } else {
                format!("'{}'", a.replace('\'', "'\\''"))
            }
        })
        .collect::<Vec<_>>()
        .join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_digest() {
        // SHA-256("abc") from FIPS 180-2.
        assert_eq!(
            sha256_bytes(b"abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a");
        std::fs::write(&p, b"abc").unwrap();
        assert_eq!(sha256_file(&p).unwrap(), sha256_bytes(b"abc"));
    }

    /// A dropped `Prehash` has joined its thread (which holds the other reference to
    /// the stop flag), here while it hashes a large file. (That the hashing stops at
    /// the flag is `a_stopped_hash_is_an_error`.)
    #[test]
    fn dropping_it_waits_for_its_thread() {
        let dir = tempfile::tempdir().unwrap();
        let big = dir.path().join("big");
        std::fs::File::create(&big)
            .unwrap()
            .set_len(256 << 20)
            .unwrap();
        let hashes = Prehash::start(vec![big.clone(), big]);
        let flag = Arc::clone(&hashes.stop);
        drop(hashes);
        assert_eq!(Arc::strong_count(&flag), 1, "the thread still runs");
    }

    /// A stopped hash is an error, not a digest of part of the file.
    #[test]
    fn a_stopped_hash_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a");
        std::fs::write(&p, b"abc").unwrap();
        let err = sha256_file_unless(&p, &AtomicBool::new(true)).unwrap_err();
        assert!(matches!(err, Error::Io { ref source, .. }
            if source.kind() == std::io::ErrorKind::Interrupted));
    }
}
