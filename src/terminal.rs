//! What the binary says on the terminal: standard output that a closed reader does not turn
//! into a panic, and errors with each cause said once.

/// Writes `text` to standard output and flushes it, returning the error `print!` would panic on.
pub fn emit(text: std::fmt::Arguments) -> std::io::Result<()> {
    use std::io::Write;
    let mut stdout = std::io::stdout().lock();
    stdout.write_fmt(text).and_then(|_| stdout.flush())
}

/// Whether `e` is standard output's reader having gone away.
pub fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

/// The error and its causes, each said once: a library error's message often already holds its
/// source's (`scene X: {source}`), and `{:#}` would print that source again after it.
pub fn said_once(e: &anyhow::Error) -> String {
    let mut text = e.to_string();
    for cause in e.chain().skip(1) {
        let c = cause.to_string();
        if !text.contains(&c) {
            text += ": ";
            text += &c;
        }
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cause_already_in_the_message_is_not_said_again() {
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "gone (os error 2)");
        let e = anyhow::Error::new(io).context("cannot read gt.json: gone (os error 2)");
        assert_eq!(said_once(&e), "cannot read gt.json: gone (os error 2)");
        let e = anyhow::anyhow!("gone").context("cannot read gt.json");
        assert_eq!(said_once(&e), "cannot read gt.json: gone");
    }
}
