//! Untrusted text in log lines: a string from the network (a model id, a frame
//! id, an error that quotes one) is escaped before it is logged, so that a
//! newline or a terminal escape in it cannot forge a log line, and cut to a
//! length that keeps one line readable.

use std::borrow::Cow;

/// Most characters of an untrusted string a log line shows.
pub const MAX_LOGGED_CHARS: usize = 200;

/// `text` with every control character (newline, carriage return, escape, …)
/// and backslash written as a Rust escape (`\n`, `\u{1b}`, `\\`), cut to
/// [`MAX_LOGGED_CHARS`] characters (then `…(N chars)` is appended). Borrowed
/// when nothing had to change.
pub fn escape(text: &str) -> Cow<'_, str> {
    let clean = text.chars().all(|c| !c.is_control() && c != '\\');
    let count = text.chars().count();
    if clean && count <= MAX_LOGGED_CHARS {
        return Cow::Borrowed(text);
    }
    let mut out = String::with_capacity(text.len().min(4 * MAX_LOGGED_CHARS) + 16);
    for c in text.chars().take(MAX_LOGGED_CHARS) {
        if c.is_control() || c == '\\' {
            out.extend(c.escape_default());
        } else {
            out.push(c);
        }
    }
    if count > MAX_LOGGED_CHARS {
        out.push_str(&format!("…({count} chars)"));
    }
    Cow::Owned(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn control_characters_cannot_forge_a_line() {
        let forged = "op\n2026-12-14T00:00:00Z  INFO remote_node: model in use\r\x1b[2K";
        let e = escape(forged);
        assert!(!e.contains('\n') && !e.contains('\r') && !e.contains('\x1b'));
        assert!(e.starts_with("op\\n2026"), "{e}");
        assert!(e.contains("\\u{1b}"), "{e}");
        assert_eq!(escape("a\\nb"), "a\\\\nb");
        assert!(matches!(escape("plain-id_42 ünïcode"), Cow::Borrowed(_)));
    }

    #[test]
    fn long_strings_are_cut() {
        let long = "x".repeat(10_000);
        let e = escape(&long);
        assert!(e.chars().count() < MAX_LOGGED_CHARS + 20);
        assert!(e.ends_with("…(10000 chars)"), "{e}");
    }
}
