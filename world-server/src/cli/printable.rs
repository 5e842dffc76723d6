//! Text from a file, made safe to print on a terminal: a scenario's `description` is the
//! author's, and raw escape sequences in it once set the terminal's title when `check`
//! printed it.

/// `text` with every control character (ESC, BEL, CR, ...) written as its escape (`\u{1b}`),
/// everything else as it is.
pub fn printable(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for ch in text.chars() {
        if ch.is_control() {
            out.extend(ch.escape_debug());
        } else {
            out.push(ch);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::printable;

    #[test]
    fn escapes_reach_the_terminal_as_text() {
        let s = printable("a\u{1b}]0;pwned\u{7}b\rc\u{9b}d é");
        assert_eq!(s, "a\\u{1b}]0;pwned\\u{7}b\\rc\\u{9b}d é");
        assert!(!s.chars().any(char::is_control));
    }
}
