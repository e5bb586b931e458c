//! Small pieces every SVG drawing needs.

/// Series colours, in order (matplotlib's ten).
pub const COLOURS: [&str; 10] = [
    "#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#d62728", "#8c564b", "#e377c2", "#7f7f7f",
    "#bcbd22", "#17becf",
];

/// `s` escaped for SVG text content and attribute values.
pub fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Average glyph width of the sans-serif font, as a fraction of the font size; used to fit text
/// to a width without a font engine (slightly generous, so text stays inside).
const GLYPH_WIDTH: f64 = 0.56;

/// How many characters of `font_size` fit in `width` pixels.
pub fn chars_in(width: f64, font_size: f64) -> usize {
    ((width / (font_size * GLYPH_WIDTH)).floor() as usize).max(1)
}

/// `text` broken into lines of at most `max_chars` characters, at spaces where it can be and
/// inside a word only when the word alone is longer than a line.
pub fn wrap(text: &str, max_chars: usize) -> Vec<String> {
    let max = max_chars.max(1);
    let mut lines = Vec::new();
    let mut line = String::new();
    for word in text.split_whitespace() {
        let mut word: Vec<char> = word.chars().collect();
        while word.len() > max {
            if !line.is_empty() {
                lines.push(std::mem::take(&mut line));
            }
            lines.push(word.drain(..max).collect());
        }
        let word: String = word.into_iter().collect();
        let need = line.chars().count() + usize::from(!line.is_empty()) + word.chars().count();
        if need > max && !line.is_empty() {
            lines.push(std::mem::take(&mut line));
        }
        if !line.is_empty() {
            line.push(' ');
        }
        line += &word;
    }
    if !line.is_empty() {
        lines.push(line);
    }
    lines
}

/// One `<text>` element of `lines` starting at baseline `(x, y)`, a line every `step` pixels;
/// `attrs` go on the element (font size, anchor, colour).
pub fn text_block(x: f64, y: f64, step: f64, lines: &[String], attrs: &str) -> String {
    let mut s = format!("<text x=\"{x}\" y=\"{y}\" {attrs}>");
    for (i, l) in lines.iter().enumerate() {
        let dy = if i == 0 { 0.0 } else { step };
        s += &format!("<tspan x=\"{x}\" dy=\"{dy}\">{}</tspan>", esc(l));
    }
    s + "</text>\n"
}

/// Axis ticks at round values (1, 2 or 5 times a power of ten) covering `[lo, hi]` with about
/// `target` intervals. Returns the ticks, first <= lo and last >= hi, and the number of decimals
/// that prints them exactly.
pub fn nice_ticks(lo: f64, hi: f64, target: usize) -> (Vec<f64>, usize) {
    let (lo, hi) = if lo.is_finite() && hi.is_finite() {
        (lo.min(hi), lo.max(hi))
    } else {
        (0.0, 1.0)
    };
    let span = if hi - lo > 1e-12 {
        hi - lo
    } else {
        lo.abs().max(1.0)
    };
    let raw = span / target.max(1) as f64;
    let pow = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * pow)
        .find(|s| *s >= raw * (1.0 - 1e-9))
        .unwrap_or(10.0 * pow);
    let first = (lo / step + 1e-9).floor();
    let last = (hi / step - 1e-9).ceil().max(first + 1.0);
    let ticks = (first as i64..=last as i64)
        .map(|k| k as f64 * step)
        .collect();
    let decimals = (-step.log10().floor()).max(0.0) as usize;
    (ticks, decimals)
}

/// The opening of a white `w` x `h` chart with its title lines centred at the top (14 px,
/// 18 px apart); the caller adds the rest and `</svg>`.
pub fn chart_start(w: f64, h: f64, title: &[String]) -> String {
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" \
         font-family=\"sans-serif\" font-size=\"12\">\n\
         <rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n"
    );
    s += &text_block(
        w / 2.0,
        24.0,
        18.0,
        title,
        "text-anchor=\"middle\" font-size=\"14\"",
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_and_cover_the_range() {
        let (t, d) = nice_ticks(150.8, 603.2, 5);
        assert_eq!(t, vec![100.0, 200.0, 300.0, 400.0, 500.0, 600.0, 700.0]);
        assert_eq!(d, 0);
        let (t, d) = nice_ticks(0.013, 0.088, 5);
        assert_eq!(d, 2);
        assert!((t[0] - 0.0).abs() < 1e-12 && (t[t.len() - 1] - 0.1).abs() < 1e-12);
        assert_eq!(t.len(), 6);
        let (t, _) = nice_ticks(-1.0, 1.0, 4);
        assert_eq!(t, vec![-1.0, -0.5, 0.0, 0.5, 1.0]);
        // A flat series still gets two ticks around it.
        let (t, _) = nice_ticks(3.0, 3.0, 5);
        assert!(t.len() >= 2 && t[0] <= 3.0 && *t.last().unwrap() >= 3.0);
    }

    #[test]
    fn wrap_breaks_at_spaces_and_splits_only_long_words() {
        assert_eq!(
            wrap("walk past the sofa and stop", 10),
            ["walk past", "the sofa", "and stop"]
        );
        assert_eq!(wrap("abcdefghijkl x", 5), ["abcde", "fghij", "kl x"]);
        assert!(wrap("", 5).is_empty());
        for l in wrap(&"word ".repeat(100), 37) {
            assert!(l.chars().count() <= 37);
        }
    }

    #[test]
    fn text_block_escapes_and_stacks_lines() {
        let s = text_block(
            4.0,
            20.0,
            16.0,
            &["a<b".into(), "c".into()],
            "font-size=\"12\"",
        );
        assert_eq!(s.matches("<tspan").count(), 2);
        assert!(s.contains("a&lt;b") && s.contains("dy=\"16\""));
    }
}
