//! Real QGIS for the styled-output and plugin tests: Debian's Python with its bindings,
//! and `qgis_process`, both run headless. `.ci/setup` installs them; a test that needs
//! them fails, with the fix, when they are missing.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// A Python that imports `qgis.core`: `$CLEARSIGHT_QGIS_PYTHON`, else Debian's
/// `/usr/bin/python3` (a pyenv or venv Python first on PATH lacks the bindings), else
/// `python3`.
pub fn python() -> PathBuf {
    let candidates = std::env::var_os("CLEARSIGHT_QGIS_PYTHON")
        .map(PathBuf::from)
        .into_iter()
        .chain([PathBuf::from("/usr/bin/python3"), PathBuf::from("python3")]);
    for c in candidates {
        let ok = Command::new(&c)
            .args(["-c", "import qgis.core"])
            .env("QT_QPA_PLATFORM", "offscreen")
            .output()
            .is_ok_and(|o| o.status.success());
        if ok {
            return c;
        }
    }
    panic!(
        "QGIS's Python bindings are needed for this test: run .ci/setup \
         (apt-get install qgis python3-qgis)"
    );
}

/// The `qgis_process` executable: Debian's `qgis_process.bin` when there is one (its
/// `qgis_process` wrapper passes the desktop's `--noversioncheck`, which QGIS 3.22's
/// `qgis_process` refuses), else `qgis_process`.
pub fn qgis_process() -> PathBuf {
    for c in ["/usr/bin/qgis_process.bin", "qgis_process"] {
        let ok = Command::new(c)
            .arg("--version")
            .env("QT_QPA_PLATFORM", "offscreen")
            .output()
            .is_ok_and(|o| o.status.success());
        if ok {
            return PathBuf::from(c);
        }
    }
    panic!(
        "qgis_process is needed for this test: run .ci/setup (apt-get install qgis python3-qgis)"
    );
}

/// Runs `qgis_process ARGS` headless with its own settings folder `config` and the
/// plugins in `plugins`, the clearsight binary under test first on PATH.
pub fn run_qgis_process(config: &Path, plugins: &Path, args: &[&str]) -> Output {
    let bin_dir = Path::new(env!("CARGO_BIN_EXE_clearsight"))
        .parent()
        .unwrap()
        .to_path_buf();
    let path = std::env::join_paths(std::iter::once(bin_dir).chain(std::env::split_paths(
        &std::env::var_os("PATH").unwrap_or_default(),
    )))
    .unwrap();
    Command::new(qgis_process())
        .args(args)
        .env("QT_QPA_PLATFORM", "offscreen")
        .env("QGIS_CUSTOM_CONFIG_PATH", config)
        .env("QGIS_PLUGINPATH", plugins)
        .env("PATH", path)
        .env_remove("CLEARSIGHT_BINARY")
        .output()
        .expect("run qgis_process")
}
