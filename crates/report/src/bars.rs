//! Dependency-free grouped horizontal bar charts (one row per label, one bar per series), for
//! comparing variants side by side (`analyze nav-score`'s `nav_score_variants.svg`).

use crate::svg::{esc, nice_ticks, COLOURS};

/// `rows[i].1[k]` is series `k`'s value of row `i`; non-finite values draw no bar.
pub struct Bars<'a> {
    pub title: &'a str,
    pub series: &'a [&'a str],
    pub rows: &'a [(String, Vec<f64>)],
}

impl Bars<'_> {
    pub fn svg(&self) -> String {
        let k = self.series.len().max(1);
        // Labels such as "objpos+occlusion / rooms / lengths only (control)" fit in 360 px.
        let (label_w, m, bar, gap) = (360.0, 30.0, 7.0, 8.0);
        let w = 860.0;
        let row_h = bar * k as f64 + gap;
        let top = 70.0;
        let h = top + row_h * self.rows.len() as f64 + 50.0;
        let values = self.rows.iter().flat_map(|r| r.1.iter().copied());
        let (lo, hi) = values
            .filter(|v| v.is_finite())
            .fold((0.0f64, 0.0f64), |(a, b), v| (a.min(v), b.max(v)));
        let (ticks, d) = nice_ticks(lo, hi.max(lo + 1e-6), 6);
        let (x0, x1) = (ticks[0], ticks[ticks.len() - 1]);
        let plot = w - label_w - m;
        let sx = |x: f64| label_w + (x - x0) / (x1 - x0).max(1e-12) * plot;
        let mut s = format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" \
             font-family=\"sans-serif\" font-size=\"12\">\n\
             <rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n\
             <text x=\"{}\" y=\"24\" text-anchor=\"middle\" font-size=\"14\">{}</text>\n",
            w / 2.0,
            esc(self.title)
        );
        for (i, name) in self.series.iter().enumerate() {
            let x = label_w + 150.0 * i as f64;
            s += &format!(
                "<rect x=\"{x}\" y=\"38\" width=\"12\" height=\"12\" fill=\"{}\"/>\
                 <text x=\"{}\" y=\"48\">{}</text>\n",
                COLOURS[i % COLOURS.len()],
                x + 16.0,
                esc(name)
            );
        }
        let bottom = h - 40.0;
        for &t in &ticks {
            s += &format!(
                "<path d=\"M{0:.1} {top} V{bottom}\" stroke=\"#ddd\"/>\
                 <text x=\"{0:.1}\" y=\"{1}\" text-anchor=\"middle\">{t:.d$}</text>\n",
                sx(t),
                bottom + 16.0
            );
        }
        s += &format!(
            "<path d=\"M{0:.1} {top} V{bottom}\" stroke=\"black\"/>\n",
            sx(0.0)
        );
        for (i, (label, vals)) in self.rows.iter().enumerate() {
            let y = top + row_h * i as f64;
            s += &format!(
                "<text x=\"{}\" y=\"{:.1}\" text-anchor=\"end\">{}</text>\n",
                label_w - 8.0,
                y + row_h / 2.0,
                esc(label)
            );
            for (j, &v) in vals.iter().enumerate().filter(|(_, v)| v.is_finite()) {
                let (a, b) = (sx(0.0).min(sx(v)), sx(0.0).max(sx(v)));
                s += &format!(
                    "<rect x=\"{a:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"{bar}\" fill=\"{}\"/>\n",
                    y + bar * j as f64,
                    (b - a).max(0.5),
                    COLOURS[j % COLOURS.len()]
                );
            }
        }
        s + "</svg>\n"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_bar_per_finite_value_and_labels_escaped() {
        let rows = vec![
            ("a < b".to_string(), vec![0.5, -0.2]),
            ("c".to_string(), vec![f64::NAN, 0.1]),
        ];
        let svg = Bars {
            title: "t",
            series: &["x", "y"],
            rows: &rows,
        }
        .svg();
        assert!(svg.starts_with("<svg") && svg.ends_with("</svg>\n"));
        // Two legend swatches and three bars.
        assert_eq!(svg.matches("<rect").count(), 1 + 2 + 3);
        assert!(svg.contains("a &lt; b"));
    }
}
