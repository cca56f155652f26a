//! Text from input files shown to people: in the HTML report, the map and messages on the
//! terminal. Control characters (which can rewrite a terminal line or hide text) and
//! bidirectional overrides (which can make `gnp.exe` read as `exe.png`) are shown as
//! U+FFFD; right-to-left letters themselves are kept. Data files (GeoJSON, JSON) keep
//! the text as given, escaped by their own rules.

/// Whether `c` is a control or bidirectional-formatting character that should not reach
/// a reader's screen as is (newline and tab excepted).
pub fn is_hidden(c: char) -> bool {
    (c.is_control() && c != '\n' && c != '\t')
        || ('\u{202A}'..='\u{202E}').contains(&c)
        || ('\u{2066}'..='\u{2069}').contains(&c)
}

/// `s` with every [`is_hidden`] character replaced by U+FFFD.
pub fn visible(s: &str) -> String {
    s.chars()
        .map(|c| if is_hidden(c) { '\u{FFFD}' } else { c })
        .collect()
}

/// [`visible`], cut to `max` characters with an ellipsis: for names inside messages.
pub fn short(s: &str, max: usize) -> String {
    let mut t = visible(&s.chars().take(max).collect::<String>());
    if s.chars().nth(max).is_some() {
        t.push('…');
    }
    t
}

/// `v` with at most `max_decimals` decimals and no trailing zeros (`2.50` → `2.5`,
/// `3.000` → `3`): a figure in a label or a sentence.
pub fn number(v: f64, max_decimals: usize) -> String {
    let s = format!("{v:.max_decimals$}");
    match s.contains('.') {
        true => s.trim_end_matches('0').trim_end_matches('.').to_string(),
        false => s,
    }
}

/// A count and its noun, singular for one: `count(1, "site")` is "1 site",
/// `count(3, "site")` "3 sites" (nouns that take an s).
pub fn count(n: usize, noun: &str) -> String {
    match n {
        1 => format!("1 {noun}"),
        _ => format!("{n} {noun}s"),
    }
}

/// The first `k` of `items` joined by `sep`, then how many more there are
/// ("a, b, c, and 4 more"): a warning names a few and counts the rest.
pub fn some_of(items: &[String], k: usize, sep: &str) -> String {
    let shown = items[..items.len().min(k)].join(sep);
    match items.len().saturating_sub(k) {
        0 => shown,
        more => format!("{shown}{sep}and {more} more"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_agree_with_their_noun() {
        assert_eq!(count(1, "site"), "1 site");
        assert_eq!(count(0, "zone"), "0 zones");
        assert_eq!(count(12, "detection"), "12 detections");
    }

    #[test]
    fn numbers_drop_trailing_zeros_only_after_the_point() {
        assert_eq!(number(2.5, 2), "2.5");
        assert_eq!(number(3.0, 3), "3");
        assert_eq!(number(10.0, 0), "10");
        assert_eq!(number(0.0125 * 100.0, 2), "1.25");
    }

    #[test]
    fn controls_and_overrides_are_shown_not_obeyed() {
        assert_eq!(
            visible("a\u{1b}[31mb\u{202E}c\n\td"),
            "a\u{FFFD}[31mb\u{FFFD}c\n\td"
        );
        assert_eq!(visible("אב عربي"), "אב عربي");
        assert_eq!(short("abcdef", 3), "abc…");
        assert_eq!(short("abc", 3), "abc");
    }
}
