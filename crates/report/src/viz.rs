//! Top-down drawing of one episode's topological map, like the paper's Fig. 9: the scan's
//! graph in grey, observed nodes hollow, visited nodes filled, the trajectory, the local goals
//! chosen by exploitation with their scores (S_nav for `spectral`) and the ground-truth path.

use crate::record::{EpisodeRecord, Mode};
use crate::svg::{chars_in, text_block, wrap};
use me_env::NavGraph;
use std::collections::HashMap;

/// The SVG of `record` on graph `g`; `trajectory` and `gt_path` are viewpoint ids.
pub fn episode_svg(
    g: &NavGraph,
    record: &EpisodeRecord,
    trajectory: &[String],
    gt_path: &[String],
    title: &str,
) -> String {
    let (w, m) = (720.0, 40.0);
    // The instruction can be long: the title wraps to the canvas and the map moves down.
    let title = wrap(title, chars_in(w - 2.0 * m, 14.0));
    let top = 18.0 * title.len().saturating_sub(1) as f64;
    let h = 720.0 + top;
    let pos: Vec<[f64; 3]> = (0..g.len()).map(|n| g.position(n)).collect();
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for p in &pos {
        x0 = x0.min(p[0]);
        x1 = x1.max(p[0]);
        y0 = y0.min(p[1]);
        y1 = y1.max(p[1]);
    }
    let span = (x1 - x0).max(y1 - y0).max(1e-6);
    let sx = |x: f64| m + (x - x0) / span * (w - 2.0 * m);
    let sy = |y: f64| h - m - (y - y0) / span * (h - top - 2.0 * m);
    let at = |id: &str| g.node(id).map(|n| (sx(pos[n][0]), sy(pos[n][1])));
    let exploits = record
        .steps
        .iter()
        .filter(|x| x.mode == Mode::Exploit)
        .count();
    let legend = wrap(
        &format!(
            "green: ground truth; dashed blue: trajectory; filled: visited; hollow: observed; \
             red rings: local goals with their score ({exploits} exploitations)"
        ),
        chars_in(w - 2.0 * m, 11.0),
    );
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{}\" \
         font-family=\"sans-serif\" font-size=\"11\">\n\
         <rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n",
        h + 14.0 * legend.len() as f64 + 16.0,
    );
    s += &text_block(m, 24.0, 18.0, &title, "font-size=\"14\"");
    s += "<g stroke=\"#ddd\" stroke-width=\"1\">\n";
    for a in 0..g.len() {
        for b in g.neighbors(a).filter(|&b| b > a) {
            s += &format!(
                "<line x1=\"{:.1}\" y1=\"{:.1}\" x2=\"{:.1}\" y2=\"{:.1}\"/>\n",
                sx(pos[a][0]),
                sy(pos[a][1]),
                sx(pos[b][0]),
                sy(pos[b][1])
            );
        }
    }
    s += "</g>\n";
    let line = |ids: &[String], color: &str, width: f64, dash: &str| {
        let pts: Vec<String> = ids
            .iter()
            .filter_map(|v| at(v))
            .map(|(x, y)| format!("{x:.1},{y:.1}"))
            .collect();
        format!(
            "<polyline points=\"{}\" fill=\"none\" stroke=\"{color}\" stroke-width=\"{width}\" \
             stroke-dasharray=\"{dash}\" stroke-opacity=\"0.8\"/>\n",
            pts.join(" ")
        )
    };
    s += &line(gt_path, "#2ca02c", 6.0, "none");
    s += &line(trajectory, "#1f77b4", 2.5, "6 3");
    let visited: HashMap<&str, bool> = record.map.iter().map(|(v, b)| (v.as_str(), *b)).collect();
    for (n, p) in pos.iter().enumerate() {
        let (x, y) = (sx(p[0]), sy(p[1]));
        let (fill, stroke, r) = match visited.get(g.id(n)) {
            Some(true) => ("#1f77b4", "#1f77b4", 5.0),
            Some(false) => ("white", "#1f77b4", 5.0),
            None => ("#eee", "#ccc", 3.0),
        };
        s += &format!(
            "<circle cx=\"{x:.1}\" cy=\"{y:.1}\" r=\"{r}\" fill=\"{fill}\" stroke=\"{stroke}\"/>\n"
        );
    }
    for (goal, score) in record.local_goals() {
        if let Some((x, y)) = at(goal) {
            s += &format!(
                "<circle cx=\"{x:.1}\" cy=\"{y:.1}\" r=\"9\" fill=\"none\" stroke=\"#d62728\" \
                 stroke-width=\"2\"/>\n<text x=\"{:.1}\" y=\"{:.1}\" fill=\"#d62728\">{score:.3}</text>\n",
                x + 10.0,
                y - 8.0
            );
        }
    }
    if let (Some(first), Some(last)) = (gt_path.first(), gt_path.last()) {
        for (id, label) in [(first, "start"), (last, "goal")] {
            if let Some((x, y)) = at(id) {
                s += &format!(
                    "<text x=\"{:.1}\" y=\"{:.1}\" fill=\"#2ca02c\">{label}</text>\n",
                    x + 8.0,
                    y + 14.0
                );
            }
        }
    }
    s += &text_block(m, h + 20.0, 14.0, &legend, "");
    s + "</svg>\n"
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::StepRecord;
    use me_env::fixtures::line_graph;

    #[test]
    fn draws_every_node_and_the_local_goals() {
        let g = line_graph();
        let id = |n: usize| g.id(n).to_string();
        let rec = EpisodeRecord {
            instr_id: "x_0".into(),
            scan: "s".into(),
            steps: vec![StepRecord {
                t: 1,
                viewpoint: id(1),
                mode: Mode::Exploit,
                p_explore: 0.2,
                progress: 0.4,
                p_stop: 0.1,
                target: Some(id(5)),
                goal_score: Some(0.125),
            }],
            counted_moves: 2,
            map: vec![(id(0), true), (id(1), true), (id(5), false)],
            stopped: true,
            object: None,
            ended_at: None,
        };
        let svg = episode_svg(
            &g,
            &rec,
            &[id(0), id(1), id(5)],
            &[id(0), id(1), id(2)],
            "t",
        );
        assert_eq!(svg.matches("<circle").count(), g.len() + 1);
        assert!(svg.contains("0.125") && svg.contains("(1") && svg.contains("exploitations)"));
    }

    #[test]
    fn a_long_title_wraps_inside_the_canvas() {
        let g = line_graph();
        let rec = EpisodeRecord {
            instr_id: "x_0".into(),
            scan: "s".into(),
            steps: vec![],
            counted_moves: 0,
            map: vec![],
            stopped: true,
            object: None,
            ended_at: None,
        };
        let title = "walk down the long hallway past the kitchen and the dining table ".repeat(4);
        let svg = episode_svg(&g, &rec, &[], &[], &title);
        let fit = crate::svg::chars_in(720.0 - 80.0, 14.0);
        let head = &svg[..svg.find("</text>").unwrap()];
        let lines: Vec<&str> = head
            .split("<tspan")
            .skip(1)
            .map(|t| &t[t.find('>').unwrap() + 1..t.find("</tspan>").unwrap()])
            .collect();
        assert!(lines.len() >= 4, "{lines:?}");
        assert!(lines.iter().all(|l| l.chars().count() <= fit));
        // Every word of the title is drawn.
        assert_eq!(
            lines.join(" ").split_whitespace().count(),
            title.split_whitespace().count()
        );
    }
}
