//! A picture of a map as SVG text: roadmap, landmarks coloured by LEPD group, optional start,
//! goal, planned path and sensor range circles.
//!
//! Hand-written SVG (no fonts to embed: the viewer renders the text). The output depends only
//! on the inputs, so pictures are reproducible. World frame: x right, y up (the SVG y axis is
//! flipped).

use std::fmt::Write as _;

use nalgebra::Point2;

use super::{GroupKind, Map};

/// Colours for groups, cycled; always-present landmarks are drawn black.
const PALETTE: [&str; 8] = [
    "#d62728", "#1f77b4", "#2ca02c", "#9467bd", "#ff7f0e", "#17becf", "#e377c2", "#8c564b",
];

/// Width of the drawing area, pixels (height follows the map's aspect ratio).
const WIDTH_PX: f64 = 800.0;

/// What to draw on top of the map.
#[derive(Debug, Clone, Default)]
pub struct Overlay {
    /// Title line at the top.
    pub title: String,
    /// Start position, world frame, metres.
    pub start: Option<Point2<f64>>,
    /// Goal position, world frame, metres.
    pub goal: Option<Point2<f64>>,
    /// The planned path as world points (start, roadmap nodes, goal), metres.
    pub path: Vec<Point2<f64>>,
    /// If given, a dashed circle of this radius (metres) around every landmark.
    pub sensor_range_m: Option<f64>,
}

struct Frame {
    min_x: f64,
    max_y: f64,
    scale: f64,
    margin: f64,
}

impl Frame {
    fn x(&self, x: f64) -> f64 {
        self.margin + (x - self.min_x) * self.scale
    }
    fn y(&self, y: f64) -> f64 {
        self.margin + (self.max_y - y) * self.scale
    }
}

fn esc(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Renders `map` with `overlay` as a standalone SVG document.
pub fn render(map: &Map, overlay: &Overlay) -> String {
    let mut pts: Vec<Point2<f64>> = map.roadmap().nodes().to_vec();
    pts.extend(map.landmark_positions().iter().copied());
    pts.extend(overlay.start);
    pts.extend(overlay.goal);
    pts.extend(overlay.path.iter().copied());
    let (mut min_x, mut max_x, mut min_y, mut max_y) = (0.0f64, 1.0f64, 0.0f64, 1.0f64);
    if let Some(first) = pts.first() {
        (min_x, max_x, min_y, max_y) = (first.x, first.x, first.y, first.y);
        for p in &pts {
            min_x = min_x.min(p.x);
            max_x = max_x.max(p.x);
            min_y = min_y.min(p.y);
            max_y = max_y.max(p.y);
        }
    }
    let pad = overlay
        .sensor_range_m
        .unwrap_or(0.0)
        .max(0.05 * (max_x - min_x).max(max_y - min_y));
    let pad = if pad > 0.0 { pad } else { 1.0 };
    min_x -= pad;
    max_x += pad;
    min_y -= pad;
    max_y += pad;
    let scale = WIDTH_PX / (max_x - min_x);
    let margin = 40.0;
    let legend_h = 20.0 * (map.groups().len() as f64 + 2.0);
    let frame = Frame {
        min_x,
        max_y,
        scale,
        margin,
    };
    let w = WIDTH_PX + 2.0 * margin;
    let map_h = (max_y - min_y) * scale + 2.0 * margin;
    let h = map_h + legend_h;
    let r_node = 4.0;
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w:.0}" height="{h:.0}" viewBox="0 0 {w:.1} {h:.1}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let _ = writeln!(
        s,
        r#"<text x="{margin}" y="24" font-size="16">{}</text>"#,
        esc(&overlay.title)
    );
    // Sensor range circles (under everything else).
    if let Some(r) = overlay.sensor_range_m {
        for (i, p) in map.landmark_positions().iter().enumerate() {
            let colour = colour_of(map, i);
            let _ = writeln!(
                s,
                r#"<circle cx="{:.2}" cy="{:.2}" r="{:.2}" fill="none" stroke="{colour}" stroke-opacity="0.35" stroke-dasharray="4 3"/>"#,
                frame.x(p.x),
                frame.y(p.y),
                r * scale
            );
        }
    }
    // Roadmap edges and nodes.
    let nodes = map.roadmap().nodes();
    for (a, b) in map.roadmap().edges() {
        if let (Some(pa), Some(pb)) = (nodes.get(a), nodes.get(b)) {
            let _ = writeln!(
                s,
                r##"<line x1="{:.2}" y1="{:.2}" x2="{:.2}" y2="{:.2}" stroke="#bbbbbb" stroke-width="1"/>"##,
                frame.x(pa.x),
                frame.y(pa.y),
                frame.x(pb.x),
                frame.y(pb.y)
            );
        }
    }
    let label_nodes = nodes.len() <= 60;
    for (i, p) in nodes.iter().enumerate() {
        let _ = writeln!(
            s,
            r##"<circle cx="{:.2}" cy="{:.2}" r="{r_node}" fill="#777777"/>"##,
            frame.x(p.x),
            frame.y(p.y)
        );
        if label_nodes {
            let _ = writeln!(
                s,
                r##"<text x="{:.2}" y="{:.2}" fill="#555555" font-size="10">{i}</text>"##,
                frame.x(p.x) + 5.0,
                frame.y(p.y) - 5.0
            );
        }
    }
    // The path.
    if overlay.path.len() >= 2 {
        let pts: Vec<String> = overlay
            .path
            .iter()
            .map(|p| format!("{:.2},{:.2}", frame.x(p.x), frame.y(p.y)))
            .collect();
        let _ = writeln!(
            s,
            r##"<polyline points="{}" fill="none" stroke="#0050ff" stroke-width="3" stroke-opacity="0.8"/>"##,
            pts.join(" ")
        );
    }
    // Landmarks: squares, coloured by group, labelled with their tag id.
    let label_landmarks = map.landmarks().len() <= 40;
    for (i, l) in map.landmarks().iter().enumerate() {
        let colour = colour_of(map, i);
        let (x, y) = (frame.x(l.position.x), frame.y(l.position.y));
        let _ = writeln!(
            s,
            r#"<rect x="{:.2}" y="{:.2}" width="8" height="8" fill="{colour}"><title>tag {}</title></rect>"#,
            x - 4.0,
            y - 4.0,
            l.id
        );
        if label_landmarks {
            let _ = writeln!(
                s,
                r#"<text x="{:.2}" y="{:.2}" fill="{colour}">{}</text>"#,
                x + 6.0,
                y + 12.0,
                l.id
            );
        }
    }
    for (p, colour, name) in [
        (overlay.start, "#00a000", "start"),
        (overlay.goal, "#e00000", "goal"),
    ] {
        if let Some(p) = p {
            let _ = writeln!(
                s,
                r#"<circle cx="{:.2}" cy="{:.2}" r="7" fill="{colour}"/><text x="{:.2}" y="{:.2}" fill="{colour}">{name}</text>"#,
                frame.x(p.x),
                frame.y(p.y),
                frame.x(p.x) + 9.0,
                frame.y(p.y) + 4.0
            );
        }
    }
    // Legend.
    let mut y = map_h + 4.0;
    let _ = writeln!(
        s,
        r#"<rect x="{margin}" y="{:.1}" width="10" height="10" fill="black"/><text x="{:.1}" y="{:.1}">always present</text>"#,
        y,
        margin + 16.0,
        y + 10.0
    );
    for (gi, g) in map.groups().iter().enumerate() {
        y += 20.0;
        let colour = PALETTE[gi % PALETTE.len()];
        let params = match &g.kind {
            GroupKind::Independent { p_present } => {
                let first = p_present.first().copied().unwrap_or(0.0);
                if p_present.iter().all(|&p| p == first) {
                    format!("p_present = {first}")
                } else {
                    "p_present per landmark".to_string()
                }
            }
            GroupKind::Latent {
                p_no_landmarks,
                p_present_given_any,
            } => format!(
                "p_no_landmarks = {p_no_landmarks}, p_present_given_any = {p_present_given_any}"
            ),
            GroupKind::Mutex => "exactly one present".to_string(),
            GroupKind::Table { rows } => format!("{} rows", rows.len()),
        };
        let _ = writeln!(
            s,
            r#"<rect x="{margin}" y="{:.1}" width="10" height="10" fill="{colour}"/><text x="{:.1}" y="{:.1}">group {gi}: {} ({} landmarks), {}</text>"#,
            y,
            margin + 16.0,
            y + 10.0,
            g.kind.name(),
            g.members.len(),
            esc(&params)
        );
    }
    let _ = writeln!(s, "</svg>");
    s
}

fn colour_of(map: &Map, index: usize) -> &'static str {
    match map.group_of(index) {
        Some(g) => PALETTE[g % PALETTE.len()],
        None => "black",
    }
}
