//! `rlscape._rlscape`, the extension module of the `rlscape` Python package (python/). Every
//! computation is the Rust crates': runs are read and written by `run`, landscapes and views
//! built and drawn by `landscape` and `outputs`. This module only converts: numpy arrays in and
//! out, JSON for manifests, headers and results, and errors into Python exceptions — input the
//! caller must fix raises `ValueError`, a file that cannot be read or written `OSError`. No Rust
//! panic is meant to reach Python: every input is checked before it is used.

mod analyses;
mod engine;
mod policies;
mod read;
mod writer;

use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use run::RunError;

pub(crate) fn run_err(e: RunError) -> PyErr {
    match e {
        RunError::File { .. } => PyValueError::new_err(e.to_string()),
        RunError::Io { .. } => PyOSError::new_err(e.to_string()),
    }
}

pub(crate) fn out_err(e: outputs::Error) -> PyErr {
    match e {
        outputs::Error::Input(m) => PyValueError::new_err(m),
        outputs::Error::Output(m) => PyOSError::new_err(m),
    }
}

/// `cli(argv)`: the `rlscape` command line run in this process on `argv` (the program's name
/// first), returning its exit code, as the binary would exit. The package's `rlscape` console
/// script (python/rlscape/cli.py) calls it, so a wheel carries the whole command line. The GIL
/// is released while it runs; it prints to the process's stdout and stderr, and is meant to be
/// called once per process (Ctrl-C handlers, the `--threads` pool).
#[pyfunction]
fn cli(py: Python<'_>, argv: Vec<std::ffi::OsString>) -> i32 {
    // the command line owns the signals, as the binary does: Ctrl-C marks a run interrupted
    sweep::train::HOST_SIGNALS.store(false, std::sync::atomic::Ordering::Relaxed);
    i32::from(py.detach(|| rlscape_cli::main_with(argv)))
}

#[pymodule]
fn _rlscape(m: &Bound<'_, PyModule>) -> PyResult<()> {
    // the products' kernels are chosen once per process: a bad RLSCAPE_GEMM fails the import
    nn::gemm_packed_from_env().map_err(PyValueError::new_err)?;
    // Ctrl-C stays Python's KeyboardInterrupt: the engine's work watches for it (engine.rs)
    sweep::train::HOST_SIGNALS.store(true, std::sync::atomic::Ordering::Relaxed);
    m.add_function(wrap_pyfunction!(read::load_run, m)?)?;
    m.add_function(wrap_pyfunction!(analyses::build_landscape, m)?)?;
    m.add_function(wrap_pyfunction!(analyses::views, m)?)?;
    m.add_function(wrap_pyfunction!(analyses::hessian, m)?)?;
    m.add_function(wrap_pyfunction!(analyses::geometry, m)?)?;
    m.add_function(wrap_pyfunction!(analyses::stability, m)?)?;
    m.add_function(wrap_pyfunction!(analyses::robustness, m)?)?;
    m.add_function(wrap_pyfunction!(engine::plant_surface, m)?)?;
    m.add_function(wrap_pyfunction!(engine::plant_scan, m)?)?;
    m.add_function(wrap_pyfunction!(engine::report, m)?)?;
    m.add_function(wrap_pyfunction!(engine::run_sweep, m)?)?;
    m.add_class::<writer::Writer>()?;
    m.add_function(wrap_pyfunction!(policies::actor_plane, m)?)?;
    m.add_class::<policies::Policies>()?;
    m.add_function(wrap_pyfunction!(policies::write_gym_surface, m)?)?;
    m.add_function(wrap_pyfunction!(policies::scan_points, m)?)?;
    m.add_function(wrap_pyfunction!(policies::gym_scan, m)?)?;
    m.add_function(wrap_pyfunction!(cli, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("FORMAT", run::FORMAT)?;
    Ok(())
}
