//! Lines for the terminal. A closed standard output (`cargo xtask run |
//! head`) is not an error of the command: the lines are dropped and the
//! command finishes its work (its files are still written), where
//! `println!` would panic.

use std::io::{ErrorKind, Write};

/// Writes `args` and a newline to standard output.
///
/// # Errors
/// Any I/O error but a broken pipe.
pub(crate) fn line(args: std::fmt::Arguments<'_>) -> std::io::Result<()> {
    let mut out = std::io::stdout().lock();
    match out.write_fmt(args).and_then(|()| out.write_all(b"\n")) {
        Err(e) if e.kind() == ErrorKind::BrokenPipe => Ok(()),
        other => other,
    }
}

/// `println!` for the command's output, through [`line`]: evaluates to an
/// `io::Result<()>`.
macro_rules! say {
    ($($arg:tt)*) => {
        $crate::console::line(format_args!($($arg)*))
    };
}
pub(crate) use say;
