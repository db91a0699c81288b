//! What a failure is to the binary: bad input (exit 2) or a stop (exit 130).

/// Bad input: one line, exit 2.
#[derive(Debug)]
pub struct UsageError(pub String);
impl std::fmt::Display for UsageError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}
impl std::error::Error for UsageError {}

/// Stopped by Ctrl-C or SIGTERM before the work was done: exit 130, with what resumes it.
#[derive(Debug)]
pub struct Interrupted(pub String);
impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "interrupted; {}", self.0)
    }
}
impl std::error::Error for Interrupted {}

pub fn usage(msg: impl Into<String>) -> anyhow::Error {
    UsageError(msg.into()).into()
}

/// Bad input (exit 2) for an error of the outputs crate: its input errors, and a path that
/// cannot be written, which is the caller's to change as well.
pub fn outputs_error(e: outputs::Error) -> anyhow::Error {
    match e {
        outputs::Error::Input(m) | outputs::Error::Output(m) => usage(m),
    }
}
