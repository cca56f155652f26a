//! Small helpers for hand-built SVG: escaping and number formatting.

/// Escapes text for XML/HTML content and attribute values.
pub fn esc(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c if crate::text::is_hidden(c) => out.push('\u{FFFD}'),
            c => out.push(c),
        }
    }
    out
}

/// A relative file path as a URL path: every byte but the unreserved ones and `/`
/// percent-encoded, so that a folder named `s#1?x` or `50%` links to itself.
pub fn url_path(path: &str) -> String {
    let mut out = String::with_capacity(path.len());
    for b in path.bytes() {
        if b.is_ascii_alphanumeric() || b"-._~/".contains(&b) {
            out.push(b as char);
        } else {
            out.push_str(&format!("%{b:02X}"));
        }
    }
    out
}

/// A coordinate with two decimals (enough at screen scale, and stable across runs).
pub fn n2(v: f64) -> String {
    format!("{v:.2}")
}

/// The opening and closing tags around a drawn thing of class `class` (a zone, a site):
/// a link to `#anchor` that a tap follows, or without an anchor a plain group (nothing,
/// when there is no class either).
pub fn link(anchor: &str, class: &str) -> (String, &'static str) {
    let class = if class.is_empty() {
        String::new()
    } else {
        format!(r#" class="{class}""#)
    };
    match (anchor.is_empty(), class.is_empty()) {
        (false, _) => (format!(r##"<a{class} href="#{}">"##, esc(anchor)), "</a>"),
        (true, false) => (format!("<g{class}>"), "</g>"),
        (true, true) => (String::new(), ""),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escapes_markup_and_controls() {
        assert_eq!(
            esc("<script>alert(1)</script>"),
            "&lt;script&gt;alert(1)&lt;/script&gt;"
        );
        assert_eq!(esc("a\"b'c&d"), "a&quot;b&#39;c&amp;d");
        assert_eq!(esc("x\u{0}y"), "x\u{FFFD}y");
    }

    #[test]
    fn url_paths_keep_slashes_and_encode_the_rest() {
        assert_eq!(
            url_path("../a b/s#1?x/50%/é"),
            "../a%20b/s%231%3Fx/50%25/%C3%A9"
        );
    }
}
