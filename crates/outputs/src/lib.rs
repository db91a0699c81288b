//! What rlscape writes of a run, for the command line and the Python package alike: a
//! landscape's files and figures ([`landscape`], [`write_landscape`]), the views' file and
//! figures ([`views::views`]), the training figures ([`plots`]). Reads runs through `run`,
//! computes through `landscape`, draws through `figures`; the trainer is never asked.

pub mod plots;
pub mod report;
pub mod sweep;
pub mod views;
pub mod vtk;

use std::path::Path;

/// Errors say what to change in one line. `Input` is the caller's to fix (a directory that
/// holds no run, an option out of range): the command line exits 2 on it, Python raises
/// `ValueError`. `Output` is a file that could not be written.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("{0}")]
    Input(String),
    #[error("{0}")]
    Output(String),
}

impl Error {
    pub(crate) fn input(e: impl std::fmt::Display) -> Self {
        Error::Input(e.to_string())
    }
    pub(crate) fn output(e: impl std::fmt::Display) -> Self {
        Error::Output(e.to_string())
    }
}

pub type Result<T> = std::result::Result<T, Error>;

/// A run file that cannot be read is the input's fault.
impl From<run::RunError> for Error {
    fn from(e: run::RunError) -> Self {
        Error::input(e)
    }
}

impl From<figures::FigureError> for Error {
    fn from(e: figures::FigureError) -> Self {
        Error::output(e)
    }
}

impl From<std::io::Error> for Error {
    fn from(e: std::io::Error) -> Self {
        Error::output(e)
    }
}

/// Open the run in `run_dir` and build the loss landscape of its `net` (critic or actor)
/// as its analysis section defines it. Nothing is written. `tick` is called once per grid point.
pub fn landscape(
    run_dir: &Path,
    opts: &landscape::Options,
    net: run::NetKind,
    tick: &(dyn Fn() + Sync),
) -> Result<landscape::Landscape> {
    // no landscape reads a target network's snapshots
    let run = run::Run::open_with(run_dir, |r| {
        !matches!(
            r,
            run::Role::CriticTarget | run::Role::Critic2Target | run::Role::ActorTarget
        )
    })
    .map_err(Error::input)?;
    match net {
        run::NetKind::Actor => landscape::actor_landscape(&run, opts, tick),
        run::NetKind::Critic => landscape::critic_landscape(&run, opts, tick),
    }
    .map_err(Error::input)
}

/// Write `landscape.json`, `landscape.safetensors` and the 3-D surface and 2-D contour
/// figures into `out`.
pub fn write_landscape(l: &landscape::Landscape, out: &Path) -> Result<()> {
    l.write(out).map_err(Error::output)?;
    plots::landscape(l, out)
}
