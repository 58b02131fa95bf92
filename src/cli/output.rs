//! What a command returns, and how it is printed and turned into an exit code.

use std::io::Write;
use std::process::ExitCode;

use serde_json::Value;

/// A command's result: the JSON object for `--json` and the text for people.
#[derive(Debug)]
pub struct Outcome {
    /// Printed on stdout with `--json`.
    pub json: Value,
    /// Printed on stdout without `--json`.
    pub text: String,
    /// Exit with 1 although the command ran (e.g. `validate` found problems).
    pub user_failure: bool,
    /// Exit with [`EXIT_BELOW_FLOOR`]: `bench` ran, but a rate fell below its
    /// `--fail-under` floor.
    pub below_floor: bool,
}

/// The exit status of a `bench` whose rates fell below a `--fail-under` floor (the run and
/// its files are complete).
pub const EXIT_BELOW_FLOOR: u8 = 3;

impl Outcome {
    /// A successful outcome.
    pub fn ok(json: Value, text: String) -> Self {
        Self {
            json,
            text,
            user_failure: false,
            below_floor: false,
        }
    }
}

/// A failure: `User` (bad file, bad flag: exit 1) or `Internal` (exit 2).
#[derive(Debug)]
pub enum CliError {
    /// The user's input was wrong; the message says how.
    User(anyhow::Error),
    /// handme itself failed.
    Internal(anyhow::Error),
}

impl CliError {
    /// Wraps a user error.
    pub fn user(e: impl Into<anyhow::Error>) -> Self {
        Self::User(e.into())
    }
    /// Wraps an internal error.
    pub fn internal(e: impl Into<anyhow::Error>) -> Self {
        Self::Internal(e.into())
    }
}

/// Prints the outcome or the error and returns the exit code.
pub fn finish(result: Result<Outcome, CliError>, json: bool) -> ExitCode {
    match result {
        Ok(out) => {
            // Write errors (a closed pipe, as in `handme objects | head`) are not worth a panic.
            let mut stdout = std::io::stdout().lock();
            if json {
                let _ = writeln!(stdout, "{}", out.json);
            } else if !out.text.is_empty() {
                let _ = write!(stdout, "{}", out.text);
                if !out.text.ends_with('\n') {
                    let _ = writeln!(stdout);
                }
            }
            ExitCode::from(if out.below_floor {
                EXIT_BELOW_FLOOR
            } else if out.user_failure {
                1
            } else {
                0
            })
        }
        Err(e) => {
            let (code, kind, err) = match e {
                CliError::User(err) => (1u8, "user", err),
                CliError::Internal(err) => (2u8, "internal", err),
            };
            let message = error_message(&err);
            eprintln!("error: {message}");
            if json {
                let _ = writeln!(
                    std::io::stdout().lock(),
                    "{}",
                    serde_json::json!({ "error": message, "kind": kind })
                );
            }
            ExitCode::from(code)
        }
    }
}

/// The error and its causes joined by ": ", leaving out a cause whose text the message
/// already holds (library errors put their source into their own message, so `{:#}` would
/// print it twice).
fn error_message(err: &anyhow::Error) -> String {
    let mut message = err.to_string();
    for cause in err.chain().skip(1) {
        let text = cause.to_string();
        if !message.contains(&text) {
            message.push_str(": ");
            message.push_str(&text);
        }
    }
    message
}

#[cfg(test)]
mod tests {
    use super::error_message;

    #[derive(Debug, thiserror::Error)]
    #[error("outer: {source}")]
    struct Quoting {
        source: std::io::Error,
    }

    #[test]
    fn a_cause_already_in_the_message_is_printed_once() {
        let io = std::io::Error::other("disk on fire");
        let err = anyhow::Error::new(Quoting { source: io });
        assert_eq!(error_message(&err), "outer: disk on fire");
    }

    #[test]
    fn a_context_keeps_its_cause() {
        let err = anyhow::anyhow!("inner").context("outer");
        assert_eq!(error_message(&err), "outer: inner");
    }
}
